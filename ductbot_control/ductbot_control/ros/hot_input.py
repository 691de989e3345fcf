"""A node's hot input: one subscription the node waits on and takes itself, outside the executor.

The lockstep simulator's /wheel_torques is the critical path of every step, and it needs each
command's DDS publication info (sequence numbers: ``commands_lost``). rclpy's
SingleThreadedExecutor rebuilds its whole wait set in Python at every wake-up (every entity
of the node: parameter services, timers, guard conditions), and the EventsExecutor, which does
not, cannot hand a callback the message info (rclpy 7.1.6: "SystemError: null argument to
internal routine", measured). So the subscription lives on a node no executor spins, a wait set
of its own holds only it, and :func:`ductbot_control.ros.lifecycle.spin` alternates
:meth:`HotInput.wait` with a non-blocking turn of the executor for the rest of the node.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription


def take(subscription: Subscription) -> tuple[Any, dict[str, Any]] | None:
    """The oldest waiting message of a subscription no executor spins, with its info dict
    (``publication_sequence_number``, ``source_timestamp``, ``received_timestamp``), or None."""
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, subscription.raw)


def take_waiting(subscription: Subscription, handler: Callable[[Any, dict[str, Any]], None],
                 max_n: int) -> int:
    """Hands up to ``max_n`` waiting messages, oldest first, to ``handler(msg, info)``;
    returns how many (the rest stay queued)."""
    handled = 0
    while handled < max_n:
        taken = take(subscription)
        if taken is None:
            break
        handler(*taken)
        handled += 1
    return handled


class HotInput:
    """Waits for ``subscription`` and hands each message with its info dict to ``handler``.

    Parameters
    ----------
    subscription
        A subscription on a node that no executor spins (its callback is never called).
    handler
        Called as ``handler(msg, info)`` for every message taken (``info``: rclpy's dict with
        ``publication_sequence_number``, ``source_timestamp``, ``received_timestamp``).
    context
        The subscription's context.
    max_per_wait
        Messages taken per :meth:`wait` at most (a burst costs bounded work before the
        executor's turn: the rest stay queued for the next wait).
    """

    def __init__(self, subscription: Subscription, handler: Callable[[Any, dict[str, Any]], None],
                 context: Context, max_per_wait: int) -> None:
        self.subscription = subscription
        self.handler = handler
        self.max_per_wait = max_per_wait
        self._wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, context.handle)

    def wait(self, timeout_s: float) -> int:
        """Blocks until a message is waiting or ``timeout_s`` passed; handles what is waiting
        (up to ``max_per_wait``); returns how many were handled."""
        handle = self.subscription.handle
        with handle:
            self._wait_set.clear_entities()
            self._wait_set.add_subscription(handle)
            self._wait_set.wait(round(timeout_s * 1e9))
            if not self._wait_set.get_ready_entities("subscription"):
                return 0
        return take_waiting(self.subscription, self.handler, self.max_per_wait)
