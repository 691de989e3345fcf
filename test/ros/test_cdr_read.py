"""ros/cdr_read: the fields read from serialised bytes are the ones rclpy deserialises, for
random values and frame ids of every length; bytes of another shape give None."""

from __future__ import annotations

import random
import struct
from typing import Any

import pytest

SEEDS = range(200)


def _frame(rng: random.Random) -> str:
    return "".join(rng.choice("abé_/ ") for _ in range(rng.randint(0, 11)))


def _stamp(msg: Any, rng: random.Random) -> int:
    msg.header.stamp.sec = rng.randint(-2**31, 2**31 - 1)
    msg.header.stamp.nanosec = rng.randint(0, 999_999_999)
    msg.header.frame_id = _frame(rng)
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _fill(obj: Any, names: str, rng: random.Random) -> None:
    for name in names.split():
        setattr(obj, name, rng.uniform(-1e3, 1e3))


@pytest.mark.parametrize("seed", SEEDS)
def test_odometry_fields_are_the_deserialised_ones(seed: int) -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message

    from ductbot_control.ros import cdr_read

    rng = random.Random(seed)
    msg = Odometry(child_frame_id=_frame(rng))
    _stamp(msg, rng)
    p, tw = msg.pose.pose, msg.twist.twist
    _fill(p.position, "x y z", rng)
    _fill(p.orientation, "x y z w", rng)
    _fill(tw.linear, "x y z", rng)
    _fill(tw.angular, "x y z", rng)
    msg.pose.covariance = [rng.uniform(-1, 1) for _ in range(36)]
    msg.twist.covariance = [rng.uniform(-1, 1) for _ in range(36)]
    data = serialize_message(msg)
    got = deserialize_message(data, Odometry)
    p, tw = got.pose.pose, got.twist.twist
    q = p.orientation
    assert cdr_read.odometry(data) == (
        int(got.header.stamp.sec) * 1_000_000_000 + int(got.header.stamp.nanosec),
        got.header.frame_id, got.child_frame_id, p.position.x, p.position.y, q.x, q.y, q.z,
        q.w, tw.linear.x, tw.linear.y, tw.angular.z)
    assert all(cdr_read.odometry(data[:n]) is None for n in range(len(data) - 3))


@pytest.mark.parametrize("seed", SEEDS)
def test_imu_range_and_arm_fields_are_the_deserialised_ones(seed: int) -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu, Range

    from ductbot_control.ros import cdr_read
    from ductbot_msgs.msg import BrushState

    rng = random.Random(seed)
    imu = Imu()
    stamp_ns = _stamp(imu, rng)
    _fill(imu.orientation, "x y z w", rng)
    _fill(imu.angular_velocity, "x y z", rng)
    _fill(imu.linear_acceleration, "x y z", rng)
    data = serialize_message(imu)
    got = deserialize_message(data, Imu)
    assert cdr_read.imu(data) == (stamp_ns, got.header.frame_id, got.angular_velocity.z)

    reading = Range(radiation_type=Range.ULTRASOUND)
    stamp_ns = _stamp(reading, rng)
    _fill(reading, "field_of_view min_range max_range range variance", rng)
    data = serialize_message(reading)
    got = deserialize_message(data, Range)  # float32 on the wire: the rounded value
    assert cdr_read.range_reading(data) == (stamp_ns, got.header.frame_id, got.range)

    arm = BrushState()
    stamp_ns = _stamp(arm, rng)
    _fill(arm, "arm_angle_rad arm_rate_radps normal_force_n nominal_force_n arm_period_s "
               "lateral_push_n cm_lateral_offset_m", rng)
    data = serialize_message(arm)
    got = deserialize_message(data, BrushState)
    assert cdr_read.arm_state(data) == (stamp_ns, got.header.frame_id, got.arm_angle_rad,
                                        got.arm_rate_radps, got.normal_force_n)
    for read, msg in ((cdr_read.imu, imu), (cdr_read.range_reading, reading),
                      (cdr_read.arm_state, arm)):
        whole = serialize_message(msg)
        assert all(read(whole[:n]) is None for n in range(len(whole) - 3))


def test_big_endian_cdr_is_read_as_rclpy_reads_it() -> None:
    """A Range in big-endian CDR (encapsulation CDR_BE), laid out by hand."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Range

    from ductbot_control.ros import cdr_read

    frame = b"ultrasonic_front_left_link\x00"
    body = struct.pack(">iII", 12, 345, len(frame)) + frame  # stamp, frame id
    body += b"\x00"  # radiation_type ULTRASOUND (uint8: no alignment), then align to 4
    body += b"\x00" * (-len(body) % 4) + struct.pack(">5f", 0.26, 0.02, 2.0, 0.5, 0.0)
    data = b"\x00\x00\x00\x00" + body
    got = deserialize_message(data, Range)
    assert (got.header.frame_id, got.range) == ("ultrasonic_front_left_link", 0.5)
    assert cdr_read.range_reading(data) == (12_000_000_345, got.header.frame_id, got.range)


@pytest.mark.parametrize("data", [
    b"", b"\x00\x01\x00\x00", b"\x00\x07" + bytes(700),  # empty, header only, XCDR2
    b"\x01\x01" + bytes(700),  # not a CDR encapsulation
    b"\x00\x01\x00\x00" + bytes(8) + struct.pack("<I", 10**6) + bytes(700),  # frame id too long
    b"\x00\x01\x00\x00" + bytes(8) + struct.pack("<I", 2) + b"ab" + bytes(700),  # no NUL
    b"\x00\x01\x00\x00" + bytes(8) + struct.pack("<I", 3) + b"\xff\xfe\x00" + bytes(700),
])
def test_bytes_of_another_shape_give_none(data: bytes) -> None:
    from ductbot_control.ros import cdr_read

    for read in (cdr_read.odometry, cdr_read.imu, cdr_read.range_reading, cdr_read.arm_state):
        assert read(data) is None
