"""Separate process for cross-process tests: publishes one sample of each given message type.

usage: peer_publisher.py TOPIC_PREFIX pkg/msg/Type [pkg/msg/Type ...]
Publishes ``sample_message(Type)`` on ``TOPIC_PREFIX/<Type>`` (reliable, transient local) and
spins until interrupted.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from msg_samples import message_class, sample_message

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main() -> None:
    prefix, type_names = sys.argv[1], sys.argv[2:]
    rclpy.init()
    node = rclpy.create_node("peer_publisher")
    publishers = []
    for type_name in type_names:
        cls = message_class(type_name)
        pub = node.create_publisher(cls, f"{prefix}/{type_name.split('/')[-1]}", LATCHED)
        pub.publish(sample_message(cls))
        publishers.append(pub)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
