"""ProcessGroup.stop_together: every process gets each escalation step at once (the prompt stop
of a failed run), a process that ignores one step gets the next, and the codes say which."""

from __future__ import annotations

import signal
import sys
import time

from ductbot_bringup.graph.processes import ProcessGroup

IGNORES_TERM = ("import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
                "time.sleep(60)")
EXITS_ON_TERM = ("import signal, sys, time; "
                 "signal.signal(signal.SIGTERM, lambda *a: sys.exit(3)); time.sleep(60)")


def handles_sigterm(pid: int) -> bool:
    """The process has installed its SIGTERM disposition (ignored or caught: /proc masks)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            lines = f.read().splitlines()
    except OSError:
        return False
    masks = [int(ln.split(":")[1], 16) for ln in lines if ln.startswith(("SigIgn", "SigCgt"))]
    return any(m & (1 << (signal.SIGTERM - 1)) for m in masks)


def test_stop_together_starts_at_the_given_signal_and_escalates() -> None:
    group = ProcessGroup()
    a = group.start("a", [sys.executable, "-c", EXITS_ON_TERM], {})
    b = group.start("b", [sys.executable, "-c", IGNORES_TERM], {})
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not all(handles_sigterm(p.pid) for p in (a, b)):
            time.sleep(0.02)
        codes = group.stop_together([a, b], grace_s=1.0, first=signal.SIGTERM)
    finally:
        group.stop_all(grace_s=0.5)
    # a: its SIGTERM handler's code; b ignored SIGTERM and got SIGKILL after the grace period
    assert codes == {"a": 3, "b": -signal.SIGKILL}
