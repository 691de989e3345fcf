"""Feed-forward of the brush's loads from the measured arm state (Eqs. (10)-(11), beyond Eq. (7)).

A real robot measures the upper-arm angle θ and rate θ̇ (arm encoder) and the brush's normal
force on the wall F_s (arm motor current). From these the paper's brush geometry (Eqs. (10)-(11),
the same kernel :func:`arm_loads` the simulator's brush uses) predicts what the brush does to
the platform: the side loads z_l, z_r, the lateral push f_y = F_s cos θ at the joint and the CM
shift W_L. The computed-torque law (Eq. 7) then evaluates its resistances with these loads
instead of the static ones and cancels the push's generalised force:

.. math::

    \\tau = \\bar B^{-1} (\\bar M u + \\bar C v + \\bar R(v_c; z, y_l, y_r, v_y^*)
            - S^T F_{ext}), \\qquad S^T F_{ext} = [0, M_z - ICR_x F_y],
    \\quad F_y = -f_y, \\; M_z = -x_{joint} f_y

Mode ``loads``: v_y* = -ICR_x ω (the constraint, as the nominal Eq. 7). Mode ``sliding``
(stick-slip aware): v_y* is the lateral velocity at which the nominal lateral friction of the
two axles balances the push in steady motion, R_f(v_y*) + R_b(v_y*) = F_y - m ω v_x (unique:
the sum is increasing in v_y), found by bisection; beyond the friction capacity
μ_y (z_f + z_b) both axles slide (v_y* where both tanh are saturated). While the push uses
up the lateral friction the yaw friction moment M_r collapses, and the feed-forward follows it
instead of commanding the model's full yaw friction into a sliding platform
(docs/control.md, "Arm-state feed-forward").

The measurement enters the control-law kernel as the row ``arm`` (``ARM_*``: valid flag, θ
[rad], θ̇ [rad/s], F_s [N]); a zero row (valid = 0) or mode ``none`` leaves Eq. (7) exactly as
it was. θ̇ extrapolates θ to the middle of the control period over which the torque is held.

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eqs. (7), (10)-(11), (15).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.jit import inline_kernel, kernel
from ductbot_control.core.model import resistances, static_side_loads
from ductbot_control.core.params import (
    P_L,
    P_a,
    P_c_rr,
    P_g,
    P_l_arm,
    P_m,
    P_m_1,
    P_m_b,
    P_mu_y,
    P_r_b,
    P_v_sx,
    P_v_sy,
    P_w,
    P_x_joint,
)
from ductbot_control.core.vector_math import sincos

__all__ = ["ARM_FEEDFORWARD_MODES", "N_ARM", "ArmFeedforwardConfig", "ArmMeasurement",
           "arm_axle_loads", "arm_feedforward_resistance", "arm_loads", "arm_row", "arm_terms",
           "creep_balance", "sliding_resistance"]

FloatArray = NDArray[np.float64]
ARM_FEEDFORWARD_MODES = ("none", "loads", "sliding")  # "off" would read as false in YAML
# measured arm-state row
ARM_VALID, ARM_THETA, ARM_THETA_DOT, ARM_F_S = range(4)
N_ARM = 4
_BISECTIONS = 48  # halves a bracket of ~0.1 m/s to below 1e-15 m/s


@dataclass(frozen=True)
class ArmFeedforwardConfig:
    """``arm_feedforward`` section of a gain set: ``mode`` one of ARM_FEEDFORWARD_MODES."""

    mode: str = "none"

    def __post_init__(self) -> None:
        if self.mode not in ARM_FEEDFORWARD_MODES:
            raise ValueError(f"arm_feedforward.mode must be one of {ARM_FEEDFORWARD_MODES}, "
                             f"got {self.mode!r}")

    @property
    def code(self) -> float:
        """The mode as the controller row stores it (0 none, 1 loads, 2 sliding)."""
        return float(ARM_FEEDFORWARD_MODES.index(self.mode))


@dataclass(frozen=True)
class ArmMeasurement:
    """What the arm's encoder and motor current give, arrays ``(...,)``: θ [rad], θ̇ [rad/s],
    F_s [N] (the brush's normal force on the wall, >= 0)."""

    arm_angle_rad: ArrayLike
    arm_rate_radps: ArrayLike
    normal_force_n: ArrayLike


def arm_row(arm: ArmMeasurement | None, shape: tuple[int, ...]) -> FloatArray:
    """(prod(shape), N_ARM) kernel rows; all zeros (no measurement: feed-forward off) for None."""
    n = math.prod(shape)
    out = np.zeros((n, N_ARM))
    if arm is not None:
        out[:, ARM_VALID] = 1.0
        for j, value in ((ARM_THETA, arm.arm_angle_rad), (ARM_THETA_DOT, arm.arm_rate_radps),
                         (ARM_F_S, arm.normal_force_n)):
            out[:, j] = np.broadcast_to(np.asarray(value, float), shape).ravel()
    return out


@inline_kernel
def arm_terms(w, m, g, m_b, m_1, r_b, l_arm, theta, F_s):
    """:func:`arm_loads` on the platform numbers themselves (track width w [m], masses m, m_b,
    m_1 [kg], g [m/s^2], joint height r_b [m], arm length l_arm [m]): the form a loop over
    batch lanes inlines and vectorises (sin and cos from ``vector_math.sincos``, the clips as
    selects)."""
    t = 0.5 * w
    half_weight = 0.5 * m * g
    arm = m_b + 0.5 * m_1
    s, c = sincos(theta)
    common = half_weight + 0.5 * F_s * s
    roll = (c / (2.0 * t)) * (F_s * r_b - arm * (g * l_arm))
    W_L = t - arm * l_arm * c / m
    z_l, z_r = common - roll, common + roll
    # the built-in max(z, 0.0) as a select (a NaN z is kept)
    return 0.0 if z_l < 0.0 else z_l, 0.0 if z_r < 0.0 else z_r, F_s * c, W_L


@kernel
def arm_loads(pp, theta, F_s):
    """Side loads, lateral push and CM shift of the arm at θ pressing with F_s, Eqs. (10)-(11).

    .. math::

        z_{l,r} = \\tfrac{m g}{2} + \\tfrac{F_s \\sin\\theta}{2}
                 \\mp \\tfrac{\\cos\\theta}{2t}(F_s r_b - (m_b + m_1/2) g l), \\quad
        f_y = F_s \\cos\\theta, \\quad W_L = t - (m_b + m_1/2) l \\cos\\theta / m

    (m_1 sign of z_r corrected, docs/model.md).

    Parameters
    ----------
    pp : (N_PLATFORM + ...,) float64
        Platform kernel row (the arm geometry and masses ``P_l_arm``, ``P_m_b``, ``P_m_1``,
        ``P_r_b``).
    theta : float
        Upper-arm angle from the horizontal, reaching to the left wall [rad].
    F_s : float
        Brush normal force on the wall [N].

    Returns
    -------
    z_l, z_r, f_y, W_L : float
        Side loads [N] (clipped at 0), lateral push toward -y [N], left side to CM [m].
    """
    return arm_terms(pp[P_w], pp[P_m], pp[P_g], pp[P_m_b], pp[P_m_1], pp[P_r_b], pp[P_l_arm],
                     theta, F_s)


@kernel
def creep_balance(mu_y, v_sy, a, b, omega, z_f, z_b, F_y):
    """Lateral velocity v_y* [m/s] at which the axles' lateral friction balances F_y [N]:

    .. math:: \\mu_y z_f \\tanh\\frac{v_y + \\omega a}{v_{sy}}
              + \\mu_y z_b \\tanh\\frac{v_y - \\omega b}{v_{sy}} = F_y

    The left side increases with v_y; bisection on a bracket where both tanh are saturated
    (|v_y| <= |ω| max(a, b) + 20 v_sy); a push beyond the capacity μ_y (z_f + z_b) returns the
    bracket's end (both axles sliding).
    """
    hi = abs(omega) * max(a, b) + 20.0 * v_sy
    lo = -hi
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        R_y = mu_y * (z_f * np.tanh((mid + omega * a) / v_sy)
                      + z_b * np.tanh((mid - omega * b) / v_sy))
        if R_y < F_y:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@kernel
def arm_axle_loads(pp, arm, dt_s):
    """Side and axle loads [N], left side to CM W_L [m] and the push's body force F_y [N] and
    moment M_z [N m] of the measured arm state (``arm``, valid), θ extrapolated by θ̇ dt/2 to
    the middle of the period (Eqs. (10)-(11) through :func:`arm_loads`)."""
    theta = arm[ARM_THETA] + 0.5 * dt_s * arm[ARM_THETA_DOT]
    z_l, z_r, f_y, W_L = arm_loads(pp, theta, max(arm[ARM_F_S], 0.0))
    L, a = pp[P_L], pp[P_a]
    b = L - a
    z = z_l + z_r
    return z_l, z_r, b / L * z, a / L * z, W_L, -f_y, -pp[P_x_joint] * f_y


@kernel
def sliding_resistance(pp, arm, v_x, omega, v_y, icr_x_m, dt_s):
    """R̄ - S^T F_ext of Eq. (7) at a given body lateral velocity v_y [m/s] (the sliding crab's
    mean slide, docs/control.md "Sliding crab") instead of the constraint v_y = -ICR_x ω:
    with both axles sliding the lateral friction's yaw moment collapses, as the plant's does.
    The brush's loads where ``arm`` is valid, the static loads otherwise; other arguments as
    :func:`arm_feedforward_resistance`."""
    a = pp[P_a]
    b = pp[P_L] - a
    if arm[ARM_VALID] != 0.0:
        z_l, z_r, z_f, z_b, W_L, F_y, M_z = arm_axle_loads(pp, arm, dt_s)
    else:
        z_l, z_r, z_f, z_b = static_side_loads(pp)
        W_L, F_y, M_z = 0.5 * pp[P_w], 0.0, 0.0
    R_x, R_y, M_r = resistances(pp[P_c_rr], pp[P_mu_y], pp[P_v_sx], pp[P_v_sy], a, b, v_x, v_y,
                                omega, z_l, z_r, z_f, z_b, W_L, W_L - pp[P_w])
    return R_x, M_r - icr_x_m * R_y - (M_z - icr_x_m * F_y)


@kernel
def arm_feedforward_resistance(pp, arm, mode, v_x, omega, icr_x_m, dt_s):
    """R̄ - S^T F_ext of Eq. (7) with the brush loads of the measured arm state (module docstring).

    Parameters
    ----------
    pp : (N_PLATFORM + ...,) float64
        Nominal platform row.
    arm : (N_ARM,) float64
        Measured arm state (``ARM_*``), valid.
    mode : float
        1 loads (v_y on the constraint), 2 sliding (v_y* of :func:`creep_balance`).
    v_x, omega : float
        Velocity the resistance is evaluated at (v_c or the measured v) [m/s, rad/s].
    icr_x_m : float
        ICR_x of the nominal model [m].
    dt_s : float
        Control period [s]: θ is extrapolated by θ̇ dt/2 to the period's middle.

    Returns
    -------
    R_x, R_w : float
        [N], [N m] to use in place of :func:`model.reduced_resistance`.
    """
    z_l, z_r, z_f, z_b, W_L, F_y, M_z = arm_axle_loads(pp, arm, dt_s)
    a = pp[P_a]
    b = pp[P_L] - a
    if mode == 2.0:  # steady lateral balance m ω v_x = F_y - R_y (v̇_y = 0)
        v_y = creep_balance(pp[P_mu_y], pp[P_v_sy], a, b, omega, z_f, z_b,
                            F_y - pp[P_m] * omega * v_x)
    else:
        v_y = -icr_x_m * omega
    R_x, R_y, M_r = resistances(pp[P_c_rr], pp[P_mu_y], pp[P_v_sx], pp[P_v_sy], a, b, v_x, v_y,
                                omega, z_l, z_r, z_f, z_b, W_L, W_L - pp[P_w])
    return R_x, M_r - icr_x_m * R_y - (M_z - icr_x_m * F_y)

