"""``ductbot bench offline [--json] [--batch-size N] [--duration-s S] [--metrics-batch N]``.

Speed of the compiled core (warm cache; the first run of a new build compiles, with a message):

- ``single_rtf``: one default scenario (60 s, slip plant, 100 Hz control / 1 kHz physics)
  through ``run_scenario`` (loop, truth, sensing, series): simulated s / wall s;
  ``single_loop_rtf`` the closed loop alone. Every closed-loop figure runs the scenario's own
  ``feedback`` (``default``: the localizer on the sensors and ray casting).
- ``batch_scenario_s_per_s``: ``--batch-size`` copies (own seeds) in one parallel closed loop on
  all cores (numba threads): N * simulated s / wall s, the fastest of ``BATCH_REPEATS`` runs
  (as are the other ``batch_*`` loop figures); ``batch_first_scenario_s_per_s`` the first run
  of this batch size in the process (slower: 4,750 against 5,500-5,950 scenario-s/s in the three
  after it on the quiet 2-core machine, with 3x their page faults; not further attributed);
  ``batch_runner_scenario_s_per_s`` the same batch through ``run_batch`` (series of every
  element, one run); ``batch_truth_scenario_s_per_s`` the same batch with the controllers
  on the truth (no sensors, no localizer);
  ``batch_cpu_ns_per_scenario_s`` the batch's process CPU time per element and scenario-second
  (against the cost table's one-thread ``batch`` loop: what the threads add).
- ``cost_ns_per_scenario_s``: where one element's time goes (``bench.offline_costs``): each
  component's kernels replayed on a recording of the scenario in compiled loops, ns per
  scenario-second, alone (``single``) and in a block of 8 lanes (``batch``), one thread.
- ``batch_one_lane_scenario_s_per_s``: the same batch with one lane per block (the scalar
  path, same results); ``lane_speedup`` = its wall time / the 8-lane batch's (same run).
- ``rhs_ns``: one slip right-hand-side evaluation per element, 8 SIMD lanes at a time
  (``plant_kernels.rhs_lanes``) in a compiled loop; ``rhs_one_lane_ns`` one lane at a time,
  ``rhs_lane_speedup`` their ratio; ``period_us`` one control period of the single loop (10 RK4
  substeps = 40 RHS + brush loads + controller).
- ``load_average_1min``: the machine's load at the end (timings scale with it; ratios less).
- ``batch_peak_rss_mb``: peak resident memory of this process after a metrics-only batch of
  ``--metrics-batch`` scenarios (run in chunks of ``--batch-size``, each chunk's series reduced
  to ``compute_metrics`` and dropped), e.g. ``--metrics-batch 10000`` for 10,000 x 60 s.
- ``second_process_first_step_s``: a fresh process's import of the core + building the plant
  and controller + the first compiled closed-loop step, measured inside it (goal <= 1 s);
  ``second_process_wall_s`` the same process from the outside (interpreter start included),
  ``second_process_cpu_s`` its CPU time (the figure a loaded machine does not inflate),
  ``second_process_numpy_numba_import_s`` the part of the first figure spent importing numpy
  and numba (a floor this project cannot cut).
- Baseline: the same kernels as plain Python (``NUMBA_DISABLE_JIT=1``, a subprocess, a
  ``--baseline-duration-s`` scenario): ``python_single_rtf``, ``python_rhs_ns``; the ratios
  ``single_speedup``, ``rhs_speedup``, ``batch_speedup`` (batch vs one plain-Python core).
Goals (issue 11): single >= 1,000x, batch >= 10,000 scenario-s/s on 2 cores.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import resource
import subprocess
import sys
import time
from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from ductbot_bringup.bench.kinds import kind_parser, print_result
from ductbot_bringup.bench.offline_costs import COMPONENTS, component_costs
from ductbot_bringup.offline.closed_loop import closed_loop
from ductbot_bringup.offline.metrics import compute_metrics
from ductbot_bringup.offline.runner import run_batch, run_scenario
from ductbot_bringup.offline.scenario import Scenario, load_scenario
from ductbot_bringup.offline.sensing import scenario_sensing
from ductbot_control.core.jit import kernel
from ductbot_sim.core.plant import PlantParams, initial_state, plant_row
from ductbot_sim.core.plant_kernels import (
    LANES,
    N_Y,
    W_LOADS,
    W_TAU_L,
    W_TAU_R,
    lane_workspace,
    rhs_lanes,
    substep_loads,
)

SINGLE_GOAL_RTF = 1_000.0
BATCH_GOAL_SCENARIO_S_PER_S = 10_000.0
START_GOAL_S = 1.0
BATCH_REPEATS = 3  # batch loop figures: the fastest of this many runs


def add_parser(subparsers: Any) -> None:
    """``ductbot bench offline``, ``graph`` and ``driver-lost``."""
    from ductbot_bringup.bench import driver_lost
    from ductbot_bringup.bench import graph as bench_graph

    p = subparsers.add_parser("bench", help="benchmarks", description="benchmarks")
    kinds = p.add_subparsers(dest="bench_kind", metavar="KIND", required=True)
    bench_graph.add_kind(kinds)
    driver_lost.add_kind(kinds)
    q = kind_parser(kinds, "offline", "offline core speed (no ROS)", __doc__, run)
    q.add_argument("--scenario", default="default", help="scenario (default: default)")
    q.add_argument("--duration-s", type=float, default=None,
                   help="override the scenario duration [s]")
    q.add_argument("--batch-size", type=int, default=64, help="scenarios in the batch (64)")
    q.add_argument("--metrics-batch", type=int, default=128,
                   help="scenarios of the metrics-only batch (128; 10000 for the memory goal)")
    q.add_argument("--baseline-duration-s", type=float, default=1.0,
                   help="simulated seconds of the plain-Python baseline (1.0)")


@kernel
def _rhs_loop(prows, n_lanes, n):
    """n slip RHS evaluations of ``n_lanes`` lanes (the state nudged each time so none is
    hoisted); a checksum."""
    members = np.arange(LANES)
    par, ys = lane_workspace(prows, members, n_lanes)
    y, out = ys[:N_Y * LANES], ys[N_Y * LANES:2 * N_Y * LANES]
    for j in range(n_lanes):
        loads = substep_loads(prows[j], 0.3, 0.5)
        for i in range(7):
            par[(W_LOADS + i) * LANES + j] = loads[i]
        par[W_TAU_L * LANES + j], par[W_TAU_R * LANES + j] = 0.1, 0.12
        y[2 * LANES + j], y[5 * LANES + j], y[6 * LANES + j] = 1.0, 0.001, 0.02
        y[7 * LANES + j], y[8 * LANES + j] = 1.0, 1.1
    acc = 0.0
    for i in range(n):
        for j in range(n_lanes):
            y[4 * LANES + j] = 0.05 + 1e-9 * i
        rhs_lanes(par, y, out, n_lanes)
        acc += out[4 * LANES] + out[6 * LANES] + out[7 * LANES]
    return acc


def rhs_ns(n: int, n_lanes: int = LANES) -> float:
    """Wall time of one slip RHS evaluation of one element [ns], ``n_lanes`` lanes at a time
    (``plant_kernels.rhs_lanes``; plain Python when the JIT is disabled)."""
    prows = np.tile(np.array(plant_row(PlantParams())), (LANES, 1))
    _rhs_loop(prows, n_lanes, 10)
    start = time.perf_counter()
    _rhs_loop(prows, n_lanes, n // n_lanes)
    return (time.perf_counter() - start) / (n // n_lanes * n_lanes) * 1e9


def _copies(scenario: Scenario, n: int) -> list[Scenario]:
    return [dataclasses.replace(scenario, name=f"{scenario.name}-{i}", seed=scenario.seed + i)
            for i in range(n)]


def _loop_times(scenarios: list[Scenario], lanes: int = LANES, sensed: bool = True,
                repeats: int = 1) -> tuple[float, float]:
    """Wall and process CPU time [s] of the closed loop alone for these scenarios (rows built
    beforehand), blocks of ``lanes`` SIMD lanes; ``sensed``: with each scenario's sensors and
    localizer (its ``feedback``), else on the truth. With ``repeats`` > 1: the fastest run's
    (as ``timeit``)."""
    return min(_loop_time(scenarios, lanes, sensed) for _ in range(repeats))


def _loop_time(scenarios: list[Scenario], lanes: int, sensed: bool) -> tuple[float, float]:
    s0 = scenarios[0]
    platform = s0.build_platform_params()
    plants = [s.build_plant_params(platform) for s in scenarios]
    ctrls = [s.build_controller(platform) for s in scenarios]
    refs = [s.build_reference() for s in scenarios]
    r_n = np.stack([s.rngs()[0].uniform(0.0, 1.0, size=s0.n_steps) for s in scenarios])
    p = s0.initial_pose
    n = len(scenarios)
    init = initial_state(np.full(n, p.x_m), np.full(n, p.y_m), np.full(n, p.yaw_rad))
    sensing = [scenario_sensing(s) for s in scenarios] if sensed else None
    start, cpu = time.perf_counter(), time.process_time()
    closed_loop(plants, ctrls, refs, init, r_n, s0.n_steps, s0.dt_s, lanes=lanes,
                sensing=sensing)
    return time.perf_counter() - start, time.process_time() - cpu


def _costs(scenario: Scenario) -> dict[str, dict[str, float]]:
    """``offline_costs.component_costs`` of the scenario's first element."""
    platform = scenario.build_platform_params()
    p = scenario.initial_pose
    return component_costs(scenario.build_plant_params(platform),
                           scenario.build_controller(platform), scenario.build_reference(),
                           (p.x_m, p.y_m, p.yaw_rad),
                           scenario.rngs()[0].uniform(0.0, 1.0, size=scenario.n_steps),
                           scenario.n_steps, scenario.dt_s, scenario_sensing(scenario))


