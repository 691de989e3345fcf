"""Integrator backstepping, Eqs. (16)-(17).

Symbols (arrays ``(...,)`` unless noted):

    pose = [x, y, φ]          measured CM pose in ``odom`` [m, m, rad], ``(..., 3)``
    e = [e_x, e_y, e_φ]       tracking error in the body frame, Eq. (16), ``(..., 3)``
    v = [v_x, ω]              measured body velocity [m/s, rad/s], ``(..., 2)``
    v_y                       measured lateral body velocity [m/s]
    v_r, ω_r, v̇_r, ω̇_r        reference speed, yaw rate and their rates (ReferenceSample)
    v_c = [v_xc, ω_c]         velocity command, Eq. (16), ``(..., 2)``
    u                         control input (commanded acceleration), Eq. (17), ``(..., 2)``
    k1 [1/s], k2 [1/m²], k3 [1/m], k4 [1/s]   gains

Eq. (16):

    e   = R(φ)ᵀ [x_r - x, y_r - y, φ_r - φ]
    ė   = [-v_x + ω e_y + v_r cos e_φ,  -ω e_x + v_r sin e_φ - v_y,  ω_r - ω]
    v_c = [v_r cos e_φ + k1 e_x,  ω_r + k2 v_r e_y + k3 v_r sin e_φ]

Eq. (17): u = v̇_c + k4 (v_c - v); the torque then follows from the nominal model,
τ = computed_torque(...) (Eq. 7, :mod:`ductbot_control.core.model`); the per-period pipeline is
``control_law.control_period``. Every function here is a numba kernel on float64 scalars.

Deviations from the print (see docs/control.md):

* ė_y includes ``-v_y``: the exact derivative of e_y for a body that also slides sideways
  (skid-steer: v_y = -ICR_x ω). The paper's ė (a unicycle) has v_y = 0; pass ``v_y=0`` for it.
* v̇_c: the paper prints v̈_r cos e_φ and φ̇_r in the feed-forward term; the derivative of v_c
  has v̇_r cos e_φ and ω̇_r (:func:`velocity_command_dot`).

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eqs. (16)-(17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ductbot_control.core.jit import kernel

__all__ = [
    "BacksteppingGains",
    "error_rate",
    "tracking_error",
    "velocity_command",
    "velocity_command_dot",
    "wrap_angle",
]


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of Eqs. (16)-(17): k1 [1/s], k2 [1/m²], k3 [1/m], k4 [1/s], all > 0."""

    k1: float
    k2: float
    k3: float
    k4: float

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3", "k4"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@kernel
def wrap_angle(angle_rad):
    """Wrap to (-π, π] [rad]."""
    return np.pi - np.mod(np.pi - angle_rad, 2.0 * np.pi)


@kernel
def tracking_error(x_m, y_m, yaw_rad, x_r_m, y_r_m, yaw_r_rad):
    """Body-frame tracking error (e_x [m], e_y [m], e_φ [rad]) of Eq. (16), e_φ wrapped."""
    dx, dy = x_r_m - x_m, y_r_m - y_m
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(yaw_r_rad - yaw_rad)


@kernel
def error_rate(e_x, e_y, e_yaw, v_x, omega, v_y, v_r, omega_r):
    """ė of Eq. (16) with the lateral-slip term ė_y = -ω e_x + v_r sin e_φ - v_y
    [m/s, m/s, rad/s]."""
    return (-v_x + omega * e_y + v_r * np.cos(e_yaw),
            -omega * e_x + v_r * np.sin(e_yaw) - v_y,
            omega_r - omega)


@kernel
def velocity_command(k1, k2, k3, e_x, e_y, e_yaw, v_r, omega_r):
    """v_c = [v_r cos e_φ + k1 e_x, ω_r + k2 v_r e_y + k3 v_r sin e_φ] (Eq. 16) [m/s, rad/s]."""
    return (v_r * np.cos(e_yaw) + k1 * e_x,
            omega_r + k2 * v_r * e_y + k3 * v_r * np.sin(e_yaw))


@kernel
def velocity_command_dot(k1, k2, k3, e_y, e_yaw, e_x_dot, e_y_dot, e_yaw_dot, v_r, v_r_dot,
                         omega_r_dot):
    """Time derivative of v_c (Eq. 16, corrected) [m/s², rad/s²]:

    .. math::

        \\dot v_{xc} = \\dot v_r \\cos e_\\varphi - v_r \\sin e_\\varphi \\dot e_\\varphi
            + k_1 \\dot e_x, \\quad
        \\dot\\omega_c = \\dot\\omega_r + k_2 (\\dot v_r e_y + v_r \\dot e_y)
            + k_3 (\\dot v_r \\sin e_\\varphi + v_r \\cos e_\\varphi \\dot e_\\varphi)

    (the print has v̈_r for v̇_r and φ̇_r for ω̇_r in the first column)."""
    s, c = np.sin(e_yaw), np.cos(e_yaw)
    return (v_r_dot * c - v_r * s * e_yaw_dot + k1 * e_x_dot,
            omega_r_dot + k2 * (v_r_dot * e_y + v_r * e_y_dot)
            + k3 * (v_r_dot * s + v_r * c * e_yaw_dot))
