"""Driver-like sensors of the platform: wheel-encoder odometry, a z gyro, ultrasonic rangers.

What a real robot's drivers publish, computed from the plant state (ROS-free):

* **Wheel odometry** as a skid-steer motor driver computes it (ros2_controllers'
  ``diff_drive_controller``): each side's encoder count ``n = floor(theta N / 2 pi)``
  (``ticks_per_rev`` N), the side wheel speeds from the count differences over the period,
  the twist with v_y = 0 and a yaw rate over the effective track ``w_eff = w *
  wheel_separation_multiplier``, and the pose integrated from that (exact arc, Runge-Kutta 2
  for a near-zero turn, as ``Odometry::integrateExact``). It cannot see lateral slip and, on
  a skid-steer platform, under-reports turning (multiplier 1.0 as shipped).
* **Gyro** (REP 145: sensor frame, raw rate, no orientation): z rate = true rate + bias +
  white noise; the bias is a random walk.
* **Ultrasonic rangers**: ``UltrasonicSensor`` of ``ductbot_sim.core.duct`` (cone, noise,
  dropouts, REP 117 +-inf) in a layout of ``n_per_side`` sensors per side, each firing at
  ``rate_hz`` (10-40 Hz for ultrasonic sensors), the sensors staggered in time so that no two
  fire in the same control period when possible (cross-talk).

The per-sample math is in small functions on floats (``encoder_count``,
``wheel_odometry_increment``, ``gyro_sample``, ``ranger_due``) that compile under
``numba.njit`` and run as plain Python; the classes only hold state and random generators.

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

from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.duct import Duct, UltrasonicSensor, ranges

__all__ = ["EncoderParams", "Gyro", "GyroParams", "RangerParams", "SensorSample", "SensorSuite",
           "WheelOdometry",
           "encoder_count", "gyro_sample", "period_steps", "ranger_due", "ranger_layout",
           "ranger_phases", "sample_rangers", "wheel_odometry_increment"]

TWO_PI = 2.0 * math.pi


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


def encoder_count(theta_rad: float, ticks_per_rev: float) -> float:
    r"""Encoder count of a wheel at angle ``theta_rad``.

    .. math:: n = \lfloor \theta N / 2\pi \rfloor

    Parameters
    ----------
    theta_rad : float
        Wheel angle [rad] (plant state ``theta_L_rad`` / ``theta_R_rad``).
    ticks_per_rev : float
        Counts per revolution N [-].

    Returns
    -------
    float
        The count n (an integer value) [-].
    """
    return math.floor(theta_rad * ticks_per_rev / TWO_PI)


def wheel_odometry_increment(
    x_m: float, y_m: float, yaw_rad: float, dn_L: float, dn_R: float, dt_s: float,
    ticks_per_rev: float, r_m: float, w_eff_m: float,
) -> tuple[float, float, float, float, float]:
    r"""One odometry update of a differential/skid-steer driver from encoder count deltas.

    .. math::

        \omega_s = \frac{2\pi\,\Delta n_s}{N\,\Delta t},\quad
        v = \frac{r(\omega_L + \omega_R)}{2},\quad
        \omega = \frac{r(\omega_R - \omega_L)}{w_{eff}},\quad v_y = 0

    then the pose by the exact arc of (v dt, omega dt), Runge-Kutta 2 for
    :math:`|\omega \Delta t| < 10^{-6}` (diff_drive_controller ``integrateExact``). The
    kinematics are the no-slip limit of the paper's Eq. (2) with ICR_y = +-w_eff/2.

    Parameters
    ----------
    x_m, y_m, yaw_rad : float
        Odometry pose before the update [m, m, rad] (odom frame).
    dn_L, dn_R : float
        Encoder count increments of the left and right side over the period [-].
    dt_s : float
        Period [s], > 0.
    ticks_per_rev, r_m, w_eff_m : float
        Counts per revolution N, wheel radius r [m], effective track w_eff [m].

    Returns
    -------
    tuple of float
        ``(x_m, y_m, yaw_rad, v_x_mps, omega_radps)`` after the update.

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper), Eq. (2).
    """
    d_L = r_m * TWO_PI * dn_L / ticks_per_rev
    d_R = r_m * TWO_PI * dn_R / ticks_per_rev
    ds = 0.5 * (d_L + d_R)
    dyaw = (d_R - d_L) / w_eff_m
    if abs(dyaw) < 1e-6:
        mid = yaw_rad + 0.5 * dyaw
        x_m += ds * math.cos(mid)
        y_m += ds * math.sin(mid)
    else:
        radius = ds / dyaw
        x_m += radius * (math.sin(yaw_rad + dyaw) - math.sin(yaw_rad))
        y_m -= radius * (math.cos(yaw_rad + dyaw) - math.cos(yaw_rad))
    return x_m, y_m, yaw_rad + dyaw, ds / dt_s, dyaw / dt_s


class WheelOdometry:
    """The driver's dead reckoning: counts -> twist and pose (see module docstring).

    The odom frame starts at ``initial_pose`` (the robot's known start pose in the map), so
    the map -> odom correction is the identity at t = 0.
    """

    def __init__(self, params: EncoderParams, platform: PlatformParams,
                 initial_pose: tuple[float, float, float], theta_L_rad: float = 0.0,
                 theta_R_rad: float = 0.0) -> None:
        self.params, self.r_m = params, platform.r_m
        self.w_eff_m = platform.w_m * params.wheel_separation_multiplier
        self.x_m, self.y_m, self.yaw_rad = (float(v) for v in initial_pose)
        self.v_x_mps = self.omega_radps = 0.0
        self.n_L = encoder_count(theta_L_rad, params.ticks_per_rev)
        self.n_R = encoder_count(theta_R_rad, params.ticks_per_rev)

    def update(self, theta_L_rad: float, theta_R_rad: float, dt_s: float) -> None:
        """Read the encoders at the wheel angles and integrate over ``dt_s`` [s]."""
        n_L = encoder_count(theta_L_rad, self.params.ticks_per_rev)
        n_R = encoder_count(theta_R_rad, self.params.ticks_per_rev)
        self.x_m, self.y_m, self.yaw_rad, self.v_x_mps, self.omega_radps = (
            wheel_odometry_increment(self.x_m, self.y_m, self.yaw_rad, n_L - self.n_L,
                                     n_R - self.n_R, dt_s, self.params.ticks_per_rev,
                                     self.r_m, self.w_eff_m))
        self.n_L, self.n_R = n_L, n_R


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


def gyro_sample(omega_radps: float, bias_radps: float, dt_s: float, noise_std_radps: float,
                bias_walk_radps: float, n_noise: float, n_walk: float) -> tuple[float, float]:
    r"""One gyro sample and the next bias.

    .. math::

        \omega_g = \omega + b_k + \sigma_n n_1,\qquad
        b_{k+1} = b_k + \sigma_b \sqrt{\Delta t}\, n_2,\qquad n_1, n_2 \sim N(0, 1)

    Parameters
    ----------
    omega_radps : float
        True yaw rate omega of the paper's Eq. (2) [rad/s].
    bias_radps : float
        Bias b_k [rad/s].
    dt_s : float
        Sample period [s].
    noise_std_radps, bias_walk_radps : float
        White-noise std sigma_n [rad/s], bias random walk sigma_b [rad/s/sqrt(s)].
    n_noise, n_walk : float
        Standard normal draws n_1, n_2.

    Returns
    -------
    tuple of float
        ``(omega_g_radps, next_bias_radps)``.

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper), Eq. (2).
    """
    return (omega_radps + bias_radps + noise_std_radps * n_noise,
            bias_radps + bias_walk_radps * math.sqrt(dt_s) * n_walk)


class Gyro:
    """Gyro state (the bias) and its generator."""

    def __init__(self, params: GyroParams, rng: np.random.Generator) -> None:
        self.params, self.rng = params, rng
        self.bias_radps = params.bias_radps

    def sample(self, omega_radps: float, dt_s: float) -> float:
        """The z rate read now [rad/s]; advances the bias over ``dt_s``."""
        n_noise, n_walk = self.rng.standard_normal(2)
        p = self.params
        rate, self.bias_radps = gyro_sample(omega_radps, self.bias_radps, dt_s,
                                            p.noise_std_radps, p.bias_walk_radps,
                                            float(n_noise), float(n_walk))
        return rate


# --- ultrasonic rangers -----------------------------------------------------------------------
@dataclass(frozen=True)
class RangerParams:
    """Layout and timing of the side ultrasonic rangers."""

    n_per_side: int = 2  # sensors per side: 1 at the CM station, 2 front and rear
    x_mount_m: float = 0.1  # |x| of the front / rear sensors from the CM [m]
    rate_hz: float = 20.0  # firing rate of each sensor [Hz] (10-40 Hz for ultrasonic)
    noise_std_m: float = 0.003  # range noise std [m]
    dropout_prob: float = 0.0  # probability of no echo (reads +inf) [-]
    max_range_m: float = 2.0  # beyond: +inf (REP 117) [m]

    def __post_init__(self) -> None:
        if self.n_per_side not in (1, 2):
            raise ValueError(f"n_per_side must be 1 or 2, got {self.n_per_side!r}")
        _check(self, positive=("rate_hz", "max_range_m"),
               non_negative=("x_mount_m", "noise_std_m", "dropout_prob"))
        if self.dropout_prob > 1.0:
            raise ValueError(f"dropout_prob must be in [0, 1], got {self.dropout_prob!r}")


def ranger_layout(params: RangerParams, platform: PlatformParams) -> tuple[UltrasonicSensor, ...]:
    """Side sensors on the body sides (y = +-t), pointing +-90 deg.

    ``n_per_side`` 1: ``left``, ``right`` at the CM station (x = 0: lateral offset only;
    the heading to the wall is not observable from them). 2: ``front_left``, ``rear_left``,
    ``front_right``, ``rear_right`` at x = +-``x_mount_m`` (their difference measures it).
    """
    t = platform.t_m
    if params.n_per_side == 1:
        mounts = [("left", 0.0, t), ("right", 0.0, -t)]
    else:
        x = params.x_mount_m
        mounts = [("front_left", x, t), ("rear_left", -x, t),
                  ("front_right", x, -t), ("rear_right", -x, -t)]
    return tuple(UltrasonicSensor(name, x_m, y_m, math.copysign(0.5 * math.pi, y_m),
                                  noise_std_m=params.noise_std_m,
                                  dropout_prob=params.dropout_prob,
                                  max_range_m=params.max_range_m)
                 for name, x_m, y_m in mounts)


def ranger_phases(n_sensors: int, period_steps: int) -> tuple[int, ...]:
    """Firing phase of each sensor in control periods: spread over the firing period."""
    return tuple((i * period_steps) // n_sensors for i in range(n_sensors))


def ranger_due(k: int, period_steps: int, phase_steps: int) -> bool:
    """True when a sensor of firing period ``period_steps`` and phase ``phase_steps`` (control
    periods) reads at control step ``k``."""
    return k % period_steps == phase_steps


def sample_rangers(duct: Duct, pose: tuple[float, float, float],
                   sensors: tuple[UltrasonicSensor, ...], due: tuple[int, ...],
                   rng: np.random.Generator) -> list[tuple[int, float]]:
    """``[(sensor index, reading [m])]`` of the sensors in ``due`` at the CM ``pose``, by the
    duct's ray casting (``duct.ranges``: cone, noise, dropout, REP 117 +-inf), rounded to
    float32 as sensor_msgs/Range carries them (so offline and graph see the same numbers)."""
    if not due:
        return []
    readings = ranges(duct, np.asarray(pose, float), tuple(sensors[i] for i in due), rng)
    return [(i, float(r)) for i, r in zip(due, readings.astype(np.float32), strict=True)]


def period_steps(rate_hz: float, dt_s: float) -> int:
    """Control periods between two readings of a sensor at ``rate_hz`` (at least 1)."""
    return max(1, round(1.0 / (rate_hz * dt_s)))



# --- the suite: what the drivers publish at one control step -------------------------------
@dataclass(frozen=True)
class SensorSample:
    """Driver outputs at one control step."""

    odometry: tuple[float, float, float, float, float]  # x, y, yaw [m, m, rad]; v_x, omega
    gyro_radps: float  # z rate read by the gyro [rad/s]
    ranges: list[tuple[int, float]]  # (ranger index, reading [m]) of the rangers due now


class SensorSuite:
    """Encoders, gyro and rangers sampled once per control period from the plant state.

    ``sample`` is called at steps k = 0, 1, ...: the odometry integrates the encoder counts
    since the previous call, the gyro reads the current yaw rate, and the rangers due at k
    (:func:`ranger_due`, staggered :func:`ranger_phases`) read the duct (none without one).
    """

    def __init__(self, encoder: EncoderParams, gyro: GyroParams, rangers: RangerParams,
                 platform: PlatformParams, duct: Duct | None, dt_s: float,
                 initial_pose: tuple[float, float, float], rng: np.random.Generator) -> None:
        self.dt_s, self.duct, self.rng = dt_s, duct, rng
        self.odometry = WheelOdometry(encoder, platform, initial_pose)
        self.gyro = Gyro(gyro, rng)
        self.sensors = ranger_layout(rangers, platform)
        self.period_steps = period_steps(rangers.rate_hz, dt_s)
        self.phases = ranger_phases(len(self.sensors), self.period_steps)
        self.k = 0

    def sample(self, x_m: float, y_m: float, yaw_rad: float, omega_radps: float,
               theta_L_rad: float, theta_R_rad: float) -> SensorSample:
        """Readings at the current step from the true pose, yaw rate and wheel angles."""
        if self.k > 0:
            self.odometry.update(theta_L_rad, theta_R_rad, self.dt_s)
        o = self.odometry
        gyro = self.gyro.sample(omega_radps, self.dt_s)
        due = tuple(i for i, ph in enumerate(self.phases)
                    if ranger_due(self.k, self.period_steps, ph))
        readings = ([] if self.duct is None else
                    sample_rangers(self.duct, (x_m, y_m, yaw_rad), self.sensors, due, self.rng))
        self.k += 1
        return SensorSample((o.x_m, o.y_m, o.yaw_rad, o.v_x_mps, o.omega_radps), gyro, readings)
