"""Consistent reduced dynamic model of the skid-steered platform, paper Eqs. (1)-(9): kernels.

Kozlowski & Pazderski (2004) model written at the centre of mass (CM):

.. math::

    q = [X, Y, \\varphi], \\quad v = [v_x, \\omega], \\quad v_y + ICR_x \\omega = 0

    \\dot q = S(q) v, \\quad S = \\begin{bmatrix} \\cos\\varphi & ICR_x \\sin\\varphi \\\\
    \\sin\\varphi & -ICR_x \\cos\\varphi \\\\ 0 & 1 \\end{bmatrix}            \\quad (3)-(4)

    \\bar M \\dot v + \\bar C(v) v + \\bar R(v) = \\bar B \\tau                \\quad (6)

    \\bar M = \\mathrm{diag}(m, I + m ICR_x^2), \\quad
    \\bar C v = [m ICR_x \\omega^2, -m ICR_x \\omega v_x], \\quad
    \\bar R = [R_x, M_r - ICR_x R_y], \\quad
    \\bar B = \\frac{1}{r} \\begin{bmatrix} 1 & 1 \\\\ -t & t \\end{bmatrix}

    \\tau = \\bar B^{-1} (\\bar M u + \\bar C v + \\bar R)                       \\quad (7)

The printed S (Eq. 4) and A (Eq. 5) give A S != 0, and the printed M's couplings belong to a
reference point displaced by ICR_x from the CM; we use the CM form above (docs/model.md).

Resistances (F of Eq. (1)) are *resistances*: minus the ground forces on the body, body frame,
moment about the CM. Wheel i at (x_i, y_i) with load F_zi and contact velocity
(v_x - omega y_i, v_y + omega x_i) resists with R_xi = c_x F_zi tanh(v_cx / v_sx),
R_yi = mu_y F_zi tanh(v_cy / v_sy), M_r = sum_i x_i R_yi - y_i R_xi, instead of Eq. (2)'s
hand-signed sums (its F_y has units N/m); tanh replaces sgn (``vector_math.tanh``: arithmetic,
within 9 ulp of libm's, so the plant's lane loops vectorise). Wheels 1 FL, 2 FR, 3 RR, 4 RL share
x per axle and y per side, so the sums need only the side loads z_l = F_z1 + F_z4,
z_r = F_z2 + F_z3, the axle loads z_f = F_z1 + F_z2, z_b = F_z3 + F_z4 and the wheel lines
y_l, y_r (exact for any F_z).

Every function here is a numba kernel on float64 scalars (``ductbot_control.core.jit``); the
platform enters as its kernel row (``params.platform_row``, indices ``P_*``).

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper, /work/shared/paper), Eqs. (1)-(9).
"""

from __future__ import annotations

import numpy as np

from ductbot_control.core.jit import inline_kernel, kernel
from ductbot_control.core.params import (
    P_I,
    P_L,
    P_a,
    P_c_rr,
    P_g,
    P_m,
    P_mu_y,
    P_r,
    P_v_sx,
    P_v_sy,
    P_w,
)
from ductbot_control.core.vector_math import tanh

__all__ = ["computed_torque", "icr_from_velocity", "reduced_resistance", "resistances",
           "rigid_acceleration", "slip_ratio", "static_side_loads"]


@inline_kernel
def resistances(c_x, mu_y, v_sx, v_sy, a, b, v_x, v_y, omega, z_l, z_r, z_f, z_b, y_l, y_r):
    """Resistances of the four contacts, summed (Eqs. (1)-(2) read as above).

    Parameters
    ----------
    c_x, mu_y : float
        Longitudinal (rolling c_rr, or Coulomb mu_x) and lateral coefficients [-].
    v_sx, v_sy : float
        Smoothing velocities of the signs [m/s].
    a, b : float
        Front axle ahead of and rear axle behind the CM [m] (b = L - a).
    v_x, v_y, omega : float
        Body velocity [m/s, m/s, rad/s].
    z_l, z_r, z_f, z_b : float
        Side (left, right) and axle (front, rear) loads [N].
    y_l, y_r : float
        Lateral positions of the left and right wheel lines [m].

    Returns
    -------
    R_x, R_y, M_r : float
        Resistance force [N] (body frame) and moment about the CM [N m].
    """
    R_L = c_x * z_l * tanh((v_x - omega * y_l) / v_sx)
    R_R = c_x * z_r * tanh((v_x - omega * y_r) / v_sx)
    R_f = mu_y * z_f * tanh((v_y + omega * a) / v_sy)
    R_b = mu_y * z_b * tanh((v_y - omega * b) / v_sy)
    return R_L + R_R, R_f + R_b, a * R_f - b * R_b - y_l * R_L - y_r * R_R


@kernel
def static_side_loads(pp):
    """(z_l, z_r, z_f, z_b) of the platform at rest without brush: Eq. (10) with F_s = 0 [N]."""
    L, a = pp[P_L], pp[P_a]
    weight = pp[P_m] * pp[P_g]
    return 0.5 * weight, 0.5 * weight, weight * (L - a) / L, weight * a / L


