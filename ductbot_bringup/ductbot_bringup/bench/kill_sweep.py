"""SIGKILL sweep: each process of `ductbot run` killed at a random moment, then checked.

``python -m ductbot_bringup.bench.kill_sweep [--targets supervisor,recorder,...] [--trials 5]
[--seed S] [--window-s 8] [--out DIR] [--json]``

One trial starts the graph of the default scenario (lockstep, recorded, ``--duration 600``: the
run only ends by the fault), waits until the target process is listed in ``pids.json`` (at once
for ``supervisor``), sleeps a random delay in ``[0, window_s)`` (start-up, then stepping) and
SIGKILLs it. It then checks the issue-14 goals:

- no orphan: every process in ``pids.json`` has exited (``orphans_gone_s``: time from the kill
  until the last one did; goal 2 s, ``ORPHAN_GOAL_S``);
- the supervisor (when it is not the target) exits 1 with a ``FAILED`` line naming the target;
- the bag is finalised (``metadata.yaml``) or ``ductbot recover`` rescues it (``bag``:
  ``finalised`` / ``recovered`` / ``none`` when the kill came before the recorder created it);
  ``unrecoverable`` fails the trial.

Prints one JSON object per trial and a summary (``--json``: one object with every trial).
ROS-free: the graph runs in child processes; each trial leases its own ROS_DOMAIN_ID.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ductbot_bringup.graph.processes import (
    DomainLease,
    ProcessGroup,
    ros_environment,
    wait_until,
)

TARGETS = ("recorder", "reference_publisher", "tracking_controller", "platform_sim",
           "supervisor")
ORPHAN_GOAL_S = 2.0
ORPHAN_LIMIT_S = 15.0  # give up waiting (the trial fails) after this long
START_TIMEOUT_S = 120.0


@dataclass
class Trial:
    """The outcome of one kill."""

    target: str
    delay_s: float
    killed: bool = False  # False: the target was not running at the chosen moment
    orphans_gone_s: float | None = None  # None: some process still alive at ORPHAN_LIMIT_S
    exit_times_s: dict[str, float] = field(default_factory=dict)
    supervisor_code: int | None = None
    cause_line: str = ""
    bag: str = ""
    problems: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.problems


def _gone(pid: int) -> bool:
    """Exited (a zombie waiting to be reaped counts as gone)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def _pids(run_dir: Path) -> dict[str, int]:
    try:
        return {k: int(v) for k, v in json.loads((run_dir / "pids.json").read_text()).items()}
    except (OSError, ValueError):
        return {}


def _graph_processes(run_dir: Path, exclude: int) -> dict[str, int]:
    """Live processes whose command line names ``run_dir`` (every node and the recorder: their
    ``--params-file`` / ``--out`` are in it), by name, found in /proc: also one started just
    before a supervisor died, before it could list it in ``pids.json``."""
    marker = str(run_dir).encode()
    found = {}
    for entry in Path("/proc").glob("[0-9]*"):
        pid = int(entry.name)
        try:
            argv = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if pid != exclude and any(marker in arg for arg in argv) and not _gone(pid):
            name = next((Path(a.decode()).name for a in argv if b"/lib/" in a), "")
            found[name or ("recorder" if b"recorder" in b" ".join(argv) else str(pid))] = pid
    return found


def _bag_state(bag: Path) -> str:
    from ductbot_bringup.bags.reader import BagError
    from ductbot_bringup.bags.recover import recover

    if (bag / "metadata.yaml").is_file():
        return "finalised"
    if not any(bag.glob("*.mcap")):
        return "none"
    try:
        recover(bag, bag.parent / "bag_recovered")
    except BagError as exc:
        return f"unrecoverable: {exc}"
    return "recovered"


