"""The supervisor contract of the ductbot nodes, ROS-free: a node started by ``ductbot run``
(ductbot_bringup.graph.processes) finds its supervisor's PID in ``DUCTBOT_SUPERVISOR_PID`` and
stops, as on SIGTERM, once that process is no longer its parent (it died: no orphans)."""

from __future__ import annotations

import os

SUPERVISOR_ENV = "DUCTBOT_SUPERVISOR_PID"


def supervisor_gone() -> bool:
    """True if this process was started by a ductbot supervisor that is no longer its parent."""
    try:
        supervisor = int(os.environ.get(SUPERVISOR_ENV, ""))
    except ValueError:
        return False
    return os.getppid() != supervisor
