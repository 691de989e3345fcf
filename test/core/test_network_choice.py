"""The bringup's network guard (ductbot_bringup.graph.network), without ROS.

Discovery beyond this computer only with --network trusted|secured; otherwise exit 2 with one
line, before anything is created. No test here starts a node with SUBNET discovery: on these
machines DDS traffic must not leave loopback.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.graph.external import announce_domain
from ductbot_bringup.graph.network import choose_network
from ductbot_bringup.graph.processes import ros_environment


@pytest.mark.parametrize("environ", [{}, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
                                     {"ROS_AUTOMATIC_DISCOVERY_RANGE": "localhost"}])
def test_without_the_option_discovery_stays_on_this_computer(environ: dict[str, str]) -> None:
    choice = choose_network(None, environ)
    assert (choice.network, choice.discovery_range) == ("local", "LOCALHOST")
    assert "this computer only" in choice.describe()


@pytest.mark.parametrize(("environ", "named"), [
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET"),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT"}, "SYSTEM_DEFAULT"),
    ({"ROS_STATIC_PEERS": "192.168.1.7"}, "ROS_STATIC_PEERS=192.168.1.7")])
def test_a_reach_beyond_this_computer_is_refused_without_the_option(
        environ: dict[str, str], named: str) -> None:
    with pytest.raises(ValueError, match="--network trusted") as exc:
        choose_network(None, environ)
    assert named in str(exc.value) and "\n" not in str(exc.value)


def test_trusted_takes_the_requested_range_or_subnet_and_says_who_can_join() -> None:
    assert choose_network("trusted", {}).discovery_range == "SUBNET"
    choice = choose_network("trusted", {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT",
                                        "ROS_STATIC_PEERS": "10.0.0.2"})
    assert choice.discovery_range == "SYSTEM_DEFAULT" and choice.static_peers == "10.0.0.2"
    assert "--network trusted" in choice.describe() and "10.0.0.2" in choice.describe()


def test_secured_needs_sros2_enforced_with_a_keystore(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="ROS_SECURITY_ENABLE=true") as exc:
        choose_network("secured", {})
    assert "PyPI wheels" in str(exc.value)
    enforced = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce",
                "ROS_SECURITY_KEYSTORE": str(tmp_path)}
    assert choose_network("secured", enforced).network == "secured"
    with pytest.raises(ValueError, match="KEYSTORE"):
        choose_network("secured", {**enforced, "ROS_SECURITY_KEYSTORE": str(tmp_path / "no")})


def test_unknown_ranges_and_networks_are_refused() -> None:
    with pytest.raises(ValueError, match="ROS_AUTOMATIC_DISCOVERY_RANGE must be"):
        choose_network(None, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "EVERYWHERE"})
    with pytest.raises(ValueError, match="--network must be"):
        choose_network("open", {})


def test_the_start_lines_and_the_record_carry_domain_range_and_network(tmp_path: Path) -> None:
    import yaml

    text = announce_domain(7, "--domain-id", tmp_path, choose_network("trusted", {}))
    assert "ROS domain 7 (--domain-id), discovery SUBNET" in text
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET" in text
    record = yaml.safe_load((tmp_path / "ros_domain.yaml").read_text())
    assert (record["network"], record["ros_automatic_discovery_range"]) == ("trusted", "SUBNET")


def test_localhost_nodes_get_no_static_peers() -> None:
    env = ros_environment(3, base={"ROS_STATIC_PEERS": "10.0.0.2"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and "ROS_STATIC_PEERS" not in env


def test_run_refuses_subnet_discovery_with_exit_2_one_line_and_creates_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    out = tmp_path / "run"
    assert cli.main(["run", "default", "--out", str(out), "--domain-id", "5", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ductbot: error: ROS_AUTOMATIC_DISCOVERY_RANGE")
    assert not out.exists()


def test_run_refuses_an_unusable_command_key_with_exit_2_and_creates_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    loose = tmp_path / "key"
    loose.write_text("ab" * 32)
    loose.chmod(0o644)
    for path in (tmp_path / "missing", loose):
        out = tmp_path / "run"
        assert cli.main(["run", "default", "--out", str(out), "--domain-id", "5", "--quiet",
                         "--command-key", str(path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("ductbot: error: ") and "key" in err[0]
        assert "ab" * 32 not in err[0] and not out.exists()


def test_secured_puts_every_started_process_in_the_enclave_its_generated_policy_names(
        tmp_path: Path) -> None:
    from ductbot_bringup.graph.bringup import NODES
    from ductbot_bringup.graph.permissions import enclaves

    enforced = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce",
                "ROS_SECURITY_KEYSTORE": str(tmp_path)}
    secured = choose_network("secured", enforced)
    started = [name for _, name in NODES] + ["recorder", "ductbot_bringup"]
    args = {name: secured.ros_args(name) for name in started}
    assert all(a[0] == "--enclave" and len(a) == 2 for a in args.values())
    # every process the bringup starts has a policy file, and no two share an enclave
    assert {a[1] for a in args.values()} == set(enclaves()) - {"/ductbot/template_driver"}
    for choice in (choose_network(None, {}), choose_network("trusted", {})):
        assert all(choice.ros_args(name) == [] for name in started)
