"""Duct localizer <-> ROS messages (REP 103 / REP 105: estimate in ``map``, SI units)."""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point, Quaternion, TransformStamped
from nav_msgs.msg import Odometry
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ductbot_control.control_messages import time_msg
from ductbot_control.core.duct_map import DuctMap, wrap_angle
from ductbot_control.core.localizer import DuctLocalizer

MAP_FRAME, ODOM_FRAME, BASE_FRAME = "map", "odom", "base_link"
UNUSED_VARIANCE = 1e6  # z, roll, pitch: not estimated (planar, robot_localization two_d_mode)


def _yaw_quaternion(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw_rad), w=math.cos(0.5 * yaw_rad))


def estimate_odometry(loc: DuctLocalizer, stamp_ns: int) -> Odometry:
    """The estimate: pose in ``map`` and twist in ``base_link`` with their covariances
    (6x6 row-major over x, y, z, roll, pitch, yaw)."""
    msg = Odometry(header=Header(stamp=time_msg(stamp_ns), frame_id=MAP_FRAME),
                   child_frame_id=BASE_FRAME)
    x, y, yaw = loc.map_pose()
    msg.pose.pose.position = Point(x=x, y=y, z=0.0)
    msg.pose.pose.orientation = _yaw_quaternion(yaw)
    pose_cov = np.diag([0.0, 0.0, UNUSED_VARIANCE, UNUSED_VARIANCE, UNUSED_VARIANCE, 0.0])
    idx = np.array([0, 1, 5])
    pose_cov[np.ix_(idx, idx)] = loc.pose_covariance()
    msg.pose.covariance = pose_cov.ravel().tolist()
    v_x, v_y, omega = loc.twist()
    msg.twist.twist.linear.x, msg.twist.twist.linear.y = v_x, v_y
    msg.twist.twist.angular.z = omega
    var = loc.twist_variances()
    msg.twist.covariance = np.diag([var[0], var[1], UNUSED_VARIANCE, UNUSED_VARIANCE,
                                    UNUSED_VARIANCE, var[2]]).ravel().tolist()
    return msg


def map_to_odom(estimate: tuple[float, float, float], odom: tuple[float, float, float],
                stamp_ns: int) -> TransformStamped:
    """The map -> odom correction T_map_odom = T_map_base (estimate) * T_odom_base^-1 (wheel
    odometry), as robot_localization / AMCL publish it on /tf."""
    xe, ye, yawe = estimate
    xo, yo, yawo = odom
    yaw = wrap_angle(yawe - yawo)
    c, s = math.cos(yaw), math.sin(yaw)
    msg = TransformStamped(header=Header(stamp=time_msg(stamp_ns), frame_id=MAP_FRAME),
                           child_frame_id=ODOM_FRAME)
    msg.transform.translation.x = xe - (c * xo - s * yo)
    msg.transform.translation.y = ye - (s * xo + c * yo)
    msg.transform.rotation = _yaw_quaternion(yaw)
    return msg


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
