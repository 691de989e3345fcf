"""The lockstep graph on duct_bend's clothoid-eased reference equals `ductbot simulate`: the
reference publisher and the controller sample the same eased path as the offline loop (the
run starts 12 s into the path, on the entry clothoid, so the short run sees ω_r ramping; the
scenario's own feedback, the localizer)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader

from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import DomainLease, ProcessGroup, ros_environment
from ductbot_bringup.offline.runner import run_scenario
from ductbot_bringup.offline.scenario import load_scenario

DURATION_S = 3.0
# on the entry clothoid at t = 0 (it starts at s = 0.555 m, 11.1 s), the robot on that point
OVERRIDES = ("reference.t0_s=-12.0", "initial_pose.x_m=0.6", "initial_pose.y_m=0.0")


def test_graph_matches_the_offline_simulator_on_the_eased_bend(tmp_path: Path) -> None:
    scenario = load_scenario("duct_bend", [f"duration_s={DURATION_S}", *OVERRIDES])
    offline = run_scenario(scenario).series
    assert np.all(np.diff(offline["omega_r_radps"]) > 0.0)  # on the clothoid: ω_r ramps
    lease, group = DomainLease(), ProcessGroup()
    out = tmp_path / "run"
    try:
        argv = [sys.executable, "-m", "ductbot_bringup.graph.bringup", "duct_bend", "--out",
                str(out), "--domain-id", str(lease.domain_id), "--quiet", "--duration",
                str(DURATION_S), *(a for o in OVERRIDES for a in ("--set", o))]
        proc = group.start("bringup", argv, ros_environment(lease.domain_id),
                           log_path=tmp_path / "run.log")
        code = proc.popen.wait(timeout=180.0)
        proc.close_log()
    finally:
        group.stop_all()
        lease.release()
    assert code == 0, (tmp_path / "run.log").read_text()
    truth, torques = [], []
    with AnyReader([out / "bag"], default_typestore=ductbot_typestore()) as reader:
        for conn, _, raw in reader.messages():
            if conn.topic == "/sim/truth/odom":
                truth.append(reader.deserialize(raw, conn.msgtype))
            elif conn.topic == "/wheel_torques":
                torques.append(reader.deserialize(raw, conn.msgtype))
    n = len(offline["t_s"])
    x = np.array([m.pose.pose.position.x for m in truth[:n]])
    y = np.array([m.pose.pose.position.y for m in truth[:n]])
    np.testing.assert_allclose(x, offline["x_m"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(y, offline["y_m"], rtol=0, atol=1e-6)
    tau = np.array([m.left_nm for m in torques[:n]])
    np.testing.assert_allclose(tau, offline["tau_L_nm"], rtol=0, atol=1e-6)
