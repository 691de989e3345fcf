"""SIGKILL sweep: each process of `ductbot run` killed at a random moment, then checked.

``python -m ductbot_bringup.bench.kill_sweep [--targets supervisor,recorder,...] [--trials 5]
[--seed S] [--window-s 8] [--from start|stepping] [--out DIR]``

One trial starts the graph of the default scenario (lockstep, recorded, ``--duration 600``: the
run only ends by the fault), waits until the target process is listed in ``pids.json`` (at once
for ``supervisor``; with ``--from stepping``: until the bag holds 100 flushed messages, the
simulator stepping), sleeps a random delay in ``[0, window_s)`` and SIGKILLs it. It then
checks the issue-14 goals:

- no orphan: every graph process has exited (by PID: those in ``pids.json`` and any other whose
  command line names the run directory; ``alive_at_kill``: how many besides the target were
  running at the kill; ``orphans_gone_s``: the supervisor killed, from the kill until the last
  one did; a node killed, the same from the supervisor's exit for what it
  left behind; a problem after ``ORPHAN_LIMIT_S``; the goal, 2 s, is ``within_goal``);
- a node killed: the supervisor stops its peers (``graph_stopped_s``, from the kill), prints the
  summary and exits 1 with a ``FAILED`` line naming the target (``supervisor_exit_s``);
- the bag is finalised (``metadata.yaml``) or ``ductbot recover`` rescues it (``bag``:
  ``finalised`` / ``recovered`` / ``none`` when the kill came before the recorder created it),
  as expected for the target (``EXPECTED_BAGS``).

Prints one JSON object per trial and a summary; exit 0 if every trial passed within the goal.
ROS-free: the graph runs in child processes; each trial leases its own ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ductbot_bringup.bags.bag_files import BagError, flushed_messages
from ductbot_bringup.graph.processes import (
    DomainLease,
    ProcessGroup,
    process_gone,
    ros_environment,
    wait_for_exits,
    wait_until,
)

TARGETS = ("recorder", "reference_publisher", "tracking_controller", "duct_localizer",
           "platform_sim", "supervisor")  # every process of the default (localizer) scenario
# "none": killed before the recorder created the bag; a node's death makes the supervisor stop
# the recorder (finalised); the supervisor's, SIGTERM to the recorder (finalised, or recovered
# after its hard exit); the recorder's own, what it had flushed (recovered)
EXPECTED_BAGS = {"recorder": ("recovered", "none"),
                 "supervisor": ("finalised", "recovered", "none")}
EXPECTED_BAGS.update({t: ("finalised", "none") for t in TARGETS if t not in EXPECTED_BAGS})
ORPHAN_GOAL_S = 2.0
ORPHAN_LIMIT_S = 15.0  # give up waiting (the trial fails) after this long
START_TIMEOUT_S = 120.0


@dataclass
class Trial:
    """The outcome of one kill."""

    target: str
    delay_s: float
    killed: bool = False  # False: the target was not running at the chosen moment
    alive_at_kill: int = 0  # graph processes besides the target running at the kill
    graph_stopped_s: float | None = None  # a node killed: until its peers were stopped
    supervisor_exit_s: float | None = None  # a node killed: until the supervisor exited
    orphans_gone_s: float | None = None  # None: some process still alive at ORPHAN_LIMIT_S
    exit_times_s: dict[str, float] = field(default_factory=dict)
    supervisor_code: int | None = None
    cause_line: str = ""
    bag: str = ""
    problems: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        """No functional problem (the timing goal is :attr:`within_goal`)."""
        return not self.problems

    @property
    def within_goal(self) -> bool:
        return self.orphans_gone_s is not None and self.orphans_gone_s <= ORPHAN_GOAL_S


def _pids(run_dir: Path) -> dict[str, int]:
    try:
        return {k: int(v) for k, v in json.loads((run_dir / "pids.json").read_text()).items()}
    except (OSError, ValueError):
        return {}


def _graph_processes(run_dir: Path, exclude: int) -> dict[str, int]:
    """Live processes whose command line names ``run_dir`` (every node and the recorder: their
    ``--params-file`` / ``--out`` are in it), by script name (``python SCRIPT ...``), found in
    /proc: also one started just before a supervisor died, before it could list it in
    ``pids.json``."""
    marker = str(run_dir).encode()
    found = {}
    for entry in Path("/proc").glob("[0-9]*"):
        pid = int(entry.name)
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if pid != exclude and any(marker in arg for arg in argv) and not process_gone(pid):
            found[Path(argv[1].decode()).name if len(argv) > 1 else str(pid)] = pid
    return found


def _live_graph(run_dir: Path, exclude: int) -> dict[str, int]:
    """The live processes of the graph by name: ``pids.json``'s and :func:`_graph_processes`'."""
    listed = {name: pid for name, pid in _pids(run_dir).items()
              if pid != exclude and not process_gone(pid)}
    return {**_graph_processes(run_dir, exclude), **listed}


def _bag_state(bag: Path) -> str:
    from ductbot_bringup.bags.recover import recover

    if (bag / "metadata.yaml").is_file():
        return "finalised"
    if not any(f.stat().st_size > 0 for f in bag.glob("*.mcap")):
        return "none"  # killed before the recorder wrote anything
    try:
        recover(bag, bag.parent / "bag_recovered")
    except BagError as exc:
        return f"unrecoverable: {exc}"
    return "recovered"


def run_trial(target: str, delay_s: float, work: Path, stepping: bool = False,
              env: dict[str, str] | None = None) -> Trial:
    """One kill of ``target`` ``delay_s`` after it appeared (``stepping``: after the graph
    stepped); see the module docstring. ``env``: a ROS environment with its own
    ROS_DOMAIN_ID (default: lease one)."""
    if target not in TARGETS:
        raise ValueError(f"unknown target {target!r}; expected one of {', '.join(TARGETS)}")
    trial = Trial(target, round(delay_s, 3))
    run_dir = work / "run"
    lease = None
    if env is None:
        lease = DomainLease()
        env = ros_environment(lease.domain_id, log_dir=work / "ros_log")
    group = ProcessGroup(inherit_fds=(lease.fileno(),) if lease is not None else ())
    argv = [sys.executable, "-m", "ductbot_bringup.graph.bringup", "default", "--out",
            str(run_dir), "--domain-id", env["ROS_DOMAIN_ID"], "--quiet", "--duration", "600"]
    log = work / "bringup.log"
    try:
        supervisor = group.start("supervisor", argv, env, log_path=log)

        def started() -> bool:
            if stepping:
                return flushed_messages(next((run_dir / "bag").glob("*.mcap"), None)) >= 100
            return target == "supervisor" or target in _pids(run_dir)

        if not wait_until(lambda: started() or supervisor.poll() is not None, START_TIMEOUT_S,
                          poll_s=0.01 if not stepping else 0.2):
            trial.problems.append(f"{target} never started ({'stepping' if stepping else ''})")
            return trial
        time.sleep(delay_s)
        pids = _pids(run_dir)
        victim = supervisor.pid if target == "supervisor" else pids.get(target)
        if victim is None or process_gone(victim) or supervisor.poll() is not None:
            trial.problems.append(f"{target} not running at the kill (supervisor code "
                                  f"{supervisor.poll()}; log {log})")
            return trial
        before = _live_graph(run_dir, exclude=supervisor.pid)
        before.pop(target, None)
        sigkill(victim)
        trial.killed, trial.alive_at_kill = True, len(before)
        killed = time.monotonic()
        if target == "supervisor":  # every process left is an orphan from now on
            trial.orphans_gone_s = _exit_times(before, killed, trial)
        else:  # the supervisor stops the others, summarises the bag, exits
            trial.graph_stopped_s = _exit_times(before, killed, trial)
            try:
                trial.supervisor_code = supervisor.popen.wait(timeout=60.0)
                trial.supervisor_exit_s = round(time.monotonic() - killed, 3)
            except subprocess.TimeoutExpired:
                trial.problems.append("supervisor did not exit within 60 s of the kill")
            # anything it started after the kill and left behind is an orphan
            late = _live_graph(run_dir, exclude=supervisor.pid)
            late.pop(target, None)
            trial.orphans_gone_s = _exit_times(late, time.monotonic(), trial)
        stuck = trial.orphans_gone_s is None or (target != "supervisor"
                                                 and trial.graph_stopped_s is None)
        if stuck:
            left = {**before, **_live_graph(run_dir, exclude=supervisor.pid)}
            alive = [name for name, pid in left.items()
                     if name != target and not process_gone(pid)]
            trial.problems.append(f"alive {ORPHAN_LIMIT_S:.0f} s after the kill: "
                                  f"{', '.join(sorted(alive))}")
        _check_outcome(trial, log, run_dir / "bag")
    finally:
        group.stop_all(grace_s=5.0)
        if lease is not None:
            lease.release()
    return trial


def _exit_times(pids: dict[str, int], since: float, trial: Trial) -> float | None:
    """Waits (at most ``ORPHAN_LIMIT_S``) until every process of ``pids`` exited, noting each
    one's time from ``since`` in ``trial.exit_times_s``; the last one's (None: some alive)."""
    times, done = wait_for_exits(pids, since, ORPHAN_LIMIT_S)
    trial.exit_times_s.update(times)
    return max(times.values(), default=0.0) if done else None


def sigkill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _check_outcome(trial: Trial, log: Path, bag: Path) -> None:
    if trial.target != "supervisor":
        text = log.read_text(errors="replace") if log.is_file() else ""
        failed = [ln for ln in text.splitlines() if "FAILED" in ln]
        trial.cause_line = failed[-1] if failed else ""
        if trial.supervisor_code != 1:
            trial.problems.append(f"supervisor exit code {trial.supervisor_code}, expected 1")
        if f"'{trial.target}'" not in trial.cause_line:
            trial.problems.append(f"the FAILED line does not name {trial.target}: "
                                  f"{trial.cause_line!r}")
        if "Traceback" in text:
            trial.problems.append(f"traceback in {log}")
    trial.bag = _bag_state(bag)
    if trial.bag not in EXPECTED_BAGS[trial.target]:
        expected = " or ".join(EXPECTED_BAGS[trial.target])
        trial.problems.append(f"bag {trial.bag}, expected {expected}")


def sweep(targets: list[str], trials: int, seed: int, window_s: float, out: Path,
          stepping: bool = False) -> list[Trial]:
    """``trials`` kills of each target at delays drawn from ``random.Random(seed)``."""
    rng = random.Random(seed)
    results = []
    for k in range(trials):
        for target in targets:
            work = out / f"{target}-{k}"
            work.mkdir(parents=True)
            trial = run_trial(target, rng.uniform(0.0, window_s), work, stepping)
            results.append(trial)
            print(json.dumps({**asdict(trial), "passed": trial.passed,
                              "within_goal": trial.within_goal}), flush=True)
    return results


def summary(results: list[Trial]) -> dict[str, object]:
    times = sorted(t.orphans_gone_s for t in results if t.orphans_gone_s is not None)
    stops = sorted(t.graph_stopped_s for t in results if t.graph_stopped_s is not None)
    exits = sorted(t.supervisor_exit_s for t in results if t.supervisor_exit_s is not None)
    return {"trials": len(results), "passed": sum(t.passed for t in results),
            "graph_stopped_max_s": stops[-1] if stops else None,
            "supervisor_exit_max_s": exits[-1] if exits else None,
            "within_goal": sum(t.within_goal for t in results),
            "orphans_gone_max_s": times[-1] if times else None,
            "orphans_gone_median_s": times[len(times) // 2] if times else None,
            "bags": {s: sum(t.bag == s for t in results)
                     for s in sorted({t.bag for t in results})}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="kill_sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("--targets", default=",".join(TARGETS),
                   help=f"comma-separated subset of {','.join(TARGETS)}")
    p.add_argument("--trials", type=int, default=5, help="kills per target (5)")
    p.add_argument("--seed", type=int, default=None, help="seed of the kill moments")
    p.add_argument("--window-s", type=float, default=8.0,
                   help="kill moments are drawn from [0, window) after the target started")
    p.add_argument("--from", dest="origin", choices=("start", "stepping"), default="start",
                   help="count the delay from the target's start (default) or from stepping")
    p.add_argument("--out", type=Path, default=None, help="work directory (default: a temp dir)")
    args = p.parse_args(argv)
    targets = [t for t in args.targets.split(",") if t]
    unknown = sorted(set(targets) - set(TARGETS))
    if unknown or args.trials < 1 or not args.window_s >= 0.0:
        print(f"kill_sweep: error: bad arguments (unknown targets {unknown}, trials "
              f"{args.trials}, window {args.window_s})", file=sys.stderr)
        return 2
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**31)
    out = args.out or Path(tempfile.mkdtemp(prefix="kill_sweep-"))
    print(f"kill_sweep: seed {seed}, work directory {out}", file=sys.stderr, flush=True)
    results = sweep(targets, args.trials, seed, args.window_s, out, args.origin == "stepping")
    print(json.dumps({"seed": seed, **summary(results)}), flush=True)
    return 0 if all(t.passed and t.within_goal for t in results) else 1


if __name__ == "__main__":
    sys.exit(main())
