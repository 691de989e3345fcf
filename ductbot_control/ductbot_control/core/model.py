"""Consistent reduced dynamic model of the skid-steered platform, paper Eqs. (1)-(9).

Kozlowski & Pazderski (2004) model written at the centre of mass (CM):

    q = [X, Y, phi]            CM pose in the world frame [m, m, rad]
    v = [v_x, omega]           body forward speed [m/s], yaw rate [rad/s]
    v_y + ICR_x omega = 0      constraint: the body point x = ICR_x does not slide sideways
    q_dot = S(q) v             S = [[cos, ICR_x sin], [sin, -ICR_x cos], [0, 1]]       (Eqs. 3-4)
    A(q) q_dot = 0             A = [-sin, cos, ICR_x],  A S = 0                        (Eq. 5)
    M q_ddot + F = E tau + A^T lambda,  M = diag(m, m, I)                              (Eq. 1)
    Mbar v_dot + Cbar(v) v + Rbar(v) = Bbar tau                                       (Eq. 6)
        Mbar = S^T M S = diag(m, I + m ICR_x^2)
        Cbar v = S^T M S_dot v = [m ICR_x omega^2, -m ICR_x omega v_x]
        Rbar = S^T F = [R_x, M_r - ICR_x R_y]
        Bbar = S^T E = (1/r) [[1, 1], [-t, t]],  tau = [tau_L, tau_R]
    tau = Bbar^-1 (Mbar u + Cbar v + Rbar)                                            (Eq. 7)

The printed S (Eq. 4) and A (Eq. 5) give A S != 0, and the printed M's couplings m ICR_x sin(phi)
belong to a reference point displaced by ICR_x from the CM (which would also need I + m ICR_x^2);
we use the CM form above (docs/model.md).

Resistances (F of Eq. (1)) are returned as *resistances*: the negatives of the ground forces on
the body, body frame, moment about the CM. Each wheel i at body position (x_i, y_i) with load F_zi
and contact velocity (v_x - omega y_i, v_y + omega x_i) resists with
    R_xi = c_x F_zi tanh(v_cx / v_sx),  R_yi = mu_y F_zi tanh(v_cy / v_sy),
    M_r = sum_i x_i R_yi - y_i R_xi,
instead of Eq. (2)'s hand-signed sums (its F_y = mu_y m g / L (...) has units N/m). c_x is the
rolling resistance c_rr (default) or a Coulomb mu_x (Eq. (2) literally). tanh replaces sgn: it
saturates faster than Eq. (12)'s arctan, so the creep under a sub-breakaway force stays small.

Wheels: 1 FL, 2 FR, 3 RR, 4 RL (Eq. (10)); arrays broadcast as (..., n).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.params import PlatformParams

__all__ = [
    "A_matrix",
    "S_matrix",
    "computed_torque",
    "computed_torque_from_resistance",
    "coriolis_vector",
    "icr_from_velocity",
    "input_matrix",
    "reduced_mass_matrix",
    "reduced_resistance",
    "resistive_forces",
    "rigid_acceleration",
    "slip_ratio",
    "stack_last",
    "wheel_positions_m",
]

Array = NDArray[np.float64]


def stack_last(*arrays: ArrayLike) -> Array:
    """``np.stack(np.broadcast_arrays(*arrays), axis=-1)`` as float, shape (..., n), without the
    intermediate views (a hot path: 0-d inputs, the usual case for one platform, cost ~1 us)."""
    arrs = [np.asarray(a, float) for a in arrays]
    if not any([a.ndim for a in arrs]):
        return np.array(arrs)
    out = np.empty(np.broadcast_shapes(*(a.shape for a in arrs)) + (len(arrs),))
    for i, a in enumerate(arrs):
        out[..., i] = a
    return out


# nominal wheel positions and static loads per params object (identity-keyed: hashing the
# many-field frozen dataclass per call would cost as much as computing them)
_NOMINAL: dict[int, tuple[PlatformParams, Array, Array]] = {}


def _nominal(params: PlatformParams) -> tuple[Array, Array]:
    """Read-only (wheel_positions_m(params), params.static_wheel_loads_n)."""
    entry = _NOMINAL.get(id(params))
    if entry is None or entry[0] is not params:
        if len(_NOMINAL) > 64:
            _NOMINAL.clear()
        pos = _wheel_positions(params, params.t_m)
        loads = np.array(params.static_wheel_loads_n, float)
        pos.flags.writeable = loads.flags.writeable = False
        entry = _NOMINAL[id(params)] = (params, pos, loads)
    return entry[1], entry[2]


def S_matrix(phi: ArrayLike, icr_x_m: ArrayLike) -> Array:
    """Kinematic matrix S(q), q_dot = S v, shape (..., 3, 2) (Eqs. (3)-(4), CM form)."""
    phi, icr = np.broadcast_arrays(np.asarray(phi, float), np.asarray(icr_x_m, float))
    c, s = np.cos(phi), np.sin(phi)
    out = np.zeros(phi.shape + (3, 2))
    out[..., 0, 0], out[..., 0, 1] = c, icr * s
    out[..., 1, 0], out[..., 1, 1] = s, -icr * c
    out[..., 2, 1] = 1.0
    return out


def A_matrix(phi: ArrayLike, icr_x_m: ArrayLike) -> Array:
    """Constraint matrix A(q), A q_dot = 0, shape (..., 1, 3) (Eq. (5))."""
    phi, icr = np.broadcast_arrays(np.asarray(phi, float), np.asarray(icr_x_m, float))
    return np.stack([-np.sin(phi), np.cos(phi), icr], axis=-1)[..., None, :]


def reduced_mass_matrix(params: PlatformParams, icr_x_m: ArrayLike) -> Array:
    """Mbar = S^T M S = diag(m, I + m ICR_x^2), shape (..., 2, 2)."""
    icr = np.asarray(icr_x_m, float)
    out = np.zeros(icr.shape + (2, 2))
    out[..., 0, 0] = params.m_kg
    out[..., 1, 1] = params.I_kgm2 + params.m_kg * icr**2
    return out


def coriolis_vector(params: PlatformParams, v: ArrayLike, icr_x_m: ArrayLike) -> Array:
    """Cbar(v) v = S^T M S_dot v = [m ICR_x omega^2, -m ICR_x omega v_x], shape (..., 2)."""
    v = np.asarray(v, float)
    icr = np.asarray(icr_x_m, float)
    v_x, omega = v[..., 0], v[..., 1]
    m = params.m_kg
    return stack_last(m * icr * omega**2, -m * icr * omega * v_x)


def input_matrix(params: PlatformParams) -> Array:
    """Bbar = S^T E = (1/r) [[1, 1], [-t, t]] for tau = [tau_L, tau_R], shape (2, 2)."""
    t = params.t_m
    return np.array([[1.0, 1.0], [-t, t]]) / params.r_m


def wheel_positions_m(params: PlatformParams, W_L_m: ArrayLike | None = None) -> Array:
    """Body-frame contact positions (x_i, y_i) rel. to the CM, wheels 1-4, shape (..., 4, 2).

    ``W_L_m`` is Eq. (15)'s distance from the left side to the CM (nominal t = w / 2): left
    wheels sit at y = W_L, right wheels at y = W_L - w.
    """
    if W_L_m is None:
        return _nominal(params)[0].copy()
    return _wheel_positions(params, W_L_m)


def _wheel_positions(params: PlatformParams, W_L_m: ArrayLike) -> Array:
    W_L = np.asarray(W_L_m, float)
    x_f, x_r = params.a_m, -(params.L_m - params.a_m)
    y_l, y_r = W_L, W_L - params.w_m
    out = np.empty(W_L.shape + (4, 2))
    out[..., :, 0] = (x_f, x_f, x_r, x_r)
    out[..., 0, 1], out[..., 1, 1], out[..., 2, 1], out[..., 3, 1] = y_l, y_r, y_r, y_l
    return out


def resistive_forces(
    params: PlatformParams,
    v_x: ArrayLike,
    v_y: ArrayLike,
    omega: ArrayLike,
    F_z_n: ArrayLike,
    *,
    coulomb_mu_x: float | None = None,
    W_L_m: ArrayLike | None = None,
) -> tuple[Array, Array, Array]:
    """Resistances (F_rx, F_ry, M_r) of the four contacts, body frame, about the CM.

    ``F_z_n`` (..., 4) are the wheel loads [N]; ``coulomb_mu_x`` replaces ``params.c_rr`` as the
    longitudinal coefficient (Eq. (2) literally uses mu_x). Signs: resistances, i.e. minus the
    ground forces on the body (the F of Eq. (1)).
    """
    c_x = params.c_rr if coulomb_mu_x is None else float(coulomb_mu_x)
    pos = _nominal(params)[0] if W_L_m is None else _wheel_positions(params, W_L_m)
    x_i, y_i = pos[..., 0], pos[..., 1]
    v_x = np.asarray(v_x, float)[..., None]
    v_y = np.asarray(v_y, float)[..., None]
    omega = np.asarray(omega, float)[..., None]
    F_z = np.asarray(F_z_n, float)
    R_x = c_x * F_z * np.tanh((v_x - omega * y_i) / params.v_sx_mps)
    R_y = params.mu_y * F_z * np.tanh((v_y + omega * x_i) / params.v_sy_mps)
    M_r = (x_i * R_y - y_i * R_x).sum(axis=-1)
    return R_x.sum(axis=-1), R_y.sum(axis=-1), M_r


def reduced_resistance(
    params: PlatformParams,
    v: ArrayLike,
    icr_x_m: ArrayLike,
    F_z_n: ArrayLike | None = None,
    *,
    coulomb_mu_x: float | None = None,
    W_L_m: ArrayLike | None = None,
) -> Array:
    """Rbar = S^T F = [R_x, M_r - ICR_x R_y] on the constraint v_y = -ICR_x omega, (..., 2)."""
    v = np.asarray(v, float)
    icr = np.asarray(icr_x_m, float)
    F_z = _nominal(params)[1] if F_z_n is None else F_z_n
    v_x, omega = v[..., 0], v[..., 1]
    R_x, R_y, M_r = resistive_forces(
        params, v_x, -icr * omega, omega, F_z, coulomb_mu_x=coulomb_mu_x, W_L_m=W_L_m
    )
    return stack_last(R_x, M_r - icr * R_y)


def computed_torque(
    params: PlatformParams,
    v: ArrayLike,
    u: ArrayLike,
    icr_x_m: ArrayLike,
    F_z_n: ArrayLike | None = None,
) -> Array:
    """Eq. (7): tau = Bbar^-1 (Mbar u + Cbar v + Rbar), tau = [tau_L, tau_R] [N m], (..., 2).

    ``u`` (..., 2) is the commanded v_dot; F_z_n defaults to the static loads (the controller
    never sees the brush). No saturation here: the plant clips to +-tau_max.
    """
    icr = np.asarray(icr_x_m, float)
    return computed_torque_from_resistance(
        params, v, u, icr, reduced_resistance(params, v, icr, F_z_n)
    )


def computed_torque_from_resistance(
    params: PlatformParams, v: ArrayLike, u: ArrayLike, icr_x_m: ArrayLike, Rbar: ArrayLike
) -> Array:
    """Eq. (7) with a given Rbar (..., 2) (:func:`reduced_resistance`), so a caller that also
    needs Rbar evaluates it once: tau = Bbar^-1 (Mbar u + Cbar v + Rbar), (..., 2)."""
    u = np.asarray(u, float)
    icr = np.asarray(icr_x_m, float)
    Mbar_u = stack_last(params.m_kg * u[..., 0], (params.I_kgm2 + params.m_kg * icr**2) * u[..., 1])
    Q = Mbar_u + coriolis_vector(params, v, icr) + np.asarray(Rbar, float)
    # Bbar^-1 = (r / 2) [[1, -1/t], [1, 1/t]]
    half_r, inv_t = 0.5 * params.r_m, 1.0 / params.t_m
    return stack_last(half_r * (Q[..., 0] - inv_t * Q[..., 1]),
                      half_r * (Q[..., 0] + inv_t * Q[..., 1]))


def rigid_acceleration(
    params: PlatformParams,
    v: ArrayLike,
    tau: ArrayLike,
    icr_x_m: ArrayLike,
    F_z_n: ArrayLike,
    external_body_force: ArrayLike | Sequence[float] = (0.0, 0.0, 0.0),
    *,
    coulomb_mu_x: float | None = None,
    W_L_m: ArrayLike | None = None,
) -> Array:
    """Forward reduced model: v_dot = Mbar^-1 (Bbar tau - Cbar v - Rbar + S^T F_ext), (..., 2).

    ``external_body_force`` (..., 3) = (F_x, F_y, M_z) applied to the body (body frame, moment
    about the CM). Its projection S^T gives [F_x, M_z - ICR_x F_y]: the rest of a lateral force
    is carried by the constraint force lambda (the wheels do not slide in this fidelity).
    The traction moment uses the (possibly shifted) wheel lines y_L = W_L, y_R = W_L - w.
    """
    tau = np.asarray(tau, float)
    icr = np.asarray(icr_x_m, float)
    ext = np.asarray(external_body_force, float)
    W_L = params.t_m if W_L_m is None else np.asarray(W_L_m, float)
    tau_L, tau_R = tau[..., 0], tau[..., 1]
    Q_x = (tau_L + tau_R) / params.r_m + ext[..., 0]
    Q_w = (-W_L * tau_L + (params.w_m - W_L) * tau_R) / params.r_m + ext[..., 2] - icr * ext[..., 1]
    Q = stack_last(Q_x, Q_w)
    Q = Q - coriolis_vector(params, v, icr) - reduced_resistance(
        params, v, icr, F_z_n, coulomb_mu_x=coulomb_mu_x, W_L_m=W_L_m
    )
    return np.stack(
        [Q[..., 0] / params.m_kg, Q[..., 1] / (params.I_kgm2 + params.m_kg * icr**2)], axis=-1
    )


def slip_ratio(
    r_m: float, omega_wheel: ArrayLike, v_x_wheel: ArrayLike, v_reg_mps: float = 1e-3
) -> Array:
    """Signed longitudinal slip ratio lambda = (r omega - v) / (r omega) (Eq. (9)).

    Eq. (9) prints |r omega - v| / (r omega), which loses the sign between driving (lambda > 0)
    and braking (lambda < 0); we keep the sign. Near r omega = 0 the denominator is held at
    +-v_reg_mps (sign of r omega, + at 0), so a locked wheel gives a large finite ratio.
    """
    if not v_reg_mps > 0.0:
        raise ValueError(f"v_reg_mps must be > 0, got {v_reg_mps!r}")
    rw = r_m * np.asarray(omega_wheel, float)
    den = np.copysign(np.maximum(np.abs(rw), v_reg_mps), rw)
    return (rw - np.asarray(v_x_wheel, float)) / den


def icr_from_velocity(
    v_x: ArrayLike, v_y: ArrayLike, omega: ArrayLike, eps: float = 1e-6
) -> tuple[Array, Array]:
    """ICR position in the body frame, Eq. (8): ICR_x = -v_y / omega, ICR_y = v_x / omega.

    Where |omega| < eps [rad/s] the ICR is undefined (at infinity in straight motion): both
    components are NaN there, never inf, so consumers test ``np.isfinite`` once.
    """
    v_x, v_y, omega = (np.asarray(a, float) for a in (v_x, v_y, omega))
    turning = np.abs(omega) >= eps
    safe = np.where(turning, omega, 1.0)
    return (np.where(turning, -v_y / safe, np.nan), np.where(turning, v_x / safe, np.nan))
