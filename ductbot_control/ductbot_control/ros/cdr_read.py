"""The few fields a node uses, read from a received message's serialised CDR bytes.

rclpy builds a Python object tree for every message a typed subscription receives (one object
per nested field, each with its setters' checks): an Odometry, Imu, Range or BrushState cost
the localizer and the controller most of their Python time per lockstep step (cProfile,
docs/interfaces.md "Timing"). Their hot inputs are subscribed raw instead (the serialised
bytes), and these functions read the stamp, the frame ids and the used numbers at their CDR
offsets with ``struct``: the values rclpy's deserialisation gives (test/ros/test_cdr_read.py,
for random values and frame ids, both byte orders).

Only plain CDR (XCDR1, encapsulation ``CDR_BE`` / ``CDR_LE``: what rmw_fastrtps and
rmw_cyclonedds send for ROS messages) is read; anything else, or bytes too short for the
message, or a frame id that is not terminated UTF-8, gives None: the caller rejects the
message and counts it (``rejected_undecodable``), where a typed subscription dropped it with a
console line only. Bytes beyond the message are ignored, as the deserialiser ignores them.
Alignment is counted from the end of the 4-byte encapsulation header, 8 bytes for a float64.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

# byte order flag (second encapsulation byte) -> struct prefix
_ORDER = {0: ">", 1: "<"}
_STAMP = {o: struct.Struct(f"{o}iI") for o in _ORDER.values()}
_U32 = {o: struct.Struct(f"{o}I") for o in _ORDER.values()}
# nav_msgs/Odometry from pose.pose: position xyz, orientation xyzw, 36 covariances, twist
# linear xyz, angular xyz (the twist covariance follows: 288 bytes more)
_ODOM = {o: struct.Struct(f"{o}7d288x6d") for o in _ORDER.values()}
_ODOM_SIZE = 56 + 288 + 48 + 288
_IMU = {o: struct.Struct(f"{o}104x3d") for o in _ORDER.values()}  # to angular_velocity
_IMU_SIZE = 32 + 72 + 24 + 72 + 24 + 72
_RANGE = {o: struct.Struct(f"{o}5f") for o in _ORDER.values()}  # fov, min, max, range, variance
_BRUSH = {o: struct.Struct(f"{o}3d") for o in _ORDER.values()}  # angle, rate, normal force
_BRUSH_SIZE = 5 * 8 + 2 * 4 * 8 + 2 * 8


class OdometryFields(NamedTuple):
    """The used fields of a nav_msgs/Odometry (pose in the header's frame, twist in the
    child frame)."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    x_m: float
    y_m: float
    q_x: float
    q_y: float
    q_z: float
    q_w: float
    v_x_mps: float
    v_y_mps: float
    omega_radps: float


class ImuFields(NamedTuple):
    """The used fields of a sensor_msgs/Imu (the gyro's z rate)."""

    stamp_ns: int
    frame_id: str
    omega_z_radps: float


class RangeFields(NamedTuple):
    """The used fields of a sensor_msgs/Range."""

    stamp_ns: int
    frame_id: str
    range_m: float


class ArmFields(NamedTuple):
    """The measurable fields of a ductbot_msgs/BrushState."""

    stamp_ns: int
    frame_id: str
    arm_angle_rad: float
    arm_rate_radps: float
    normal_force_n: float


def _aligned(pos: int, alignment: int) -> int:
    """``pos`` moved up to a multiple of ``alignment`` counted from the payload start (4)."""
    return 4 + -(-(pos - 4) // alignment) * alignment


def _string(data: bytes, pos: int, order: str) -> tuple[str, int] | None:
    """The CDR string at ``pos`` (uint32 length with the NUL, bytes, NUL) and the position
    after it; None if it does not fit or is not NUL-terminated UTF-8."""
    pos = _aligned(pos, 4)
    if pos + 4 > len(data):
        return None
    (n,) = _U32[order].unpack_from(data, pos)
    end = pos + 4 + n
    if end > len(data) or (n and data[end - 1] != 0):
        return None
    try:
        return data[pos + 4:end - 1].decode() if n else "", end
    except UnicodeDecodeError:
        return None


def _header(data: bytes) -> tuple[str, int, str, int] | None:
    """(byte order, stamp [ns], frame id, position after the header) of a message whose first
    field is a std_msgs/Header; None if undecodable."""
    if len(data) < 16 or data[0] != 0 or data[1] not in _ORDER:
        return None
    order = _ORDER[data[1]]
    sec, nanosec = _STAMP[order].unpack_from(data, 4)
    frame = _string(data, 12, order)
    if frame is None:
        return None
    return order, sec * 1_000_000_000 + nanosec, frame[0], frame[1]


def odometry(data: bytes) -> OdometryFields | None:
    """The used fields of a serialised nav_msgs/Odometry, or None if undecodable."""
    head = _header(data)
    if head is None:
        return None
    order, stamp_ns, frame_id, pos = head
    child = _string(data, pos, order)
    if child is None:
        return None
    pos = _aligned(child[1], 8)
    if pos + _ODOM_SIZE > len(data):
        return None
    x, y, _, q_x, q_y, q_z, q_w, v_x, v_y, _, _, _, omega = _ODOM[order].unpack_from(data, pos)
    return OdometryFields(stamp_ns, frame_id, child[0], x, y, q_x, q_y, q_z, q_w, v_x, v_y,
                          omega)


def imu(data: bytes) -> ImuFields | None:
    """The used fields of a serialised sensor_msgs/Imu, or None if undecodable."""
    head = _header(data)
    if head is None:
        return None
    order, stamp_ns, frame_id, pos = head
    pos = _aligned(pos, 8)
    if pos + _IMU_SIZE > len(data):
        return None
    return ImuFields(stamp_ns, frame_id, _IMU[order].unpack_from(data, pos)[2])


def range_reading(data: bytes) -> RangeFields | None:
    """The used fields of a serialised sensor_msgs/Range, or None if undecodable."""
    head = _header(data)
    if head is None:
        return None
    order, stamp_ns, frame_id, pos = head
    pos = _aligned(pos + 1, 4)  # after radiation_type (uint8)
    if pos + _RANGE[order].size > len(data):
        return None
    return RangeFields(stamp_ns, frame_id, _RANGE[order].unpack_from(data, pos)[3])


def arm_state(data: bytes) -> ArmFields | None:
    """The measurable fields of a serialised ductbot_msgs/BrushState, or None if
    undecodable."""
    head = _header(data)
    if head is None:
        return None
    order, stamp_ns, frame_id, pos = head
    pos = _aligned(pos, 8)
    if pos + _BRUSH_SIZE > len(data):
        return None
    return ArmFields(stamp_ns, frame_id, *_BRUSH[order].unpack_from(data, pos))
