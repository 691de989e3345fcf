"""Disturbance rejection for the outer (kinematic) and inner (velocity) loops, beyond the paper.

Pure functions of scalars or equal-shape arrays, arithmetic only (no Python objects, no
allocation beyond the results), compiled as kernels (``jit.kernel``; plain Python under
``NUMBA_DISABLE_JIT=1``). Each step function takes the state of the previous control period
and returns the new one. :func:`disturbance_command`, :func:`disturbance_acceleration` and
:func:`resistance_update` apply them to the extension's slices of the controller's kernel row
(``D_*`` entries, :func:`disturbance_row`) and state row (``DS_*``), which
``control_law.control_period`` calls when the extension is on.

Three mechanisms (derivation, gains and stability argument: docs/control.md, "Disturbance
rejection"):

* **Integral action** on the outer-loop errors e_x, e_y (Eq. 16) added to the object velocity
  v_c (Eq. 16 or 18'):

  .. math::

      z_x = \\int e_x \\, dt, \\quad z_y = \\int e_y \\, dt, \\qquad
      \\Delta v_{xc} = k_{i,x} z_x, \\quad \\Delta\\omega_c = k_{i,y} v_r z_y

  with conditional integration (anti-wind-up tied to the torque saturation: an increment that
  would push the motors further into the limit where both are saturated is dropped, the
  direction test of ``pd_backstepping.saturation_blocks``) and integral separation (integrate
  only while |e| <= ``band_m``: the start-up transient does not charge the integrator; the
  integrator starts at z = 0, so engaging it is bumpless in v_c).

* **Creep observer**: the body-frame lateral error obeys exactly (Eq. 16 with lateral slip)

  .. math::

      \\dot e_y = -\\omega e_x + v_r \\sin e_\\phi - v_y ,

  where everything but the lateral velocity v_y is measured from the pose and the yaw rate.
  A second-order observer estimates v_y (the creep the brush's lateral push causes) from e_y
  alone, so a robot without a lateral-velocity sensor can use it:

  .. math::

      \\dot{\\hat e}_y = -\\omega e_x + v_r \\sin e_\\phi - \\hat v_y + l_1 (e_y - \\hat e_y),
      \\qquad \\dot{\\hat v}_y = -l_2 (e_y - \\hat e_y),

  estimation-error poles s^2 + l_1 s + l_2 = 0. The compensation
  :math:`\\Delta\\omega_c = -k_3 \\hat v_y` makes the heading term of Eq. (16) act on
  :math:`v_r \\sin e_\\phi - \\hat v_y`, so the crab angle that a constant creep needs no longer
  costs the offset e_y = -(k_3/k_2) v_y / v_r.

* **Resistance observer**: the velocity loop obeys :math:`\\dot v = a_{nom} + a_d` where
  :math:`a_{nom} = \\bar M^{-1}(\\bar B \\tau - \\bar C v - \\bar R(v))` (Eq. 7's nominal model
  with the torque actually applied) and :math:`a_d` lumps what the nominal model does not know
  (the brush's extra rolling resistance, the lateral-friction moment, a wrong mass). Per channel

  .. math::

      \\dot{\\hat v} = a_{nom} + \\hat a_d + l_1 (v - \\hat v), \\qquad
      \\dot{\\hat a}_d = l_2 (v - \\hat v),

  and Eq. (17) becomes :math:`u = \\dot v_c + k_4 (v_c - v) - \\hat a_d`; the estimated
  resistance force and moment are :math:`-\\bar M \\hat a_d`.

Two more, off unless set: the **start-up error limit** (:func:`limited_error`) and the
**sliding crab** (:func:`crab_command`: beyond the lateral friction capacity, the heading turned
into the measured mean slide; docs/control.md "Sliding crab").

Observer gains from a bandwidth ω_o and damping ζ: l_1 = 2 ζ ω_o, l_2 = ω_o² (forward-Euler
discretisation, stable for ω_o dt << 1; :func:`observer_gains` checks ω_o dt <= 0.5).

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper): Eqs. (7), (16)-(18). The paper has
no integral or observer term; everything here is our extension.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ductbot_control.core.jit import kernel
from ductbot_control.core.pd_backstepping import saturation_block

__all__ = [
    "N_DIST_ROW",
    "N_DIST_STATE",
    "DisturbanceConfig",
    "disturbance_acceleration",
    "disturbance_command",
    "disturbance_row",
    "resistance_update",
    "acceleration_observer_step",
    "crab_command",
    "limited_error",
    "creep_compensation",
    "creep_observer_step",
    "integral_command",
    "integral_command_rate",
    "integrator_step",
    "observer_gains",
]

# ``Any``: a float or an ndarray of floats/bools of one common shape (numba: scalars)
Value = Any


def observer_gains(bandwidth_radps: float, damping: float, dt_s: float) -> tuple[float, float]:
    """(l_1, l_2) = (2 ζ ω_o, ω_o²) of a second-order observer.

    Parameters
    ----------
    bandwidth_radps : float
        ω_o [rad/s], > 0.
    damping : float
        ζ [-], > 0.
    dt_s : float
        Control period [s]; ω_o dt must be <= 0.5 for the forward-Euler step to be accurate.

    Returns
    -------
    l1_radps, l2_radps2 : float
        [1/s], [1/s²].
    """
    for name, value in (("bandwidth_radps", bandwidth_radps), ("damping", damping),
                        ("dt_s", dt_s)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    if bandwidth_radps * dt_s > 0.5:
        raise ValueError(f"observer bandwidth {bandwidth_radps} rad/s too high for dt = {dt_s} s"
                         " (need bandwidth * dt <= 0.5)")
    return 2.0 * damping * bandwidth_radps, bandwidth_radps * bandwidth_radps


@kernel
def integrator_step(
    z: Value, e: Value, dt_s: float, block_up: Value, block_down: Value, band_m: float
) -> tuple[Value, Value]:
    """One step of a conditionally integrated error.

    .. math::

        g = [|e| \\le b] \\cdot (1 - [\\text{up} \\wedge e > 0 \\,\\vee\\,
        \\text{down} \\wedge e < 0]), \\qquad z_k = z_{k-1} + g \\, e \\, dt

    Parameters
    ----------
    z : float or ndarray
        Integral of the error up to the previous period [m s].
    e : float or ndarray
        Error now (e_x or e_y of Eq. 16) [m].
    dt_s : float
        Control period [s].
    block_up, block_down : bool or ndarray of bool
        A positive / negative increment would push both motors further into the saturation
        they are at (``saturation_blocks`` of the previous period, this channel).
    band_m : float
        Integral separation: integrate only while |e| <= band_m [m] (``inf``: always).

    Returns
    -------
    z : float or ndarray
        New integral [m s].
    gate : float or ndarray
        1.0 where it integrated, 0.0 where it held (feeds :func:`integral_command_rate`).
    """
    blocked = (block_up & (e > 0.0)) | (block_down & (e < 0.0))
    gate = (np.abs(e) <= band_m) * (1.0 - blocked)
    return z + gate * e * dt_s, gate


@kernel
def integral_command(
    z_x: Value, z_y: Value, v_r_mps: Value, ki_x: float, ki_y: float
) -> tuple[Value, Value]:
    """Integral terms added to v_c = [v_xc, ω_c]:

    .. math:: \\Delta v_{xc} = k_{i,x} z_x, \\qquad \\Delta\\omega_c = k_{i,y} v_r z_y

    Parameters
    ----------
    z_x, z_y : float or ndarray
        Integrals of e_x, e_y [m s].
    v_r_mps : float or ndarray
        Reference speed [m/s] (ω_c's e_y terms scale with v_r, as k_2 in Eq. 16).
    ki_x, ki_y : float
        [1/s²], [1/(m² s)].

    Returns
    -------
    dv_xc_mps, domega_c_radps : float or ndarray
    """
    return ki_x * z_x, ki_y * v_r_mps * z_y


@kernel
def integral_command_rate(
    e_x: Value, e_y: Value, z_y: Value, gate_x: Value, gate_y: Value,
    v_r_mps: Value, v_r_dot_mps2: Value, ki_x: float, ki_y: float,
) -> tuple[Value, Value]:
    """Time derivative of :func:`integral_command` for Eq. (17)'s v̇_c feed-through:

    .. math:: k_{i,x} g_x e_x, \\qquad k_{i,y} (\\dot v_r z_y + v_r g_y e_y)

    Returns
    -------
    dv_xc_dot_mps2, domega_c_dot_radps2 : float or ndarray
    """
    return ki_x * gate_x * e_x, ki_y * (v_r_dot_mps2 * z_y + v_r_mps * gate_y * e_y)


@kernel
def creep_observer_step(
    e_y_hat: Value, v_y_hat: Value, e_x: Value, e_y: Value, e_yaw: Value, omega_radps: Value,
    v_r_mps: Value, dt_s: float, l1: float, l2: float,
) -> tuple[Value, Value, Value]:
    """One forward-Euler step of the creep observer (module docstring).

    Parameters
    ----------
    e_y_hat, v_y_hat : float or ndarray
        Previous estimates of e_y [m] and of the lateral velocity v_y [m/s].
    e_x, e_y, e_yaw : float or ndarray
        Tracking error now, Eq. (16) [m, m, rad].
    omega_radps, v_r_mps : float or ndarray
        Measured yaw rate and reference speed.
    dt_s, l1, l2 : float
        Period [s] and observer gains (:func:`observer_gains`).

    Returns
    -------
    e_y_hat, v_y_hat : float or ndarray
        New estimates.
    v_y_hat_dot : float or ndarray
        dv̂_y/dt [m/s²] used by this step (for the v̇_c feed-through).
    """
    innovation = e_y - e_y_hat
    e_y_hat_dot = -omega_radps * e_x + v_r_mps * np.sin(e_yaw) - v_y_hat + l1 * innovation
    v_y_hat_dot = -l2 * innovation
    return e_y_hat + dt_s * e_y_hat_dot, v_y_hat + dt_s * v_y_hat_dot, v_y_hat_dot


@kernel
def creep_compensation(v_y_hat: Value, k3_per_m: float) -> Value:
    """Δω_c = -k_3 v̂_y [rad/s]: the heading term of Eq. (16) acts on v_r sin e_φ - v̂_y.

    Parameters
    ----------
    v_y_hat : float or ndarray
        Estimated lateral velocity [m/s].
    k3_per_m : float
        The heading gain of the law in use (k3 of Eq. 16, kp_φ of Eq. 18') [1/m].
    """
    return -k3_per_m * v_y_hat


@kernel
def acceleration_observer_step(
    v_hat: Value, a_hat: Value, v: Value, a_nominal: Value, dt_s: float, l1: float, l2: float
) -> tuple[Value, Value]:
    """One forward-Euler step of the resistance (acceleration-disturbance) observer, per
    velocity channel (v_x [m/s] or ω [rad/s]; module docstring).

    Parameters
    ----------
    v_hat, a_hat : float or ndarray
        Previous estimates of the velocity and of the unknown acceleration a_d.
    v : float or ndarray
        Measured velocity now.
    a_nominal : float or ndarray
        Acceleration the nominal model predicts for the torque applied from now to the next
        sample, M̄⁻¹(B̄τ - C̄v - R̄(v)) of Eq. (7) [m/s² or rad/s²].
    dt_s, l1, l2 : float
        Period [s] and observer gains (:func:`observer_gains`).

    Returns
    -------
    v_hat, a_hat : float or ndarray
        Estimates for the next sample (call after the torque of this period is known).
    """
    innovation = v - v_hat
    return (v_hat + dt_s * (a_nominal + a_hat + l1 * innovation),
            a_hat + dt_s * l2 * innovation)


# extension row (after the controller's own entries): flags as 0.0 / 1.0
(D_INTEGRAL, D_KI_X, D_KI_Y, D_BAND, D_CREEP, D_CREEP_BW, D_RESIST, D_RESIST_BW,
 D_DAMPING, D_ERROR_LIMIT, D_ERROR_LIMIT_S, D_ERROR_LIMIT_RATE, D_CRAB, D_CRAB_ENGAGE,
 D_CRAB_TAU, D_CRAB_AFTER, D_CRAB_KP, D_CRAB_KI, D_CRAB_KH, D_CRAB_RATE,
 D_CRAB_MAX) = range(21)
N_DIST_ROW = 21
# extension state (after the controller's own state entries)
(DS_Z_X, DS_Z_Y, DS_EY_HAT, DS_VY_HAT, DS_VHAT_X, DS_VHAT_W, DS_AHAT_X, DS_AHAT_W,
 DS_STARTED, DS_LIMIT_T, DS_LIMIT_ON, DS_CRAB_VY, DS_CRAB_ON, DS_CRAB_Z) = range(14)
N_DIST_STATE = 14
_CONFIG_POSITIVE = ("creep_bandwidth_radps", "resistance_bandwidth_radps", "observer_damping",
                    "integral_band_m", "error_limit_m", "error_limit_s",
                    "error_limit_rate_mps", "crab_engage_mps", "crab_time_constant_s",
                    "crab_after_s", "crab_heading_gain_1ps", "crab_rate_limit_radps",
                    "crab_max_rad")


@dataclass(frozen=True)
class DisturbanceConfig:
    """Which mechanisms run and their gains (``disturbance`` section of controller.yaml).

    All off (the default) leaves the paper's laws exactly as they are."""

    integral: bool = False
    ki_x: float = 0.0  # [1/s²] on ∫e_x, into v_xc
    ki_y: float = 0.0  # [1/(m² s)] on ∫e_y, into ω_c (times v_r)
    integral_band_m: float = math.inf  # integrate only while |e| <= this [m]
    creep_observer: bool = False
    creep_bandwidth_radps: float = 2.0
    resistance_observer: bool = False
    resistance_bandwidth_radps: float = 5.0
    observer_damping: float = 1.0
    error_limit_m: float = math.inf  # [m] the law sees e_x, e_y clamped to +- this ...
    error_limit_s: float = math.inf  # [s] ... for this long from the start, then the limit ...
    error_limit_rate_mps: float = 0.05  # [m/s] ... grows at this until |e| is within it
    crab: bool = False  # sliding crab beyond the lateral capacity (docs/control.md)
    crab_engage_mps: float = 0.015  # [m/s] engage once |mean v_y| exceeds this ...
    crab_time_constant_s: float = 6.0  # [s] ... the mean: a low-pass of the measured v_y ...
    crab_after_s: float = 3.0  # [s] ... not before this time after a reset (the start-up)
    crab_kp_radpm: float = 10.0  # [rad/m] e_y -> crab angle
    crab_ki_radpms: float = 1.0  # [rad/(m s)] integral of e_y -> crab angle
    crab_heading_gain_1ps: float = 2.5  # [1/s] heading error to the crab angle -> ω_c - ω_r
    crab_rate_limit_radps: float = 0.15  # [rad/s] bound on ω_c - ω_r (turning adds slide)
    crab_max_rad: float = 1.0  # [rad] bound on the crab angle

    def __post_init__(self) -> None:
        for name in ("integral", "creep_observer", "resistance_observer", "crab"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"disturbance.{name} must be true or false, "
                                 f"got {getattr(self, name)!r}")
        for name in ("ki_x", "ki_y", "crab_kp_radpm", "crab_ki_radpms"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"disturbance.{name} must be finite and >= 0, got {value!r}")
        for name in _CONFIG_POSITIVE:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0.0 and not math.isnan(value)):
                raise ValueError(f"disturbance.{name} must be > 0, got {value!r}")

    @property
    def enabled(self) -> bool:
        return (self.integral or self.creep_observer or self.resistance_observer
                or math.isfinite(self.error_limit_m) or self.crab)


def disturbance_row(config: DisturbanceConfig) -> np.ndarray:
    """The extension's (N_DIST_ROW,) kernel row."""
    c = config
    return np.array([float(c.integral), c.ki_x, c.ki_y, c.integral_band_m,
                     float(c.creep_observer), c.creep_bandwidth_radps,
                     float(c.resistance_observer), c.resistance_bandwidth_radps,
                     c.observer_damping, c.error_limit_m,
                     c.error_limit_s, c.error_limit_rate_mps, float(c.crab), c.crab_engage_mps,
                     c.crab_time_constant_s, c.crab_after_s, c.crab_kp_radpm, c.crab_ki_radpms,
                     c.crab_heading_gain_1ps, c.crab_rate_limit_radps, c.crab_max_rad])


@kernel
def disturbance_command(dr, ds, e_x, e_y, e_yaw, v_x, omega, v_r, v_r_dot, k3, sat_L, sat_R,
                        dt_s):
    """(Δv_xc, Δω_c, Δv̇_xc, Δω̇_c) of this period; advances the integrator and the creep
    observer in the state slice ``ds``. The first call after a reset starts every estimate at
    rest (z = 0, ê_y = e_y, v̂_y = 0, v̂ = v, â = 0): bumpless in v_c and u.

    Parameters
    ----------
    dr : (N_DIST_ROW,) float64
        Extension row (:func:`disturbance_row`).
    ds : (N_DIST_STATE,) float64
        Extension state, updated in place.
    e_x, e_y, e_yaw : float
        Tracking error, Eq. (16) [m, m, rad].
    v_x, omega : float
        Measured body velocity [m/s, rad/s].
    v_r, v_r_dot : float
        Reference speed [m/s] and its rate [m/s²].
    k3 : float
        Heading gain of the law in use (k3 or kp_φ) [1/m].
    sat_L, sat_R : float
        Motor saturation signs of the previous period (anti-wind-up).
    dt_s : float
        Control period [s].
    """
    if ds[DS_STARTED] == 0.0:
        ds[DS_Z_X] = ds[DS_Z_Y] = ds[DS_VY_HAT] = ds[DS_AHAT_X] = ds[DS_AHAT_W] = 0.0
        ds[DS_CRAB_VY] = ds[DS_CRAB_ON] = ds[DS_CRAB_Z] = 0.0
        ds[DS_EY_HAT], ds[DS_VHAT_X], ds[DS_VHAT_W] = e_y, v_x, omega
        ds[DS_STARTED] = 1.0
    dvc_x = dvc_w = dvcd_x = dvcd_w = 0.0
    if dr[D_INTEGRAL] != 0.0:
        up_x, down_x = saturation_block(sat_L, sat_R, v_r, 0)
        up_y, down_y = saturation_block(sat_L, sat_R, v_r, 1)
        ds[DS_Z_X], g_x = integrator_step(ds[DS_Z_X], e_x, dt_s, up_x, down_x, dr[D_BAND])
        ds[DS_Z_Y], g_y = integrator_step(ds[DS_Z_Y], e_y, dt_s, up_y, down_y, dr[D_BAND])
        dvc_x, dvc_w = integral_command(ds[DS_Z_X], ds[DS_Z_Y], v_r, dr[D_KI_X], dr[D_KI_Y])
        dvcd_x, dvcd_w = integral_command_rate(e_x, e_y, ds[DS_Z_Y], g_x, g_y, v_r, v_r_dot,
                                               dr[D_KI_X], dr[D_KI_Y])
    if dr[D_CREEP] != 0.0:
        bw = dr[D_CREEP_BW]
        ds[DS_EY_HAT], ds[DS_VY_HAT], vy_hat_dot = creep_observer_step(
            ds[DS_EY_HAT], ds[DS_VY_HAT], e_x, e_y, e_yaw, omega, v_r, dt_s,
            2.0 * dr[D_DAMPING] * bw, bw * bw)
        dvc_w += creep_compensation(ds[DS_VY_HAT], k3)
        dvcd_w += creep_compensation(vy_hat_dot, k3)
    for j in range(N_DIST_STATE):  # an overflow must not poison the estimates
        if not np.isfinite(ds[j]):
            ds[j] = 0.0
    return dvc_x, dvc_w, dvcd_x, dvcd_w


@kernel
def limited_error(dr, ds, e_x, e_y, ex_dot, ey_dot, dt_s):
    """The position error the law acts on in the start-up: e_x, e_y each clamped to ±b(t),
    the rate where clamped ḃ (the bounded start-up, docs/control.md "Round 4"):

    .. math:: b(t) = b_0 + r \\max(0, t - T)

    (b_0 ``error_limit_m``, T ``error_limit_s``, r ``error_limit_rate_mps``; t since the first
    period after a reset, a runtime switch carries the state). Released for good at the first
    period after T in which both errors are within b(t): bumpless, and the law is Eq. (16)'s
    from then on.

    Parameters
    ----------
    dr : (N_DIST_ROW,) float64
        Extension row (:func:`disturbance_row`).
    ds : (N_DIST_STATE,) float64
        Extension state (``DS_LIMIT_*`` updated in place).
    e_x, e_y : float
        Tracking error, Eq. (16) [m].
    ex_dot, ey_dot : float
        Its rate [m/s].
    dt_s : float
        Control period [s].

    Returns
    -------
    e_x, e_y, ex_dot, ey_dot : float
        [m, m, m/s, m/s].
    """
    limit = dr[D_ERROR_LIMIT]
    if ds[DS_STARTED] == 0.0:
        ds[DS_LIMIT_T], ds[DS_LIMIT_ON] = 0.0, 1.0
    else:
        ds[DS_LIMIT_T] += dt_s
    if ds[DS_LIMIT_ON] == 0.0:
        return e_x, e_y, ex_dot, ey_dot
    late_s = ds[DS_LIMIT_T] - dr[D_ERROR_LIMIT_S]
    rate = dr[D_ERROR_LIMIT_RATE] if late_s >= 0.0 else 0.0
    limit += rate * max(late_s, 0.0)
    if late_s >= 0.0 and abs(e_x) <= limit and abs(e_y) <= limit:
        ds[DS_LIMIT_ON] = 0.0
        return e_x, e_y, ex_dot, ey_dot
    if abs(e_x) > limit:
        e_x, ex_dot = math.copysign(limit, e_x), math.copysign(rate, e_x)
    if abs(e_y) > limit:
        e_y, ey_dot = math.copysign(limit, e_y), math.copysign(rate, e_y)
    return e_x, e_y, ex_dot, ey_dot


@kernel
def disturbance_acceleration(dr, ds):
    """â_d = (â_x, â_ω) to subtract from Eq. (17)'s u; (0, 0) while the observer is off."""
    if dr[D_RESIST] == 0.0:
        return 0.0, 0.0
    return ds[DS_AHAT_X], ds[DS_AHAT_W]


@kernel
def resistance_update(dr, ds, v_x, omega, a_nom_x, a_nom_w, dt_s):
    """Advance the resistance observer (no-op while off) with the nominal acceleration
    (a_nom_x [m/s²], a_nom_w [rad/s²]) of the torque applied from now to the next sample."""
    if dr[D_RESIST] == 0.0:
        return
    bw = dr[D_RESIST_BW]
    l1, l2 = 2.0 * dr[D_DAMPING] * bw, bw * bw
    ds[DS_VHAT_X], ds[DS_AHAT_X] = acceleration_observer_step(ds[DS_VHAT_X], ds[DS_AHAT_X], v_x,
                                                              a_nom_x, dt_s, l1, l2)
    ds[DS_VHAT_W], ds[DS_AHAT_W] = acceleration_observer_step(ds[DS_VHAT_W], ds[DS_AHAT_W],
                                                              omega, a_nom_w, dt_s, l1, l2)
    for j in (DS_VHAT_X, DS_VHAT_W, DS_AHAT_X, DS_AHAT_W):
        if not np.isfinite(ds[j]):
            ds[j] = 0.0


@kernel
def crab_command(dr, ds, e_y, e_yaw, ey_dot, eyaw_dot, v_y, v_r, omega_r, omega_r_dot, dt_s):
    """The sliding crab beyond the lateral capacity (docs/control.md, "Sliding crab"):
    (engaged, ω_c, ω̇_c); advances its state in ``ds``.

    The mean slide v̄_y is a first-order low-pass (``crab_time_constant_s``) of the measured
    body lateral velocity. From ``crab_after_s`` after a reset (``limited_error``'s clock), the
    first period with |v̄_y| > ``crab_engage_mps`` engages the crab for good (a reset starts
    over). Engaged, the heading is steered to a crab angle into the slide,

    .. math::

        \\alpha = \\mathrm{clip}(\\operatorname{asin}(-\\bar v_y / v_r) + k_p e_y + k_i z,
                                 \\pm\\alpha_{max}), \\quad \\dot z = e_y, \\qquad
        \\omega_c = \\omega_r + \\mathrm{clip}(k_h (e_\\phi + \\alpha), \\pm\\omega_{max})

    (e_φ* = −α: the body turned by α from the reference heading; the yaw-rate bound keeps the
    turning from adding slide). z starts where α equals the heading offset of the engaging
    period (bumpless in ω_c up to the clip) and is held where α is clipped (anti-wind-up).

    Parameters
    ----------
    dr, ds : (N_DIST_ROW,), (N_DIST_STATE,) float64
        Extension row and state (``DS_CRAB_*`` updated in place).
    e_y, e_yaw, ey_dot, eyaw_dot : float
        Measured lateral and heading error and rates (Eq. 16 with the slip) [m, rad, m/s,
        rad/s].
    v_y : float
        Measured body lateral velocity [m/s].
    v_r, omega_r, omega_r_dot : float
        Reference speed [m/s], yaw rate [rad/s] and its rate [rad/s²].
    dt_s : float
        Control period [s].

    Returns
    -------
    engaged, omega_c, omega_c_dot : float
        1.0 / 0.0, [rad/s], [rad/s²] (the last two 0 while not engaged).
    """
    ds[DS_CRAB_VY] += (v_y - ds[DS_CRAB_VY]) * min(dt_s / dr[D_CRAB_TAU], 1.0)
    kp, ki, a_max = dr[D_CRAB_KP], dr[D_CRAB_KI], dr[D_CRAB_MAX]
    ratio = -ds[DS_CRAB_VY] / v_r if v_r > 0.0 else 0.0
    alpha_0 = math.asin(min(max(ratio, -0.95), 0.95))
    if ds[DS_CRAB_ON] == 0.0:
        if ds[DS_LIMIT_T] < dr[D_CRAB_AFTER] or abs(ds[DS_CRAB_VY]) <= dr[D_CRAB_ENGAGE]:
            return 0.0, 0.0, 0.0
        ds[DS_CRAB_ON] = 1.0
        ds[DS_CRAB_Z] = (-e_yaw - alpha_0 - kp * e_y) / ki if ki > 0.0 else 0.0
    alpha = alpha_0 + kp * e_y + ki * ds[DS_CRAB_Z]
    if abs(alpha) < a_max or alpha * e_y < 0.0:  # hold z where the angle is clipped
        ds[DS_CRAB_Z] += e_y * dt_s
    alpha = min(max(alpha, -a_max), a_max)
    turn = dr[D_CRAB_KH] * (e_yaw + alpha)
    limit = dr[D_CRAB_RATE]
    if abs(turn) >= limit:
        return 1.0, omega_r + math.copysign(limit, turn), omega_r_dot
    return 1.0, omega_r + turn, omega_r_dot + dr[D_CRAB_KH] * (eyaw_dot + kp * ey_dot
                                                                + ki * e_y)
