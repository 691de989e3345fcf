"""Messages <-> core arrays for the control nodes (REP 103 / REP 105, SI units)."""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Header

from ductbot_control.core.command_auth import CommandFields, CommandSigner, CommandVerifier
from ductbot_control.core.controller import ControllerDiagnostics, ControllerInput
from ductbot_control.core.references import ReferenceSample
from ductbot_msgs.msg import ReferenceState, ReferenceTrajectory, TrackingError, WheelTorques


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def time_msg(t_ns: int) -> Time:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def yaw_of(q: object) -> float:
    """Yaw of a quaternion (x, y, z, w) about +z."""
    x, y, z, w = (float(getattr(q, k)) for k in ("x", "y", "z", "w"))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def anchor_pose(t_ns: int, x_m: float, y_m: float, yaw_rad: float) -> PoseStamped:
    """/reference/anchor: the robot's pose at the reference's t = 0 (stamp) in ``odom``."""
    msg = PoseStamped(header=Header(stamp=time_msg(t_ns), frame_id="odom"))
    msg.pose.position.x, msg.pose.position.y = float(x_m), float(y_m)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw_rad / 2), math.cos(yaw_rad / 2)
    return msg


def anchor_of(msg: PoseStamped) -> tuple[int, float, float, float] | None:
    """(stamp [ns], x [m], y [m], yaw [rad]) of a /reference/anchor; None if not finite. Both
    the controller and the reference publisher anchor from these values (the same spec)."""
    p, q = msg.pose.position, msg.pose.orientation
    values = (p.x, p.y, q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values) or stamp_ns(msg.header.stamp) < 0:
        return None
    return stamp_ns(msg.header.stamp), float(p.x), float(p.y), yaw_of(q)


def controller_input(odom: Odometry) -> ControllerInput | None:
    """Odometry -> ControllerInput; None if any used field is not finite."""
    p, tw = odom.pose.pose, odom.twist.twist
    values = (p.position.x, p.position.y, p.orientation.x, p.orientation.y, p.orientation.z,
              p.orientation.w, tw.linear.x, tw.linear.y, tw.angular.z)
    if not all(math.isfinite(v) for v in values):
        return None
    return ControllerInput(x_m=p.position.x, y_m=p.position.y, yaw_rad=yaw_of(p.orientation),
                           v_x_mps=tw.linear.x, v_y_mps=tw.linear.y, omega_radps=tw.angular.z)


def wheel_torques(t_ns: int, diag: ControllerDiagnostics | None) -> WheelTorques:
    """The command answering the odometry stamped ``t_ns`` (zero torque when ``diag`` is None)."""
    msg = WheelTorques(header=Header(stamp=time_msg(t_ns), frame_id="base_link"))
    if diag is not None:
        tau, req, sat = (np.asarray(a) for a in (diag.tau_nm, diag.tau_requested_nm,
                                                  diag.saturated))
        msg.left_nm, msg.right_nm = float(tau[0]), float(tau[1])
        msg.left_requested_nm, msg.right_requested_nm = float(req[0]), float(req[1])
        msg.left_saturated, msg.right_saturated = bool(sat[0]), bool(sat[1])
    return msg


def command_fields(msg: WheelTorques) -> CommandFields:
    """What a command's authentication tag covers (ductbot_control.core.command_auth)."""
    return CommandFields(
        int(msg.header.stamp.sec), int(msg.header.stamp.nanosec), str(msg.header.frame_id),
        float(msg.left_nm), float(msg.right_nm), float(msg.left_requested_nm),
        float(msg.right_requested_nm), bool(msg.left_saturated), bool(msg.right_saturated))


def sign(msg: WheelTorques, signer: CommandSigner | None) -> WheelTorques:
    """Sets ``auth_counter`` and ``auth_tag`` (left 0 / empty without a signer)."""
    if signer is not None:
        msg.auth_counter, tag = signer.sign(command_fields(msg))
        msg.auth_tag = array.array("B", tag)
    return msg


def verify(msg: WheelTorques, verifier: CommandVerifier) -> str:
    """The verifier's verdict on ``msg`` (authentic, forged or replayed)."""
    return verifier.verify(command_fields(msg), int(msg.auth_counter), bytes(msg.auth_tag))


def tracking_error(t_ns: int, diag: ControllerDiagnostics) -> TrackingError:
    v_c, v_c_err = np.asarray(diag.v_c), np.asarray(diag.v_c_error)
    return TrackingError(
        header=Header(stamp=time_msg(t_ns), frame_id="base_link"),
        e_x_m=float(diag.e_x_m), e_y_m=float(diag.e_y_m), e_yaw_rad=float(diag.e_yaw_rad),
        e_v_r_mps=float(diag.e_v_r_mps), e_v_c_mps=float(v_c_err[0]),
        e_omega_c_radps=float(v_c_err[1]), v_c_mps=float(v_c[0]),
        omega_c_radps=float(v_c[1]), icr_x_m=float(diag.icr_x_m), controller=diag.controller,
        saturated=bool(np.any(diag.saturated)))


def reference_state(sample: ReferenceSample, index: int | None = None,
                    start_ns: int = 0) -> ReferenceState:
    """One ReferenceState (element ``index`` of an array sample, or a scalar sample), stamped
    ``start_ns`` + its reference time t."""
    def at(a: np.ndarray) -> float:
        return float(np.asarray(a) if index is None else np.asarray(a)[index])

    t_ns = start_ns + round(at(sample.t_s) * 1e9)
    return ReferenceState(
        header=Header(stamp=time_msg(t_ns), frame_id="odom"), x_m=at(sample.x_m),
        y_m=at(sample.y_m), yaw_rad=at(sample.yaw_rad), v_mps=at(sample.v_mps),
        omega_radps=at(sample.omega_radps), v_dot_mps2=at(sample.v_dot_mps2),
        omega_dot_radps2=at(sample.omega_dot_radps2))


def trajectory(kind: str, spec_yaml: str, sample: ReferenceSample, period_s: float,
               start_ns: int) -> ReferenceTrajectory:
    """The whole reference; ``header.stamp`` = ``start_ns``, the plant-clock time of t = 0."""
    n = int(np.size(sample.t_s))
    return ReferenceTrajectory(
        header=Header(stamp=time_msg(start_ns), frame_id="odom"), kind=kind,
        spec_yaml=spec_yaml, sample_period_s=float(period_s),
        samples=[reference_state(sample, i, start_ns) for i in range(n)])


def reference_time_s(t_ns: int, trajectory_start_ns: int) -> float:
    """The reference time t [s] of a plant-clock time: seconds since the trajectory's start."""
    return (t_ns - trajectory_start_ns) * 1e-9


def path(sample: ReferenceSample, start_ns: int) -> Path:
    stamp = time_msg(start_ns)
    msg = Path(header=Header(stamp=stamp, frame_id="odom"))
    for i in range(int(np.size(sample.t_s))):
        pose = PoseStamped(header=Header(stamp=stamp, frame_id="odom"))
        pose.pose.position.x = float(sample.x_m[i])
        pose.pose.position.y = float(sample.y_m[i])
        yaw = float(sample.yaw_rad[i])
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
        msg.poses.append(pose)
    return msg
