"""`ductbot run default --robot FILE`: a heavier robot with coarser encoders and its own ranger
layout, through the real graph (lockstep, real processes over DDS on loopback, 3 s).

The nodes get the robot's values (their params files in RUN/params, what they were started
with) and the recorded run shows them: wheel odometry on the 1024-count lattice, only the
robot's rangers with its cone and range limit, torques beyond the default 0.95 N*m limit up to
the robot's 1.5 N*m, and more than 1.5 times the default robot's mean torque (the offline run
of the same scenario without the file: the graph equals it, test_graph.py) for twice the mass.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from test_graph import read_bag, run_bringup

from ductbot_bringup.graph.processes import ProcessGroup
from ductbot_bringup.offline.runner import run_scenario
from ductbot_bringup.offline.scenario import load_scenario

DURATION_S = 3.0
DT_S = 0.01
TICKS_PER_REV = 1024
R_M = 0.05  # the default set's wheel radius (the file does not change it)
LAYOUT = [{"name": "front_left", "x_m": 0.12, "y_m": 0.115, "yaw_rad": math.pi / 2},
          {"name": "rear_left", "x_m": -0.12, "y_m": 0.115, "yaw_rad": math.pi / 2},
          {"name": "front_right", "x_m": 0.0, "y_m": -0.115, "yaw_rad": -math.pi / 2}]
ROBOT = {"name": "heavy-test", "platform": {"m_kg": 16.0, "I_kgm2": 0.39, "tau_max_nm": 1.5},
         "driver": {"command_timeout_s": 0.3}, "encoders": {"ticks_per_rev": TICKS_PER_REV},
         "sensors": {"fov_rad": 0.3, "n_rays": 3, "max_range_m": 1.5, "rangers": LAYOUT}}


@pytest.fixture(scope="module")
def robot_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from ductbot_bringup.graph.processes import DomainLease, ros_environment

    root = tmp_path_factory.mktemp("robot_graph")
    robot_file = root / "robot.yaml"
    robot_file.write_text(yaml.safe_dump(ROBOT))
    lease = DomainLease()
    group = ProcessGroup()
    try:
        out = root / "run"
        code, log = run_bringup(group, ros_environment(lease.domain_id), out, "--duration",
                                str(DURATION_S), "--robot", str(robot_file))
    finally:
        group.stop_all()
        lease.release()
    return {"code": code, "log": log, "out": out, "msgs": read_bag(out / "bag")}


def node_params(out: Path, node: str) -> dict[str, Any]:
    return yaml.safe_load((out / "params" / f"{node}.yaml").read_text())[node]["ros__parameters"]


def test_the_nodes_are_started_with_the_robots_values(robot_run: dict[str, Any]) -> None:
    assert robot_run["code"] == 0, robot_run["log"]
    out = robot_run["out"]
    sim, controller = node_params(out, "platform_sim"), node_params(out, "tracking_controller")
    localizer = node_params(out, "duct_localizer")
    for node in (sim, controller):
        assert (node["platform.m_kg"], node["platform.I_kgm2"], node["platform.tau_max_nm"]) \
            == (16.0, 0.39, 1.5)
    assert sim["command_timeout_s"] == 0.3 and sim["encoder.ticks_per_rev"] == TICKS_PER_REV
    mounts = [v for m in LAYOUT for v in (m["x_m"], m["y_m"], m["yaw_rad"])]
    for node in (sim, localizer):
        assert node["rangers.names"] == "front_left,rear_left,front_right"
        assert node["rangers.mounts_xyyaw"] == mounts
        assert (node["rangers.fov_rad"], node["rangers.n_rays"]) == (0.3, 3)


def test_the_recorded_run_shows_the_robots_encoders_rangers_and_torque_limit(
        robot_run: dict[str, Any]) -> None:
    msgs = robot_run["msgs"]
    # wheel odometry speed = r 2 pi (dn_L + dn_R) / 2 / (N dt): (dn_L + dn_R) integer at N = 1024
    # (and odd somewhere, so not a coarser lattice; 4096 counts give quarters of it)
    v = np.array([m.twist.twist.linear.x for _, m in msgs["/odom"]])
    counts = v * TICKS_PER_REV * DT_S / (math.pi * R_M)
    assert np.count_nonzero(v) > 100
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    assert np.any(np.round(counts).astype(int) % 2 == 1)
    rangers = {t.removeprefix("/ultrasonic/") for t in msgs if t.startswith("/ultrasonic/")}
    assert rangers == {m["name"] for m in LAYOUT}
    for name in rangers:
        readings = [m for _, m in msgs[f"/ultrasonic/{name}"]]
        assert len(readings) >= 50  # 20 Hz over 3 s
        assert all(math.isclose(m.field_of_view, 0.3, rel_tol=1e-6) and m.max_range == 1.5
                   for m in readings)
    applied = np.array([(m.left_applied_nm, m.right_applied_nm) for _, m in msgs["/sim/truth"]])
    assert np.max(np.abs(applied)) > 0.95 and np.max(np.abs(applied)) <= 1.5 + 1e-9


def test_the_heavier_robot_takes_more_torque_than_the_default_one(
        robot_run: dict[str, Any]) -> None:
    default = run_scenario(load_scenario("default", [f"duration_s={DURATION_S}"])).series
    default_nm = np.mean(np.abs(np.r_[default["tau_L_nm"], default["tau_R_nm"]]))
    heavy = np.array([(m.left_nm, m.right_nm) for _, m in robot_run["msgs"]["/wheel_torques"]])
    assert np.mean(np.abs(heavy)) > 1.5 * default_nm  # 16 kg against 7.8 kg
