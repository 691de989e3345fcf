"""1,000 bad /reference/trajectory messages at once into a tracking controller (a separate
process; the test node the topic's only publisher). The topic is latched with depth 1, so a
burst overwrites unread ones: each is either refused (``rejected_trajectories``) or counted
from the publication sequence numbers (``trajectories_lost``, ``trajectories_before_first``),
and the controller never takes a reference from them. In a live run the reference publisher
publishes the topic too, the numbers of two publishers interleave and the gaps are
``unmeasured`` (test_hostile_topics.py sends its few bad ones one at a time)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml
from rclpy.duration import Duration

from ductbot_bringup.graph.processes import ProcessGroup
from ductbot_control.ros import topics

from discovery import spin_until

ROOT = Path(__file__).resolve().parents[3]
FLOOD = 1000
ACCOUNTED = ("rejected_trajectories", "trajectories_lost", "trajectories_before_first")


def bad_trajectories() -> list[Any]:
    """Not YAML, not a mapping, a period that is not a number, a negative stamp."""
    from ductbot_msgs.msg import ReferenceState, ReferenceTrajectory

    line = yaml.safe_dump({"type": "line", "speed_mps": 0.05}, default_flow_style=True)
    samples = [ReferenceState(), ReferenceState()]
    broken = [ReferenceTrajectory(kind="line", spec_yaml="not: [valid", sample_period_s=0.01,
                                  samples=samples),
              ReferenceTrajectory(kind="line", spec_yaml="[1, 2]", sample_period_s=0.01,
                                  samples=samples),
              ReferenceTrajectory(kind="line", spec_yaml=line, sample_period_s=math.nan,
                                  samples=samples),
              ReferenceTrajectory(kind="line", spec_yaml=line, sample_period_s=0.01,
                                  samples=samples)]
    broken[3].header.stamp.sec = -5
    for msg in broken:
        msg.header.frame_id = "odom"
    return broken


def test_a_flood_of_bad_trajectories_is_counted_whole_refused_or_lost(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any,
        tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    from ductbot_control.ros.qos import message_class, qos_for

    params = tmp_path / "tracking_controller.yaml"
    params.write_text(yaml.safe_dump({"tracking_controller": {"ros__parameters": {}}}))
    exe = ROOT / "install" / "ductbot_control" / "lib" / "ductbot_control" / "tracking_controller"
    log = tmp_path / "tracking_controller.log"
    processes.start("tracking_controller", [str(exe), "--ros-args", "--params-file",
                                            str(params)], ros_env, log_path=log)
    status: list[dict[str, str]] = []
    ros_node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS.name,
        lambda m: status.extend({kv.key: kv.value for kv in s.values} for s in m.status
                                if s.name == "tracking_controller"), qos_for(topics.DIAGNOSTICS))
    pub = ros_node.create_publisher(message_class(topics.REFERENCE_TRAJECTORY.type_name),
                                    topics.REFERENCE_TRAJECTORY.name,
                                    qos_for(topics.REFERENCE_TRAJECTORY))
    assert spin_until(ros_node, lambda: pub.get_subscription_count() >= 1 and bool(status),
                      60.0), log.read_text()

    def accounted() -> int:
        return sum(int(status[-1][k]) for k in ACCOUNTED)

    assert accounted() == 0, status[-1]
    bad = bad_trajectories()
    for burst in (1, 2):  # before the first take (before_first), then after it (lost)
        for k in range(FLOOD):
            pub.publish(bad[k % len(bad)])
        assert pub.wait_for_all_acked(Duration(seconds=30))  # the last one delivered
        # the last one is never overwritten: once it is refused, every earlier one is counted
        assert spin_until(ros_node, lambda b=burst: accounted() >= b * FLOOD, 30.0), status[-1:]
        print(f"trajectory flood {burst}: { {k: status[-1][k] for k in ACCOUNTED} }")
        assert accounted() == burst * FLOOD, status[-1]
    assert int(status[-1]["rejected_trajectories"]) >= 2, status[-1]  # each burst's last one
    assert int(status[-1]["trajectories_lost"]) > 0, status[-1]
    assert status[-1]["answered"] == "0" and "reference" not in log.read_text().replace(
        "unusable reference trajectory", ""), log.read_text()  # none was taken
