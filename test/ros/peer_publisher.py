"""Separate process for cross-process tests: publishes one sample of each given message type.

usage: peer_publisher.py TOPIC_PREFIX pkg/msg/Type [pkg/msg/Type ...]
Publishes ``sample_message(Type)`` on ``TOPIC_PREFIX/<Type>`` (reliable, transient local) and
spins until interrupted.
"""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ductbot_control.ros.lifecycle import run_node

from msg_samples import message_class, sample_message

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


class PeerPublisher(Node):
    def __init__(self, prefix: str, type_names: list[str]) -> None:
        super().__init__("peer_publisher")
        for type_name in type_names:
            cls = message_class(type_name)
            pub = self.create_publisher(cls, f"{prefix}/{type_name.split('/')[-1]}", LATCHED)
            pub.publish(sample_message(cls))


if __name__ == "__main__":
    run_node(lambda: PeerPublisher(sys.argv[1], sys.argv[2:]), "peer_publisher")
