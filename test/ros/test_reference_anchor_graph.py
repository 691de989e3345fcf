"""reference.start: at_robot over DDS: the tracking controller anchors the reference at the
first odometry it answers, the reference publisher re-publishes it there, and odometry past
the horizon is answered with zero torque and counted.

reference_publisher and tracking_controller run as separate processes; the test node plays
the driver (odometry with chosen stamps and pose) and listens to everything they publish.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from ductbot_bringup.graph.processes import ProcessGroup
from ductbot_control.ros import topics

from discovery import spin_until

ROOT = Path(__file__).resolve().parents[2]
POSE = (1.0, -2.0, 0.5)  # the robot: x [m], y [m], yaw [rad]
HORIZON_S = 1.0
FLOOD = 1000  # anchors per burst
PERIOD_NS = 10_000_000
SAMPLES = 150  # 1.49 s of stamps: 49 past the horizon


def start(processes: ProcessGroup, env: dict[str, str], tmp_path: Path, name: str,
          params: dict[str, Any]) -> None:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({name: {"ros__parameters": params}}))
    exe = ROOT / "install" / "ductbot_control" / "lib" / "ductbot_control" / name
    processes.start(name, [str(exe), "--ros-args", "--params-file", str(path)], env,
                    log_path=tmp_path / f"{name}.log")


def odometry(stamp_ns: int) -> Any:
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.stamp = Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y = POSE[0], POSE[1]
    msg.pose.pose.orientation.z = math.sin(POSE[2] / 2)
    msg.pose.pose.orientation.w = math.cos(POSE[2] / 2)
    return msg


def stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def test_the_controller_anchors_the_reference_and_holds_zero_past_its_horizon(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any,
        tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticArray

    from ductbot_control.ros.qos import message_class, qos_for

    spec = {"type": "line", "speed_mps": 0.05, "start": "at_robot"}
    start(processes, ros_env, tmp_path, "reference_publisher",
          {"spec_yaml": yaml.safe_dump(spec, default_flow_style=True), "duration_s": HORIZON_S})
    start(processes, ros_env, tmp_path, "tracking_controller", {})
    got: dict[str, list[Any]] = {t.name: [] for t in (
        topics.WHEEL_TORQUES, topics.TRACKING_ERROR, topics.REFERENCE_ANCHOR,
        topics.REFERENCE_TRAJECTORY)}
    for t in (topics.WHEEL_TORQUES, topics.TRACKING_ERROR, topics.REFERENCE_ANCHOR,
              topics.REFERENCE_TRAJECTORY):
        ros_node.create_subscription(message_class(t.type_name), t.name, got[t.name].append,
                                     qos_for(t))
    status: list[dict[str, str]] = []
    ros_node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS.name,
        lambda m: status.extend({kv.key: kv.value for kv in s.values} for s in m.status
                                if s.name == "tracking_controller"), qos_for(topics.DIAGNOSTICS))
    odom_pub = ros_node.create_publisher(message_class(topics.ODOM.type_name), topics.ODOM.name,
                                         qos_for(topics.ODOM))
    # the controller subscribes /odom once it has the (unanchored) trajectory: ready
    assert spin_until(ros_node, lambda: odom_pub.get_subscription_count() >= 1, 60.0), (
        (tmp_path / "tracking_controller.log").read_text())
    t0_ns = time.time_ns()
    stamps = [t0_ns + k * PERIOD_NS for k in range(SAMPLES)]
    for s in stamps:
        odom_pub.publish(odometry(s))
    answers = got[topics.WHEEL_TORQUES.name]

    def answered() -> bool:
        return len({stamp_ns(m.header.stamp) for m in answers} & set(stamps)) == SAMPLES

    assert spin_until(ros_node, answered, 30.0), len(answers)
    # the anchor: the first odometry's stamp and the robot's pose
    assert spin_until(ros_node, lambda: bool(got[topics.REFERENCE_ANCHOR.name]), 10.0)
    anchor = got[topics.REFERENCE_ANCHOR.name][-1]
    assert stamp_ns(anchor.header.stamp) == t0_ns
    assert (anchor.pose.position.x, anchor.pose.position.y) == POSE[:2]
    # the reference publisher re-publishes the trajectory there, t = 0 at the anchor
    trajectories = got[topics.REFERENCE_TRAJECTORY.name]
    assert spin_until(ros_node, lambda: any(stamp_ns(m.header.stamp) == t0_ns
                                            for m in trajectories), 10.0)
    placed = trajectories[-1]
    assert yaml.safe_load(placed.spec_yaml)["start"] == "anchored"
    first = placed.samples[0]
    assert (first.x_m, first.y_m, first.yaw_rad) == pytest.approx(POSE, abs=1e-12)
    # zero initial tracking error; no errors (no law) past the horizon
    errors = sorted(got[topics.TRACKING_ERROR.name], key=lambda m: stamp_ns(m.header.stamp))
    assert stamp_ns(errors[0].header.stamp) == t0_ns
    assert max(abs(errors[0].e_x_m), abs(errors[0].e_y_m), abs(errors[0].e_yaw_rad)) < 1e-9
    horizon_ns = t0_ns + round(HORIZON_S * 1e9)
    assert [stamp_ns(m.header.stamp) for m in errors] == [s for s in stamps if s <= horizon_ns]
    by_stamp = {stamp_ns(m.header.stamp): m for m in answers}
    past = [by_stamp[s] for s in stamps if s > horizon_ns]
    assert len(past) == 49 and all(m.left_nm == m.right_nm == 0.0 for m in past)
    assert any(by_stamp[s].left_nm != 0.0 for s in stamps if s <= horizon_ns)  # it drove
    assert spin_until(ros_node, lambda: any(v.get("beyond_horizon") == "49" for v in status),
                      10.0), status[-1:]
    assert status[-1]["anchored"] == "True"


def anchor_graph(processes: ProcessGroup, ros_env: dict[str, str], tmp_path: Path,
                 ros_node: Any) -> tuple[list[Any], list[dict[str, str]], Any,
                                         Callable[[int, float], Any]]:
    """A reference publisher with ``start: at_robot`` and the test node as its controller:
    the trajectories and reference_publisher statuses received, the anchor publisher (its
    subscriber discovered), and a builder of anchors stamped ``stamp_s`` at ``x_m``."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped

    from ductbot_control.ros.qos import message_class, qos_for

    spec = {"type": "line", "speed_mps": 0.05, "start": "at_robot"}
    start(processes, ros_env, tmp_path, "reference_publisher",
          {"spec_yaml": yaml.safe_dump(spec, default_flow_style=True), "duration_s": HORIZON_S})
    trajectories: list[Any] = []
    ros_node.create_subscription(message_class(topics.REFERENCE_TRAJECTORY.type_name),
                                 topics.REFERENCE_TRAJECTORY.name, trajectories.append,
                                 qos_for(topics.REFERENCE_TRAJECTORY))
    status: list[dict[str, str]] = []
    ros_node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS.name,
        lambda m: status.extend({kv.key: kv.value for kv in s.values} for s in m.status
                                if s.name == "reference_publisher"), qos_for(topics.DIAGNOSTICS))
    anchor_pub = ros_node.create_publisher(PoseStamped, topics.REFERENCE_ANCHOR.name,
                                           qos_for(topics.REFERENCE_ANCHOR))
    assert spin_until(ros_node, lambda: anchor_pub.get_subscription_count() >= 1
                      and bool(trajectories) and bool(status), 60.0), (
        (tmp_path / "reference_publisher.log").read_text())

    def anchor(stamp_s: int, x_m: float) -> PoseStamped:
        msg = PoseStamped()
        msg.header.stamp, msg.header.frame_id = Time(sec=stamp_s), "odom"
        msg.pose.position.x, msg.pose.orientation.w = x_m, 1.0
        return msg
    return trajectories, status, anchor_pub, anchor


