"""Separate process: publishes N DiagnosticArrays on TOPIC, one at a time, each once the
previous one was acknowledged, and prints ``ACKS`` and each one's wait_for_all_acked verdict
within TIMEOUT_S (``1`` acknowledged, ``0`` not).

usage: ack_writer.py TOPIC N TIMEOUT_S
Starts once a reader matched; the QoS is the /diagnostics one (reliable, volatile, depth 1000).
"""

from __future__ import annotations

import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration

from ductbot_control.ros import topics
from ductbot_control.ros.qos import qos_for


def main() -> None:
    topic, count, timeout_s = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("ack_writer")
    pub = node.create_publisher(DiagnosticArray, topic, qos_for(topics.DIAGNOSTICS))
    while pub.get_subscription_count() < 1:
        rclpy.spin_once(node, timeout_sec=0.02)
    verdicts = []
    for _ in range(count):
        pub.publish(DiagnosticArray())
        verdicts.append(pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9))))
    print("ACKS", *(int(v) for v in verdicts), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
