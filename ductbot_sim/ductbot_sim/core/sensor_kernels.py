r"""Driver-like sensors as compiled kernels: wheel-encoder odometry, z gyro, side rangers.

One period of every sensor of one element is :func:`sensor_period`; the simulator node (through
``sensors.SensorSuite``) and the offline closed loop call it, so both see the same samples.
It reads the sensor row (:func:`ductbot_sim.core.sensors.sensor_row`, layout ``SR_*`` and
``RG_*`` per ranger) and updates the sensor state row in place (``SS_*``: the driver's
odometry, the encoder counts, the gyro bias, the step counter, and the readings of this step).
Random numbers are never drawn here: each period takes one pre-drawn noise row (``N_*``:
two gyro normals, one range normal and one dropout uniform per ranger slot) from the element's
own generators (``sensors.SensorNoise``).

* **Wheel odometry** as a skid-steer motor driver computes it (ros2_controllers'
  ``diff_drive_controller``): counts :math:`n = \lfloor \theta N / 2\pi \rfloor`, the twist
  with v_y = 0 and a yaw rate over ``w * wheel_separation_multiplier``, the pose by the exact
  arc (:func:`wheel_odometry_increment`).
* **Gyro** (REP 145): :math:`\omega_g = \omega + b + \sigma_n n_1`, bias random walk
  :math:`b \leftarrow b + \sigma_b\sqrt{\Delta t}\, n_2`.
* **Rangers**: the duct's ray casting (``duct.ray_distance``, the cone's first echo), noise,
  dropout, REP 117 +-inf, each at its own rate with a phase; an injected fault (dead, stuck,
  NaN) over a time window; readings rounded to float32 as sensor_msgs/Range carries them.

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper), Eq. (2); its side ultrasonic sensors.
"""

from __future__ import annotations

import math

import numpy as np

from ductbot_control.core.jit import kernel
from ductbot_sim.core.duct import ray_distance

__all__ = ["FAULTS", "MAX_RANGERS", "MAX_RAYS", "N_NOISE", "N_SENSOR_ROW", "N_SENSOR_STATE",
           "encoder_count", "gyro_sample", "sensor_period", "wheel_odometry_increment"]

TWO_PI = 2.0 * math.pi
MAX_RANGERS = 4  # ranger slots of a row (layouts of 1 or 2 per side)
MAX_RAYS = 9  # rays per cone at most
FAULTS = ("none", "dead", "stuck", "nan")  # injected ranger faults (docs/sensing.md)

# sensor row: the driver models, then MAX_RANGERS ranger blocks of N_RG entries
(SR_DT, SR_TICKS, SR_R, SR_W_EFF, SR_GYRO_NOISE, SR_BIAS_WALK, SR_BIAS0, SR_PERIOD_STEPS,
 SR_N_RANGERS, SR_FAULT, SR_FAULT_RANGER, SR_FAULT_VALUE, SR_FAULT_T0, SR_FAULT_T1) = range(14)
SR_RANGERS = 14
(RG_X, RG_Y, RG_NOISE, RG_MIN, RG_MAX, RG_DROPOUT, RG_PHASE, RG_N_RAYS) = range(8)
RG_ANGLES = 8  # MAX_RAYS ray angles in base_link [rad]
N_RG = RG_ANGLES + MAX_RAYS
N_SENSOR_ROW = SR_RANGERS + MAX_RANGERS * N_RG
# sensor state row
(SS_X, SS_Y, SS_YAW, SS_V, SS_OMEGA, SS_N_L, SS_N_R, SS_BIAS, SS_K, SS_GYRO) = range(10)
SS_READING = 10  # MAX_RANGERS readings of this step [m]
SS_DUE = SS_READING + MAX_RANGERS  # 1.0 where the ranger read at this step
N_SENSOR_STATE = SS_DUE + MAX_RANGERS
# noise row of one period
N_GYRO, N_RANGE, N_DROP = 0, 2, 2 + MAX_RANGERS
N_NOISE = 2 + 2 * MAX_RANGERS


