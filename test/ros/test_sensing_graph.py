"""`ductbot run` with driver-like feedback: the bag holds the new topics with their QoS, and
the lockstep graph matches `ductbot simulate` (the batched compiled closed loop) for each
feedback mode (truth: test_graph.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from test_graph import run_bringup

from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import DomainLease, ProcessGroup, ros_environment
from ductbot_bringup.offline.runner import run_scenario
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_control.ros.topics import graph_topics

DURATION_S = 3.0


def _run(tmp: Path, feedback: str) -> dict[str, Any]:
    lease = DomainLease()
    group = ProcessGroup()
    try:
        out = tmp / f"run_{feedback}"
        code, log = run_bringup(group, ros_environment(lease.domain_id), out, "--duration",
                                str(DURATION_S), "--set", f"feedback={feedback}")
    finally:
        group.stop_all()
        lease.release()
    by_topic: dict[str, list[Any]] = {}
    qos: dict[str, str] = {}
    with AnyReader([out / "bag"], default_typestore=ductbot_typestore()) as reader:
        for conn in reader.connections:
            qos[conn.topic] = str(conn.ext.offered_qos_profiles)
        for conn, _, raw in reader.messages():
            by_topic.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return {"code": code, "log": log, "msgs": by_topic, "qos": qos}


@pytest.fixture(scope="module", params=["wheel_odometry", "localizer"])
def sensing_run(request: pytest.FixtureRequest,
                tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    run = _run(tmp_path_factory.mktemp("sensing"), request.param)
    run["feedback"] = request.param
    return run


def test_bag_holds_the_driver_topics(sensing_run: dict[str, Any]) -> None:
    assert sensing_run["code"] == 0, sensing_run["log"]
    msgs = sensing_run["msgs"]
    assert set(msgs) == {t.name for t in graph_topics(sensing_run["feedback"])}
    steps = round(DURATION_S * 100) + 1
    assert len(msgs["/imu"]) == len(msgs["/odom"]) == steps
    for name in ("front_left", "rear_left", "front_right", "rear_right"):  # 20 Hz each
        assert abs(len(msgs[f"/ultrasonic/{name}"]) - steps / 5) <= 1, name
    odom = msgs["/odom"][-1]
    assert odom.header.frame_id == "odom" and odom.twist.twist.linear.y == 0.0
    assert msgs["/imu"][0].orientation_covariance[0] == -1.0  # REP 145: no orientation
    assert msgs["/sim/truth/odom"][0].header.frame_id == "map"
    if sensing_run["feedback"] == "localizer":
        est = msgs["/localizer/odom"]
        assert len(est) == steps and est[0].header.frame_id == "map"
        assert est[-1].pose.covariance[7] > 0.0  # y variance published
        tf = msgs["/tf"][-1].transforms
        assert [(t.header.frame_id, t.child_frame_id) for t in tf] == [("map", "odom")]
    for topic in ("/imu", "/ultrasonic/front_left", "/sim/truth/odom"):
        assert "RELIABLE" in sensing_run["qos"][topic], sensing_run["qos"][topic]


def test_lockstep_graph_matches_ductbot_simulate(sensing_run: dict[str, Any]) -> None:
    feedback = sensing_run["feedback"]
    scenario = load_scenario("default", [f"feedback={feedback}", f"duration_s={DURATION_S}"])
    offline = run_scenario(scenario).series
    n = len(offline["t_s"])
    msgs = sensing_run["msgs"]
    for topic, (x_col, y_col) in (("/sim/truth/odom", ("x_m", "y_m")),
                                  ("/odom" if feedback == "wheel_odometry" else
                                   "/localizer/odom", ("x_est_m", "y_est_m"))):
        x = np.array([m.pose.pose.position.x for m in msgs[topic][:n]])
        y = np.array([m.pose.pose.position.y for m in msgs[topic][:n]])
        np.testing.assert_allclose(x, offline[x_col], rtol=0, atol=1e-6, err_msg=topic)
        np.testing.assert_allclose(y, offline[y_col], rtol=0, atol=1e-6, err_msg=topic)
    # the same sensor samples: every ranger reading of the graph is the offline one
    for name in ("front_left", "rear_right"):
        graph = np.array([m.range for m in msgs[f"/ultrasonic/{name}"]])
        column = offline[f"range_{name}_m"]
        fired = column[~np.isnan(column)]
        np.testing.assert_array_equal(graph[:len(fired)], fired.astype(np.float32))
    tau = np.array([m.left_nm for m in msgs["/wheel_torques"][:n]])
    np.testing.assert_allclose(tau, offline["tau_L_nm"], rtol=0, atol=1e-6)
