"""Separate process standing in for a real motor-driver node (the --plant external contract).

Publishes /odom at 50 Hz on wall time (a platform creeping forward at 0.05 m/s) and takes
/wheel_torques. No /clock, no simulator topics.
"""

from __future__ import annotations

import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException

from ductbot_control.qos import qos_for
from ductbot_control.topics import ODOM, WHEEL_TORQUES
from ductbot_msgs.msg import WheelTorques


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("fake_driver")
    pub = node.create_publisher(Odometry, ODOM.name, qos_for(ODOM))
    node.create_subscription(WheelTorques, WHEEL_TORQUES.name, lambda msg: None,
                             qos_for(WHEEL_TORQUES))
    start = node.get_clock().now()

    def tick() -> None:
        now = node.get_clock().now()
        msg = Odometry()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        msg.pose.pose.position.x = 0.05 * (now - start).nanoseconds * 1e-9
        msg.pose.pose.orientation.w = 1.0
        msg.twist.twist.linear.x = 0.05
        pub.publish(msg)

    node.create_timer(0.02, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
