"""The plant's compiled kernels: both fidelities' right-hand sides, the RK4 control period, truth.

Row layouts: the plant row (``plant.plant_row``) holds the platform row (``params.P_*``), the
brush row (``brush.B_*``), then ``K_FIDELITY`` (0 rigid, 1 slip), ``K_ICR_X``,
``K_PHYSICS_DT``; the state row holds the ``PlantState`` fields in order (``X_*``). The RK4
integrates y = (x, y, cos φ, sin φ, v_x, v_y, ω, ω_L, ω_R) (``N_Y``). Equations:
``ductbot_sim.core.plant`` (module docstring) and docs/model.md §6-7; the rigid fidelity's
right-hand side is ``model.rigid_acceleration``, both fidelities' resistances
``model.resistances``.

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eqs. (1)-(15).
"""

from __future__ import annotations

import numpy as np

from ductbot_control.core.jit import kernel
from ductbot_control.core.model import (
    icr_from_velocity,
    resistances,
    rigid_acceleration,
    slip_ratio,
)
from ductbot_control.core.params import (
    P_I,
    P_L,
    P_a,
    P_c_rr,
    P_C_s,
    P_J_side,
    P_m,
    P_mu_x,
    P_mu_y,
    P_r,
    P_tau_max,
    P_v_slip_reg,
    P_v_sx,
    P_v_sy,
    P_w,
    P_x_joint,
)
from ductbot_sim.core.brush import N_BRUSH, N_PLATFORM, brush_components

__all__ = ["N_PLANT", "N_STATE", "N_Y", "plant_period", "rhs", "saturate", "step_all",
           "substep_loads", "truth", "truth_all"]

# Eq. (9) slip ratio reported as truth: regularised only in a +-1 mm/s band around r omega = 0.
_SLIP_REPORT_REG_MPS = 1e-3
# plant row: platform, brush, then these (fidelity 0 rigid / 1 slip)
K_FIDELITY, K_ICR_X, K_PHYSICS_DT = range(N_PLATFORM + N_BRUSH, N_PLATFORM + N_BRUSH + 3)
N_PLANT = N_PLATFORM + N_BRUSH + 3
# state row: the PlantState fields in order
(X_X, X_Y, X_YAW, X_VX, X_VY, X_W, X_WL, X_WR, X_THL, X_THR, X_T, X_RN) = range(12)
N_STATE = 12
# integrated vector of the RK4: x, y, cos yaw, sin yaw, v_x, v_y, omega, omega_L, omega_R
N_Y = 9

@kernel
def saturate(tau_nm, tau_max_nm):
    """Applied motor torque: clip to +-tau_max_nm; NaN (no valid command) -> 0 [N m]."""
    if tau_nm != tau_nm:
        return 0.0
    return min(max(tau_nm, -tau_max_nm), tau_max_nm)


@kernel
def substep_loads(row, t_s, r_n):
    """Held inputs of one physics substep: side loads z_l, z_r, axle loads z_f, z_b [N], the
    brush body force F_y [N] and yaw moment M_z [N m], the left wheel line y_L = W_L [m]."""
    _, _, _, z_l, z_r, f_y, W_L = brush_components(row, t_s, r_n)
    z = z_l + z_r
    L, a = row[P_L], row[P_a]
    return z_l, z_r, (L - a) / L * z, a / L * z, -f_y, -row[P_x_joint] * f_y, W_L


@kernel
def rhs(row, y, loads, tau_L, tau_R, out):
    """Right-hand side ẏ of the integrated vector y (N_Y,) for the row's fidelity.

    Slip: per side s the slip ratio lambda_s = (r w_s - v_cs) / max(|r w_s|, |v_cs|, v_reg),
    traction T_s = mu_x z_s tanh(C_s lambda_s / mu_x), the wheels' resistances from
    ``model.resistances`` (actual v_y), Newton-Euler in the body frame (see module docstring)
    and J_side w_s_dot = tau_s - r T_s. Rigid: ``model.rigid_acceleration`` at the row's ICR_x.
    """
    z_l, z_r, z_f, z_b, F_y, M_z, y_l = loads
    c, s, v_x, v_y, w = y[2], y[3], y[4], y[5], y[6]
    a, r, m = row[P_a], row[P_r], row[P_m]
    if row[K_FIDELITY] == 0.0:
        icr = row[K_ICR_X]
        v_y = -icr * w
        out[4], out[6] = rigid_acceleration(row, row[P_c_rr], v_x, w, tau_L, tau_R, icr, z_l,
                                            z_r, z_f, z_b, y_l, F_y, M_z)
        out[5] = out[7] = out[8] = 0.0
    else:
        y_r = y_l - row[P_w]
        mu_x, v_reg = row[P_mu_x], row[P_v_slip_reg]
        cs_mu = row[P_C_s] / mu_x
        v_cl, v_cr = v_x - w * y_l, v_x - w * y_r
        rw_l, rw_r = r * y[7], r * y[8]
        T_L = mu_x * z_l * np.tanh(cs_mu * (rw_l - v_cl) / max(abs(rw_l), abs(v_cl), v_reg))
        T_R = mu_x * z_r * np.tanh(cs_mu * (rw_r - v_cr) / max(abs(rw_r), abs(v_cr), v_reg))
        R_x, R_y, M_r = resistances(row[P_c_rr], row[P_mu_y], row[P_v_sx], row[P_v_sy], a,
                                    row[P_L] - a, v_x, v_y, w, z_l, z_r, z_f, z_b, y_l, y_r)
        out[4] = (T_L + T_R - R_x) / m + w * v_y
        out[5] = (F_y - R_y) / m - w * v_x
        out[6] = (M_z - M_r - y_l * T_L - y_r * T_R) / row[P_I]
        out[7] = (tau_L - r * T_L) / row[P_J_side]
        out[8] = (tau_R - r * T_R) / row[P_J_side]
    out[0], out[1] = c * v_x - s * v_y, s * v_x + c * v_y
    out[2], out[3] = -s * w, c * w


