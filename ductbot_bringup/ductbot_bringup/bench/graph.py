"""``ductbot bench graph [--json] [--duration-s 60] [--realtime-duration-s 20] [--hogs 2]
[--loaded-duration-s 60] [--rss-duration-s 0]``.

1. Lockstep: the default scenario through the whole graph (recorder on) for ``--duration-s``
   sim seconds at 100 Hz: ``lockstep_steps_per_s`` = steps / wall time from the simulator's
   step-0 status to its finish; ``rtf`` = sim s / that wall time.
2. A bare rclpy ping-pong between two processes (Odometry out, WheelTorques back, one at a
   time: the floor of a lockstep step): ``pingpong_exchanges_per_s``; ``ratio`` = 1 / 2.
   Goal: ratio >= 0.5 (RTF >= 10x). The lockstep run's hops, from the publishers' DDS send
   times of the samples of one stamp (ductbot_bringup.bench.hops): ``lockstep_hop_p50_ms``
   and ``lockstep_hop_p99_ms`` by hop: ``odom_to_estimate`` (transport + localizer),
   ``estimate_to_torque`` (transport + controller), ``odom_to_torque`` (both) and
   ``torque_to_odom`` (transport + the simulator's step up to its next /odom).
3. Realtime: the same graph on wall-clock timers for ``--realtime-duration-s``; the simulator
   measures odometry-publish to command-arrival (DDS reception) latency:
   ``realtime_latency_p50_ms`` and
   ``realtime_latency_p99_ms`` (goal p99 <= 2 ms at 100 Hz); from its last /diagnostics status
   also ``realtime_stale_commands`` (rejected as stale), ``realtime_watchdog_trips`` and
   ``realtime_deadline_misses``.
4. Loaded realtime (``--hogs N``, default 2; 0 skips it): the same realtime run for
   ``--loaded-duration-s`` with N CPU hogs (busy-loop processes this benchmark starts and kills
   by PID): ``realtime_latency_p50_loaded_ms``, ``realtime_latency_p99_loaded_ms`` (goal <= 5
   ms), ``realtime_stale_commands_loaded``, ``realtime_watchdog_trips_loaded`` (goals 0, 0),
   ``realtime_deadline_misses_loaded``.
5. Memory (``--rss-duration-s S`` > 0; 3600 for the goal's hour): a lockstep run of S sim
   seconds; every node's resident memory at its first status, at half the run's sim time and
   at the end: ``rss_start_mb``, ``rss_mid_mb``, ``rss_end_mb``, ``rss_growth_pct`` (start to
   end; goal <= 5 %), ``rss_second_half_growth_pct`` (mid to end: what a leak shows and a
   warm-up, such as a bounded buffer filling, does not), ``rss_settled_mb`` and
   ``rss_settled_growth_pct`` (from the first sample at or after ``RSS_SETTLE_SIM_S``, or half
   the run if earlier, to the end: without the first seconds of recording, in which the
   recorder's RSS rose about 10 MB over its start sample in the 1 h runs) and ``rss_peak_mb``
   (the kernel's high-water mark, VmHWM, start-up included) by node.
``load_average_1min`` is the machine's load at the end (timings scale with it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ductbot_bringup.bench.hops import HopProbe
from ductbot_bringup.bench.kinds import kind_parser, print_result
from ductbot_bringup.graph.bringup import Bringup, GraphRun, RunFailed
from ductbot_bringup.graph.kernels import warm_node_kernels
from ductbot_bringup.graph.processes import (
    DomainLease,
    ProcessGroup,
    die_with_parent,
    ros_environment,
)
from ductbot_bringup.offline.scenario import load_scenario

RATIO_GOAL = 0.5
P99_GOAL_MS = 2.0
P99_LOADED_GOAL_MS = 5.0
RSS_GROWTH_GOAL_PCT = 5.0
RSS_SETTLE_SIM_S = 60.0  # the settled sample's sim time (or half the run if that is earlier)
# the simulator's counters of a realtime run (its /diagnostics values) reported by the benchmark
_COUNTERS = {"stale_commands": "rejected_stale", "watchdog_trips": "watchdog_trips",
             "deadline_misses": "deadline_misses"}


def add_kind(kinds: Any) -> None:
    q = kind_parser(kinds, "graph", "ROS graph speed and latency", __doc__, run)
    q.add_argument("--duration-s", type=float, default=60.0, help="lockstep sim seconds (60)")
    q.add_argument("--realtime-duration-s", type=float, default=20.0,
                   help="realtime run length [s] (20)")
    q.add_argument("--exchanges", type=int, default=3000, help="ping-pong exchanges (3000)")
    q.add_argument("--hogs", type=int, default=2,
                   help="CPU hogs of the loaded realtime run (2; 0 skips it)")
    q.add_argument("--loaded-duration-s", type=float, default=60.0,
                   help="loaded realtime run length [s] (60)")
    q.add_argument("--rss-duration-s", type=float, default=0.0,
                   help="lockstep sim seconds of the memory run (0 skips it; 3600 = the goal)")


class _RssBringup(Bringup):
    """A bringup that samples every node's resident memory while it runs (the run loop's
    liveness check, about every 50 ms, samples at most once a second): the first sample, the
    first at or after ``RSS_SETTLE_SIM_S`` and at or after half the scenario's sim time, the
    last, and the last high-water mark."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.mid_sim_s = 0.5 * self.run.scenario.duration_s
        self.settled_sim_s = min(RSS_SETTLE_SIM_S, self.mid_sim_s)
        self.rss_settled_mb: dict[str, float] = {}
        self.rss_start_mb: dict[str, float] = {}
        self.rss_mid_mb: dict[str, float] = {}
        self.rss_end_mb: dict[str, float] = {}
        self.rss_peak_mb: dict[str, float] = {}
        self._sampled = 0.0

    def _check_alive(self) -> None:
        super()._check_alive()
        now = time.monotonic()
        probe = getattr(self, "probe", None)
        if probe is None or probe.first_status_wall is None or now - self._sampled < 1.0:
            return
        self._sampled = now
        for proc in self.group.processes:
            memory = _memory_mb(proc.pid)
            if memory is not None:
                rss, peak = memory
                self.rss_start_mb.setdefault(proc.name, rss)
                if probe.sim_time_s >= self.settled_sim_s:
                    self.rss_settled_mb.setdefault(proc.name, rss)
                if probe.sim_time_s >= self.mid_sim_s:
                    self.rss_mid_mb.setdefault(proc.name, rss)
                self.rss_end_mb[proc.name] = rss
                self.rss_peak_mb[proc.name] = peak


