"""The duct_localizer node in-process: hostile inputs give counted rejections and a finite
estimate; steps wait for their gyro sample; readings are fused on the next step. The node's
inputs are serialised (raw subscriptions): the helpers give the bytes of a typed message."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import pytest

RANGERS = ("front_left", "rear_left", "front_right", "rear_right")  # the node's defaults


@pytest.fixture
def node(ros_env: dict[str, str]) -> Iterator[Any]:
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    from ductbot_control.duct_localizer_node import DuctLocalizerNode

    rclpy.init(domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    n = DuctLocalizerNode()
    n.published = []
    # capture instead of DDS (the node publishes the estimate serialised: read it back)
    n.estimate_pub.publish = lambda data: n.published.append(deserialize_message(data, Odometry))
    yield n
    n.destroy_node()
    rclpy.try_shutdown()


def _odom(stamp_ns: int, v: float = 0.05, x: float = 0.0, frame: str = "odom",
          child: str = "base_link") -> bytes:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from ductbot_control.control_messages import time_msg

    msg = Odometry(child_frame_id=child)
    msg.header.stamp, msg.header.frame_id = time_msg(stamp_ns), frame
    msg.pose.pose.position.x, msg.pose.pose.orientation.w = x, 1.0
    msg.twist.twist.linear.x = v
    return serialize_message(msg)


def _imu(stamp_ns: int, rate: float = 0.0, frame: str = "imu_link") -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    from ductbot_control.control_messages import time_msg

    msg = Imu()
    msg.header.stamp, msg.header.frame_id = time_msg(stamp_ns), frame
    msg.angular_velocity.z = rate
    return serialize_message(msg)


def _range(stamp_ns: int, value: float, ranger: int = 0) -> bytes:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Range

    from ductbot_control.control_messages import time_msg

    msg = Range()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = f"ultrasonic_{RANGERS[ranger]}_link"
    msg.range = value
    return serialize_message(msg)


def test_a_step_waits_for_its_gyro_and_fuses_readings_on_the_next(node: Any) -> None:
    node._on_odom(_odom(0))
    assert node.published == []  # waiting for /imu of stamp 0
    node._on_imu(_imu(0))
    assert len(node.published) == 1
    # front_left reads the left wall at 0.4 - 0.05 - 0.115 m (start y = 0.05 m)
    node._on_range(0, _range(0, 0.235))
    node._on_imu(_imu(10_000_000))
    node._on_odom(_odom(10_000_000))
    assert node.loc.counts["accepted"] == 1 and node.counts["steps"] == 2
    assert node.published[-1].header.frame_id == "map"


def test_hostile_inputs_are_counted_and_the_estimate_stays_finite(node: Any) -> None:
    node._on_imu(_imu(0))
    node._on_odom(_odom(0))
    for k, value in enumerate((math.nan, math.inf, -math.inf), start=1):
        node._on_range(1, _range(k * 10_000_000 - 1, value, 1))
        node._on_imu(_imu(k * 10_000_000, value))  # rejected: the step takes the newest rate
        node._on_odom(_odom(k * 10_000_000, v=value))  # rejected: no step
        node._on_odom(_odom(k * 10_000_000))
    node._on_imu(_imu(5_000_000))
    node._on_odom(_odom(5_000_000))  # older than the last step: stale
    node._on_odom(_odom(3_600 * 10**9))  # an hour ahead: future
    node._on_odom(_odom(40_000_000, v=1e308))  # no robot's speed
    node._on_imu(_imu(-1))
    node._on_range(0, _range(3_600 * 10**9, 0.235))  # would wait for a step that never comes
    node._on_range(0, _range(0, 0.235))  # 30 ms behind: fused late
    # frames other than the contract's: rejected before anything else looks at them
    node._on_odom(_odom(40_000_000, frame="map"))
    node._on_odom(_odom(40_000_000, child="odom"))
    node._on_imu(_imu(40_000_000, frame="base_link"))
    node._on_range(1, _range(30_000_000, 0.235, 0))  # front_left's frame on rear_left's topic
    node._on_odom(_odom(40_000_000))  # steps the one waiting for its (rejected) gyro
    c, inputs, gate = node.loc.counts, node.inputs.counts, node.inputs.gate.counts
    assert (c["rejected_nan"], c["no_echo"], c["too_close"]) == (1, 1, 1)
    assert c["rejected_inputs"] == 0  # nothing non-finite reached the filter
    assert (gate["rejected_nonfinite"], gate["rejected_stale"], gate["rejected_future"],
            gate["rejected_out_of_range"]) == (3, 1, 1, 1)
    assert (inputs["rejected_imu"], inputs["rejected_range_stamps"],
            inputs["rejected_frame"]) == (4, 1, 4)
    assert node.counts["steps"] == 4 and node.counts["imu_missing"] == 3
    assert node.counts["late_readings"] == 1
    assert node.counts["rejected_undecodable"] == 0


def test_bytes_of_another_shape_are_counted_undecodable(node: Any) -> None:
    good = _odom(0)
    node._on_imu(_imu(0))
    node._on_odom(good[:-1])  # one byte short
    node._on_odom(b"\x00\x07" + good[2:])  # an encapsulation it does not read
    node._on_imu(_range(0, 0.235))  # a Range on the gyro's topic: too short for an Imu
    node._on_range(0, b"")
    assert node.counts["rejected_undecodable"] == 4
    assert node.counts["steps"] == 0 and node.published == []
    node._on_odom(good)
    assert node.counts["steps"] == 1 and len(node.published) == 1
    est = node.published[-1]
    assert all(math.isfinite(v) for v in (est.pose.pose.position.x, est.pose.pose.position.y,
                                          *est.pose.covariance))