def _metrics_batch(scenario: Scenario, n: int, chunk: int) -> float:
    """Run n copies in chunks keeping only their metrics; returns the wall time [s]."""
    start = time.perf_counter()
    kept: list[dict[str, Any]] = []
    for i0 in range(0, n, chunk):
        batch = [dataclasses.replace(scenario, name=f"m{i}", seed=scenario.seed + i)
                 for i in range(i0, min(n, i0 + chunk))]
        kept.extend(compute_metrics(r.series) for r in run_batch(batch))
    assert len(kept) == n
    return time.perf_counter() - start


_SECOND = """
import time
t0 = time.perf_counter()
import numpy as np
import numba
t_numba = time.perf_counter() - t0
from ductbot_bringup.offline.closed_loop import closed_loop
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_sim.core.plant import initial_state
s = load_scenario("default")
p = s.build_platform_params()
closed_loop([s.build_plant_params(p)], [s.build_controller(p)], [s.build_reference()],
            initial_state(-0.02, 0.05, 0.0), np.zeros((1, 1)), 1, s.dt_s)
print(t_numba, time.perf_counter() - t0)
"""

_BASELINE = """
import sys, time
from ductbot_bringup.bench.offline import rhs_ns
from ductbot_bringup.offline.runner import run_scenario
from ductbot_bringup.offline.scenario import load_scenario
s = load_scenario(sys.argv[1], ["duration_s=" + sys.argv[2]])
t0 = time.perf_counter()
run_scenario(s)
print(s.n_steps * s.dt_s / (time.perf_counter() - t0), rhs_ns(2000))
"""


