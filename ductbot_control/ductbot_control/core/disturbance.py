"""Disturbance rejection for the outer (kinematic) and inner (velocity) loops, beyond the paper.

Pure functions of scalars or equal-shape arrays, arithmetic only (no Python objects, no
allocation beyond the results), so the same code runs vectorised over a batch in numpy and
compiles unchanged in a ``numba.njit`` kernel (tested). Each step function takes the state of
the previous control period and returns the new one; the caller owns the state arrays.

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
from typing import Any

import numpy as np

__all__ = [
    "acceleration_observer_step",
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