@kernel
def reduced_resistance(pp, v_x, omega, icr_x_m):
    """R̄ = S^T F = [R_x, M_r - ICR_x R_y] on the constraint v_y = -ICR_x omega, static loads.

    Parameters
    ----------
    pp : (N_PLATFORM,) float64
        Platform kernel row.
    v_x, omega : float
        Body velocity [m/s, rad/s].
    icr_x_m : float
        ICR_x [m].

    Returns
    -------
    R_x, R_w : float
        [N], [N m].
    """
    a = pp[P_a]
    z_l, z_r, z_f, z_b = static_side_loads(pp)
    t = 0.5 * pp[P_w]
    R_x, R_y, M_r = resistances(pp[P_c_rr], pp[P_mu_y], pp[P_v_sx], pp[P_v_sy], a, pp[P_L] - a,
                                v_x, -icr_x_m * omega, omega, z_l, z_r, z_f, z_b, t, -t)
    return R_x, M_r - icr_x_m * R_y


@kernel
def computed_torque(pp, v_x, omega, u_x, u_w, icr_x_m, R_x, R_w):
    """Eq. (7): tau = B̄^-1 (M̄ u + C̄ v + R̄), without saturation.

    Parameters
    ----------
    pp : (N_PLATFORM,) float64
        Platform kernel row.
    v_x, omega : float
        Body velocity [m/s, rad/s].
    u_x, u_w : float
        Commanded acceleration u [m/s^2, rad/s^2].
    icr_x_m : float
        ICR_x [m].
    R_x, R_w : float
        R̄ [N, N m] (:func:`reduced_resistance`, at v or at v_c).

    Returns
    -------
    tau_L, tau_R : float
        Motor torques [N m]; B̄^-1 = (r / 2) [[1, -1/t], [1, 1/t]].
    """
    m = pp[P_m]
    Q_x = m * u_x + m * icr_x_m * omega * omega + R_x
    Q_w = (pp[P_I] + m * icr_x_m * icr_x_m) * u_w - m * icr_x_m * omega * v_x + R_w
    half_r, inv_t = 0.5 * pp[P_r], 2.0 / pp[P_w]
    return half_r * (Q_x - inv_t * Q_w), half_r * (Q_x + inv_t * Q_w)


@kernel
def rigid_acceleration(pp, c_x, v_x, omega, tau_L, tau_R, icr_x_m, z_l, z_r, z_f, z_b, y_l,
                       F_y_n, M_z_nm):
    """Forward reduced model: v̇ = M̄^-1 (B̄ tau - C̄ v - R̄ + S^T F_ext) (Eq. (6)).

    Parameters
    ----------
    pp : (N_PLATFORM,) float64
        Platform kernel row.
    c_x : float
        Longitudinal resistance coefficient (c_rr, or mu_x for Eq. (2) literally) [-].
    v_x, omega : float
        Body velocity [m/s, rad/s]; v_y = -ICR_x omega.
    tau_L, tau_R : float
        Applied motor torques [N m].
    icr_x_m : float
        ICR_x [m].
    z_l, z_r, z_f, z_b, y_l : float
        Side and axle loads [N], left wheel line [m] (right: y_l - w; W_L of Eq. (15)).
    F_y_n, M_z_nm : float
        External lateral body force [N] and yaw moment about the CM [N m]; S^T projects them
        to M_z - ICR_x F_y (the constraint force carries the rest: no sliding here).

    Returns
    -------
    v_x_dot, omega_dot : float
        [m/s^2], [rad/s^2].
    """
    m, r, a = pp[P_m], pp[P_r], pp[P_a]
    y_r = y_l - pp[P_w]
    R_x, R_y, M_r = resistances(c_x, pp[P_mu_y], pp[P_v_sx], pp[P_v_sy], a, pp[P_L] - a, v_x,
                                -icr_x_m * omega, omega, z_l, z_r, z_f, z_b, y_l, y_r)
    Q_x = (tau_L + tau_R) / r - R_x - m * icr_x_m * omega * omega
    Q_w = ((-y_l * tau_L - y_r * tau_R) / r + M_z_nm - icr_x_m * F_y_n - M_r + icr_x_m * R_y
           + m * icr_x_m * omega * v_x)
    return Q_x / m, Q_w / (pp[P_I] + m * icr_x_m * icr_x_m)


@kernel
def slip_ratio(r_m, omega_wheel, v_x_wheel, v_reg_mps):
    """Signed longitudinal slip ratio lambda = (r omega - v) / (r omega), Eq. (9).

    Eq. (9) prints |r omega - v| / (r omega), which loses the sign between driving and braking;
    we keep it. Near r omega = 0 the denominator is held at +-v_reg_mps (sign of r omega).
    """
    rw = r_m * omega_wheel
    return (rw - v_x_wheel) / np.copysign(max(abs(rw), v_reg_mps), rw)


@kernel
def icr_from_velocity(v_x, v_y, omega, eps):
    """ICR in the body frame, Eq. (8): (ICR_x, ICR_y) = (-v_y / omega, v_x / omega) [m];
    both NaN where |omega| < eps [rad/s] (straight motion: ICR at infinity)."""
    if abs(omega) >= eps:
        return -v_y / omega, v_x / omega
    return np.nan, np.nan

