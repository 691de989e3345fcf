"""Readiness by discovery: wait until topics have the expected publishers or subscribers."""

from __future__ import annotations

import time
from collections.abc import Callable

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


def spin_until(node: Node, predicate: Callable[[], bool], timeout_s: float,
               executor: SingleThreadedExecutor | None = None) -> bool:
    """Spins ``node`` until ``predicate()`` holds or ``timeout_s`` of wall time passes."""
    own = executor is None
    executor = executor or SingleThreadedExecutor(context=node.context)
    if own:
        executor.add_node(node)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            executor.spin_once(timeout_sec=0.02)
        return predicate()
    finally:
        if own:
            executor.remove_node(node)
            executor.shutdown()


def wait_for_publishers(node: Node, topic: str, count: int = 1, timeout_s: float = 10.0) -> bool:
    """True once ``topic`` has at least ``count`` publishers in the graph."""
    return spin_until(node, lambda: node.count_publishers(topic) >= count, timeout_s)


def wait_for_subscribers(node: Node, topic: str, count: int = 1, timeout_s: float = 10.0) -> bool:
    """True once ``topic`` has at least ``count`` subscribers in the graph."""
    return spin_until(node, lambda: node.count_subscribers(topic) >= count, timeout_s)
