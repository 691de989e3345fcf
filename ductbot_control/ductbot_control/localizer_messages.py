"""Duct localizer <-> ROS messages (REP 103 / REP 105: estimate in ``map``, SI units)."""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point, Quaternion, TransformStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import ColorRGBA, Header
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from ductbot_control.control_messages import time_msg
from ductbot_control.core.duct_map import DuctMap, wrap_angle
from ductbot_control.core.localizer import DuctLocalizer
from ductbot_control.ros.cdr_template import CdrTemplate, split_stamp, stamp_fields

MAP_FRAME, ODOM_FRAME, BASE_FRAME = "map", "odom", "base_link"
UNUSED_VARIANCE = 1e6  # z, roll, pitch: not estimated (planar, robot_localization two_d_mode)


def _yaw_quaternion(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw_rad), w=math.cos(0.5 * yaw_rad))


def estimate_odometry(pose: tuple[float, float, float], pose_cov: np.ndarray,
                      twist: tuple[float, float, float], twist_var: tuple[float, float, float],
                      stamp_ns: int) -> Odometry:
    """The estimate: pose (x, y, yaw) in ``map`` with the (3, 3) covariance of (x, y, yaw),
    twist (v_x, v_y, omega) in ``base_link`` with their variances, as nav_msgs/Odometry
    (6x6 row-major covariances over x, y, z, roll, pitch, yaw; the rest UNUSED_VARIANCE)."""
    msg = Odometry(header=Header(stamp=time_msg(stamp_ns), frame_id=MAP_FRAME),
                   child_frame_id=BASE_FRAME)
    x, y, yaw = pose
    msg.pose.pose.position = Point(x=x, y=y, z=0.0)
    msg.pose.pose.orientation = _yaw_quaternion(yaw)
    cov = np.diag([0.0, 0.0, UNUSED_VARIANCE, UNUSED_VARIANCE, UNUSED_VARIANCE, 0.0])
    cov[np.ix_(_POSE_IDX, _POSE_IDX)] = pose_cov
    msg.pose.covariance = cov.ravel().tolist()
    v_x, v_y, omega = twist
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = v_x, v_y
    msg.twist.twist.angular.z = omega
    msg.twist.covariance = np.diag([twist_var[0], twist_var[1], UNUSED_VARIANCE,
                                    UNUSED_VARIANCE, UNUSED_VARIANCE,
                                    twist_var[2]]).ravel().tolist()
    return msg


_POSE_IDX = np.array([0, 1, 5])  # x, y, yaw among x, y, z, roll, pitch, yaw


def map_to_odom(estimate: tuple[float, float, float], odom: tuple[float, float, float],
                stamp_ns: int) -> TransformStamped:
    """The map -> odom correction T_map_odom = T_map_base (estimate) * T_odom_base^-1 (wheel
    odometry), as robot_localization / AMCL publish it on /tf."""
    msg = TransformStamped(header=Header(stamp=time_msg(stamp_ns), frame_id=MAP_FRAME),
                           child_frame_id=ODOM_FRAME)
    msg.transform.translation.x, msg.transform.translation.y, yaw = _map_odom(estimate, odom)
    msg.transform.rotation = _yaw_quaternion(yaw)
    return msg


def _map_odom(estimate: tuple[float, float, float], odom: tuple[float, float, float]
              ) -> tuple[float, float, float]:
    """(x [m], y [m], yaw [rad]) of T_map_odom (:func:`map_to_odom`)."""
    xe, ye, yawe = estimate
    xo, yo, yawo = odom
    yaw = wrap_angle(yawe - yawo)
    c, s = math.cos(yaw), math.sin(yaw)
    return xe - (c * xo - s * yo), ye - (s * xo + c * yo), yaw


class StepMessages:
    """The localizer's per-step messages (/localizer/odom, /tf) as serialised bytes from
    templates made once by the builders above (ductbot_control.ros.cdr_template): the bytes
    ``serialize_message`` gives for :func:`estimate_odometry` and a TFMessage of
    :func:`map_to_odom` (test/ros/test_cdr_template.py), without building Python messages."""

    _POSE_COV = [f"pose.covariance[{6 * i + j}]" for i in _POSE_IDX for j in _POSE_IDX]
    _TWIST_COV = [f"twist.covariance[{7 * i}]" for i in (0, 1, 5)]

    def __init__(self) -> None:
        zero3 = (0.0, 0.0, 0.0)
        self._estimate = CdrTemplate(estimate_odometry(zero3, np.zeros((3, 3)), zero3, zero3, 0), [
            *stamp_fields(), ("pose.pose.position.x", "d"), ("pose.pose.position.y", "d"),
            ("pose.pose.orientation.z", "d"), ("pose.pose.orientation.w", "d"),
            *((f, "d") for f in self._POSE_COV), ("twist.twist.linear.x", "d"),
            ("twist.twist.linear.y", "d"), ("twist.twist.angular.z", "d"),
            *((f, "d") for f in self._TWIST_COV)])
        tf = "transforms[0]."
        self._tf = CdrTemplate(TFMessage(transforms=[map_to_odom(zero3, zero3, 0)]), [
            (tf + "header.stamp.sec", "i"), (tf + "header.stamp.nanosec", "I"),
            (tf + "transform.translation.x", "d"), (tf + "transform.translation.y", "d"),
            (tf + "transform.rotation.z", "d"), (tf + "transform.rotation.w", "d")])

    def estimate(self, loc: DuctLocalizer, stamp_ns: int) -> bytes:
        """:func:`estimate_odometry` of ``loc``'s estimate."""
        x, y, yaw = loc.map_pose()
        v_x, v_y, omega = loc.twist()
        return self._estimate.fill(
            *split_stamp(stamp_ns), x, y, math.sin(0.5 * yaw), math.cos(0.5 * yaw),
            *np.asarray(loc.pose_covariance(), float).ravel().tolist(), v_x, v_y, omega,
            *loc.twist_variances())

    def map_to_odom(self, estimate: tuple[float, float, float],
                    odom: tuple[float, float, float], stamp_ns: int) -> bytes:
        """A TFMessage of :func:`map_to_odom`."""
        x, y, yaw = _map_odom(estimate, odom)
        return self._tf.fill(*split_stamp(stamp_ns), x, y, math.sin(0.5 * yaw),
                             math.cos(0.5 * yaw))


def duct_map_markers(duct_map: DuctMap, stamp_ns: int) -> MarkerArray:
    """The map's centre line and walls as LINE_STRIP markers in ``map`` (ns ``duct_map``)."""
    header = Header(stamp=time_msg(stamp_ns), frame_id=MAP_FRAME)
    table = duct_map.table[::10]  # every 5 cm
    centre = np.stack([table[:, 0], table[:, 1]], axis=-1)
    markers = []
    for i, (points, grey) in enumerate([(centre, 0.8), *[(w[::10], 0.4)
                                                          for w in duct_map.walls_xy()]]):
        m = Marker(header=header, ns="duct_map", id=i, type=Marker.LINE_STRIP,
                   action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.scale.x = 0.005 if i == 0 else 0.01
        m.color = ColorRGBA(r=grey, g=grey, b=grey, a=1.0)
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in points]
        markers.append(m)
    return MarkerArray(markers=markers)