class _HopBringup(Bringup):
    """A bringup whose probe also measures the lockstep hops (bench/hops.py) once the
    simulator is stepping; ``hops`` holds the percentiles after the run."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.hop_probe: HopProbe | None = None
        self.hops: dict[str, dict[str, float]] = {"p50": {}, "p99": {}}

    def _check_alive(self) -> None:
        super()._check_alive()
        probe = getattr(self, "probe", None)
        if probe is None or probe.first_status_wall is None:
            return
        if self.hop_probe is None:
            scenario = self.run.scenario
            self.hop_probe = HopProbe(probe.context, round(1e9 / scenario.control_rate_hz),
                                      scenario.feedback == "localizer")
        self.hop_probe.take()

    def stop(self, prompt: bool = False) -> dict[str, int]:
        if self.hop_probe is not None:  # before the probe's context goes
            self.hop_probe.take()
            self.hops = self.hop_probe.percentiles_ms()
            self.hop_probe.close()
            self.hop_probe = None
        return super().stop(prompt)


def _growth_pct(before_mb: Mapping[str, float], after_mb: Mapping[str, float]) -> dict[str, float]:
    """Growth of each node's RSS from ``before_mb`` to ``after_mb`` [%]."""
    return {name: 100.0 * (after_mb[name] / mb - 1.0)
            for name, mb in before_mb.items() if name in after_mb}


