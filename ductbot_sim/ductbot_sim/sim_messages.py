"""Plant state and truth -> ROS messages (REP 103 / REP 105 frames, SI units)."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, Range
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ductbot_control.ros.cdr_template import CdrTemplate, split_stamp, stamp_fields
from ductbot_msgs.msg import BrushState, PlantTruth
from ductbot_sim.core.brush import BrushParams
from ductbot_sim.core.duct import Duct, UltrasonicSensor
from ductbot_sim.core.plant import PlantOutputs, PlantState
from ductbot_sim.core.sensors import GyroParams, OdometryReading

ODOM_FRAME = "odom"
MAP_FRAME = "map"
IMU_FRAME = "imu_link"
BASE_FRAME = "base_link"
WHEEL_JOINTS = ("wheel_front_left_joint", "wheel_front_right_joint",
                "wheel_rear_right_joint", "wheel_rear_left_joint")


def stamp(stamp_ns: int) -> Time:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str) -> Header:
    return Header(stamp=stamp(stamp_ns), frame_id=frame_id)


def yaw_quaternion(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw_rad), w=math.cos(0.5 * yaw_rad))


# The odometry is the true state; it still declares a covariance (a small variance on the
# diagonal), as the driver contract asks: all zeros reads as "unknown" to a consumer.
ODOM_COVARIANCE = tuple(1e-9 if i % 7 == 0 else 0.0 for i in range(36))


def odometry(state: PlantState, stamp_ns: int) -> Odometry:
    """Ideal odometry: true CM pose in odom, twist in base_link (v_x, v_y, omega)."""
    msg = Odometry(header=header(stamp_ns, ODOM_FRAME), child_frame_id=BASE_FRAME)
    msg.pose.covariance = msg.twist.covariance = ODOM_COVARIANCE
    msg.pose.pose = Pose(position=Point(x=float(state.x_m), y=float(state.y_m), z=0.0),
                         orientation=yaw_quaternion(float(state.yaw_rad)))
    msg.twist.twist.linear = Vector3(x=float(state.v_x_mps), y=float(state.v_y_mps), z=0.0)
    msg.twist.twist.angular = Vector3(x=0.0, y=0.0, z=float(state.omega_radps))
    return msg


def wheel_odometry(odo: OdometryReading, stamp_ns: int) -> Odometry:
    """The motor driver's odometry (dead-reckoned from the encoders, v_y = 0) in odom, with
    its constant diagonal covariances (diff_drive_controller's pose/twist_covariance_diagonal:
    x, y, yaw and v_x, omega; the rest 1e6: not measured)."""
    msg = Odometry(header=header(stamp_ns, ODOM_FRAME), child_frame_id=BASE_FRAME)
    msg.pose.pose = Pose(position=Point(x=odo.x_m, y=odo.y_m, z=0.0),
                         orientation=yaw_quaternion(odo.yaw_rad))
    msg.twist.twist.linear = Vector3(x=odo.v_x_mps, y=0.0, z=0.0)
    msg.twist.twist.angular = Vector3(x=0.0, y=0.0, z=odo.omega_radps)
    msg.pose.covariance, msg.twist.covariance = _wheel_covariances(odo.params.pose_variance,
                                                                   odo.params.twist_variance)
    return msg


@functools.lru_cache(maxsize=8)
def _wheel_covariances(pose_var: float, twist_var: float
                       ) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The constant pose and twist covariances of the wheel odometry (built once, not per
    message)."""
    return (tuple(np.diag([pose_var, pose_var, 1e6, 1e6, 1e6, pose_var]).ravel().tolist()),
            tuple(np.diag([twist_var, 1e6, 1e6, 1e6, 1e6, twist_var]).ravel().tolist()))


def imu(rate_radps: float, params: GyroParams, stamp_ns: int) -> Imu:
    """A gyro-only sensor_msgs/Imu (REP 145): orientation unknown (covariance[0] = -1),
    no accelerometer (covariance[0] = -1), angular velocity z with its variance."""
    msg = Imu(header=header(stamp_ns, IMU_FRAME))
    msg.orientation_covariance[0] = -1.0
    msg.linear_acceleration_covariance[0] = -1.0
    msg.angular_velocity = Vector3(x=0.0, y=0.0, z=float(rate_radps))
    msg.angular_velocity_covariance = [1e6, 0.0, 0.0, 0.0, 1e6, 0.0, 0.0, 0.0,
                                       params.rate_variance]
    return msg


def truth_odometry(state: PlantState, stamp_ns: int) -> Odometry:
    """The true CM pose in map (= the simulator's world) and body twist: /sim/truth/odom."""
    msg = odometry(state, stamp_ns)
    msg.header.frame_id = MAP_FRAME
    return msg


def joint_states(state: PlantState, stamp_ns: int) -> JointState:
    """Four wheels; front and rear of a side share the belt, so their angle and speed."""
    left = (float(state.theta_L_rad), float(state.omega_L_radps))
    right = (float(state.theta_R_rad), float(state.omega_R_radps))
    sides = (left, right, right, left)
    return JointState(header=header(stamp_ns, BASE_FRAME), name=list(WHEEL_JOINTS),
                      position=[s[0] for s in sides], velocity=[s[1] for s in sides], effort=[])