def test_bad_and_second_anchors_are_ignored_and_counted(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any,
        tmp_path: Path) -> None:
    """The test node plays the controller's /reference/anchor: a non-finite pose and a stamp
    before 0 are refused, the first good anchor places the reference, a second one does not
    move it; each refusal is counted on /diagnostics."""
    trajectories, status, anchor_pub, anchor = anchor_graph(processes, ros_env, tmp_path,
                                                            ros_node)

    def counted(n: int) -> bool:
        return bool(status) and status[-1]["rejected_anchors"] == str(n)

    for n, msg in enumerate((anchor(5, math.nan), anchor(-1, 1.0)), start=1):
        anchor_pub.publish(msg)  # one at a time: the anchor's queue holds one message
        assert spin_until(ros_node, lambda n=n: counted(n), 10.0), status[-1:]
    assert status[-1]["anchored"] == "False"
    anchor_pub.publish(anchor(7, 2.0))
    assert spin_until(ros_node, lambda: any(stamp_ns(m.header.stamp) == 7_000_000_000
                                            for m in trajectories), 10.0)
    anchor_pub.publish(anchor(9, 3.0))  # a second anchor: the reference is placed once
    assert spin_until(ros_node, lambda: counted(3), 10.0), status[-1:]
    assert status[-1]["anchored"] == "True"
    placed = trajectories[-1]
    assert stamp_ns(placed.header.stamp) == 7_000_000_000 and placed.samples[0].x_m == 2.0


