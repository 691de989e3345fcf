"""Separate process: publishes N stamped WheelTorques once a subscriber matched, waits for acks.

usage: burst_publisher.py TOPIC N [PERIOD_S]
Messages go out PERIOD_S apart (default: as fast as possible).
Prints ``ACKED <n>`` when every message was acknowledged by every reliable subscriber, then
spins until interrupted.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ductbot_msgs.msg import WheelTorques


def main() -> None:
    topic, count = sys.argv[1], int(sys.argv[2])
    period_s = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
    rclpy.init()
    node = rclpy.create_node("burst_publisher")
    pub = node.create_publisher(WheelTorques, topic,
                                QoSProfile(depth=count, reliability=ReliabilityPolicy.RELIABLE))
    try:
        while pub.get_subscription_count() < 1:
            rclpy.spin_once(node, timeout_sec=0.02)
        for k in range(count):
            msg = WheelTorques(left_nm=0.001 * k, right_nm=-0.001 * k)
            msg.header.frame_id = "base_link"  # the contract's: each is judged on its values
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * 1_000_000, 10**9)
            pub.publish(msg)
            if period_s:
                time.sleep(period_s)  # pacing of the traffic itself, not a wait for readiness
        acked = pub.wait_for_all_acked(Duration(seconds=30))
        print(f"ACKED {count}" if acked else "NOT ACKED", flush=True)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
