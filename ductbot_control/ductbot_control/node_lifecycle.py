"""Start-up and shutdown of the ductbot nodes: signals, spinning, flushing the last messages.

:func:`run_node` is the nodes' ``main()``, the ros2/demos ``demo_nodes_py`` pattern (init, spin
in try/except KeyboardInterrupt / ExternalShutdownException, finally destroy and
``try_shutdown``) with two changes so that a stopped node delivers what it published last (the
recorder must get the answer to the final odometry): SIGINT/SIGTERM raise KeyboardInterrupt
instead of rclpy's handler shutting the context down first, and ``finally`` waits for
acknowledgements. Refused parameters end the process with exit code 2 and the message.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Iterable
from types import FrameType
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ductbot_control.ros_params import ParameterError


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


def spin(node: Node, wake_period_s: float = 0.1) -> None:
    """``rclpy.spin`` that returns to Python every ``wake_period_s`` so a signal is handled
    even when no callback is due (a C-level wait never runs Python signal handlers)."""
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while True:
            executor.spin_once(timeout_sec=wake_period_s)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def raise_keyboard_interrupt_on_stop_signals() -> None:
    """SIGINT and SIGTERM raise KeyboardInterrupt in the spinning main thread.

    Used with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``: rclpy's own
    handler would shut the context down first, and a node could no longer flush its last
    messages (``wait_for_acks``). Installed explicitly because a process started in the
    background by a non-interactive shell begins with SIGINT ignored.
    """

    def stop(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)


def run_node(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> None:
    """Creates the node with ``factory`` and spins it until SIGINT/SIGTERM (see module doc)."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    raise_keyboard_interrupt_on_stop_signals()
    node = None
    try:
        node = factory()
        spin(node)
    except ParameterError as exc:
        print(f"{name}: refused parameters: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            wait_for_acks(node.publishers)
            node.destroy_node()
        rclpy.try_shutdown()
