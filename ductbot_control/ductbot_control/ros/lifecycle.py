"""Start-up and shutdown of the ductbot nodes: signals, spinning, flushing the last messages.

:func:`run_node` is the nodes' ``main()``, the ros2/demos ``demo_nodes_py`` pattern (init, spin
in try/except KeyboardInterrupt / ExternalShutdownException, finally destroy and
``try_shutdown``) with two changes so that a stopped node delivers what it published last (the
recorder must get the answer to the final odometry): SIGINT/SIGTERM set a stop flag that the
spin loop checks, instead of rclpy's handler shutting the context down first, and ``finally``
waits for acknowledgements. SIGINT is the orderly stop (acknowledgements awaited up to
``ACK_TIMEOUT_S``); SIGTERM is the prompt one (up to ``PROMPT_ACK_TIMEOUT_S``): a reader
that died without leaving the graph (a killed driver stays matched until its DDS lease
expires) never acknowledges, and the bringup stops a failed run with SIGTERM. After every
clean stop the process exits 0 without the interpreter's teardown (:func:`exit_promptly`:
0.4-2 s of module and DDS finalisation per node on a loaded machine, measured); after a
prompt one it also skips destroying the node and its DDS participant. Refused parameters
(or an invalid ``DUCTBOT_SCHED_FIFO_PRIORITY``, ductbot_control.ros.scheduling) end the
process with exit code 2 and the message. The spin loop also stops, as on SIGTERM,
once the node's supervisor died (ductbot_control.ros.supervisor). A node with a
``publish_final_status()`` method publishes its /diagnostics status once more after the spin
loop stopped, so a bag holds its final counters even when the run ended before the 1 Hz
status timer fired again (a 3 s lockstep run takes well under a second of wall time).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from types import FrameType
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ductbot_control.ros.hot_input import HotInput
from ductbot_control.ros.parameters import ParameterError
from ductbot_control.ros.scheduling import apply_priority
from ductbot_control.ros.supervisor import exit_promptly, supervisor_gone


def wait_for_acks(publishers: Iterable[Any], timeout_s: float = 2.0) -> bool:
    """Blocks until every reliable subscriber acknowledged everything published (or timeout).

    Called before a node is destroyed so its last messages (the answer to the final odometry,
    the final state) reach the recorder instead of dying with the process.
    """
    deadline = time.monotonic() + timeout_s
    ok = True
    for pub in publishers:
        remaining = max(0.0, deadline - time.monotonic())
        try:
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))) and ok
        except RuntimeError:  # context already shut down: nothing left to flush
            return False
    return ok


# Set by SIGINT/SIGTERM; spin() returns when it is set. _PROMPT: SIGTERM (a short flush).
_STOP = threading.Event()
_PROMPT = threading.Event()
DRAIN_IDLE_S = 0.1
DRAIN_MAX_S = 2.0
ACK_TIMEOUT_S = 2.0
PROMPT_ACK_TIMEOUT_S = 0.3  # live readers acknowledge within milliseconds
HOT_WAIT_S = 0.005  # a node's hot input is waited on this long before the executor's turn


def spin(node: Node, wake_period_s: float = 0.1) -> None:
    """``rclpy.spin`` until a stop signal: returns to Python every ``wake_period_s`` to look
    at the flag (a C-level wait never runs Python signal handlers).

    rclpy's EventsExecutor: the SingleThreadedExecutor rebuilds its wait set from every entity
    of the node in Python at each wake-up, which made up most of a lockstep step's time
    (docs/interfaces.md, "Timing"). Its callbacks get the message only, never the message
    info; a node that needs the info for its hot input sets ``hot_input`` (a
    :class:`~ductbot_control.ros.hot_input.HotInput`): the loop then waits on that input for
    up to ``HOT_WAIT_S`` and gives the executor a non-blocking turn after each wait. A node
    whose subscription callbacks take the info as a second argument sets
    ``message_info_callbacks = True`` and is spun by the SingleThreadedExecutor (the
    EventsExecutor fails such a callback: "SystemError: null argument to internal routine").

    A node with ``drain_on_stop = True`` then handles what it had already received (until
    idle for ``DRAIN_IDLE_S``, at most ``DRAIN_MAX_S``): the reference publisher answers the
    final /clock of a lockstep run. Only for nodes without fast timers, which never idle.
    """
    executor = (SingleThreadedExecutor(context=node.context)
                if getattr(node, "message_info_callbacks", False)
                else EventsExecutor(context=node.context))
    executor.add_node(node)
    hot: HotInput | None = getattr(node, "hot_input", None)
    try:
        while not _STOP.is_set():
            if hot is None:
                executor.spin_once(timeout_sec=wake_period_s)
            else:
                hot.wait(HOT_WAIT_S)
                executor.spin_once(timeout_sec=0.0)
            if supervisor_gone():
                _STOP.set()
        if getattr(node, "drain_on_stop", False):
            deadline = time.monotonic() + DRAIN_MAX_S
            while time.monotonic() < deadline:
                started = time.monotonic()
                executor.spin_once(timeout_sec=DRAIN_IDLE_S)
                if time.monotonic() - started >= DRAIN_IDLE_S:
                    break
    finally:
        executor.remove_node(node)
        executor.shutdown()


def stop_on_signals() -> None:
    """SIGINT and SIGTERM set the stop flag that :func:`spin` checks between callbacks.

    Used with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``: rclpy's own
    handler would shut the context down first, and a node could no longer flush its last
    messages (``wait_for_acks``). A flag rather than raising KeyboardInterrupt from the
    handler: an exception raised while rclpy is inside a C++ call (taking a message) comes
    out as a RuntimeError, not as the interrupt. Installed explicitly because a process
    started in the background by a non-interactive shell begins with SIGINT ignored.
    """

    def stop(signum: int, frame: FrameType | None) -> None:
        if signum == signal.SIGTERM:
            _PROMPT.set()
        _STOP.set()

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)


def prompt_stop_requested() -> bool:
    """SIGTERM came, or the supervisor died: stop without waiting long on anyone."""
    return _PROMPT.is_set() or supervisor_gone()


def run_node(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> None:
    """Creates the node with ``factory`` and spins it until SIGINT/SIGTERM (see module doc);
    after a clean stop the process exits with 0 (:func:`exit_promptly`: its process ends here).
    The scheduling policy comes first (ductbot_control.ros.scheduling: the threads rclpy starts
    inherit it); an invalid ``DUCTBOT_SCHED_FIFO_PRIORITY`` ends the process with code 2."""
    try:
        warning = apply_priority(os.environ)
    except ValueError as exc:
        print(f"{name}: refused scheduling: {exc}", file=sys.stderr)
        sys.exit(2)
    if warning is not None:
        print(f"{name}: {warning}", file=sys.stderr)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop_on_signals()
    node = None
    try:
        node = factory()
        spin(node)
        final_status: Callable[[], None] | None = getattr(node, "publish_final_status", None)
        if final_status is not None:  # the final counters reach the recorder, however short the run
            final_status()
    except ParameterError as exc:
        print(f"{name}: refused parameters: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            # SIGTERM or orphaned (supervisor died): do not wait long on readers that may be dead
            wait_for_acks(node.publishers, timeout_s=PROMPT_ACK_TIMEOUT_S
                          if prompt_stop_requested() else ACK_TIMEOUT_S)
            if prompt_stop_requested() and sys.exc_info()[0] is None:
                # delivered: skip destroying the node and the DDS participant too (suspected,
                # not confirmed, in one 2.4 s node stop of 4 measured next to a dead driver)
                exit_promptly(0)
            node.destroy_node()
        rclpy.try_shutdown()
    # A clean stop (an exception or exit code went out above) ends here without the
    # interpreter's teardown: everything was delivered and rclpy is shut down.
    exit_promptly(0)
