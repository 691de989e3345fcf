"""Separate process standing in for a real motor-driver node (the --plant external contract).

Publishes /odom at 50 Hz on wall time (a platform standing until the first command, then
creeping forward at 0.05 m/s: it starts when the graph does, however long start-up took) and
takes /wheel_torques. No /clock, no simulator topics.
"""

from __future__ import annotations

from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.time import Time

from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.qos import qos_for
from ductbot_control.ros.topics import ODOM, WHEEL_TORQUES
from ductbot_msgs.msg import WheelTorques


class FakeDriver(Node):
    def __init__(self) -> None:
        super().__init__("fake_driver")
        self.pub = self.create_publisher(Odometry, ODOM.name, qos_for(ODOM))
        self.create_subscription(WheelTorques, WHEEL_TORQUES.name, self._on_command,
                                 qos_for(WHEEL_TORQUES))
        self.start: Time | None = None  # the first command's arrival
        self.create_timer(0.02, self._tick)

    def _on_command(self, msg: WheelTorques) -> None:
        if self.start is None:
            self.start = self.get_clock().now()

    def _tick(self) -> None:
        now = self.get_clock().now()
        msg = Odometry()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        if self.start is not None:
            msg.pose.pose.position.x = 0.05 * (now - self.start).nanoseconds * 1e-9
            msg.twist.twist.linear.x = 0.05
        msg.pose.pose.orientation.w = 1.0
        self.pub.publish(msg)


if __name__ == "__main__":
    run_node(FakeDriver, "fake_driver")
