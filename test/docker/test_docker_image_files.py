"""docker/Dockerfile.pypi, its build script and docker/compose_host.py, checked without an engine.

The image itself is built and run by test_docker_e2e.py (scripts/test-docker.sh); these checks
run in every test run and catch what would only fail there, minutes later.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DOCKER = ROOT / "docker"
DOCKERFILE = (DOCKER / "Dockerfile.pypi").read_text()
PACKAGES = ("ductbot_msgs", "ductbot_control", "ductbot_sim", "ductbot_bringup")


def load_compose_host() -> ModuleType:
    spec = importlib.util.spec_from_file_location("compose_host", DOCKER / "compose_host.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


compose_host = load_compose_host()


def instructions(text: str) -> list[list[str]]:
    """Dockerfile instructions as word lists: continuations joined, comments dropped."""
    lines = [line for line in text.splitlines() if not line.lstrip().startswith("#")]
    joined = re.sub(r"\\\n", " ", "\n".join(lines))
    return [line.split() for line in joined.splitlines() if line.strip()]


def test_every_stage_is_debian_bookworm() -> None:
    froms = [words[1] for words in instructions(DOCKERFILE) if words[0] == "FROM"]
    assert froms == ["debian:bookworm", "debian:bookworm"]


def test_pip_installs_offline_from_the_wheelhouse_the_pinned_requirements() -> None:
    env = " ".join(" ".join(w[1:]) for w in instructions(DOCKERFILE) if w[0] == "ENV")
    assert "PIP_NO_INDEX=1" in env and "PIP_FIND_LINKS=/wheelhouse" in env
    runs = [" ".join(w) for w in instructions(DOCKERFILE) if w[0] == "RUN"]
    assert any("pip install -q -r /tmp/requirements.txt" in r for r in runs)
    assert any("fix_wheel_cmake.py" in r for r in runs)
    assert not any("index-url" in r for r in runs), "the build must not name an index"


def test_every_copied_file_is_staged_by_the_build_script() -> None:
    build_script = (DOCKER / "build-image.sh").read_text()
    sources = [source for words in instructions(DOCKERFILE) if words[0] == "COPY"
               and not words[1].startswith("--from") for source in words[1:-1]]
    assert set(PACKAGES) <= set(sources)
    for source in sources:
        if source == "wheelhouse":
            assert '"$context/wheelhouse"' in build_script
        else:
            assert (ROOT / source).exists(), source
            assert re.search(rf"\s{re.escape(source)}\s", build_script), f"{source} not staged"


def test_the_entrypoint_is_valid_bash() -> None:
    assert ["ENTRYPOINT", '["/entrypoint.sh"]'] in instructions(DOCKERFILE)
    for script in ("entrypoint-pypi.sh", "lib.sh", "dockerd.sh", "make-wheelhouse.sh",
                   "make-base.sh", "build-image.sh"):
        assert subprocess.run(["bash", "-n", str(DOCKER / script)]).returncode == 0, script


def test_dockerd_is_started_without_a_bridge_or_nat() -> None:
    text = (DOCKER / "dockerd.sh").read_text()
    for flag in ("--bridge=none", "--iptables=false", "--ip-masq=false", "--pidfile"):
        assert flag in text, flag


# --- compose_host.py -----------------------------------------------------------------------------
def compose_file() -> dict[str, Any]:
    data = yaml.safe_load((DOCKER / "compose.host.yaml").read_text())
    assert isinstance(data, dict)
    return data


def test_services_start_after_what_they_depend_on() -> None:
    names = [name for name, _ in compose_host.services_in_order(compose_file())]
    assert sorted(names) == ["controller", "reference", "sim"]
    assert names[0] == "sim"


def test_each_service_runs_on_the_host_network_with_the_domain_given() -> None:
    env = {"ROS_DOMAIN_ID": "42"}
    for name, service in compose_host.services_in_order(compose_file()):
        argv = compose_host.run_arguments("p", name, service, env)
        assert argv[:2] == ["docker", "run"]
        assert argv[argv.index("--network") + 1] == "host"
        assert argv[argv.index("--ipc") + 1] == "host"
        assert "ROS_DOMAIN_ID=42" in argv and "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in argv
        assert argv[argv.index("--name") + 1] == f"p-{name}"
        assert argv[argv.index("ductbot:pypi") + 1] == "node"


@pytest.mark.parametrize("change, message", [
    ({"network_mode": "bridge"}, "network_mode must be host"),
    ({"network_mode": None}, "network_mode must be host"),
    ({"networks": ["ros"]}, "unsupported keys"),
    ({"ipc": "private"}, "ipc must be host"),
    ({"depends_on": ["nope"]}, "unknown service nope"),
])
def test_what_the_runner_does_not_implement_is_rejected(change: dict[str, Any],
                                                        message: str) -> None:
    data = compose_file()
    data["services"]["sim"].update(change)
    with pytest.raises(compose_host.ComposeError, match=message):
        compose_host.services_in_order(data)


def test_a_dependency_cycle_is_rejected() -> None:
    data = compose_file()
    data["services"]["sim"]["depends_on"] = ["controller"]
    with pytest.raises(compose_host.ComposeError, match="cycle"):
        compose_host.services_in_order(data)


def test_interpolation_takes_the_variable_or_its_default() -> None:
    assert compose_host.interpolate("${A:-x}/${B}", {"A": "1"}) == "1/"
    assert compose_host.interpolate("${A:-x}", {}) == "x"


@pytest.mark.parametrize("argv", [["up", "--domain-id", "300"], ["up", "--project", "Bad/Name"],
                                  ["sideways"]])
def test_bad_arguments_exit_with_code_2(argv: list[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        compose_host.main(argv)
    assert exit_info.value.code == 2


def test_a_bad_compose_file_is_one_line_and_exit_code_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "c.yaml"
    bad.write_text("services: [1, 2]\n")
    assert compose_host.main(["up", "--file", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no services mapping" in err
