"""The supervisor contract of the ductbot nodes, ROS-free: a node started by ``ductbot run``
(ductbot_bringup.graph.processes) finds its supervisor's PID in ``DUCTBOT_SUPERVISOR_PID`` and
stops, as on SIGTERM, once that process is no longer its parent (it died: no orphans)."""

from __future__ import annotations

import os
import sys

SUPERVISOR_ENV = "DUCTBOT_SUPERVISOR_PID"


def supervisor_gone() -> bool:
    """True if this process was started by a ductbot supervisor that is no longer its parent."""
    try:
        supervisor = int(os.environ.get(SUPERVISOR_ENV, ""))
    except ValueError:
        return False
    return os.getppid() != supervisor


def exit_promptly(code: int) -> None:
    """Ends the process now, after flushing stdio, without the interpreter's teardown (module
    and DDS finalisation: 1-2 s on a loaded machine, measured). For a process whose output
    is all written (a node that flushed, a closed bag, a supervisor that printed its summary)
    and that is ending a failed or interrupted run, where those seconds count."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)
