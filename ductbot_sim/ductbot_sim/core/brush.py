"""Brush-duct interaction disturbance, paper Eqs. (10)-(14).

Symbols:
    theta(t)  upper-arm angle from the horizontal, arm reaching to the left (+y) wall [rad]
              theta = theta_0 - dtheta cos(2 pi f t), f = 1 / arm_period_s (not in the paper)
    F'_s      = F_p (2/pi) atan(k_s sin(2 pi f t))                                     (Eq. 14)
    F_s       = |F'_s + 0.05 r_n F'_s|, r_n ~ U(0, 1) drawn once per control period    (Eq. 13)
    z_l, z_r  side loads [N] (Eq. 10, m_1 sign corrected in z_r):
              z_l = m g/2 + F_s sin(theta)/2 + cos(theta)/(2t) (-F_s r_b + m_b g l + m_1 g l/2)
              z_r = m g/2 + F_s sin(theta)/2 + cos(theta)/(2t) ( F_s r_b - m_b g l - m_1 g l/2)
    F_zi      = [(L-a)/L z_l, (L-a)/L z_r, a/L z_r, a/L z_l], wheels 1 FL, 2 FR, 3 RR, 4 RL
    f_y       = {m_b g l cos(theta) + t (z_r - z_l)} / r_b = F_s cos(theta)             (Eq. 11)
    W_L       = t - (m_b l + m_1 l / 2) cos(theta) / m, left side to CM distance [m] (Eq. 15)

The wall reaction acts along the arm onto the joint: its vertical part F_s sin(theta) loads the
wheels (sum F_zi = m g + F_s sin(theta), m includes arm and brush), its lateral part f_y pushes
the platform toward -y at the joint height r_b (the "r" of Eq. (10), not the wheel radius),
which rolls load onto the right side. In the dynamics the brush enters only through these
wheel loads and the body force (0, -f_y) at the joint, with yaw moment -x_joint f_y; Eq. (15)'s
I(theta, q, q_dot) is not used (docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.arm_feedforward import arm_terms
from ductbot_control.core.jit import inline_kernel, kernel
from ductbot_control.core.params import (
    N_PLATFORM,
    P_g,
    P_l_arm,
    P_m,
    P_m_1,
    P_m_b,
    P_r_b,
    P_w,
    PlatformParams,
    platform_row,
)
from ductbot_control.core.vector_math import atan, sincos

__all__ = ["N_BRUSH", "BrushLoads", "BrushParams", "brush_components", "brush_loads",
           "brush_row", "brush_terms"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BrushParams:
    """Brush force and arm-motion parameters (geometry and masses live in PlatformParams)."""

    F_p_n: float = 30.0  # nominal reactive normal force F_p [N] (paper: 20-40 N; 30 N mid-range)
    arm_period_s: float = 2.0  # reciprocating period 1/f [s] (paper: 1-2 s)
    k_s: float = 10.0  # smooth-sign gain of Eqs. (12), (14), > 1
    noise_fraction: float = 0.05  # the 0.05 of Eq. (13)
    theta_0_rad: float = math.pi / 3  # mean arm angle (not in paper)
    delta_theta_rad: float = math.pi / 12  # arm swing amplitude (not in paper)
    enabled: bool = True  # False: no wall contact (F_s = 0), arm parked vertical

    def __post_init__(self) -> None:
        for name in ("F_p_n", "arm_period_s", "k_s", "noise_fraction", "theta_0_rad",
                     "delta_theta_rad"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value
            ):
                raise ValueError(f"{name} must be a finite real number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.F_p_n < 0.0:
            raise ValueError(f"F_p_n must be >= 0, got {self.F_p_n!r}")
        if self.arm_period_s <= 0.0:
            raise ValueError(f"arm_period_s must be > 0, got {self.arm_period_s!r}")
        if self.k_s <= 1.0:
            raise ValueError(f"k_s must be > 1 (Eq. (12)), got {self.k_s!r}")
        if self.noise_fraction < 0.0:
            raise ValueError(f"noise_fraction must be >= 0, got {self.noise_fraction!r}")
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled must be a bool, got {self.enabled!r}")

    @property
    def f_hz(self) -> float:
        """Reciprocating-motion frequency f = 1 / arm_period_s [Hz]."""
        return 1.0 / self.arm_period_s


@dataclass(frozen=True)
class BrushLoads:
    """Brush state and the loads it puts on the platform at one instant (arrays (...,))."""

    theta_rad: Array
    theta_dot_radps: Array
    F_s_n: Array  # Eq. (13) wall normal force
    F_p_n: float
    r_n: Array
    F_z_n: Array  # (..., 4) wheel normal loads, brush and arm gravity included
    F_y_n: Array  # (..., 4) lateral brush load per wheel, Eq. (11), in the direction of f_y
    f_y_n: Array  # total lateral push (toward -y)
    W_L_m: Array  # left side to CM distance
    body_force_n: Array  # (..., 3) (F_x, F_y, M_z) on the body, body frame, about the CM


# Kernel row of a BrushParams, stored right after the platform row in the plant's row
# (ductbot_sim.core.plant.plant_row): absolute indices into that row.
(B_F_p, B_f, B_k_s, B_noise, B_theta_0, B_dtheta, B_enabled) = range(N_PLATFORM, N_PLATFORM + 7)
N_BRUSH = 7


def brush_row(brush: BrushParams) -> np.ndarray:
    """(N_BRUSH,) float64: F_p, f = 1/arm_period, k_s, noise fraction, theta_0, dtheta,
    enabled (1.0 / 0.0)."""
    return np.array([brush.F_p_n, brush.f_hz, brush.k_s, brush.noise_fraction,
                     brush.theta_0_rad, brush.delta_theta_rad, float(brush.enabled)])


@inline_kernel
def brush_terms(row, n, j, t_s, r_n):
    """:func:`brush_components` of lane j of a transposed block of rows (entry i of the lane
    at ``row[i * n + j]``; n = 1, j = 0: one plain row): the form a loop over batch lanes
    inlines and vectorises (``vector_math.sincos`` and ``atan``, the disabled brush a select).

    The phase f t_s is reduced to [0, 1) before the factor 2 pi, so the sine's argument stays
    in [0, 2 pi) at any time (``vector_math.sincos`` is accurate below 1.6e6 rad).
    """
    phase = row[B_f * n + j] * t_s
    s_wt, c_wt = sincos((2.0 * math.pi) * (phase - np.floor(phase)))
    theta = row[B_theta_0 * n + j] - row[B_dtheta * n + j] * c_wt
    theta_dot = 2.0 * math.pi * row[B_f * n + j] * row[B_dtheta * n + j] * s_wt
    F_s = abs(row[B_F_p * n + j] * (2.0 / math.pi) * atan(row[B_k_s * n + j] * s_wt)
              * (1.0 + row[B_noise * n + j] * r_n))
    # Eqs. (10)-(11): the one kernel the controller's arm-state feed-forward uses too. Paper's
    # z_r prints +m_1 g l/2: the arm weight's roll moment loads the left side (like the brush
    # weight), so it enters z_r with a minus; then z_l + z_r = m g + F_s sin(theta).
    z_l, z_r, f_y, W_L = arm_terms(row[P_w * n + j], row[P_m * n + j], row[P_g * n + j],
                                   row[P_m_b * n + j], row[P_m_1 * n + j], row[P_r_b * n + j],
                                   row[P_l_arm * n + j], theta, F_s)
    if row[B_enabled * n + j] != 0.0:
        return theta, theta_dot, F_s, z_l, z_r, f_y, W_L
    half_weight = 0.5 * row[P_m * n + j] * row[P_g * n + j]
    return 0.5 * math.pi, 0.0, 0.0, half_weight, half_weight, 0.0, 0.5 * row[P_w * n + j]


@kernel
def brush_components(row, t_s, r_n):
    """Eqs. (10)-(14) at time ``t_s`` with the period's ``r_n``.

    .. math::

        \\theta = \\theta_0 - \\Delta\\theta \\cos(2\\pi f t), \\quad
        F_s = |F_p \\tfrac{2}{\\pi} \\arctan(k_s \\sin 2\\pi f t) (1 + 0.05 r_n)|

        z_{l,r} = \\tfrac{m g}{2} + \\tfrac{F_s \\sin\\theta}{2}
                 \\mp \\tfrac{\\cos\\theta}{2t}(F_s r_b - (m_b + m_1/2) g l), \\quad
        f_y = F_s \\cos\\theta, \\quad
        W_L = t - (m_b + m_1/2) l \\cos\\theta / m

    Parameters
    ----------
    row : (N_PLATFORM + N_BRUSH + ...,) float64
        Plant kernel row (platform, then brush).
    t_s : float
        Time [s].
    r_n : float
        Eq. (13)'s uniform draw of the period, in [0, 1].

    Returns
    -------
    theta, theta_dot, F_s, z_l, z_r, f_y, W_L : float
        Arm angle [rad] and rate [rad/s], wall force [N], side loads [N] (clipped at 0: a
        lifted side carries nothing), lateral push toward -y [N], left side to CM [m].

    References
    ----------
    .. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
       Platforms" (skid-steering PD-backstepping paper), Eqs. (10)-(15).
    """
    return brush_terms(row, 1, 0, t_s, r_n)


@kernel
def _brush_series(row, t_s, r_n, out):
    for i in range(t_s.shape[0]):
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5], out[i, 6] = (
            brush_components(row, t_s[i], r_n[i]))


def brush_loads(
    brush: BrushParams, platform: PlatformParams, t_s: ArrayLike, r_n: ArrayLike
) -> BrushLoads:
    """Brush state and platform loads at times ``t_s`` with the periods' ``r_n`` (arrays of one
    shape (...,)), from :func:`brush_components`.

    Wheel loads F_zi = [(L-a)/L z_l, (L-a)/L z_r, a/L z_r, a/L z_l]; the lateral load per wheel
    (Eq. (11)) splits f_y between the sides in proportion to the side loads (the paper gives
    only y_l + y_r = f_y).
    """
    t_arr, r_arr = np.broadcast_arrays(np.asarray(t_s, float), np.asarray(r_n, float))
    shape = t_arr.shape
    row = np.concatenate([platform_row(platform), brush_row(brush)])
    out = np.empty((t_arr.size, 7))
    _brush_series(row, np.ascontiguousarray(t_arr).reshape(-1),
                  np.ascontiguousarray(r_arr).reshape(-1), out)
    theta, theta_dot, F_s, z_l, z_r, f_y, W_L = (out[:, j].reshape(shape) for j in range(7))
    front = (platform.L_m - platform.a_m) / platform.L_m
    rear = platform.a_m / platform.L_m
    F_z = np.stack([front * z_l, front * z_r, rear * z_r, rear * z_l], axis=-1)
    share_l = z_l / (z_l + z_r)
    y_l, y_r = f_y * share_l, f_y * (1.0 - share_l)
    F_y = np.stack([front * y_l, front * y_r, rear * y_r, rear * y_l], axis=-1)
    body = np.stack([np.zeros(shape), -f_y, -platform.x_joint_m * f_y], axis=-1)
    return BrushLoads(theta_rad=theta, theta_dot_radps=theta_dot, F_s_n=F_s, F_p_n=brush.F_p_n,
                      r_n=np.array(r_arr), F_z_n=F_z, F_y_n=F_y, f_y_n=f_y, W_L_m=W_L,
                      body_force_n=body)