def range_message(sensor: UltrasonicSensor, reading_m: float, stamp_ns: int) -> Range:
    """sensor_msgs/Range; +inf beyond max range or dropped, -inf below min range (REP 117)."""
    return Range(header=header(stamp_ns, f"ultrasonic_{sensor.name}_link"),
                 radiation_type=Range.ULTRASOUND, field_of_view=float(sensor.fov_rad),
                 min_range=float(sensor.min_range_m), max_range=float(sensor.max_range_m),
                 range=float(reading_m))


def brush_state(truth: PlantOutputs, brush: BrushParams, static_loads_n: np.ndarray,
                stamp_ns: int) -> BrushState:
    b = truth.brush
    return BrushState(
        header=header(stamp_ns, BASE_FRAME), arm_angle_rad=float(b.theta_rad),
        arm_rate_radps=float(b.theta_dot_radps), normal_force_n=float(b.F_s_n),
        nominal_force_n=float(b.F_p_n), arm_period_s=float(brush.arm_period_s),
        wheel_vertical_load_change_n=np.asarray(b.F_z_n, float) - static_loads_n,
        wheel_lateral_load_n=np.asarray(b.F_y_n, float),
        # BrushLoads.f_y_n pushes toward -y; the message reports it along body +y.
        lateral_push_n=-float(b.f_y_n), cm_lateral_offset_m=float(b.W_L_m))


def plant_truth(state: PlantState, truth: PlantOutputs, applied_nm: Sequence[float],
                wall_contact: bool, stamp_ns: int) -> PlantTruth:
    """Truth at ``stamp_ns``; ``applied_nm`` is the torque held over the period ending here."""
    return PlantTruth(
        header=header(stamp_ns, BASE_FRAME), v_x_mps=float(state.v_x_mps),
        v_y_mps=float(state.v_y_mps), omega_radps=float(state.omega_radps),
        slip_ratio=np.asarray(truth.slip_ratio, float), icr_x_m=float(truth.icr_x_m),
        icr_y_m=float(truth.icr_y_m), left_applied_nm=float(applied_nm[0]),
        right_applied_nm=float(applied_nm[1]), wall_contact=bool(wall_contact))


def duct_markers(duct: Duct, stamp_ns: int) -> MarkerArray:
    """The duct walls as one LINE_LIST marker in odom (for Foxglove / RViz)."""
    marker = Marker(header=header(stamp_ns, ODOM_FRAME), ns="duct", id=0,
                    type=Marker.LINE_LIST, action=Marker.ADD)
    marker.pose.orientation.w = 1.0
    marker.scale.x = 0.01
    marker.color = ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0)
    marker.points = [Point(x=float(p[0]), y=float(p[1]), z=0.0)
                     for segment in duct.walls_m for p in segment]
    return MarkerArray(markers=[marker])


# --- serialised per-step messages -------------------------------------------------------------
_ODOM_FIELDS = [*stamp_fields(), ("pose.pose.position.x", "d"), ("pose.pose.position.y", "d"),
                ("pose.pose.orientation.z", "d"), ("pose.pose.orientation.w", "d"),
                ("twist.twist.linear.x", "d"), ("twist.twist.linear.y", "d"),
                ("twist.twist.angular.z", "d")]
_WHEELS = range(len(WHEEL_JOINTS))


def _zero_state() -> PlantState:
    return PlantState(**{f.name: 0.0 for f in dataclasses.fields(PlantState)})