def run_trial(target: str, delay_s: float, work: Path) -> Trial:
    """One kill of ``target`` ``delay_s`` after it appeared; see the module docstring."""
    if target not in TARGETS:
        raise ValueError(f"unknown target {target!r}; expected one of {', '.join(TARGETS)}")
    trial = Trial(target, round(delay_s, 3))
    run_dir = work / "run"
    lease = DomainLease()
    env = ros_environment(lease.domain_id, log_dir=work / "ros_log")
    group = ProcessGroup(inherit_fds=(lease.fileno(),))
    argv = [sys.executable, "-m", "ductbot_bringup.graph.bringup", "default", "--out",
            str(run_dir), "--domain-id", str(lease.domain_id), "--quiet", "--duration", "600"]
    log = work / "bringup.log"
    try:
        supervisor = group.start("supervisor", argv, env, log_path=log)
        if target != "supervisor" and not wait_until(
                lambda: target in _pids(run_dir) or supervisor.poll() is not None,
                START_TIMEOUT_S, poll_s=0.01):
            trial.problems.append(f"{target} never started")
            return trial
        time.sleep(delay_s)
        pids = _pids(run_dir)
        victim = supervisor.pid if target == "supervisor" else pids.get(target)
        if victim is None or _gone(victim) or supervisor.poll() is not None:
            trial.problems.append(f"{target} not running at the kill (supervisor code "
                                  f"{supervisor.poll()}; log {log})")
            return trial
        signal_process(victim)
        trial.killed = True
        killed = time.monotonic()
        if target != "supervisor":
            try:
                trial.supervisor_code = supervisor.popen.wait(timeout=60.0)
            except Exception:  # TimeoutExpired: recorded as a problem below
                trial.problems.append("supervisor did not exit within 60 s of the kill")
        pids = _graph_processes(run_dir, exclude=supervisor.pid)
        pids.pop(target, None)

        def all_gone() -> bool:
            for name, pid in pids.items():
                if name not in trial.exit_times_s and _gone(pid):
                    trial.exit_times_s[name] = round(time.monotonic() - killed, 3)
            return len(trial.exit_times_s) == len(pids)

        if wait_until(all_gone, ORPHAN_LIMIT_S, poll_s=0.005):
            trial.orphans_gone_s = max(trial.exit_times_s.values(), default=0.0)
        else:
            alive = sorted(set(pids) - set(trial.exit_times_s))
            trial.problems.append(f"orphans alive {ORPHAN_LIMIT_S:.0f} s after the kill: "
                                  f"{', '.join(alive)}")
        _check_outcome(trial, log, run_dir / "bag")
    finally:
        group.stop_all(grace_s=5.0)
        lease.release()
    return trial


def signal_process(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _check_outcome(trial: Trial, log: Path, bag: Path) -> None:
    if trial.orphans_gone_s is not None and trial.orphans_gone_s > ORPHAN_GOAL_S:
        trial.problems.append(f"orphans gone only after {trial.orphans_gone_s:.2f} s "
                              f"(goal {ORPHAN_GOAL_S:.0f} s)")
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
    if trial.bag.startswith("unrecoverable"):
        trial.problems.append(trial.bag)


def sweep(targets: list[str], trials: int, seed: int, window_s: float,
          out: Path) -> list[Trial]:
    """``trials`` kills of each target at delays drawn from ``random.Random(seed)``."""
    rng = random.Random(seed)
    results = []
    for k in range(trials):
        for target in targets:
            work = out / f"{target}-{k}"
            work.mkdir(parents=True)
            trial = run_trial(target, rng.uniform(0.0, window_s), work)
            results.append(trial)
            print(json.dumps({**asdict(trial), "passed": trial.passed}), flush=True)
    return results


def summary(results: list[Trial]) -> dict[str, object]:
    times = sorted(t.orphans_gone_s for t in results if t.orphans_gone_s is not None)
    return {"trials": len(results), "passed": sum(t.passed for t in results),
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
    results = sweep(targets, args.trials, seed, args.window_s, out)
    print(json.dumps({"seed": seed, **summary(results)}), flush=True)
    return 0 if all(t.passed for t in results) else 1


if __name__ == "__main__":
    sys.exit(main())
