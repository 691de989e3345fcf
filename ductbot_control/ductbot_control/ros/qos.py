"""rclpy QoS profiles and message classes for the topics of ductbot_control.ros.topics."""

from __future__ import annotations

import importlib
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ductbot_control.ros.topics import Topic

# For entities on the per-step path: rclpy's default incompatible-QoS/-type handlers are
# waitables the executor rebuilds into its wait set at every wake-up.
NO_PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
NO_SUBSCRIPTION_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)


def qos_for(topic: Topic) -> QoSProfile:
    """Reliable for every topic (lockstep must lose nothing); transient local for latched ones."""
    if topic.latched:
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=topic.depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def message_class(type_name: str) -> Any:
    """'pkg/msg/Type' -> the generated Python message class."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)

