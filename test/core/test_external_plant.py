"""The bringup's driver-side rules without ROS: domain choice, the driver wait, a lost driver."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ductbot_bringup.graph import external


def test_domain_from_the_flag_then_the_environment_then_a_lease() -> None:
    assert external.resolve_domain(7, {"ROS_DOMAIN_ID": "57"}) == (7, "--domain-id")
    assert external.resolve_domain(None, {"ROS_DOMAIN_ID": "57"}) == (57, "$ROS_DOMAIN_ID")
    assert external.resolve_domain(None, {})[0] is None
    assert external.resolve_domain(None, {"ROS_DOMAIN_ID": " "})[0] is None


@pytest.mark.parametrize(("flag", "env", "match"), [
    (None, {"ROS_DOMAIN_ID": "abc"}, "must be an integer"),
    (None, {"ROS_DOMAIN_ID": "500"}, r"0\.\.101, got 500 \(\$ROS_DOMAIN_ID\)"),
    (-1, {}, r"got -1 \(--domain-id\)"),
])
def test_bad_domain_is_refused_naming_its_source(flag: int | None, env: dict[str, str],
                                                 match: str) -> None:
    with pytest.raises(ValueError, match=match):
        external.resolve_domain(flag, env)


def test_announced_domain_is_written_into_the_run_directory(tmp_path: Path) -> None:
    text = external.announce_domain(57, "$ROS_DOMAIN_ID", tmp_path)
    assert "export ROS_DOMAIN_ID=57 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in text
    record = yaml.safe_load((tmp_path / "ros_domain.yaml").read_text())
    assert record == {"ros_domain_id": 57, "source": "$ROS_DOMAIN_ID",
                      "ros_automatic_discovery_range": "LOCALHOST", "network": "local"}


def test_driver_needs_an_odom_publisher_and_a_torque_subscriber_besides_the_recorder() -> None:
    assert external.driver_present(1, 2, recording=True)
    assert not external.driver_present(1, 1, recording=True)  # only the recorder subscribes
    assert external.driver_present(1, 1, recording=False)
    assert not external.driver_present(0, 2, recording=True)
    message = external.no_driver_message(9, 3.0, 0, 1, recording=True)
    assert "no /odom publisher, no /wheel_torques subscriber" in message


def test_odometry_watch_names_a_lost_driver_only_past_the_timeout() -> None:
    watch = external.OdometryWatch(odom_timeout_s=0.5, first_timeout_s=10.0, started_s=100.0)
    assert watch.lost(105.0) is None  # the first sample may take first_timeout_s
    assert "no /odom within 10 s" in str(watch.lost(110.5))
    for k in range(50):
        watch.received(106.0 + 0.02 * k)
    assert watch.lost(107.4) is None
    cause = watch.lost(107.6)
    assert cause is not None and "no /odom for 0.62 s" in cause and "after 50 samples" in cause


def test_odom_timeout_from_the_params_else_the_default() -> None:
    assert external.odom_timeout_s({"odom_timeout_s": 0.3}, {"odom_timeout_s": 0.5}) == 0.3
    assert external.odom_timeout_s({}, {"odom_timeout_s": 0.5}) == 0.5
    with pytest.raises(ValueError, match="odom_timeout_s"):
        external.odom_timeout_s({"odom_timeout_s": float("nan")}, {})


def test_reference_start_defaults_to_at_robot_next_to_a_driver_only() -> None:
    import yaml

    from ductbot_bringup.graph.node_params import node_parameters
    from ductbot_bringup.offline.scenario import load_scenario

    def spec(overrides: list[str], external: bool) -> dict[str, object]:
        params = node_parameters(load_scenario("default", overrides), "realtime", True, external)
        loaded = yaml.safe_load(params["reference_publisher"]["spec_yaml"])
        assert isinstance(loaded, dict)
        return loaded

    assert spec([], external=True)["start"] == "at_robot"  # anchored by the controller
    assert spec(["reference.start=origin"], external=True)["start"] == "origin"
    assert "start" not in spec([], external=False)  # the simulator: today's reference
    anchored = spec(["reference.start=at_robot"], external=False)  # at the initial pose
    assert anchored["start"] == "anchored"
    assert (anchored["x0_m"], anchored["y0_m"]) == (-0.02, 0.05)
