"""``ductbot bench offline [--json] [--batch-size N] [--duration-s S] [--profile]``.

Real-time factor of one default scenario (60 s at the default 100 Hz control / 1 kHz physics
rates): ``single_rtf`` = simulated s / wall s; and batch throughput of ``--batch-size``
copies of it with different seeds run as one vectorised batch: ``batch_scenario_s_per_s`` =
N * simulated s / wall s. Goals: single >= 100, batch >= 10,000. ``--profile`` prints the top
cProfile entries of the single run to stderr.
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import io
import json
import pstats
import sys
import time
from typing import Any

from ductbot_bringup.offline.runner import run_batch, run_scenario
from ductbot_bringup.offline.scenario import Scenario, load_scenario

SINGLE_GOAL_RTF = 100.0
BATCH_GOAL_SCENARIO_S_PER_S = 10_000.0


def add_parser(subparsers: Any) -> None:
    """``ductbot bench offline`` and ``ductbot bench graph``."""
    from ductbot_bringup.bench import graph as bench_graph

    p = subparsers.add_parser("bench", help="benchmarks", description="benchmarks")
    kinds = p.add_subparsers(dest="bench_kind", metavar="KIND", required=True)
    bench_graph.add_kind(kinds)
    q = kinds.add_parser("offline", help="offline runner speed (no ROS)", description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter)
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.add_argument("--scenario", default="default", help="scenario (default: default)")
    q.add_argument("--duration-s", type=float, default=None,
                   help="override the scenario duration [s]")
    q.add_argument("--batch-size", type=int, default=64, help="scenarios in the batch (64)")
    q.add_argument("--profile", action="store_true", help="cProfile the single run (stderr)")
    q.set_defaults(run=run)


def _timed_single(scenario: Scenario, profile: bool) -> float:
    profiler = cProfile.Profile() if profile else None
    start = time.perf_counter()
    if profiler is not None:
        profiler.enable()
    run_scenario(scenario)
    if profiler is not None:
        profiler.disable()
    wall = time.perf_counter() - start
    if profiler is not None:
        text = io.StringIO()
        pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(20)
        print(text.getvalue(), file=sys.stderr)
    return wall


def run(args: argparse.Namespace) -> int:
    if args.batch_size < 1:
        raise ValueError(f"--batch-size must be >= 1, got {args.batch_size}")
    overrides = [] if args.duration_s is None else [f"duration_s={args.duration_s}"]
    scenario = load_scenario(args.scenario, overrides)
    sim_s = scenario.n_steps * scenario.dt_s
    single_wall = _timed_single(scenario, args.profile)
    batch = [dataclasses.replace(scenario, name=f"{scenario.name}-{i}", seed=scenario.seed + i)
             for i in range(args.batch_size)]
    start = time.perf_counter()
    run_batch(batch)
    batch_wall = time.perf_counter() - start
    result = {
        "single_rtf": sim_s / single_wall,
        "batch_scenario_s_per_s": args.batch_size * sim_s / batch_wall,
        "scenario": scenario.name,
        "sim_duration_s": sim_s,
        "control_rate_hz": scenario.control_rate_hz,
        "physics_rate_hz": scenario.physics_rate_hz,
        "single_wall_s": single_wall,
        "batch_size": args.batch_size,
        "batch_wall_s": batch_wall,
        "single_goal_rtf": SINGLE_GOAL_RTF,
        "batch_goal_scenario_s_per_s": BATCH_GOAL_SCENARIO_S_PER_S,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"single: {sim_s:.0f} s simulated in {single_wall:.2f} s wall -> "
              f"real-time factor {result['single_rtf']:.0f}x (goal {SINGLE_GOAL_RTF:.0f}x)")
        print(f"batch:  {args.batch_size} x {sim_s:.0f} s in {batch_wall:.2f} s wall -> "
              f"{result['batch_scenario_s_per_s']:.0f} scenario-s/s "
              f"(goal {BATCH_GOAL_SCENARIO_S_PER_S:.0f})")
    return 0
