"""``ductbot bench graph [--json] [--duration-s 60] [--realtime-duration-s 20]``.

1. Lockstep: the default scenario through the whole graph (recorder on) for ``--duration-s``
   sim seconds at 100 Hz: ``lockstep_steps_per_s`` = steps / wall time from the simulator's
   step-0 status to its finish; ``rtf`` = sim s / that wall time.
2. A bare rclpy ping-pong between two processes (Odometry out, WheelTorques back, one at a
   time: the floor of a lockstep step): ``pingpong_exchanges_per_s``; ``ratio`` = 1 / 2.
   Goal: ratio >= 0.5 (RTF >= 10x).
3. Realtime: the same graph on wall-clock timers for ``--realtime-duration-s``; the simulator
   measures odometry-publish to command-arrival latency: ``realtime_latency_p50_ms`` and
   ``realtime_latency_p99_ms`` (goal p99 <= 2 ms at 100 Hz).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from ductbot_bringup.graph.bringup import Bringup, GraphRun, RunFailed
from ductbot_bringup.graph.processes import DomainLease, ProcessGroup, ros_environment
from ductbot_bringup.offline.scenario import load_scenario

RATIO_GOAL = 0.5
P99_GOAL_MS = 2.0


def add_kind(kinds: Any) -> None:
    q = kinds.add_parser("graph", help="ROS graph speed and latency", description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.add_argument("--duration-s", type=float, default=60.0, help="lockstep sim seconds (60)")
    q.add_argument("--realtime-duration-s", type=float, default=20.0,
                   help="realtime run length [s] (20)")
    q.add_argument("--exchanges", type=int, default=3000, help="ping-pong exchanges (3000)")
    q.set_defaults(run=run)


def _graph(directory: Path, domain_id: int, time_mode: str, duration_s: float) -> Bringup:
    scenario = load_scenario("default", [f"duration_s={duration_s}"])
    bringup = Bringup(GraphRun(scenario, directory, time_mode, False, True), domain_id,
                      progress=False)
    codes = bringup.execute()
    if any(codes.values()):
        raise RunFailed(f"graph did not stop cleanly: {codes} (logs in {directory / 'logs'})")
    return bringup


def _pingpong(domain_id: int, exchanges: int, log_dir: Path) -> dict[str, float]:
    env = ros_environment(domain_id, log_dir=log_dir)
    group = ProcessGroup()
    try:
        group.start("pong", [sys.executable, "-m", "ductbot_bringup.bench.pingpong", "pong"], env,
                    log_dir / "pong.log")
        out = subprocess.run([sys.executable, "-m", "ductbot_bringup.bench.pingpong", "ping",
                              str(exchanges)], env=env, capture_output=True, text=True,
                             timeout=300, check=True)
    finally:
        group.stop_all()
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def _latency(bag: Path) -> tuple[float, float]:
    """p50, p99 [ms] from the simulator's last /diagnostics status in the bag."""
    from rosbags.highlevel import AnyReader

    from ductbot_bringup.bags.typestore import ductbot_typestore

    values: dict[str, str] = {}
    with AnyReader([bag], default_typestore=ductbot_typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for conn, _, raw in reader.messages(connections=conns):
            array: Any = reader.deserialize(raw, conn.msgtype)
            for status in array.status:
                if status.name.startswith("platform_sim"):
                    values = {kv.key: kv.value for kv in status.values}
    if "latency_p99_ms" not in values:
        raise RunFailed(f"no latency figures in {bag}")
    return float(values["latency_p50_ms"]), float(values["latency_p99_ms"])


def run(args: argparse.Namespace) -> int:
    lease = DomainLease()
    try:
        with tempfile.TemporaryDirectory(prefix="ductbot-bench-") as tmp:
            root = Path(tmp)
            lock = _graph(root / "lockstep", lease.domain_id, "lockstep", args.duration_s)
            probe = lock.probe
            assert probe.first_status_wall is not None and probe.finished_wall is not None
            wall = probe.finished_wall - probe.first_status_wall
            steps = round(args.duration_s * lock.run.scenario.control_rate_hz)
            pp = _pingpong(lease.domain_id, args.exchanges, root)
            realtime = _graph(root / "realtime", lease.domain_id, "realtime",
                              args.realtime_duration_s)
            p50, p99 = _latency(realtime.run.bag)
    finally:
        lease.release()
    result = {
        "lockstep_steps_per_s": steps / wall,
        "pingpong_exchanges_per_s": pp["exchanges_per_s"],
        "ratio": steps / wall / pp["exchanges_per_s"],
        "rtf": args.duration_s / wall,
        "realtime_latency_p50_ms": p50,
        "realtime_latency_p99_ms": p99,
        "lockstep_sim_s": args.duration_s,
        "lockstep_wall_s": wall,
        "ratio_goal": RATIO_GOAL,
        "realtime_latency_p99_goal_ms": P99_GOAL_MS,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"lockstep:  {steps} steps in {wall:.1f} s wall -> "
              f"{result['lockstep_steps_per_s']:.0f} steps/s, real-time factor "
              f"{result['rtf']:.1f}x")
        print(f"ping-pong: {pp['exchanges_per_s']:.0f} exchanges/s -> ratio "
              f"{result['ratio']:.2f} (goal >= {RATIO_GOAL})")
        print(f"realtime:  odom -> command latency p50 {p50:.2f} ms, p99 {p99:.2f} ms "
              f"(goal p99 <= {P99_GOAL_MS} ms)")
    return 0