class StepMessages:
    """The simulator's per-step messages as serialised bytes, from templates made once by the
    builders above (ductbot_control.ros.cdr_template): the bytes ``serialize_message`` gives
    for the builders' messages (test/ros/test_cdr_template.py), without building a Python
    message per step. Publishers take them as they are (``publish(bytes)``).

    Parameters
    ----------
    brush
        The brush parameters (``arm_period_s`` is constant in /brush/state).
    static_loads_n
        Each wheel's static vertical load [N] (subtracted in /brush/state).
    sensors
        The rangers, in the order of the readings' indices.
    gyro
        The gyro (``outputs: driver``; None without one).
    """

    def __init__(self, brush: BrushParams, static_loads_n: np.ndarray,
                 sensors: Sequence[UltrasonicSensor], gyro: GyroParams | None) -> None:
        zero = _zero_state()
        self.static_loads_n = np.asarray(static_loads_n, float)
        self._odom = CdrTemplate(odometry(zero, 0), _ODOM_FIELDS)
        self._truth_odom = CdrTemplate(truth_odometry(zero, 0), _ODOM_FIELDS)
        self._wheel_odom: dict[tuple[float, float], CdrTemplate] = {}
        self._clock = CdrTemplate(Clock(), [("clock.sec", "i"), ("clock.nanosec", "I")])
        self._joints = CdrTemplate(joint_states(zero, 0), [
            *stamp_fields(), *((f"position[{i}]", "d") for i in _WHEELS),
            *((f"velocity[{i}]", "d") for i in _WHEELS)])
        self._brush = CdrTemplate(BrushState(header=header(0, BASE_FRAME),
                                             arm_period_s=float(brush.arm_period_s)), [
            *stamp_fields(), ("arm_angle_rad", "d"), ("arm_rate_radps", "d"),
            ("normal_force_n", "d"), ("nominal_force_n", "d"),
            *((f"wheel_vertical_load_change_n[{i}]", "d") for i in _WHEELS),
            *((f"wheel_lateral_load_n[{i}]", "d") for i in _WHEELS),
            ("lateral_push_n", "d"), ("cm_lateral_offset_m", "d")])
        self._truth = CdrTemplate(PlantTruth(header=header(0, BASE_FRAME)), [
            *stamp_fields(), ("v_x_mps", "d"), ("v_y_mps", "d"), ("omega_radps", "d"),
            *((f"slip_ratio[{i}]", "d") for i in _WHEELS), ("icr_x_m", "d"), ("icr_y_m", "d"),
            ("left_applied_nm", "d"), ("right_applied_nm", "d"), ("wall_contact", "?")])
        self._ranges = [CdrTemplate(range_message(s, 0.0, 0), [*stamp_fields(), ("range", "f")])
                        for s in sensors]
        self._imu = (CdrTemplate(imu(0.0, gyro, 0), [*stamp_fields(),
                                                      ("angular_velocity.z", "d")])
                     if gyro is not None else None)

    def odometry(self, state: PlantState, stamp_ns: int, truth: bool = False) -> bytes:
        """:func:`odometry` (``truth``: :func:`truth_odometry`)."""
        yaw = float(state.yaw_rad)
        return (self._truth_odom if truth else self._odom).fill(
            *split_stamp(stamp_ns), float(state.x_m), float(state.y_m), math.sin(0.5 * yaw),
            math.cos(0.5 * yaw), float(state.v_x_mps), float(state.v_y_mps),
            float(state.omega_radps))

    def wheel_odometry(self, odo: OdometryReading, stamp_ns: int) -> bytes:
        """:func:`wheel_odometry`."""
        key = (odo.params.pose_variance, odo.params.twist_variance)
        template = self._wheel_odom.get(key)
        if template is None:
            template = self._wheel_odom[key] = CdrTemplate(wheel_odometry(
                dataclasses.replace(odo, x_m=0.0, y_m=0.0, yaw_rad=0.0, v_x_mps=0.0,
                                    omega_radps=0.0), 0), _ODOM_FIELDS)
        return template.fill(*split_stamp(stamp_ns), odo.x_m, odo.y_m,
                             math.sin(0.5 * odo.yaw_rad), math.cos(0.5 * odo.yaw_rad),
                             odo.v_x_mps, 0.0, odo.omega_radps)

    def clock(self, stamp_ns: int) -> bytes:
        return self._clock.fill(*split_stamp(stamp_ns))

    def imu(self, rate_radps: float, stamp_ns: int) -> bytes:
        """:func:`imu` with the gyro given at construction."""
        assert self._imu is not None, "StepMessages built without a gyro"
        return self._imu.fill(*split_stamp(stamp_ns), float(rate_radps))

    def joint_states(self, state: PlantState, stamp_ns: int) -> bytes:
        """:func:`joint_states`."""
        left, right = float(state.theta_L_rad), float(state.theta_R_rad)
        w_left, w_right = float(state.omega_L_radps), float(state.omega_R_radps)
        return self._joints.fill(*split_stamp(stamp_ns), left, right, right, left,
                                 w_left, w_right, w_right, w_left)

    def range_message(self, index: int, reading_m: float, stamp_ns: int) -> bytes:
        """:func:`range_message` of ranger ``index``."""
        return self._ranges[index].fill(*split_stamp(stamp_ns), float(reading_m))

    def brush_state(self, truth: PlantOutputs, stamp_ns: int) -> bytes:
        """:func:`brush_state` with the brush and static loads given at construction."""
        b = truth.brush
        return self._brush.fill(
            *split_stamp(stamp_ns), float(b.theta_rad), float(b.theta_dot_radps),
            float(b.F_s_n), float(b.F_p_n),
            *(np.asarray(b.F_z_n, float) - self.static_loads_n).tolist(),
            *np.asarray(b.F_y_n, float).tolist(), -float(b.f_y_n), float(b.W_L_m))

    def plant_truth(self, state: PlantState, truth: PlantOutputs, applied_nm: Sequence[float],
                    wall_contact: bool, stamp_ns: int) -> bytes:
        """:func:`plant_truth`."""
        return self._truth.fill(
            *split_stamp(stamp_ns), float(state.v_x_mps), float(state.v_y_mps),
            float(state.omega_radps), *np.asarray(truth.slip_ratio, float).tolist(),
            float(truth.icr_x_m), float(truth.icr_y_m), float(applied_nm[0]),
            float(applied_nm[1]), bool(wall_contact))