def test_a_flood_of_anchors_is_counted_whole_refused_or_lost(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any,
        tmp_path: Path) -> None:
    """1,000 refusable anchors at once (non-finite, stamped before 0), then a good one, then
    1,000 well-formed later ones: the topic is latched with depth 1, so a burst overwrites
    unread anchors; each is either refused (``rejected_anchors``) or counted lost from the
    publication sequence numbers (``anchors_lost``), and only the good one places the
    reference."""
    from rclpy.duration import Duration

    trajectories, status, anchor_pub, anchor = anchor_graph(processes, ros_env, tmp_path,
                                                            ros_node)

    def accounted() -> int:
        return sum(int(status[-1][k]) for k in ("rejected_anchors", "anchors_lost",
                                                 "anchors_before_first"))

    bad = [anchor(5, math.nan), anchor(-1, 1.0), anchor(5, math.inf), anchor(-2**31, 0.0)]
    for k in range(FLOOD):
        anchor_pub.publish(bad[k % len(bad)])
    assert anchor_pub.wait_for_all_acked(Duration(seconds=30))  # the last one delivered
    # the last one is never overwritten (acknowledged): once it is refused, every earlier one
    # is accounted for
    assert spin_until(ros_node, lambda: accounted() >= FLOOD, 30.0), status[-1:]
    assert accounted() == FLOOD and status[-1]["anchored"] == "False", status[-1]
    anchor_pub.publish(anchor(7, 2.0))
    assert spin_until(ros_node, lambda: status[-1]["anchored"] == "True", 10.0), status[-1]
    for k in range(FLOOD):
        anchor_pub.publish(anchor(9 + k, 3.0))  # well formed, but the reference is placed
    assert anchor_pub.wait_for_all_acked(Duration(seconds=30))
    assert spin_until(ros_node, lambda: accounted() >= 2 * FLOOD, 30.0), status[-1:]
    print(f"anchor flood: {status[-1]}")
    assert accounted() == 2 * FLOOD, status[-1]
    placed = trajectories[-1]  # the one good anchor's, never moved by a later one
    assert stamp_ns(placed.header.stamp) == 7_000_000_000 and placed.samples[0].x_m == 2.0
    assert not any(9 <= m.header.stamp.sec < 9 + FLOOD for m in trajectories)
