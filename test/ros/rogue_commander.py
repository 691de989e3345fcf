"""Separate process: a rogue node that sends N valid torque commands on /wheel_torques.

usage: rogue_commander.py N TORQUE_NM [PERIOD_S] [NODE_NAME]
NODE_NAME (default ``rogue``) may be the commander's own name: a duplicate commander.
Once /clock arrives and the topic has a subscriber, it publishes N commands of TORQUE_NM on
both sides (within the motor limit, stamped with the latest /clock: valid but for who sent
them), one per PERIOD_S (default 0.01 s), without a key. Prints ``ACKED <n>`` once every
reliable subscriber acknowledged them, then spins (still on the graph) until interrupted.
"""

from __future__ import annotations

import sys

from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ductbot_control import control_messages as cm
from ductbot_control.ros import topics
from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.qos import qos_for
from ductbot_msgs.msg import WheelTorques


class Rogue(Node):
    def __init__(self, count: int, torque_nm: float, period_s: float, name: str) -> None:
        super().__init__(name)
        self.count, self.torque_nm, self.sent = count, torque_nm, 0
        self.clock_ns: int | None = None
        self.pub = self.create_publisher(WheelTorques, topics.WHEEL_TORQUES.name,
                                         qos_for(topics.WHEEL_TORQUES))
        self.create_subscription(Clock, topics.CLOCK.name, self._on_clock, qos_for(topics.CLOCK))
        self.timer = self.create_timer(period_s, self._on_timer)

    def _on_clock(self, msg: Clock) -> None:
        self.clock_ns = cm.stamp_ns(msg.clock)

    def _on_timer(self) -> None:
        if self.clock_ns is None or self.pub.get_subscription_count() < 1:
            return
        msg = WheelTorques(left_nm=self.torque_nm, right_nm=self.torque_nm)
        msg.header.stamp, msg.header.frame_id = cm.time_msg(self.clock_ns), "base_link"
        self.pub.publish(msg)
        self.sent += 1
        if self.sent == self.count:
            self.timer.cancel()
            acked = self.pub.wait_for_all_acked(Duration(seconds=30))
            print(f"ACKED {self.sent}" if acked else "NOT ACKED", flush=True)


if __name__ == "__main__":
    args = sys.argv[1:]
    run_node(lambda: Rogue(int(args[0]), float(args[1]),
                           float(args[2]) if len(args) > 2 else 0.01,
                           args[3] if len(args) > 3 else "rogue"), "rogue")