@kernel
def _wheel_speeds(row, y):
    """Wheel speeds [rad/s]: integrated (slip) or rolling on the nominal lines y = +-w/2."""
    if row[K_FIDELITY] == 0.0:
        half_w, r = 0.5 * row[P_w], row[P_r]
        return (y[4] - half_w * y[6]) / r, (y[4] + half_w * y[6]) / r
    return y[7], y[8]


@kernel
def plant_period(row, xs, tau_L_cmd, tau_R_cmd, r_n, n_sub, work):
    """Advance one element's state row ``xs`` (N_STATE,) in place by ``n_sub`` RK4 substeps of
    the row's physics_dt_s, torques saturated and held, ``r_n`` held (Eq. (13)); ``work`` is a
    (6, N_Y) scratch array."""
    tau_max = row[P_tau_max]
    tau_L, tau_R = saturate(tau_L_cmd, tau_max), saturate(tau_R_cmd, tau_max)
    h = row[K_PHYSICS_DT]
    h2, h6 = 0.5 * h, h / 6.0
    y, tmp, k1, k2, k3, k4 = work[0], work[1], work[2], work[3], work[4], work[5]
    phi0, t0 = xs[X_YAW], xs[X_T]
    c0, s0 = np.cos(phi0), np.sin(phi0)
    y[0], y[1], y[2], y[3] = xs[X_X], xs[X_Y], c0, s0
    y[4], y[5], y[6], y[7], y[8] = xs[X_VX], xs[X_VY], xs[X_W], xs[X_WL], xs[X_WR]
    th_L, th_R = xs[X_THL], xs[X_THR]
    w_L, w_R = _wheel_speeds(row, y)
    for k in range(n_sub):
        loads = substep_loads(row, t0 + h * k, r_n)
        rhs(row, y, loads, tau_L, tau_R, k1)
        for i in range(N_Y):
            tmp[i] = y[i] + h2 * k1[i]
        rhs(row, tmp, loads, tau_L, tau_R, k2)
        for i in range(N_Y):
            tmp[i] = y[i] + h2 * k2[i]
        rhs(row, tmp, loads, tau_L, tau_R, k3)
        for i in range(N_Y):
            tmp[i] = y[i] + h * k3[i]
        rhs(row, tmp, loads, tau_L, tau_R, k4)
        for i in range(N_Y):
            y[i] = y[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        # wheel angles (display only): trapezoidal rule on the wheel speeds
        w_L0, w_R0 = w_L, w_R
        w_L, w_R = _wheel_speeds(row, y)
        th_L, th_R = th_L + h2 * (w_L0 + w_L), th_R + h2 * (w_R0 + w_R)
    c1, s1 = y[2], y[3]
    xs[X_X], xs[X_Y], xs[X_VX], xs[X_W] = y[0], y[1], y[4], y[6]
    # unwrapped yaw: phi0 + the period's rotation angle (|omega dt_s| < pi assumed)
    xs[X_YAW] = phi0 + np.arctan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
    if row[K_FIDELITY] == 0.0:
        xs[X_VY] = -row[K_ICR_X] * y[6]
    else:
        xs[X_VY] = y[5]
    xs[X_WL], xs[X_WR] = w_L, w_R
    xs[X_THL], xs[X_THR] = th_L, th_R
    xs[X_T] = t0 + n_sub * h
    xs[X_RN] = r_n


@kernel
def step_all(row, xs, tau, r_n, n_sub):
    """:func:`plant_period` for every state row of xs (N, N_STATE) with torques tau (N, 2)."""
    work = np.empty((6, N_Y))
    for b in range(xs.shape[0]):
        plant_period(row, xs[b], tau[b, 0], tau[b, 1], r_n[b], n_sub, work)


@kernel
def truth(row, xs, out):
    """Eq. (9) slip ratios (wheels 1-4) and Eq. (8) ICR (x, y) at a state row, into out (6,)."""
    v_x, w = xs[X_VX], xs[X_W]
    if row[K_FIDELITY] == 0.0:
        icr = row[K_ICR_X]
        out[0] = out[1] = out[2] = out[3] = 0.0
        _, out[5] = icr_from_velocity(v_x, -icr * w, w, 1e-6)
        out[4] = icr if out[5] == out[5] else np.nan
        return
    y_l = brush_components(row, xs[X_T], xs[X_RN])[6]
    r = row[P_r]
    lam_L = slip_ratio(r, xs[X_WL], v_x - w * y_l, _SLIP_REPORT_REG_MPS)
    lam_R = slip_ratio(r, xs[X_WR], v_x - w * (y_l - row[P_w]), _SLIP_REPORT_REG_MPS)
    out[0], out[1], out[2], out[3] = lam_L, lam_R, lam_R, lam_L
    out[4], out[5] = icr_from_velocity(v_x, xs[X_VY], w, 1e-6)


@kernel
def truth_all(row, xs, out):
    """:func:`truth` for every state row of xs (N, N_STATE) into out (N, 6)."""
    for b in range(xs.shape[0]):
        truth(row, xs[b], out[b])

