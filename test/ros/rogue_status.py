"""Separate process: a rogue node that claims on /diagnostics that the simulator finished.

usage: rogue_status.py N
Once it has seen a real (tagged, not yet finished) simulator status and its publisher is
matched with the supervisor's subscription (node ``ductbot_bringup``) and every other one
discovered, it publishes N statuses named like the simulator's (``platform_sim: command``,
level OK, ``finished`` = True) in one burst: odd ones untagged with ``sim_time_s`` far ahead,
even ones copies of the latest real status with only ``finished`` changed (its tag kept, so
they differ from the tagged status only by that field). Prints ``ACKED <n> <t>`` once every
matched reliable subscriber acknowledged them (t: CLOCK_MONOTONIC [s], which the run's
``stop_timeline.json`` shares), then spins until interrupted.
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.node import Node

from ductbot_control.ros import topics
from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.qos import qos_for
from ductbot_control.ros.readiness import matched

SIM_STATUS = "platform_sim: command"
SUPERVISOR = "ductbot_bringup"


class RogueStatus(Node):
    def __init__(self, count: int) -> None:
        super().__init__("rogue_status")
        self.count = count
        self.real: DiagnosticStatus | None = None
        self.pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                         qos_for(topics.DIAGNOSTICS))
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self._on_status,
                                 qos_for(topics.DIAGNOSTICS))
        self.timer = self.create_timer(0.05, self._on_timer)

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if (status.name == SIM_STATUS and "auth_tag" in values
                    and values.get("finished") == "False"):
                self.real = status

    def _supervisor_matched(self) -> bool:
        readers = self.get_subscriptions_info_by_topic(topics.DIAGNOSTICS.name)
        return (any(info.node_name == SUPERVISOR for info in readers)
                and matched(self, self.pub, len(readers)))

    def _forgery(self, i: int, real: DiagnosticStatus) -> DiagnosticArray:
        if i % 2:
            values = [KeyValue(key="sim_time_s", value="3600.000"),
                      KeyValue(key="finished", value="True")]
        else:
            values = [KeyValue(key=kv.key, value="True" if kv.key == "finished" else kv.value)
                      for kv in real.values]
        return DiagnosticArray(status=[DiagnosticStatus(
            name=SIM_STATUS, level=DiagnosticStatus.OK, message="finished",
            hardware_id="ductbot_sim", values=values)])

    def _on_timer(self) -> None:
        if self.real is None or not self._supervisor_matched():
            return
        self.timer.cancel()
        for i in range(self.count):
            self.pub.publish(self._forgery(i, self.real))
        acked = self.pub.wait_for_all_acked(Duration(seconds=30))
        print(f"ACKED {self.count} {time.monotonic():.6f}" if acked else "NOT ACKED",
              flush=True)


if __name__ == "__main__":
    run_node(lambda: RogueStatus(int(sys.argv[1])), "rogue_status")
