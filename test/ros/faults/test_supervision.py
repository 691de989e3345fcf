"""Faults of supervision and bad command lines: no orphans, the lease outlives the supervisor
while a child lives, a restarted supervisor stops stale children, verbs refuse bad input
before creating anything. Real processes; no ROS graph needed."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ductbot_bringup.cli.main import main
from ductbot_bringup.graph.processes import (
    LEASE_DIR,
    DomainLease,
    ProcessGroup,
    process_gone,
    wait_until,
)

SLEEPER = [sys.executable, "-c", "import time; time.sleep(120)"]


def test_children_die_with_a_sigkilled_supervisor(tmp_path: Path) -> None:
    script = ("import sys, time\n"
              "from ductbot_bringup.graph.processes import ProcessGroup\n"
              "g = ProcessGroup()\n"
              f"pids = [g.start(f'c{{i}}', {SLEEPER!r}, {{}}).pid for i in range(3)]\n"
              "print(*pids, flush=True)\n"
              "time.sleep(120)\n")
    supervisor = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                                  env=os.environ.copy(), text=True)
    try:
        assert supervisor.stdout is not None
        pids = [int(p) for p in supervisor.stdout.readline().split()]
        assert len(pids) == 3 and not any(process_gone(p) for p in pids)
        supervisor.send_signal(signal.SIGKILL)
        supervisor.wait(timeout=10)
        killed = time.monotonic()
        assert wait_until(lambda: all(process_gone(p) for p in pids), 2.0), "orphans after 2 s"
        print(f"children gone {time.monotonic() - killed:.3f} s after the supervisor's SIGKILL")
    finally:
        supervisor.kill()


def test_a_child_busy_without_running_its_sigterm_handler_dies_by_its_death_signal(
        tmp_path: Path) -> None:
    """A node inside a long callback (a first JIT compile) runs no Python signal handler until
    it returns: SIGTERM alone left it alive; its SIGKILL death signal cannot be postponed. A
    recorder-like child (SIGTERM) still runs its handler."""
    busy = [sys.executable, "-c", "import signal, time\n"
            "signal.signal(signal.SIGTERM, signal.SIG_IGN)  # stands in for a busy main thread\n"
            "time.sleep(120)\n"]
    finaliser = [sys.executable, "-c", "import pathlib, signal, sys, time\n"
                 "def stop(*_):\n"
                 f"    pathlib.Path({str(tmp_path / 'finalised')!r}).touch(); sys.exit(0)\n"
                 "signal.signal(signal.SIGTERM, stop)\n"
                 "print('ready', flush=True)\n"
                 "time.sleep(120)\n"]
    script = ("import signal, sys, time\n"
              "from ductbot_bringup.graph.processes import ProcessGroup\n"
              "g = ProcessGroup()\n"
              f"a = g.start('busy', {busy!r}, {{}}, death_signal=signal.SIGKILL)\n"
              f"b = g.start('finaliser', {finaliser!r}, {{}}, log_path=sys.argv[1])\n"
              "print(a.pid, b.pid, flush=True)\n"
              "time.sleep(120)\n")
    log = tmp_path / "finaliser.log"
    supervisor = subprocess.Popen([sys.executable, "-c", script, str(log)],
                                  stdout=subprocess.PIPE, env=os.environ.copy(), text=True)
    try:
        assert supervisor.stdout is not None
        pids = [int(p) for p in supervisor.stdout.readline().split()]
        assert wait_until(lambda: log.is_file() and "ready" in log.read_text(), 30.0)
        supervisor.send_signal(signal.SIGKILL)
        supervisor.wait(timeout=10)
        assert wait_until(lambda: all(process_gone(p) for p in pids), 15.0), "orphans after 15 s"
        assert (tmp_path / "finalised").is_file()  # the SIGTERM child ran its handler
    finally:
        supervisor.kill()


def lease_taken(domain_id: int) -> bool:
    with open(LEASE_DIR / f"{domain_id}.lock", "w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(handle, fcntl.LOCK_UN)
        return False


def test_the_domain_lease_lasts_while_a_child_lives() -> None:
    lease = DomainLease()
    group = ProcessGroup(inherit_fds=(lease.fileno(),))
    child = group.start("child", SLEEPER, os.environ)
    lease.release()  # the supervisor let go (or died): the child still holds the domain
    try:
        assert lease_taken(lease.domain_id)
    finally:
        group.stop(child, grace_s=2.0)
    assert not lease_taken(lease.domain_id)


def test_a_restarted_supervisor_stops_stale_children_from_pids_json(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    # a node left running by a supervisor that died: its command line names the run directory
    stale = subprocess.Popen([*SLEEPER, str((run_dir / "bag").resolve())])
    other = subprocess.Popen(SLEEPER)  # a pid in the file that is not ours: left alone
    try:
        (run_dir / "pids.json").write_text(json.dumps({"recorder": stale.pid,
                                                        "unrelated": other.pid}))
        assert main(["run", "default", "--out", str(run_dir), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "stopped stale node(s) of an earlier run" in err and "recorder" in err
        assert "exists and is not empty" in err
        assert stale.wait(timeout=10) == -signal.SIGTERM
        assert other.poll() is None
    finally:
        stale.kill()
        other.kill()


@pytest.mark.parametrize("argv, message", [
    (["--domain-id", "500"], "ROS_DOMAIN_ID must be in 0..101, got 500"),
    (["--domain-id", "-1"], "ROS_DOMAIN_ID must be in 0..101, got -1"),
    (["--duration", "nan"], "duration_s"),
    (["--brush-force", "-5"], "F_p_n"),
    (["--set", "no_such_key=1"], "no_such_key"),
])
def test_run_refuses_bad_input_and_leaves_nothing_behind(
        argv: list[str], message: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["run", "default", "--out", str(out), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ductbot: error: ") and message in err, err
    assert not out.exists()
