"""Readiness by discovery, shared by the ductbot nodes: is a publisher heard by its readers?"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node


def matched(node: Node, publisher: Any, required: int) -> bool:
    """``required`` subscribers of ``publisher``'s topic are in the graph, and every one
    discovered is matched with ``publisher`` (so nothing it publishes now goes into the void:
    discovery of a reader and its match with this writer complete at different times)."""
    in_graph = node.count_subscribers(publisher.topic_name)
    return in_graph >= required and publisher.get_subscription_count() >= in_graph
