"""Driver-like sensors of the platform: their parameters, the kernel rows, noise and a suite.

What a real robot's drivers publish, computed from the plant state (ROS-free). The per-period
math is in the kernels of :mod:`ductbot_sim.core.sensor_kernels` (wheel-encoder odometry as
ros2_controllers' ``diff_drive_controller`` computes it, a z gyro with bias, bias walk and
noise, the side ultrasonic rangers with their rates, noise, dropouts and injected faults);
this module holds their parameters, builds the kernel's sensor row (:func:`sensor_row`) and
initial state (:func:`initial_sensor_state`), draws the noise (:class:`SensorNoise`, one stream
per element, seeded from the scenario's seed: :func:`driver_noise`) and wraps one element for
the simulator node (:class:`SensorSuite`). The offline closed loop calls the same kernel with
the same rows and the same noise, so a node and an offline run see the same samples.

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper): the platform of Table 1 and its
side ultrasonic sensors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ductbot_control.core import jit
from ductbot_control.core.params import PlatformParams
from ductbot_sim.core import duct as duct_module
from ductbot_sim.core import sensor_kernels as sk
from ductbot_sim.core.duct import Duct, UltrasonicSensor, straight_duct
from ductbot_sim.core.sensor_kernels import (
    encoder_count,
    gyro_sample,
    sensor_period,
    wheel_odometry_increment,
)

__all__ = ["EncoderParams", "GyroParams", "RangerParams", "SensorNoise", "SensorSample",
           "SensorSuite", "OdometryReading", "driver_noise", "encoder_count", "gyro_sample",
           "initial_sensor_state", "period_steps", "ranger_due", "ranger_layout",
           "ranger_phases", "sensor_row", "wall_array", "wheel_odometry_increment"]

Array = NDArray[np.float64]


def _check(obj: object, positive: tuple[str, ...] = (), non_negative: tuple[str, ...] = ()) -> None:
    for name in positive + non_negative:
        value = getattr(obj, name)
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value)):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
        if name in positive and value <= 0.0:
            raise ValueError(f"{name} must be > 0, got {value!r}")
        if name in non_negative and value < 0.0:
            raise ValueError(f"{name} must be >= 0, got {value!r}")


# --- wheel-encoder odometry -------------------------------------------------------------------
@dataclass(frozen=True)
class EncoderParams:
    """Wheel encoders and the driver's odometry (diff_drive_controller conventions)."""

    ticks_per_rev: float = 4096.0  # encoder counts per wheel revolution (after the gearbox)
    wheel_separation_multiplier: float = 1.0  # track multiplier of the driver (1.0 as shipped)
    pose_variance: float = 1e-3  # driver's pose covariance diagonal (x, y, yaw) [m^2, rad^2]
    twist_variance: float = 1e-3  # driver's twist covariance diagonal (v_x, omega)

    def __post_init__(self) -> None:
        _check(self, positive=("ticks_per_rev", "wheel_separation_multiplier",
                               "pose_variance", "twist_variance"))


@dataclass(frozen=True)
class OdometryReading:
    """The driver's odometry of one step (odom frame: starts at the robot's known start pose
    in the map, so map -> odom is the identity at t = 0); v_y = 0."""

    x_m: float
    y_m: float
    yaw_rad: float
    v_x_mps: float
    omega_radps: float
    params: EncoderParams


# --- gyro -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GyroParams:
    """z-axis MEMS gyro after a start-up calibration (REP 145: raw rate, frame imu_link)."""

    bias_radps: float = 0.003  # residual turn-on bias b_0 [rad/s]
    bias_walk_radps: float = 1e-4  # bias random walk per sqrt(s) [rad/s/sqrt(s)]
    noise_std_radps: float = 0.002  # white noise of one sample [rad/s]
    rate_variance: float = 4e-6  # angular_velocity_covariance[8] published [(rad/s)^2]

    def __post_init__(self) -> None:
        _check(self, positive=("rate_variance",),
               non_negative=("bias_walk_radps", "noise_std_radps"))
        if not math.isfinite(self.bias_radps):
            raise ValueError(f"bias_radps must be finite, got {self.bias_radps!r}")