def _child(code: str, *argv: str, env: dict[str, str] | None = None) -> tuple[str, float, float]:
    """Run ``code`` in a fresh interpreter: (its stdout, wall time [s], CPU time [s])."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                          env={**os.environ, **(env or {})}, timeout=1800, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark subprocess failed: {proc.stderr.strip()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return proc.stdout.strip(), wall, cpu


def run(args: argparse.Namespace) -> int:
    for name in ("batch_size", "metrics_batch"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if not args.baseline_duration_s > 0.0:
        raise ValueError(f"--baseline-duration-s must be > 0, got {args.baseline_duration_s}")
    overrides = [] if args.duration_s is None else [f"duration_s={args.duration_s}"]
    scenario = load_scenario(args.scenario, overrides)
    sim_s = scenario.n_steps * scenario.dt_s
    run_scenario(scenario.with_overrides(["duration_s=0.1"]))  # load (or compile) the kernels
    start = time.perf_counter()
    run_scenario(scenario)
    single_wall = time.perf_counter() - start
    single_loop_wall = _loop_times([scenario])[0]
    batch = _copies(scenario, args.batch_size)
    first_wall = _loop_times(batch)[0]
    batch_wall, batch_cpu = _loop_times(batch, repeats=BATCH_REPEATS)
    truth_wall = _loop_times(batch, sensed=False, repeats=BATCH_REPEATS)[0]
    scalar_wall = _loop_times(batch, lanes=1, repeats=BATCH_REPEATS)[0]
    start = time.perf_counter()
    run_batch(batch)
    runner_wall = time.perf_counter() - start
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    metrics_wall = _metrics_batch(scenario, args.metrics_batch, args.batch_size)
    rss_peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    rhs = rhs_ns(2_000_000)
    rhs_one = rhs_ns(500_000, 1)
    costs = _costs(scenario)
    second_out, second_wall, second_cpu = _child(_SECOND)
    base_out, _, _ = _child(_BASELINE, args.scenario, str(args.baseline_duration_s),
                         env={"NUMBA_DISABLE_JIT": "1"})
    py_rtf, py_rhs = (float(v) for v in base_out.split()[-2:])
    single_rtf = sim_s / single_wall
    batch_rate = args.batch_size * sim_s / batch_wall
    result: dict[str, Any] = {
        "single_rtf": single_rtf,
        "single_loop_rtf": sim_s / single_loop_wall,
        "batch_scenario_s_per_s": batch_rate,
        "batch_first_scenario_s_per_s": args.batch_size * sim_s / first_wall,
        "batch_runner_scenario_s_per_s": args.batch_size * sim_s / runner_wall,
        "batch_one_lane_scenario_s_per_s": args.batch_size * sim_s / scalar_wall,
        "batch_truth_scenario_s_per_s": args.batch_size * sim_s / truth_wall,
        "batch_cpu_ns_per_scenario_s": batch_cpu / (args.batch_size * sim_s) * 1e9,
        "lane_speedup": scalar_wall / batch_wall,
        "rhs_ns": rhs,
        "rhs_one_lane_ns": rhs_one,
        "rhs_lane_speedup": rhs_one / rhs,
        "lanes": LANES,
        "period_us": single_loop_wall / scenario.n_steps * 1e6,
        "cost_ns_per_scenario_s": costs,
        "batch_peak_rss_mb": rss_peak,
        "rss_before_metrics_batch_mb": rss_before,
        "metrics_batch_size": args.metrics_batch,
        "metrics_batch_scenario_s_per_s": args.metrics_batch * sim_s / metrics_wall,
        "second_process_first_step_s": float(second_out.split()[-1]),
        "second_process_numpy_numba_import_s": float(second_out.split()[-2]),
        "second_process_wall_s": second_wall,
        "second_process_cpu_s": second_cpu,
        "python_single_rtf": py_rtf,
        "python_rhs_ns": py_rhs,
        "single_speedup": single_rtf / py_rtf,
        "rhs_speedup": py_rhs / rhs,
        "batch_speedup": batch_rate / py_rtf,
        "threads": numba.get_num_threads(),
        "load_average_1min": os.getloadavg()[0],
        "scenario": scenario.name,
        "sim_duration_s": sim_s,
        "control_rate_hz": scenario.control_rate_hz,
        "physics_rate_hz": scenario.physics_rate_hz,
        "batch_size": args.batch_size,
        "single_goal_rtf": SINGLE_GOAL_RTF,
        "batch_goal_scenario_s_per_s": BATCH_GOAL_SCENARIO_S_PER_S,
        "second_process_goal_s": START_GOAL_S,
    }

    def lines(r: Mapping[str, Any]) -> list[str]:
        return [
            f"single: {sim_s:.0f} s in {single_wall:.3f} s -> {single_rtf:.0f}x real time "
            f"(loop alone {r['single_loop_rtf']:.0f}x; plain Python {py_rtf:.1f}x; goal "
            f"{SINGLE_GOAL_RTF:.0f}x)",
            f"batch:  {args.batch_size} x {sim_s:.0f} s on {r['threads']} threads -> "
            f"{batch_rate:.0f} scenario-s/s (with series "
            f"{r['batch_runner_scenario_s_per_s']:.0f}; goal {BATCH_GOAL_SCENARIO_S_PER_S:.0f})",
            f"lanes:  the same batch one lane per block (scalar path) "
            f"{r['batch_one_lane_scenario_s_per_s']:.0f} scenario-s/s -> {LANES} lanes "
            f"{r['lane_speedup']:.2f}x faster",
            f"rhs:    {rhs:.1f} ns per slip RHS and element in {LANES} lanes, {rhs_one:.1f} ns "
            f"in one (plain Python {py_rhs:.0f} ns); {r['period_us']:.2f} us per control period",
            "costs:  CPU ns per scenario-second of one element, alone / in a block of "
            f"{LANES} lanes (one thread; bench.offline_costs):",
            *(f"        {name:18s} {costs['single'][name]:>12,.0f} {costs['batch'][name]:>12,.0f}"
              for name in (*COMPONENTS, "measured_loop")),
            f"        the parallel batch: {r['batch_cpu_ns_per_scenario_s']:,.0f} CPU ns per "
            f"element and scenario-second on {r['threads']} threads",
            f"load:   {r['load_average_1min']:.2f} (1-min load average at the end; timings "
            f"above are inflated by other processes)",
            f"memory: peak RSS {rss_peak:.0f} MB after a metrics-only batch of "
            f"{args.metrics_batch} ({r['metrics_batch_scenario_s_per_s']:.0f} scenario-s/s)",
            f"start:  second process import + first step "
            f"{r['second_process_first_step_s']:.2f} s (numpy + numba import "
            f"{r['second_process_numpy_numba_import_s']:.2f} s; {second_wall:.2f} s with "
            f"interpreter start, {second_cpu:.2f} s CPU; goal {START_GOAL_S:.0f} s)",
        ]

    print_result(result, args.json, lines)
    return 0