def _memory_mb(pid: int) -> tuple[float, float] | None:
    """Resident memory of a live process and its high-water mark (VmRSS, VmHWM) [MB]; None
    once it is gone."""
    try:
        kib = {key: int(value.split()[0]) for key, _, value in
               (line.partition(":") for line in Path(f"/proc/{pid}/status").read_text()
                .splitlines()) if key in ("VmRSS", "VmHWM")}
    except OSError:
        return None
    if len(kib) < 2:  # a zombie has no memory figures
        return None
    return kib["VmRSS"] / 1024.0, kib["VmHWM"] / 1024.0


@contextmanager
def _cpu_hogs(n: int) -> Iterator[list[int]]:
    """n busy-loop processes for the block's duration (killed by PID afterwards; they die
    with this process too)."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"],
                             preexec_fn=die_with_parent(os.getpid())) for _ in range(n)]
    try:
        yield [h.pid for h in hogs]
    finally:
        for h in hogs:
            h.kill()
            h.wait()


def _graph(directory: Path, domain_id: int, time_mode: str, duration_s: float,
           kind: type[Bringup] = Bringup) -> Bringup:
    scenario = load_scenario("default", [f"duration_s={duration_s}"])
    bringup = kind(GraphRun(scenario, directory, time_mode, False, True), domain_id,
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


def _sim_values(bag: Path) -> dict[str, str]:
    """The simulator's last /diagnostics status values in the bag."""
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
    return values


def _realtime(directory: Path, domain_id: int, duration_s: float, suffix: str
              ) -> dict[str, float]:
    """Latency percentiles and counters of one realtime run, keys ending in ``suffix``."""
    values = _sim_values(_graph(directory, domain_id, "realtime", duration_s).run.bag)
    out = {f"realtime_latency_p50{suffix}_ms": float(values["latency_p50_ms"]),
           f"realtime_latency_p99{suffix}_ms": float(values["latency_p99_ms"])}
    for key, name in _COUNTERS.items():
        out[f"realtime_{key}{suffix}"] = float(values.get(name, "nan"))
    return out


def _check(args: argparse.Namespace) -> None:
    for name in ("duration_s", "realtime_duration_s", "loaded_duration_s"):
        if not getattr(args, name) > 0.0:
            raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    if args.exchanges < 1 or args.hogs < 0 or args.rss_duration_s < 0.0:
        raise ValueError("need --exchanges >= 1, --hogs >= 0 and --rss-duration-s >= 0")