@kernel
def encoder_count(theta_rad, ticks_per_rev):
    r"""Encoder count of a wheel: :math:`n = \lfloor \theta N / 2\pi \rfloor`.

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
    return float(math.floor(theta_rad * ticks_per_rev / TWO_PI))


@kernel
def wheel_odometry_increment(x_m, y_m, yaw_rad, dn_L, dn_R, dt_s, ticks_per_rev, r_m, w_eff_m):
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


@kernel
def gyro_sample(omega_radps, bias_radps, dt_s, noise_std_radps, bias_walk_radps, n_noise,
                n_walk):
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


@kernel
def _ranger_reading(sr, j, walls_m, x_m, y_m, yaw_rad, n_range, u_drop):
    """Ranger j's reading at the CM pose: the cone's first echo + noise, +inf beyond its
    maximum or on a dropout, -inf below its minimum (REP 117)."""
    b = SR_RANGERS + j * N_RG
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ox = x_m + c * sr[b + RG_X] - s * sr[b + RG_Y]
    oy = y_m + s * sr[b + RG_X] + c * sr[b + RG_Y]
    r = math.inf
    for q in range(int(sr[b + RG_N_RAYS])):
        r = min(r, ray_distance(walls_m, ox, oy, yaw_rad + sr[b + RG_ANGLES + q]))
    r = r + sr[b + RG_NOISE] * n_range
    if r > sr[b + RG_MAX]:
        r = math.inf
    elif r < sr[b + RG_MIN]:
        r = -math.inf
    return math.inf if u_drop < sr[b + RG_DROPOUT] else r


@kernel
def sensor_period(sr, ss, walls_m, x_m, y_m, yaw_rad, omega_radps, theta_L_rad, theta_R_rad,
                  noise):
    """Every sensor of one element at its step k = ``ss[SS_K]`` (module docstring).

    Parameters
    ----------
    sr : (N_SENSOR_ROW,) float64
        Sensor row (``sensors.sensor_row``).
    ss : (N_SENSOR_STATE,) float64
        Sensor state row, updated in place: odometry (``SS_X`` ... ``SS_OMEGA``) integrated
        from the counts since step k - 1 (none at k = 0), ``SS_GYRO`` the gyro sample,
        ``SS_READING + j`` / ``SS_DUE + j`` each ranger's reading [m] and whether it fired.
    walls_m : (n, 2, 2) float64
        Duct wall segments in the world frame (n = 0: no duct, the rangers stay silent).
    x_m, y_m, yaw_rad, omega_radps : float
        True CM pose [m, m, rad] and yaw rate [rad/s] at step k.
    theta_L_rad, theta_R_rad : float
        True wheel angles [rad].
    noise : (N_NOISE,) float64
        This period's standard normal (``N_GYRO``, ``N_RANGE``) and uniform (``N_DROP``) draws.
    """
    k = int(ss[SS_K])
    dt = sr[SR_DT]
    n_L = encoder_count(theta_L_rad, sr[SR_TICKS])
    n_R = encoder_count(theta_R_rad, sr[SR_TICKS])
    if k > 0:
        (ss[SS_X], ss[SS_Y], ss[SS_YAW], ss[SS_V], ss[SS_OMEGA]) = wheel_odometry_increment(
            ss[SS_X], ss[SS_Y], ss[SS_YAW], n_L - ss[SS_N_L], n_R - ss[SS_N_R], dt,
            sr[SR_TICKS], sr[SR_R], sr[SR_W_EFF])
    ss[SS_N_L], ss[SS_N_R] = n_L, n_R
    ss[SS_GYRO], ss[SS_BIAS] = gyro_sample(omega_radps, ss[SS_BIAS], dt, sr[SR_GYRO_NOISE],
                                           sr[SR_BIAS_WALK], noise[N_GYRO], noise[N_GYRO + 1])
    t_s = k * dt
    period = int(sr[SR_PERIOD_STEPS])
    fault = sr[SR_FAULT]
    for j in range(MAX_RANGERS):
        b = SR_RANGERS + j * N_RG
        due = (j < int(sr[SR_N_RANGERS]) and walls_m.shape[0] > 0
               and k % period == int(sr[b + RG_PHASE]))
        ss[SS_DUE + j] = 1.0 if due else 0.0
        if not due:
            ss[SS_READING + j] = math.nan
            continue
        r = _ranger_reading(sr, j, walls_m, x_m, y_m, yaw_rad, noise[N_RANGE + j],
                            noise[N_DROP + j])
        if (fault != 0.0 and (sr[SR_FAULT_RANGER] < 0.0 or sr[SR_FAULT_RANGER] == j)
                and sr[SR_FAULT_T0] <= t_s < sr[SR_FAULT_T1]):
            if fault == 1.0:  # dead: never an echo
                r = math.inf
            elif fault == 2.0:  # stuck at a constant
                r = sr[SR_FAULT_VALUE]
            else:
                r = math.nan
        ss[SS_READING + j] = float(np.float32(r))  # as sensor_msgs/Range carries it
    ss[SS_K] = k + 1
