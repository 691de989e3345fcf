"""``ductbot bench driver-lost [--json] [--kill-after-s 10]``: how fast a run next to a
driver ends when the driver dies.

The template driver and ``ductbot run default --plant external --duration 60`` run as
separate processes on a leased domain; once the controller has answered ``--kill-after-s``
seconds of odometry (counted on /wheel_torques by a probe node, not slept) the driver gets
SIGKILL. Measured (wall, CLOCK_MONOTONIC, which the run's ``stop_timeline.json`` shares):
``detection_s`` (SIGKILL to the start of the stop: the odometry timeout, 0.5 s, plus the
supervisor's poll), ``nodes_stopped_s`` / ``recorder_stopped_s`` (from the start of the stop),
``summary_s``, ``exit_s`` (the rest: the bringup's own exit) and ``kill_to_exit_s``. Goal:
graph stopped (``detection_s`` + ``recorder_stopped_s``) <= ``odom_timeout_s`` + 1 s. Wall
figures grow with the load average, printed next to them.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ductbot_bringup.bench.kinds import kind_parser, print_result
from ductbot_bringup.graph.bringup import executable
from ductbot_bringup.graph.processes import DomainLease, ProcessGroup, ros_environment

ODOM_TIMEOUT_S = 0.5  # the controller's default odom_timeout_s
STOP_GOAL_S = 1.0  # graph stopped within this after the odometry timeout


def add_kind(kinds: Any) -> None:
    q = kind_parser(kinds, "driver-lost", "stop time of a run whose driver dies", __doc__, run)
    q.add_argument("--kill-after-s", type=float, default=10.0,
                   help="answered odometry before the kill [s of 100 Hz samples] (10)")


def _answers_until(domain_id: int, count: int, timeout_s: float) -> bool:
    """Spins a probe node until /wheel_torques carried ``count`` messages."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from ductbot_control.ros.qos import message_class, qos_for
    from ductbot_control.ros.topics import WHEEL_TORQUES

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("bench_driver_lost", context=context)
    seen = [0]

    def on_answer(msg: object) -> None:
        seen[0] += 1

    node.create_subscription(message_class(WHEEL_TORQUES.type_name), WHEEL_TORQUES.name,
                             on_answer, qos_for(WHEEL_TORQUES))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    try:
        while seen[0] < count and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return seen[0] >= count


def measure(root: Path, domain_id: int, kill_after_s: float) -> dict[str, float]:
    env = ros_environment(domain_id, log_dir=root / "ros_log")
    group = ProcessGroup()
    out = root / "run"
    try:
        driver = group.start("driver", [str(executable("ductbot_sim", "template_driver"))],
                             env, root / "driver.log")
        bringup = group.start("bringup", [
            sys.executable, "-m", "ductbot_bringup.graph.bringup", "default", "--plant",
            "external", "--duration", "60", "--quiet", "--out", str(out),
            "--domain-id", str(domain_id)], env, root / "bringup.log")
        if not _answers_until(domain_id, round(100 * kill_after_s), 120.0):
            raise RuntimeError(f"the controller never answered (log: {root / 'bringup.log'})")
        os.kill(driver.pid, signal.SIGKILL)
        killed = time.monotonic()
        code = bringup.popen.wait(timeout=120.0)
        kill_to_exit_s = time.monotonic() - killed
    finally:
        group.stop_all(grace_s=5.0)
    timeline = json.loads((out / "stop_timeline.json").read_text())
    detection_s = timeline["stop_started_monotonic_s"] - killed
    summary_s = timeline.get("summary_s", 0.0)
    return {"exit_code": code, "kill_to_exit_s": kill_to_exit_s, "detection_s": detection_s,
            "nodes_stopped_s": timeline["nodes_stopped_s"],
            "recorder_stopped_s": timeline["recorder_stopped_s"], "summary_s": summary_s,
            "exit_s": kill_to_exit_s - detection_s - timeline["recorder_stopped_s"] - summary_s,
            "graph_stopped_after_timeout_s": detection_s + timeline["recorder_stopped_s"]
            - ODOM_TIMEOUT_S,
            "goal_s": STOP_GOAL_S, "load_average_1min": os.getloadavg()[0]}


def run(args: argparse.Namespace) -> int:
    if not args.kill_after_s > 0.0:
        raise ValueError(f"--kill-after-s must be > 0, got {args.kill_after_s!r}")
    lease = DomainLease()
    try:
        with tempfile.TemporaryDirectory(prefix="ductbot-bench-") as tmp:
            result = measure(Path(tmp), lease.domain_id, args.kill_after_s)
    finally:
        lease.release()
    print_result(result, args.json, _lines)
    return 0


def _lines(r: Mapping[str, Any]) -> list[str]:
    return [f"driver killed: bringup exit {r['exit_code']} after {r['kill_to_exit_s']:.2f} s "
            f"(load {r['load_average_1min']:.1f}): detection {r['detection_s']:.2f} s, nodes "
            f"stopped {r['nodes_stopped_s']:.2f} s, recorder {r['recorder_stopped_s']:.2f} s, "
            f"summary {r['summary_s']:.2f} s, exit {r['exit_s']:.2f} s; graph stopped "
            f"{r['graph_stopped_after_timeout_s']:.2f} s after the odometry timeout "
            f"(goal <= {STOP_GOAL_S} s)"]
