"""Messages <-> core arrays for the control nodes (REP 103 / REP 105, SI units)."""

from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import Header

from ductbot_control.core.command_auth import (
    TAG_BYTES,
    CommandFields,
    CommandSigner,
    CommandVerifier,
)
from ductbot_control.core.controller import ControllerDiagnostics, ControllerInput
from ductbot_control.core.references import ReferenceSample
from ductbot_control.ros.cdr_read import OdometryFields
from ductbot_control.ros.cdr_template import CdrTemplate, split_stamp, stamp_fields
from ductbot_msgs.msg import ReferenceState, ReferenceTrajectory, TrackingError, WheelTorques


def stamp_ns(t: Time) -> int:
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def time_msg(t_ns: int) -> Time:
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw of the quaternion (x, y, z, w) about +z [rad]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_of(q: object) -> float:
    """Yaw of a geometry_msgs/Quaternion about +z [rad]."""
    return quaternion_yaw(*(float(getattr(q, k)) for k in ("x", "y", "z", "w")))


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


def controller_input(odom: OdometryFields) -> ControllerInput | None:
    """An odometry sample's fields -> ControllerInput; None if any used one is not finite."""
    values = (odom.x_m, odom.y_m, odom.q_x, odom.q_y, odom.q_z, odom.q_w, odom.v_x_mps,
              odom.v_y_mps, odom.omega_radps)
    if not all(math.isfinite(v) for v in values):
        return None
    return ControllerInput(x_m=odom.x_m, y_m=odom.y_m,
                           yaw_rad=quaternion_yaw(odom.q_x, odom.q_y, odom.q_z, odom.q_w),
                           v_x_mps=odom.v_x_mps, v_y_mps=odom.v_y_mps,
                           omega_radps=odom.omega_radps)


def wheel_torques(t_ns: int, diag: ControllerDiagnostics | None) -> WheelTorques:
    """The command answering the odometry stamped ``t_ns`` (zero torque when ``diag`` is None)."""
    msg = WheelTorques(header=Header(stamp=time_msg(t_ns), frame_id="base_link"))
    (msg.left_nm, msg.right_nm, msg.left_requested_nm, msg.right_requested_nm,
     msg.left_saturated, msg.right_saturated) = _torque_values(diag)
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


def _torque_values(diag: ControllerDiagnostics | None
                   ) -> tuple[float, float, float, float, bool, bool]:
    """(left, right, left requested, right requested [N m], left, right saturated) of
    :func:`wheel_torques` (zero torque when ``diag`` is None)."""
    if diag is None:
        return 0.0, 0.0, 0.0, 0.0, False, False
    tau, req, sat = (np.asarray(a) for a in (diag.tau_nm, diag.tau_requested_nm, diag.saturated))
    return (float(tau[0]), float(tau[1]), float(req[0]), float(req[1]), bool(sat[0]),
            bool(sat[1]))


_TORQUE_FIELDS = [*stamp_fields(), ("left_nm", "d"), ("right_nm", "d"),
                  ("left_requested_nm", "d"), ("right_requested_nm", "d"),
                  ("left_saturated", "?"), ("right_saturated", "?")]
_ERROR_FIELDS = [*stamp_fields(), *((f, "d") for f in (
    "e_x_m", "e_y_m", "e_yaw_rad", "e_v_r_mps", "e_v_c_mps", "e_omega_c_radps", "v_c_mps",
    "omega_c_radps", "icr_x_m")), ("saturated", "?")]


class StepMessages:
    """The controller's per-step /wheel_torques (signed with ``signer`` if given) and
    /controller/tracking_error as serialised bytes from templates made once by
    :func:`wheel_torques`, :func:`sign` and :func:`tracking_error`
    (ductbot_control.ros.cdr_template): the bytes ``serialize_message`` gives for their
    messages (test/ros/test_cdr_template.py), without building Python messages."""

    def __init__(self, signer: CommandSigner | None) -> None:
        self.signer = signer
        template = wheel_torques(0, None)
        fields = list(_TORQUE_FIELDS)
        if signer is not None:  # a tag of TAG_BYTES: every signed command's length
            template.auth_tag = array.array("B", bytes(TAG_BYTES))
            fields += [("auth_counter", "Q"), *((f"auth_tag[{i}]", "B")
                                                for i in range(TAG_BYTES))]
        self._torques = CdrTemplate(template, fields)
        self._errors: dict[str, CdrTemplate] = {}  # by controller name (a string field)

    def wheel_torques(self, t_ns: int, diag: ControllerDiagnostics | None) -> bytes:
        """``sign(wheel_torques(t_ns, diag), signer)`` serialised (the signer counts it)."""
        sec, nanosec = split_stamp(t_ns)
        values = _torque_values(diag)
        if self.signer is None:
            return self._torques.fill(sec, nanosec, *values)
        counter, tag = self.signer.sign(CommandFields(sec, nanosec, "base_link", *values))
        return self._torques.fill(sec, nanosec, *values, counter, *tag)

    def tracking_error(self, t_ns: int, diag: ControllerDiagnostics) -> bytes:
        """:func:`tracking_error` serialised."""
        template = self._errors.get(diag.controller)
        if template is None:
            msg = tracking_error(0, diag)
            template = self._errors[diag.controller] = CdrTemplate(msg, _ERROR_FIELDS)
        v_c, v_c_err = np.asarray(diag.v_c), np.asarray(diag.v_c_error)
        return template.fill(
            *split_stamp(t_ns), float(diag.e_x_m), float(diag.e_y_m), float(diag.e_yaw_rad),
            float(diag.e_v_r_mps), float(v_c_err[0]), float(v_c_err[1]), float(v_c[0]),
            float(v_c[1]), float(diag.icr_x_m), bool(np.any(diag.saturated)))
