"""Command faults on a realtime simulator: a burst of bad commands faster than the plant steps.
Every command is accounted for (rejected, lost in the queue, or sent before the first one
arrived), none is applied, and the plant keeps stepping."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

from ductbot_bringup.graph.processes import ProcessGroup

from conftest import HERE as ROS_TESTS
from conftest import SimProbe
from discovery import spin_until

N = 4000
SIM_STATUS = "platform_sim: command"


def test_a_burst_of_bad_commands_is_counted_whole_and_none_is_applied(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    import ductbot_control.ros.topics as topics

    probe = SimProbe(ros_node, [SIM_STATUS])
    statuses = probe.statuses[SIM_STATUS]
    executable = (ROS_TESTS.parents[1] / "install" / "ductbot_sim" / "lib" / "ductbot_sim"
                  / "platform_sim")
    sim = processes.start("platform_sim", [str(executable), "--ros-args", "-p",
                                           "time_mode:=realtime", "-p",
                                           "required_subscribers.odom:=0", "-p",
                                           "required_subscribers.diagnostics:=1"],
                          ros_env, log_path=tmp_path / "sim.log")
    # sim time beyond 4.2 s: every burst stamp (k ms, k < 4000) is stale by then
    assert spin_until(ros_node, lambda: probe.clock_ns > 5e9, 60.0), (
        (tmp_path / "sim.log").read_text())
    before_burst = probe.clock_ns
    started = time.monotonic()
    # values 0.001 k N*m: in range below k = 951 (stale stamps), out of range above
    processes.start("burst", [sys.executable, str(ROS_TESTS / "burst_publisher.py"),
                              topics.WHEEL_TORQUES.name, str(N)], ros_env,
                    log_path=tmp_path / "burst.log")

    def counted() -> dict[str, str] | None:
        for v in reversed(statuses):
            total = sum(int(v[k]) for k in ("rejected_nonfinite", "rejected_out_of_range",
                                            "rejected_stale", "rejected_future",
                                            "commands_lost", "commands_before_first"))
            if total >= N:
                return v
        return None

    assert spin_until(ros_node, lambda: counted() is not None, 90.0), statuses[-1:]
    v = counted()
    assert v is not None
    assert int(v["rejected_out_of_range"]) + int(v["rejected_stale"]) + int(
        v["commands_lost"]) + int(v["commands_before_first"]) == N, v
    assert int(v["rejected_out_of_range"]) + int(v["commands_lost"]) + int(
        v["commands_before_first"]) >= N - 951
    assert all(a == (0.0, 0.0) for a in probe.applied), "a rejected command was applied"
    assert all(math.isfinite(x) for a in probe.applied for x in a)
    wall_s = time.monotonic() - started
    sim_s = (probe.clock_ns - before_burst) * 1e-9
    print(f"burst: {v}; sim advanced {sim_s:.2f} s in {wall_s:.2f} s of wall time")
    assert sim.poll() is None
