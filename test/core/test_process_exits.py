"""Whether a process has exited (a zombie counts), and waiting for a group of them to exit."""

from __future__ import annotations

import subprocess
import sys
import time

from ductbot_bringup.graph.processes import process_gone, wait_for_exits

SLEEPER = [sys.executable, "-c", "import time; time.sleep(60)"]


def test_a_running_process_is_not_gone_a_killed_unreaped_one_is() -> None:
    proc = subprocess.Popen(SLEEPER)
    try:
        assert not process_gone(proc.pid)
        proc.kill()
        # not reaped yet: a zombie, which counts as gone
        times, all_exited = wait_for_exits({"sleeper": proc.pid}, time.monotonic(), 10.0)
        assert all_exited and set(times) == {"sleeper"} and times["sleeper"] >= 0.0
        assert process_gone(proc.pid)
    finally:
        proc.kill()
        proc.wait()
    assert process_gone(proc.pid)  # reaped: no /proc entry


def test_waiting_for_a_live_process_reports_it_missing() -> None:
    proc = subprocess.Popen(SLEEPER)
    try:
        times, all_exited = wait_for_exits({"sleeper": proc.pid}, time.monotonic(), 0.05)
        assert not all_exited and times == {}
    finally:
        proc.kill()
        proc.wait()
