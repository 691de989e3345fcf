"""The one-commander rule in platform_sim (docs/security.md), real processes over DDS.

The simulator runs in realtime with the probe node as its commander; the probe sends valid
commands at 50 Hz. A second node that publishes /wheel_torques blocks every command (none is
applied, each is counted as rejected_foreign, a WARN names the node) until it is gone.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from test_safety import (
    DISCOVERY_S,
    MARGIN_S,
    SIM_STATUS,
    Probe,
    applied,
    start_node,
    torques,
    values,
)

from ductbot_bringup.graph.processes import ProcessGroup
from ductbot_control.ros import topics

TAU_NM = 0.3


def test_a_foreign_publisher_blocks_commands_until_it_is_gone(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus

    probe = Probe(ros_node).listen(topics.CLOCK, topics.SIM_TRUTH, topics.DIAGNOSTICS)
    pub = probe.publisher(topics.WHEEL_TORQUES)
    sim = start_node(processes, ros_env, tmp_path, "ductbot_sim", "platform_sim",
                     "time_mode:=realtime", "required_subscribers.odom:=0",
                     "required_subscribers.clock:=1", "required_subscribers.diagnostics:=1",
                     "commander_node:=/test_probe")
    ros_node.create_timer(0.02, lambda: probe.clock_ns >= 0 and pub.publish(
        torques(probe.clock_ns, TAU_NM, TAU_NM)))

    def applying(since: int) -> bool:
        return any(applied(m) == (TAU_NM, TAU_NM) for m in probe.truth(since))

    assert probe.until(lambda: applying(0), DISCOVERY_S), "the commander's torque is applied"

    rogue = rclpy.create_node("rogue", context=ros_node.context)
    rogue_pub = rogue.create_publisher(pub.msg_type, topics.WHEEL_TORQUES.name, 10)

    def blocked() -> bool:
        warn = [values(s) for s in probe.statuses(SIM_STATUS)
                if s.level == DiagnosticStatus.WARN and "/rogue" in s.message]
        return bool(warn) and int(warn[-1]["rejected_foreign"]) > 0
    assert probe.until(blocked, DISCOVERY_S)
    mark = len(probe.truth())
    assert probe.until(lambda: len(probe.truth()) > mark + 20, MARGIN_S)
    assert all(applied(m) == (0.0, 0.0) for m in probe.truth(mark))  # none applied

    rogue.destroy_publisher(rogue_pub)
    rogue.destroy_node()
    mark = len(probe.truth())
    assert probe.until(lambda: applying(mark), DISCOVERY_S), "recovers once the rogue is gone"
    assert sim.poll() is None