# --- ultrasonic rangers -----------------------------------------------------------------------
@dataclass(frozen=True)
class RangerParams:
    """Layout, timing and injected fault of the side ultrasonic rangers."""

    n_per_side: int = 2  # sensors per side: 1 at the CM station, 2 front and rear
    x_mount_m: float = 0.1  # |x| of the front / rear sensors from the CM [m]
    rate_hz: float = 20.0  # firing rate of each sensor [Hz] (10-40 Hz for ultrasonic)
    noise_std_m: float = 0.003  # range noise std [m]
    dropout_prob: float = 0.0  # probability of no echo (reads +inf) [-]
    max_range_m: float = 2.0  # beyond: +inf (REP 117) [m]
    fault: str = "none"  # injected fault: none, dead (+inf), stuck (fault_value_m), nan
    fault_ranger: str = "all"  # the faulty ranger's name, or all
    fault_value_m: float = 0.25  # reading of a stuck ranger [m]
    fault_start_s: float = 0.0  # fault from this time [s]
    fault_duration_s: float = 0.0  # for this long [s] (0: to the end)
    # an explicit layout (a robot file's, docs/robot.md) replaces n_per_side and x_mount_m
    names: str = ""  # comma-separated ranger names of an explicit layout (empty: n_per_side)
    mounts_xyyaw: tuple[float, ...] = (0.0, 0.0, 0.0)  # x y yaw per name [m, m, rad]
    fov_rad: float = math.radians(15.0)  # cone width of every ranger [rad]
    n_rays: int = 5  # rays sampling each cone
    min_range_m: float = 0.02  # below: -inf (REP 117) [m]

    def __post_init__(self) -> None:
        if self.n_per_side not in (1, 2):
            raise ValueError(f"n_per_side must be 1 or 2, got {self.n_per_side!r}")
        _check(self, positive=("rate_hz", "max_range_m", "fov_rad"),
               non_negative=("x_mount_m", "noise_std_m", "dropout_prob", "fault_value_m",
                             "fault_start_s", "fault_duration_s", "min_range_m"))
        if self.dropout_prob > 1.0:
            raise ValueError(f"dropout_prob must be in [0, 1], got {self.dropout_prob!r}")
        if self.fault not in sk.FAULTS:
            raise ValueError(f"fault must be one of {list(sk.FAULTS)}, got {self.fault!r}")
        if isinstance(self.n_rays, bool) or not isinstance(self.n_rays, int) or \
                not 1 <= self.n_rays <= sk.MAX_RAYS:
            raise ValueError(f"n_rays must be an integer in [1, {sk.MAX_RAYS}], "
                             f"got {self.n_rays!r}")
        mounts = tuple(float(v) for v in self.mounts_xyyaw)
        object.__setattr__(self, "mounts_xyyaw", mounts)  # a ROS parameter arrives as a list
        names = self.layout_names
        if self.names and (not all(names) or len(set(names)) != len(names)
                           or len(mounts) != 3 * len(names) or not 1 <= len(names) <= sk.MAX_RANGERS
                           or not all(map(math.isfinite, mounts))):
            raise ValueError(f"names and mounts_xyyaw need 1 to {sk.MAX_RANGERS} distinct "
                             f"names and finite x y yaw for each, got {self.names!r} and "
                             f"{len(mounts)} numbers")
        if self.fault_ranger not in ("all", *names):
            raise ValueError(f"fault_ranger must be one of {['all', *names]}, "
                             f"got {self.fault_ranger!r}")

    @property
    def layout_names(self) -> tuple[str, ...]:
        """The rangers' names: the explicit layout's, else the n_per_side layout's."""
        if self.names:
            return tuple(n.strip() for n in self.names.split(","))
        return RANGER_NAMES[self.n_per_side]


RANGER_NAMES = {1: ("left", "right"),
                2: ("front_left", "rear_left", "front_right", "rear_right")}


def ranger_layout(params: RangerParams, platform: PlatformParams) -> tuple[UltrasonicSensor, ...]:
    """The rangers: an explicit layout (``names``, ``mounts_xyyaw``) as given, else side
    sensors on the body sides (y = +-t), pointing +-90 deg; every one with the cone, range
    limits and noise of ``params``.

    ``n_per_side`` 1: ``left``, ``right`` at the CM station (x = 0: lateral offset only;
    the heading to the wall is not observable from them). 2: ``front_left``, ``rear_left``,
    ``front_right``, ``rear_right`` at x = +-``x_mount_m`` (their difference measures it).
    """
    t, x = platform.t_m, params.x_mount_m
    if params.names:
        m = params.mounts_xyyaw
        mounts = [(m[i], m[i + 1], m[i + 2]) for i in range(0, len(m), 3)]
    else:
        mounts = [(x_m, y_m, math.copysign(0.5 * math.pi, y_m)) for x_m, y_m in
                  ([(0.0, t), (0.0, -t)] if params.n_per_side == 1
                   else [(x, t), (-x, t), (x, -t), (-x, -t)])]
    return tuple(UltrasonicSensor(name, x_m, y_m, yaw_rad, min_range_m=params.min_range_m,
                                  max_range_m=params.max_range_m, fov_rad=params.fov_rad,
                                  noise_std_m=params.noise_std_m,
                                  dropout_prob=params.dropout_prob, n_rays=params.n_rays)
                 for name, (x_m, y_m, yaw_rad) in zip(params.layout_names, mounts, strict=True))


