"""The supervisor contract of the ductbot processes, ROS-free: a process started by
``ductbot run`` (ductbot_bringup.graph.processes) finds its supervisor's PID in
``DUCTBOT_SUPERVISOR_PID`` and stops, as on SIGTERM, once that process is no longer its parent
(it died: no orphans).

The bringup's nodes are killed by the kernel when it dies (PR_SET_PDEATHSIG SIGKILL); the
recorder gets SIGTERM, to finalise the bag, and :func:`watch_supervisor` bounds that: a daemon
thread (not the main loop, which may be busy) requests the stop and, if the process still runs
``grace_s`` later, ends it with ``os._exit`` (the bag is then left as after a SIGKILL:
recoverable to within the flush period). Nodes started without the bringup (tests) look at
:func:`supervisor_gone` in their spin loop.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable

SUPERVISOR_ENV = "DUCTBOT_SUPERVISOR_PID"
WATCH_PERIOD_S = 0.05
ORPHAN_EXIT_CODE = 1  # runtime failure: the supervisor died


def supervisor_gone() -> bool:
    """True if this process was started by a ductbot supervisor that is no longer its parent."""
    try:
        supervisor = int(os.environ.get(SUPERVISOR_ENV, ""))
    except ValueError:
        return False
    return os.getppid() != supervisor


def watch_supervisor(name: str, on_orphan: Callable[[], None], grace_s: float,
                     period_s: float = WATCH_PERIOD_S,
                     gone: Callable[[], bool] = supervisor_gone,
                     hard_exit: Callable[[int], None] = os._exit) -> threading.Thread:
    """Starts a daemon thread that polls ``gone()`` every ``period_s``; once true it calls
    ``on_orphan()`` (request a clean stop) and, if the process still runs ``grace_s`` later,
    ``hard_exit(ORPHAN_EXIT_CODE)`` after one line on stderr. A process without a supervisor
    (``gone()`` never true) is never touched."""

    def watch() -> None:
        while not gone():
            time.sleep(period_s)
        on_orphan()
        time.sleep(grace_s)
        print(f"{name}: supervisor gone and no clean stop within {grace_s:g} s: exiting",
              file=sys.stderr, flush=True)
        hard_exit(ORPHAN_EXIT_CODE)

    thread = threading.Thread(target=watch, name="supervisor-watch", daemon=True)
    thread.start()
    return thread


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
