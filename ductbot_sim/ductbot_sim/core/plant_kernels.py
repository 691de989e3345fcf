"""The plant's compiled kernels: both fidelities' right-hand sides, the RK4 control period, truth.

Lanes: the RK4 advances a block of up to ``LANES`` elements of one fidelity and one number of
substeps together (:func:`block_period`); a lane's numbers live at ``[row * LANES + lane]`` of
the block's flat workspaces (``par``: the plant rows transposed, the held loads and torques;
``ys``: y, the stage argument, k1..k4), so the slip right-hand side over the lanes
(:func:`rhs_lanes`) is a loop LLVM turns into SIMD instructions (4 lanes of AVX2). Each lane
does the same IEEE operations whatever the block's size or its place in it (no fast-math, no
reduction across lanes), so an element's result does not depend on its batch.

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
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.jit import inline_kernel, kernel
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
from ductbot_control.core.vector_math import max3, tanh
from ductbot_sim.core.brush import N_BRUSH, N_PLATFORM, brush_components, brush_terms

__all__ = ["LANES", "N_PAR", "N_PLANT", "N_STATE", "N_Y", "block_period", "lane_blocks",
           "lane_workspace", "loads_lanes", "rhs_lanes", "saturate", "step_all", "substep_loads",
           "truth", "truth_all"]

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
# lanes of a block (two AVX2 vectors of float64)
LANES = 8
# par rows: the plant row, the held substep loads (substep_loads), the saturated torques, the
# wheel speeds and angles of the last substep, the period's r_n, the period's start time
W_LOADS = N_PLANT
W_TAU_L, W_TAU_R = W_LOADS + 7, W_LOADS + 8
W_WL, W_WR, W_THL, W_THR, W_RN, W_T0 = range(W_LOADS + 9, W_LOADS + 15)
N_PAR = W_LOADS + 15
# ys rows (N_Y each): y, the stage argument, k1..k4
S_Y, S_TMP, S_K1, S_K2, S_K3, S_K4 = (i * N_Y for i in range(6))
N_YS = 6 * N_Y

@kernel
def saturate(tau_nm, tau_max_nm):
    """Applied motor torque: clip to +-tau_max_nm; NaN (no valid command) -> 0 [N m]."""
    if tau_nm != tau_nm:
        return 0.0
    return min(max(tau_nm, -tau_max_nm), tau_max_nm)


@inline_kernel
def _held_loads(row, n, j, t_s, r_n):
    """:func:`substep_loads` of lane j of a transposed block of rows (``brush.brush_terms``)."""
    _, _, _, z_l, z_r, f_y, W_L = brush_terms(row, n, j, t_s, r_n)
    z = z_l + z_r
    L, a = row[P_L * n + j], row[P_a * n + j]
    return z_l, z_r, (L - a) / L * z, a / L * z, -f_y, -row[P_x_joint * n + j] * f_y, W_L


@kernel
def substep_loads(row, t_s, r_n):
    """Held inputs of one physics substep: side loads z_l, z_r, axle loads z_f, z_b [N], the
    brush body force F_y [N] and yaw moment M_z [N m], the left wheel line y_L = W_L [m]."""
    return _held_loads(row, 1, 0, t_s, r_n)


@kernel
def loads_lanes(par, k, n_lanes):
    """:func:`substep_loads` of substep k of every lane into par's load rows (a SIMD loop: the
    same operations as the scalar kernel, so the same numbers)."""
    n = LANES
    for j in range(n_lanes):
        t_s = par[W_T0 * n + j] + par[K_PHYSICS_DT * n + j] * k
        (par[W_LOADS * n + j], par[(W_LOADS + 1) * n + j], par[(W_LOADS + 2) * n + j],
         par[(W_LOADS + 3) * n + j], par[(W_LOADS + 4) * n + j], par[(W_LOADS + 5) * n + j],
         par[(W_LOADS + 6) * n + j]) = _held_loads(par, n, j, t_s, par[W_RN * n + j])


@inline_kernel
def _slip_rhs(par, src, dst, j):
    """Slip right-hand side ẏ of lane j: y at rows ``src`` of ``ys``, ẏ to rows ``dst``.

    Per side s the slip ratio lambda_s = (r w_s - v_cs) / max(|r w_s|, |v_cs|, v_reg),
    traction T_s = mu_x z_s tanh(C_s lambda_s / mu_x), the wheels' resistances from
    ``model.resistances`` (actual v_y), Newton-Euler in the body frame (see module docstring)
    and J_side w_s_dot = tau_s - r T_s.
    """
    n = LANES
    z_l, z_r = par[W_LOADS * n + j], par[(W_LOADS + 1) * n + j]
    z_f, z_b = par[(W_LOADS + 2) * n + j], par[(W_LOADS + 3) * n + j]
    F_y, M_z, y_l = (par[(W_LOADS + 4) * n + j], par[(W_LOADS + 5) * n + j],
                     par[(W_LOADS + 6) * n + j])
    c, s = src[2 * n + j], src[3 * n + j]
    v_x, v_y, w = src[4 * n + j], src[5 * n + j], src[6 * n + j]
    a, r, m = par[P_a * n + j], par[P_r * n + j], par[P_m * n + j]
    y_r = y_l - par[P_w * n + j]
    mu_x, v_reg = par[P_mu_x * n + j], par[P_v_slip_reg * n + j]
    cs_mu = par[P_C_s * n + j] / mu_x
    v_cl, v_cr = v_x - w * y_l, v_x - w * y_r
    rw_l, rw_r = r * src[7 * n + j], r * src[8 * n + j]
    T_L = mu_x * z_l * tanh(cs_mu * (rw_l - v_cl) / max3(abs(rw_l), abs(v_cl), v_reg))
    T_R = mu_x * z_r * tanh(cs_mu * (rw_r - v_cr) / max3(abs(rw_r), abs(v_cr), v_reg))
    R_x, R_y, M_r = resistances(par[P_c_rr * n + j], par[P_mu_y * n + j], par[P_v_sx * n + j],
                                par[P_v_sy * n + j], a, par[P_L * n + j] - a, v_x, v_y, w, z_l,
                                z_r, z_f, z_b, y_l, y_r)
    J_side = par[P_J_side * n + j]
    dst[j] = c * v_x - s * v_y
    dst[n + j] = s * v_x + c * v_y
    dst[2 * n + j] = -s * w
    dst[3 * n + j] = c * w
    dst[4 * n + j] = (T_L + T_R - R_x) / m + w * v_y
    dst[5 * n + j] = (F_y - R_y) / m - w * v_x
    dst[6 * n + j] = (M_z - M_r - y_l * T_L - y_r * T_R) / par[P_I * n + j]
    dst[7 * n + j] = (par[W_TAU_L * n + j] - r * T_L) / J_side
    dst[8 * n + j] = (par[W_TAU_R * n + j] - r * T_R) / J_side


@kernel
def rhs_lanes(par, src, dst, n_lanes):
    """:func:`_slip_rhs` of lanes 0 <= j < n_lanes (a SIMD loop): y (N_Y * LANES,) in
    ``src``, ẏ into ``dst``; parameters, held loads and torques from ``par`` (N_PAR * LANES,)."""
    for j in range(n_lanes):
        _slip_rhs(par, src, dst, j)


@kernel
def _rigid_rhs(row, par, src, dst, j):
    """Rigid right-hand side of lane j (``model.rigid_acceleration`` at the row's ICR_x)."""
    n = LANES
    c, s, v_x, w = src[2 * n + j], src[3 * n + j], src[4 * n + j], src[6 * n + j]
    icr = row[K_ICR_X]
    v_y = -icr * w
    dst[4 * n + j], dst[6 * n + j] = rigid_acceleration(
        row, row[P_c_rr], v_x, w, par[W_TAU_L * n + j], par[W_TAU_R * n + j], icr,
        par[W_LOADS * n + j], par[(W_LOADS + 1) * n + j], par[(W_LOADS + 2) * n + j],
        par[(W_LOADS + 3) * n + j], par[(W_LOADS + 6) * n + j], par[(W_LOADS + 4) * n + j],
        par[(W_LOADS + 5) * n + j])
    dst[5 * n + j] = dst[7 * n + j] = dst[8 * n + j] = 0.0
    dst[j] = c * v_x - s * v_y
    dst[n + j] = s * v_x + c * v_y
    dst[2 * n + j] = -s * w
    dst[3 * n + j] = c * w


@kernel
def _stage(prows, members, n_lanes, par, src, dst):
    """Right-hand side of every lane of the block (its fidelity is the first lane's)."""
    if par[K_FIDELITY * LANES] == 0.0:
        for j in range(n_lanes):
            _rigid_rhs(prows[members[j]], par, src, dst, j)
    else:
        rhs_lanes(par, src, dst, n_lanes)


@kernel
def _axpy(par, y, k, out, scale, n_lanes):
    """out = y + scale h k on every row and lane (h: each lane's physics step)."""
    n = LANES
    for i in range(N_Y):
        for j in range(n_lanes):
            out[i * n + j] = y[i * n + j] + (scale * par[K_PHYSICS_DT * n + j]) * k[i * n + j]


@kernel
def _wheels(par, y, n_lanes, first):
    """Wheel speeds [rad/s] of every lane (integrated (slip) or rolling on y = +-w/2 (rigid));
    after a substep (``first`` False) the wheel angles advance by the trapezoidal rule."""
    n = LANES
    for j in range(n_lanes):
        if par[K_FIDELITY * n + j] == 0.0:
            half_w, r = 0.5 * par[P_w * n + j], par[P_r * n + j]
            w_L, w_R = (y[4 * n + j] - half_w * y[6 * n + j]) / r, (
                y[4 * n + j] + half_w * y[6 * n + j]) / r
        else:
            w_L, w_R = y[7 * n + j], y[8 * n + j]
        if not first:
            h2 = 0.5 * par[K_PHYSICS_DT * n + j]
            par[W_THL * n + j] += h2 * (par[W_WL * n + j] + w_L)
            par[W_THR * n + j] += h2 * (par[W_WR * n + j] + w_R)
        par[W_WL * n + j], par[W_WR * n + j] = w_L, w_R


def lane_blocks(fidelity: ArrayLike, n_sub: ArrayLike, width: int = LANES
                ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Blocks of at most ``width`` (<= LANES) elements of equal (fidelity, n_sub), in batch
    order within each group: (members (n_blocks, LANES), n_lanes (n_blocks,), n_sub
    (n_blocks,)) for :func:`block_period`."""
    if not 1 <= width <= LANES:
        raise ValueError(f"lane width must be in 1..{LANES}, got {width}")
    groups: dict[tuple[float, int], list[int]] = {}
    for b, (fid, n) in enumerate(zip(np.asarray(fidelity, float).tolist(),
                                     np.asarray(n_sub, int).tolist(), strict=True)):
        groups.setdefault((fid, n), []).append(b)
    blocks = [(key[1], idx[i:i + width]) for key, idx in groups.items()
              for i in range(0, len(idx), width)]
    members = np.zeros((len(blocks), LANES), dtype=np.int64)
    for i, (_, idx) in enumerate(blocks):
        members[i, :len(idx)] = idx
    return (members, np.array([len(idx) for _, idx in blocks], dtype=np.int64),
            np.array([n for n, _ in blocks], dtype=np.int64))


@kernel
def lane_workspace(prows, members, n_lanes):
    """The workspaces of a block: ``par`` (N_PAR * LANES,) with the plant rows of
    ``prows[members[j]]`` transposed in, ``ys`` (N_YS * LANES,)."""
    par = np.zeros(N_PAR * LANES)
    for j in range(n_lanes):
        for i in range(N_PLANT):
            par[i * LANES + j] = prows[members[j], i]
    return par, np.zeros(N_YS * LANES)


@kernel
def block_period(prows, members, n_lanes, par, ys, xs, tau_cmd, r_n, n_sub):
    """Advance the state rows ``xs[members[j]]`` (N_STATE,) of lanes j < n_lanes in place by
    ``n_sub`` RK4 substeps of their physics_dt_s, torques ``tau_cmd[j]`` (2,) saturated and
    held, ``r_n[j]`` held (Eq. (13)); ``par``, ``ys`` from :func:`lane_workspace`."""
    n = LANES
    k1, k2 = ys[S_K1 * n:(S_K1 + N_Y) * n], ys[S_K2 * n:(S_K2 + N_Y) * n]
    k3, k4 = ys[S_K3 * n:(S_K3 + N_Y) * n], ys[S_K4 * n:(S_K4 + N_Y) * n]
    y, tmp = ys[S_Y * n:(S_Y + N_Y) * n], ys[S_TMP * n:(S_TMP + N_Y) * n]
    for j in range(n_lanes):
        xs_j = xs[members[j]]
        tau_max = par[P_tau_max * n + j]
        par[W_TAU_L * n + j] = saturate(tau_cmd[j, 0], tau_max)
        par[W_TAU_R * n + j] = saturate(tau_cmd[j, 1], tau_max)
        par[W_RN * n + j] = r_n[j]
        par[W_T0 * n + j] = xs_j[X_T]
        phi0 = xs_j[X_YAW]
        y[j], y[n + j], y[2 * n + j], y[3 * n + j] = xs_j[X_X], xs_j[X_Y], np.cos(phi0), np.sin(
            phi0)
        y[4 * n + j], y[5 * n + j], y[6 * n + j] = xs_j[X_VX], xs_j[X_VY], xs_j[X_W]
        y[7 * n + j], y[8 * n + j] = xs_j[X_WL], xs_j[X_WR]
        par[W_THL * n + j], par[W_THR * n + j] = xs_j[X_THL], xs_j[X_THR]
    _wheels(par, y, n_lanes, True)
    for k in range(n_sub):
        loads_lanes(par, k, n_lanes)
        _stage(prows, members, n_lanes, par, y, k1)
        _axpy(par, y, k1, tmp, 0.5, n_lanes)
        _stage(prows, members, n_lanes, par, tmp, k2)
        _axpy(par, y, k2, tmp, 0.5, n_lanes)
        _stage(prows, members, n_lanes, par, tmp, k3)
        _axpy(par, y, k3, tmp, 1.0, n_lanes)
        _stage(prows, members, n_lanes, par, tmp, k4)
        for i in range(N_Y):
            for j in range(n_lanes):
                h6 = par[K_PHYSICS_DT * n + j] / 6.0
                y[i * n + j] = y[i * n + j] + h6 * (k1[i * n + j] + 2.0 * (
                    k2[i * n + j] + k3[i * n + j]) + k4[i * n + j])
        _wheels(par, y, n_lanes, False)
    for j in range(n_lanes):
        xs_j = xs[members[j]]
        phi0, c1, s1 = xs_j[X_YAW], y[2 * n + j], y[3 * n + j]
        c0, s0 = np.cos(phi0), np.sin(phi0)
        xs_j[X_X], xs_j[X_Y], xs_j[X_VX], xs_j[X_W] = y[j], y[n + j], y[4 * n + j], y[6 * n + j]
        # unwrapped yaw: phi0 + the period's rotation angle (|omega dt_s| < pi assumed)
        xs_j[X_YAW] = phi0 + np.arctan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
        if par[K_FIDELITY * n + j] == 0.0:
            xs_j[X_VY] = -par[K_ICR_X * n + j] * y[6 * n + j]
        else:
            xs_j[X_VY] = y[5 * n + j]
        xs_j[X_WL], xs_j[X_WR] = par[W_WL * n + j], par[W_WR * n + j]
        xs_j[X_THL], xs_j[X_THR] = par[W_THL * n + j], par[W_THR * n + j]
        xs_j[X_T] = xs_j[X_T] + n_sub * par[K_PHYSICS_DT * n + j]
        xs_j[X_RN] = r_n[j]


@kernel
def step_all(row, xs, tau, r_n, n_sub):
    """:func:`block_period` for every state row of xs (N, N_STATE) with torques tau (N, 2),
    one plant row for all, in blocks of LANES."""
    n_el = xs.shape[0]
    prows = np.empty((n_el, row.shape[0]))
    for b in range(n_el):
        prows[b] = row
    members = np.arange(min(LANES, n_el))
    par, ys = lane_workspace(prows, members, members.shape[0])
    for b0 in range(0, n_el, LANES):
        n_lanes = min(LANES, n_el - b0)
        block_period(prows, members[:n_lanes] + b0, n_lanes, par, ys, xs, tau[b0:b0 + n_lanes],
                     r_n[b0:b0 + n_lanes], n_sub)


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