def ranger_phases(n_sensors: int, period_steps: int) -> tuple[int, ...]:
    """Firing phase of each sensor in control periods: spread over the firing period."""
    return tuple((i * period_steps) // n_sensors for i in range(n_sensors))


def ranger_due(k: int, period_steps: int, phase_steps: int) -> bool:
    """True when a sensor of firing period ``period_steps`` and phase ``phase_steps`` (control
    periods) reads at control step ``k`` (the rule of ``sensor_kernels.sensor_period``)."""
    return k % period_steps == phase_steps


def period_steps(rate_hz: float, dt_s: float) -> int:
    """Control periods between two readings of a sensor at ``rate_hz`` (at least 1)."""
    return max(1, round(1.0 / (rate_hz * dt_s)))


# --- kernel rows and noise --------------------------------------------------------------------
def sensor_row(encoder: EncoderParams, gyro: GyroParams, rangers: RangerParams,
               platform: PlatformParams, dt_s: float) -> Array:
    """The sensor row of :func:`sensor_kernels.sensor_period` (layout ``SR_*``, ``RG_*``)."""
    sensors = ranger_layout(rangers, platform)
    steps = period_steps(rangers.rate_hz, dt_s)
    row = np.zeros(sk.N_SENSOR_ROW)
    names = [s.name for s in sensors]
    t1 = (rangers.fault_start_s + rangers.fault_duration_s if rangers.fault_duration_s > 0.0
          else math.inf)
    row[:sk.SR_RANGERS] = (
        dt_s, encoder.ticks_per_rev, platform.r_m,
        platform.w_m * encoder.wheel_separation_multiplier, gyro.noise_std_radps,
        gyro.bias_walk_radps, gyro.bias_radps, steps, len(sensors),
        sk.FAULTS.index(rangers.fault),
        -1.0 if rangers.fault_ranger == "all" else names.index(rangers.fault_ranger),
        rangers.fault_value_m, rangers.fault_start_s, t1)
    for j, (s, phase) in enumerate(zip(sensors, ranger_phases(len(sensors), steps),
                                       strict=True)):
        if s.n_rays > sk.MAX_RAYS:
            raise ValueError(f"n_rays must be <= {sk.MAX_RAYS}, got {s.n_rays}")
        b = sk.SR_RANGERS + j * sk.N_RG
        row[b:b + sk.RG_ANGLES] = (s.x_m, s.y_m, s.noise_std_m, s.min_range_m, s.max_range_m,
                                   s.dropout_prob, phase, s.n_rays)
        offsets = (np.linspace(-0.5 * s.fov_rad, 0.5 * s.fov_rad, s.n_rays) if s.n_rays > 1
                   else np.zeros(1))  # the cone's rays, as duct.ranges samples them
        row[b + sk.RG_ANGLES:b + sk.RG_ANGLES + s.n_rays] = s.yaw_rad + offsets
    return row


def initial_sensor_state(row: Array, initial_pose: tuple[float, float, float]) -> Array:
    """Sensor state before step 0: odometry at ``initial_pose`` (the odom frame's origin in
    the map), at rest, counts of wheels at angle 0, the gyro's turn-on bias."""
    ss = np.zeros(sk.N_SENSOR_STATE)
    ss[sk.SS_X], ss[sk.SS_Y], ss[sk.SS_YAW] = initial_pose
    ss[sk.SS_BIAS] = row[sk.SR_BIAS0]
    ss[sk.SS_READING:sk.SS_READING + sk.MAX_RANGERS] = math.nan
    return ss


def wall_array(duct: Duct | None) -> Array:
    """The duct's wall segments (n, 2, 2) for the kernel; (0, 2, 2) without a duct."""
    return np.zeros((0, 2, 2)) if duct is None else np.ascontiguousarray(duct.walls_m)


class SensorNoise:
    """The sensors' random draws of one element: rows of ``sensor_kernels.N_NOISE`` per period
    (gyro and range normals from one generator, dropout uniforms from another), drawn in
    chunks; chunks of any size concatenate to the same stream, so a node drawing as it runs
    and an offline run drawing the whole block get the same numbers."""

    def __init__(self, seed: np.random.SeedSequence) -> None:
        normal_seq, uniform_seq = seed.spawn(2)
        self.normal = np.random.default_rng(normal_seq)
        self.uniform = np.random.default_rng(uniform_seq)

    def draw(self, n: int) -> Array:
        """(n, N_NOISE) rows for the next n periods."""
        out = np.empty((n, sk.N_NOISE))
        out[:, :sk.N_DROP] = self.normal.standard_normal((n, sk.N_DROP))
        out[:, sk.N_DROP:] = self.uniform.random((n, sk.N_NOISE - sk.N_DROP))
        return out


def driver_noise(seed: int) -> SensorNoise:
    """The sensor noise of a run with ``seed``: the third child of ``SeedSequence(seed)`` (the
    first two are the brush's r_n and the legacy left/right rangers, ``Scenario.rngs``)."""
    return SensorNoise(np.random.SeedSequence(seed).spawn(3)[2])


# --- one element, period by period (the simulator node) ---------------------------------------
@dataclass(frozen=True)
class SensorSample:
    """Driver outputs at one control step."""

    odometry: OdometryReading
    gyro_radps: float  # z rate read by the gyro [rad/s]
    ranges: list[tuple[int, float]]  # (ranger index, reading [m]) of the rangers due now


class SensorSuite:
    """Encoders, gyro and rangers of one robot, sampled once per control period from the plant
    state by :func:`sensor_kernels.sensor_period` (steps k = 0, 1, ...)."""

    CHUNK = 1000  # noise rows drawn at a time

    def __init__(self, encoder: EncoderParams, gyro: GyroParams, rangers: RangerParams,
                 platform: PlatformParams, duct: Duct | None, dt_s: float,
                 initial_pose: tuple[float, float, float], noise: SensorNoise) -> None:
        self.encoder = encoder
        self.row = sensor_row(encoder, gyro, rangers, platform, dt_s)
        self.state = initial_sensor_state(self.row, initial_pose)
        self.walls = wall_array(duct)
        self.sensors = ranger_layout(rangers, platform)
        self.noise = noise
        self._rows = np.empty((0, sk.N_NOISE))
        self._next = 0
        # the kernel loaded (or compiled) now, not during a lockstep graph's first step
        jit.warm_up("sensor")

    def sample(self, x_m: float, y_m: float, yaw_rad: float, omega_radps: float,
               theta_L_rad: float, theta_R_rad: float) -> SensorSample:
        """Readings at the current step from the true pose, yaw rate and wheel angles."""
        if self._next == len(self._rows):
            self._rows, self._next = self.noise.draw(self.CHUNK), 0
        ss = self.state
        sensor_period(self.row, ss, self.walls, x_m, y_m, yaw_rad, omega_radps, theta_L_rad,
                      theta_R_rad, self._rows[self._next])
        self._next += 1
        readings = [(j, float(ss[sk.SS_READING + j])) for j in range(len(self.sensors))
                    if ss[sk.SS_DUE + j] != 0.0]
        return SensorSample(self.odometry, float(ss[sk.SS_GYRO]), readings)

    @property
    def odometry(self) -> OdometryReading:
        """The driver's odometry of the last step."""
        ss = self.state
        return OdometryReading(float(ss[sk.SS_X]), float(ss[sk.SS_Y]), float(ss[sk.SS_YAW]),
                               float(ss[sk.SS_V]), float(ss[sk.SS_OMEGA]), self.encoder)


def _warm_up() -> None:
    """:func:`sensor_kernels.sensor_period` with the node's argument types, in a tiny duct."""
    suite = SensorSuite(EncoderParams(), GyroParams(), RangerParams(), PlatformParams(),
                        straight_duct(0.8, 1.0), 0.01, (0.0, 0.0, 0.0),
                        SensorNoise(np.random.SeedSequence(0)))
    suite.sample(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


jit.register_warm_up("sensor", [sk.__file__, duct_module.__file__, jit.__file__], _warm_up, 5.0)