def run(args: argparse.Namespace) -> int:
    _check(args)
    warm_node_kernels()
    lease = DomainLease()
    result: dict[str, Any] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="ductbot-bench-") as tmp:
            root = Path(tmp)
            lock = _graph(root / "lockstep", lease.domain_id, "lockstep", args.duration_s,
                          _HopBringup)
            assert isinstance(lock, _HopBringup)
            probe = lock.probe
            assert probe.first_status_wall is not None and probe.finished_wall is not None
            wall = probe.finished_wall - probe.first_status_wall
            steps = round(args.duration_s * lock.run.scenario.control_rate_hz)
            pp = _pingpong(lease.domain_id, args.exchanges, root)
            result.update({
                "lockstep_steps_per_s": steps / wall,
                "pingpong_exchanges_per_s": pp["exchanges_per_s"],
                "ratio": steps / wall / pp["exchanges_per_s"],
                "rtf": args.duration_s / wall,
                "lockstep_sim_s": args.duration_s,
                "lockstep_wall_s": wall,
                "lockstep_hop_p50_ms": lock.hops["p50"],
                "lockstep_hop_p99_ms": lock.hops["p99"],
            })
            result.update(_realtime(root / "realtime", lease.domain_id,
                                    args.realtime_duration_s, ""))
            if args.hogs > 0:
                with _cpu_hogs(args.hogs):
                    result.update(_realtime(root / "loaded", lease.domain_id,
                                            args.loaded_duration_s, "_loaded"))
                result["hogs"] = args.hogs
                result["loaded_duration_s"] = args.loaded_duration_s
            if args.rss_duration_s > 0.0:
                mem = _graph(root / "memory", lease.domain_id, "lockstep", args.rss_duration_s,
                             _RssBringup)
                assert isinstance(mem, _RssBringup)
                result["rss_duration_s"] = args.rss_duration_s
                result["rss_start_mb"] = mem.rss_start_mb
                result["rss_end_mb"] = mem.rss_end_mb
                result["rss_mid_mb"] = mem.rss_mid_mb
                result["rss_peak_mb"] = mem.rss_peak_mb
                result["rss_settled_mb"] = mem.rss_settled_mb
                result["rss_settled_growth_pct"] = _growth_pct(mem.rss_settled_mb,
                                                               mem.rss_end_mb)
                result["rss_growth_pct"] = _growth_pct(mem.rss_start_mb, mem.rss_end_mb)
                result["rss_second_half_growth_pct"] = _growth_pct(mem.rss_mid_mb,
                                                                   mem.rss_end_mb)
    finally:
        lease.release()
    result.update({"ratio_goal": RATIO_GOAL, "realtime_latency_p99_goal_ms": P99_GOAL_MS,
                   "realtime_latency_p99_loaded_goal_ms": P99_LOADED_GOAL_MS,
                   "rss_growth_goal_pct": RSS_GROWTH_GOAL_PCT,
                   "load_average_1min": os.getloadavg()[0]})

    def lines(r: Mapping[str, Any]) -> Iterator[str]:
        yield (f"lockstep:  {steps} steps in {wall:.1f} s wall -> "
               f"{r['lockstep_steps_per_s']:.0f} steps/s, real-time factor {r['rtf']:.1f}x")
        hops = ", ".join(f"{hop} {ms:.2f}/{r['lockstep_hop_p99_ms'][hop]:.2f}"
                         for hop, ms in r["lockstep_hop_p50_ms"].items())
        yield f"hops:      p50/p99 [ms] {hops}"
        yield (f"ping-pong: {r['pingpong_exchanges_per_s']:.0f} exchanges/s -> ratio "
               f"{r['ratio']:.2f} (goal >= {RATIO_GOAL})")
        for suffix, what in (("", "quiet"), ("_loaded", f"{args.hogs} CPU hogs")):
            if f"realtime_latency_p99{suffix}_ms" not in r:
                continue
            goal = P99_GOAL_MS if suffix == "" else P99_LOADED_GOAL_MS
            yield (f"realtime ({what}): odom -> command latency p50 "
                   f"{r[f'realtime_latency_p50{suffix}_ms']:.2f} ms, p99 "
                   f"{r[f'realtime_latency_p99{suffix}_ms']:.2f} ms (goal p99 <= {goal} ms); "
                   f"stale commands {r[f'realtime_stale_commands{suffix}']:.0f}, watchdog trips "
                   f"{r[f'realtime_watchdog_trips{suffix}']:.0f}, deadline misses "
                   f"{r[f'realtime_deadline_misses{suffix}']:.0f}")
        for name, start in r.get("rss_start_mb", {}).items():
            yield (f"memory ({r['rss_duration_s']:.0f} sim s lockstep): {name} RSS {start:.1f} "
                   f"-> {r['rss_mid_mb'].get(name, float('nan')):.1f} (half-way) -> "
                   f"{r['rss_end_mb'][name]:.1f} MB ({r['rss_growth_pct'][name]:+.1f} %, "
                   f"goal <= {RSS_GROWTH_GOAL_PCT:.0f} %; second half "
                   f"{r['rss_second_half_growth_pct'].get(name, float('nan')):+.1f} %; from "
                   f"{min(RSS_SETTLE_SIM_S, 0.5 * r['rss_duration_s']):.0f} sim s "
                   f"{r['rss_settled_growth_pct'].get(name, float('nan')):+.1f} %; peak "
                   f"{r['rss_peak_mb'][name]:.1f} MB)")
        yield f"load:      {r['load_average_1min']:.2f} (1-min load average at the end)"

    print_result(result, args.json, lines)
    return 0
