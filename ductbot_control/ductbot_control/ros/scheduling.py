"""Realtime scheduling of a node process: SCHED_FIFO at ``DUCTBOT_SCHED_FIFO_PRIORITY``.

A realtime run's latency was dominated by the operating system, not by the nodes: measured
(issue 11, `ductbot bench graph`, 20 s realtime runs at load 9.6-10.3 on 2 cores), the
odometry-to-command p99 was 28.6 ms (76.8 ms with 2 CPU hogs) at normal priority, with no
garbage collection over 1 ms in any node, and 1.49 ms (1.77 ms with the hogs) with the
simulator, localizer and controller at SCHED_FIFO 10 (docs/interfaces.md). The woken node
waited for a CPU behind other runnable processes at each of the three hops. A robot's control
stack runs this way (ros2_control's ``configure_sched_fifo``). The bringup sets the variable
for those three nodes in realtime runs only: a lockstep graph runs flat out and would starve
the machine.

The policy is set before ``rclpy.init`` so that every thread of the process (the DDS
participant's too) inherits it. Values: unset, empty or ``0``: normal scheduling; 1-99: that
SCHED_FIFO priority; anything else is refused (the node exits with code 2 and one line). The
operating system refusing (no CAP_SYS_NICE, no realtime budget) is not an error: the node
runs at normal priority after one warning line.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

PRIORITY_ENV = "DUCTBOT_SCHED_FIFO_PRIORITY"
REALTIME_PRIORITY = 10  # low among realtime priorities: below the kernel's threaded IRQs (50)


def requested_priority(environ: Mapping[str, str]) -> int:
    """The SCHED_FIFO priority ``environ`` asks for (0: normal scheduling).

    Raises
    ------
    ValueError
        The value is not an integer 0-99.
    """
    text = environ.get(PRIORITY_ENV, "").strip()
    if not text:
        return 0
    if not (text.isascii() and text.isdigit()) or not 0 <= int(text) <= 99:
        raise ValueError(f"{PRIORITY_ENV}={text!r}: need an integer 0-99 (0: normal scheduling)")
    return int(text)


def apply_priority(environ: Mapping[str, str]) -> str | None:
    """Sets this process's scheduling from ``environ``; returns a warning line when the
    operating system refused (the process keeps normal scheduling), else None.

    Raises
    ------
    ValueError
        The requested value is invalid (:func:`requested_priority`).
    """
    priority = requested_priority(environ)
    if priority == 0:
        return None
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return (f"SCHED_FIFO priority {priority} refused by the operating system "
                f"({exc.strerror}): running at normal priority")
    return None
