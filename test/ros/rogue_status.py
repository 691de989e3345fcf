"""Separate process: a rogue node that claims on /diagnostics that the simulator finished.

usage: rogue_status.py N
Once it has seen a real simulator status, it publishes N statuses named like the simulator's
(``platform_sim: command``, level OK, ``finished`` = True, ``sim_time_s`` far ahead) at 20 Hz:
odd ones untagged, even ones copies of the latest real status with only ``finished`` changed
(its tag kept, so they differ from the tagged status only by that field). Prints
``ACKED <n>`` once every reliable subscriber acknowledged them, then spins until interrupted.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node

from ductbot_control.ros import topics
from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.qos import qos_for

SIM_STATUS = "platform_sim: command"


class RogueStatus(Node):
    def __init__(self, count: int) -> None:
        super().__init__("rogue_status")
        self.count, self.sent = count, 0
        self.real: DiagnosticStatus | None = None
        self.pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                         qos_for(topics.DIAGNOSTICS))
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self._on_status,
                                 qos_for(topics.DIAGNOSTICS))
        self.timer = self.create_timer(0.05, self._on_timer)

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == SIM_STATUS and any(kv.key == "auth_tag" for kv in status.values):
                self.real = status

    def _on_timer(self) -> None:
        if self.real is None:
            return
        if self.sent % 2:
            values = [KeyValue(key="sim_time_s", value="3600.000"),
                      KeyValue(key="finished", value="True")]
        else:
            values = [KeyValue(key=kv.key, value="True" if kv.key == "finished" else kv.value)
                      for kv in self.real.values]
        self.pub.publish(DiagnosticArray(status=[DiagnosticStatus(
            name=SIM_STATUS, level=DiagnosticStatus.OK, message="finished",
            hardware_id="ductbot_sim", values=values)]))
        self.sent += 1
        if self.sent == self.count:
            self.timer.cancel()
            acked = self.pub.wait_for_all_acked(Duration(seconds=30))
            print(f"ACKED {self.sent}" if acked else "NOT ACKED", flush=True)


if __name__ == "__main__":
    run_node(lambda: RogueStatus(int(sys.argv[1])), "rogue_status")
