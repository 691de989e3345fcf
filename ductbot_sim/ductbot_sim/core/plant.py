"""Pure-functional plant of the skid-steered platform: ``step(state, inputs, dt_s, params, rng)``.

Two fidelities with one interface (docs/model.md):

``rigid``  the constrained reduced model of ductbot_control.core.model (Eq. (6)) with a fixed ICR_x:
           states X, Y, phi, v_x, omega (v_y = -ICR_x omega), wheels roll without slip.
``slip``   body 3-DOF (v_x, v_y, omega) + one wheel speed per side (front and rear belt-coupled):
             lambda_s = (r w_s - v_cs) / max(|r w_s|, |v_cs|, v_slip_reg)  (signed, bounded:
                        Eq. (9)'s r w denominator is singular for a braking/locked wheel)
             F_x,i   = mu_x F_zi tanh(C_s lambda_s / mu_x) - c_rr F_zi tanh(v_cs / v_sx)
             F_y,i   = -mu_y F_zi tanh(v_cy,i / v_sy)
             m (v_x_dot - omega v_y) = sum F_x,   m (v_y_dot + omega v_x) = sum F_y + F_brush_y
             I omega_dot = sum (x_i F_y,i - y_i F_x,i) + M_brush
             J_side w_s_dot = tau_s - r sum_side mu_x F_zi tanh(...)
           so slip and ICR_x emerge.

Per control period: torques are saturated to +-tau_max (NaN -> 0) and held; r_n is drawn once
from ``rng`` (one value per batch element) and held; the brush loads are evaluated at the start
of each physics substep and held over its RK4 stages (zero-order hold at physics_dt_s). The
heading is integrated as (cos phi, sin phi), so RK stages need no trigonometry.
Batched states (shape (...,)) use numpy; unbatched states run on Python floats (same equations,
``math`` functions) because 0-d numpy calls cost microseconds each.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.model import icr_from_velocity, slip_ratio, stack_last
from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.brush import (
    MATH_BACKEND,
    NUMPY_BACKEND,
    BrushLoads,
    BrushParams,
    brush_components,
    brush_loads,
)

__all__ = ["FIDELITIES", "PlantInputs", "PlantOutputs", "PlantParams", "PlantState",
           "initial_state", "observe", "saturate_torque", "step"]

Array = NDArray[np.float64]
FIDELITIES = ("rigid", "slip")
_INTEGRATORS = ("rk4",)
# Eq. (9) slip ratio reported as truth: regularised only in a +-1 mm/s band around r omega = 0.
_SLIP_REPORT_REG_MPS = 1e-3


@dataclass(frozen=True)
class PlantParams:
    """Simulator configuration."""

    platform: PlatformParams = field(default_factory=PlatformParams)
    brush: BrushParams = field(default_factory=BrushParams)
    fidelity: str = "slip"
    icr_x_m: float = 0.0  # ICR_x of the rigid fidelity [m]
    physics_dt_s: float = 1e-3
    integrator: str = "rk4"

    def __post_init__(self) -> None:
        if self.fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {self.fidelity!r}")
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"integrator must be one of {_INTEGRATORS}, got {self.integrator!r}")
        if not (math.isfinite(self.physics_dt_s) and self.physics_dt_s > 0.0):
            raise ValueError(f"physics_dt_s must be finite and > 0, got {self.physics_dt_s!r}")
        if not math.isfinite(self.icr_x_m):
            raise ValueError(f"icr_x_m must be finite, got {self.icr_x_m!r}")


@dataclass(frozen=True)
class PlantState:
    """Plant state, every field an array of the batch shape (...,) (0-d for one platform)."""

    x_m: Array
    y_m: Array
    yaw_rad: Array
    v_x_mps: Array  # body forward speed of the CM
    v_y_mps: Array  # body lateral speed of the CM
    omega_radps: Array
    omega_L_radps: Array  # left wheel (motor side) angular speed
    omega_R_radps: Array
    theta_L_rad: Array  # left wheel angle (for /joint_states)
    theta_R_rad: Array
    t_s: Array
    r_n: Array  # Eq. (13) r_n of the period that ended at t_s (0 before the first step)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        shapes = {np.shape(v) for v in self.__dict__.values()}
        return shapes.pop() if len(shapes) == 1 else np.broadcast_shapes(*shapes)

    @property
    def pose(self) -> Array:
        """(..., 3) [X, Y, phi]."""
        return np.stack(np.broadcast_arrays(self.x_m, self.y_m, self.yaw_rad), axis=-1)

    @property
    def velocity(self) -> Array:
        """(..., 2) v = [v_x, omega] of the reduced model."""
        return np.stack(np.broadcast_arrays(self.v_x_mps, self.omega_radps), axis=-1)


@dataclass(frozen=True)
class PlantInputs:
    """Inputs held over one control period."""

    tau_cmd_nm: ArrayLike  # (..., 2) requested [tau_L, tau_R]; saturated by the plant
    r_n: ArrayLike | None = None  # force Eq. (13)'s r_n for the period (None: draw from rng)


@dataclass(frozen=True)
class PlantOutputs:
    """Ground truth at a state (for runners, nodes and metrics)."""

    tau_applied_nm: Array  # (..., 2)
    slip_ratio: Array  # (..., 4) Eq. (9) signed, wheels 1 FL, 2 FR, 3 RR, 4 RL
    icr_x_m: Array  # Eq. (8); NaN when |omega| < 1e-6 rad/s
    icr_y_m: Array
    brush: BrushLoads


def saturate_torque(tau_nm: ArrayLike, tau_max_nm: float) -> Array:
    """Applied motor torque: clip to +-tau_max_nm; NaN (no valid command) -> 0."""
    tau = np.asarray(tau_nm, float)
    return np.where(np.isnan(tau), 0.0, np.clip(tau, -tau_max_nm, tau_max_nm))


def initial_state(
    x_m: ArrayLike,
    y_m: ArrayLike,
    yaw_rad: ArrayLike,
    batch_shape: tuple[int, ...] = (),
    *,
    v_x_mps: ArrayLike = 0.0,
    t_s: float = 0.0,
    params: PlantParams | None = None,
) -> PlantState:
    """State at pose (x, y, yaw) moving straight at ``v_x_mps`` with rolling wheels."""
    r_m = (params.platform if params is not None else PlatformParams()).r_m
    shape = np.broadcast_shapes(batch_shape, *(np.shape(a) for a in (x_m, y_m, yaw_rad, v_x_mps)))

    def full(value: ArrayLike) -> Array:
        return np.array(np.broadcast_to(np.asarray(value, float), shape))

    w_wheel = np.asarray(v_x_mps, float) / r_m
    return PlantState(x_m=full(x_m), y_m=full(y_m), yaw_rad=full(yaw_rad), v_x_mps=full(v_x_mps),
                      v_y_mps=full(0.0), omega_radps=full(0.0), omega_L_radps=full(w_wheel),
                      omega_R_radps=full(w_wheel), theta_L_rad=full(0.0), theta_R_rad=full(0.0),
                      t_s=full(t_s), r_n=full(0.0))


def _substeps(dt_s: float, physics_dt_s: float) -> int:
    n = round(dt_s / physics_dt_s)
    if not (math.isfinite(dt_s) and n >= 1 and abs(n * physics_dt_s - dt_s) <= 1e-9 * dt_s):
        raise ValueError(
            f"dt_s must be a positive integer multiple of physics_dt_s={physics_dt_s}, got {dt_s!r}"
        )
    return n


def _period_loads(params: PlantParams, t0: Array, r_n: Array, n_sub: int) -> list[tuple[Any, ...]]:
    """Held inputs of each substep of a period: side loads z_l, z_r, axle loads, brush body
    force (F_y, M_z) and the left-wheel line y_L = W_L. One vectorised numpy evaluation per
    period; Python floats for an unbatched state."""
    p, b = params.platform, params.brush
    front, rear = (p.L_m - p.a_m) / p.L_m, p.a_m / p.L_m
    k = np.arange(n_sub, dtype=float).reshape((n_sub,) + (1,) * t0.ndim)
    t = t0 + params.physics_dt_s * k
    _, _, z_l, z_r, f_y, W_L = brush_components(b, p, t, r_n, NUMPY_BACKEND)
    z_l, z_r = np.maximum(z_l, 0.0), np.maximum(z_r, 0.0)  # a lifted side carries nothing
    z = z_l + z_r
    cols = (z_l, z_r, front * z, rear * z, -f_y, -p.x_joint_m * f_y, W_L)  # all t.shape
    if t0.ndim == 0:
        return list(zip(*(c.tolist() for c in cols), strict=True))
    return list(zip(*cols, strict=True))


# Each fidelity: hold(u, tau_L, tau_R) -> the products of the substep's held inputs (computed
# once, not in each of the 4 RK stages) and rhs(y, held) -> y_dot. Same expressions and
# evaluation order as written out in one line (``c_rr * z_l * tanh(.)`` = ``(c_rr z_l) tanh(.)``).
Hold = Callable[[tuple[Any, ...], Any, Any], tuple[Any, ...]]
Rhs = Callable[[Any, tuple[Any, ...]], list[Any]]


def _slip_rhs(params: PlantParams, xp: Any) -> tuple[Hold, Rhs]:
    p = params.platform
    a, b, w_m, r, m = p.a_m, p.L_m - p.a_m, p.w_m, p.r_m, p.m_kg
    inv_I, inv_J = 1.0 / p.I_kgm2, 1.0 / p.J_side_kgm2
    mu_x, cs_mu, c_rr, mu_y = p.mu_x, p.C_s / p.mu_x, p.c_rr, p.mu_y
    inv_vsx, inv_vsy, v_reg = 1.0 / p.v_sx_mps, 1.0 / p.v_sy_mps, p.v_slip_reg_mps
    tanh, max3 = xp.tanh, xp.max3

    def hold(u: tuple[Any, ...], tau_L: Any, tau_R: Any) -> tuple[Any, ...]:
        z_l, z_r, z_f, z_b, Fb_y, Mb_z, y_l = u
        return (mu_x * z_l, mu_x * z_r, c_rr * z_l, c_rr * z_r, -mu_y * z_f, -mu_y * z_b,
                Fb_y, Mb_z, y_l, y_l - w_m, tau_L, tau_R)

    def rhs(y: Any, held: tuple[Any, ...]) -> list[Any]:
        _, _, c, s, vx, vy, w, wL, wR = y
        mz_l, mz_r, cz_l, cz_r, mz_f, mz_b, Fb_y, Mb_z, y_l, y_r, tau_L, tau_R = held
        v_cl, v_cr = vx - w * y_l, vx - w * y_r
        rwl, rwr = r * wL, r * wR
        T_L = mz_l * tanh(cs_mu * (rwl - v_cl) / max3(abs(rwl), abs(v_cl), v_reg))
        T_R = mz_r * tanh(cs_mu * (rwr - v_cr) / max3(abs(rwr), abs(v_cr), v_reg))
        F_L = T_L - cz_l * tanh(v_cl * inv_vsx)
        F_R = T_R - cz_r * tanh(v_cr * inv_vsx)
        F_f = mz_f * tanh((vy + w * a) * inv_vsy)
        F_b = mz_b * tanh((vy - w * b) * inv_vsy)
        return [c * vx - s * vy, s * vx + c * vy, -s * w, c * w,
                (F_L + F_R) / m + w * vy,
                (F_f + F_b + Fb_y) / m - w * vx,
                (a * F_f - b * F_b - y_l * F_L - y_r * F_R + Mb_z) * inv_I,
                (tau_L - r * T_L) * inv_J, (tau_R - r * T_R) * inv_J]

    return hold, rhs


def _rigid_rhs(params: PlantParams, xp: Any) -> tuple[Hold, Rhs]:
    p = params.platform
    a, b, w_m, r, m = p.a_m, p.L_m - p.a_m, p.w_m, p.r_m, p.m_kg
    icr = params.icr_x_m
    inv_Mw = 1.0 / (p.I_kgm2 + m * icr * icr)
    c_rr, mu_y, inv_vsx, inv_vsy = p.c_rr, p.mu_y, 1.0 / p.v_sx_mps, 1.0 / p.v_sy_mps
    a_icr, b_icr, m_icr = a - icr, b + icr, m * icr
    tanh = xp.tanh

    def hold(u: tuple[Any, ...], tau_L: Any, tau_R: Any) -> tuple[Any, ...]:
        z_l, z_r, z_f, z_b, Fb_y, Mb_z, y_l = u
        y_r = y_l - w_m
        # S^T of the brush force = [0, M_b - ICR_x F_b_y]
        Q_x0 = (tau_L + tau_R) / r
        Q_w0 = (-y_l * tau_L - y_r * tau_R) / r + Mb_z - icr * Fb_y
        return c_rr * z_l, c_rr * z_r, mu_y * z_f, mu_y * z_b, y_l, y_r, Q_x0, Q_w0

    def rhs(y: Any, held: tuple[Any, ...]) -> list[Any]:
        _, _, c, s, vx, w = y
        cz_l, cz_r, mz_f, mz_b, y_l, y_r, Q_x0, Q_w0 = held
        vy = -icr * w
        R_L = cz_l * tanh((vx - w * y_l) * inv_vsx)
        R_R = cz_r * tanh((vx - w * y_r) * inv_vsx)
        R_f = mz_f * tanh(w * a_icr * inv_vsy)
        R_b = mz_b * tanh(-w * b_icr * inv_vsy)
        # Rbar = [R_x, M_r - ICR_x R_y]
        Q_x = Q_x0 - R_L - R_R - m_icr * w * w
        Q_w = (Q_w0 - (a * R_f - b * R_b - y_l * R_L - y_r * R_R) + icr * (R_f + R_b)
               + m_icr * w * vx)
        return [c * vx - s * vy, s * vx + c * vy, -s * w, c * w, Q_x / m, Q_w * inv_Mw]

    return hold, rhs


def step(
    state: PlantState,
    inputs: PlantInputs,
    dt_s: float,
    params: PlantParams,
    rng: np.random.Generator,
) -> PlantState:
    """Advance one control period ``dt_s`` (an integer multiple of physics_dt_s) with RK4."""
    n_sub = _substeps(dt_s, params.physics_dt_s)
    p = params.platform
    shape = state.batch_shape
    rigid = params.fidelity == "rigid"
    # integrated: X, Y, the heading as (cos phi, sin phi) (no trig per RK stage), velocities
    names = (["x_m", "y_m", "v_x_mps", "omega_radps"] if rigid else
             ["x_m", "y_m", "v_x_mps", "v_y_mps", "omega_radps", "omega_L_radps",
              "omega_R_radps"])
    y: list[Any]
    tau_cmd = np.asarray(inputs.tau_cmd_nm, float)
    if shape == () and tau_cmd.shape == (2,):  # one platform: plain floats (fast path)
        xp: Any = MATH_BACKEND
        lim = p.tau_max_nm
        tau_L, tau_R = (0.0 if x != x else min(max(x, -lim), lim) for x in tau_cmd.tolist())
        r_n: Any = rng.uniform() if inputs.r_n is None else float(inputs.r_n)  # type: ignore[arg-type]
        t: Any = float(state.t_s)
        y = [float(getattr(state, n)) for n in names]
        phi0: Any = float(state.yaw_rad)
        th_L: Any = float(state.theta_L_rad)
        th_R: Any = float(state.theta_R_rad)
    else:
        xp = NUMPY_BACKEND
        tau = np.broadcast_to(saturate_torque(tau_cmd, p.tau_max_nm), shape + (2,))
        tau_L, tau_R = tau[..., 0], tau[..., 1]
        r_n = (rng.uniform(0.0, 1.0, size=shape) if inputs.r_n is None
               else np.broadcast_to(np.asarray(inputs.r_n, float), shape))
        t = np.broadcast_to(np.asarray(state.t_s, float), shape)
        y = [np.broadcast_to(np.asarray(getattr(state, n), float), shape) for n in names]
        phi0 = np.broadcast_to(np.asarray(state.yaw_rad, float), shape)
        th_L = np.broadcast_to(np.asarray(state.theta_L_rad, float), shape)
        th_R = np.broadcast_to(np.asarray(state.theta_R_rad, float), shape)
    held = _period_loads(params, np.asarray(t), np.asarray(r_n), n_sub)
    hold, rhs = _rigid_rhs(params, xp) if rigid else _slip_rhs(params, xp)
    h = params.physics_dt_s
    h2, h6 = 0.5 * h, h / 6.0
    t_m, r_m, icr = p.t_m, p.r_m, params.icr_x_m
    c0, s0 = xp.cos(phi0), xp.sin(phi0)
    y[2:2] = [c0, s0]
    if rigid:
        w_L, w_R = (y[4] - t_m * y[5]) / r_m, (y[4] + t_m * y[5]) / r_m
    else:
        w_L, w_R = y[7], y[8]
    # the state as one vector (a list of floats, or one (n, ...) array for a batch)
    y = xp.pack(y)
    for u in held:
        c = hold(u, tau_L, tau_R)
        k1 = rhs(y, c)
        k2 = rhs(xp.axpy(y, h2, k1), c)
        k3 = rhs(xp.axpy(y, h2, k2), c)
        k4 = rhs(xp.axpy(y, h, k3), c)
        y = xp.rk4(y, h6, k1, k2, k3, k4)
        # wheel angles (display only): trapezoidal rule on the wheel speeds
        w_L0, w_R0 = w_L, w_R
        if rigid:  # rolling without slip on the nominal wheel lines y = +-t
            w_L, w_R = (y[4] - t_m * y[5]) / r_m, (y[4] + t_m * y[5]) / r_m
        else:
            w_L, w_R = y[7], y[8]
        th_L, th_R = th_L + h2 * (w_L0 + w_L), th_R + h2 * (w_R0 + w_R)
    y = list(y)
    c1, s1 = y[2], y[3]
    del y[2:4]
    out = dict(zip(names, y, strict=True))
    # unwrapped yaw: phi0 + the period's rotation angle (|omega dt_s| < pi assumed)
    out["yaw_rad"] = phi0 + xp.atan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
    out["theta_L_rad"], out["theta_R_rad"] = th_L, th_R
    if rigid:
        out["v_y_mps"] = -icr * out["omega_radps"]
        out["omega_L_radps"], out["omega_R_radps"] = w_L, w_R
    out["t_s"] = t + n_sub * h
    out["r_n"] = r_n
    return PlantState(**{n: np.asarray(v, float) for n, v in out.items()})


def observe(state: PlantState, inputs: PlantInputs, params: PlantParams) -> PlantOutputs:
    """Truth at ``state``: applied torque, Eq. (9) slip ratios, Eq. (8) ICR, brush loads.

    The brush is evaluated at ``state.t_s`` with ``state.r_n`` (the last period's draw).
    """
    p = params.platform
    shape = state.batch_shape
    tau = np.broadcast_to(saturate_torque(inputs.tau_cmd_nm, p.tau_max_nm), shape + (2,))
    brush = brush_loads(params.brush, p, state.t_s, state.r_n)
    v_x, omega = np.asarray(state.v_x_mps, float), np.asarray(state.omega_radps, float)
    if params.fidelity == "rigid":
        slip = np.zeros(shape + (4,))
        _, icr_y = icr_from_velocity(v_x, -params.icr_x_m * omega, omega)
        icr_x = np.where(np.isfinite(icr_y), params.icr_x_m, np.nan)
    else:
        y_l = brush.W_L_m
        lam_L = slip_ratio(p.r_m, state.omega_L_radps, v_x - omega * y_l, _SLIP_REPORT_REG_MPS)
        lam_R = slip_ratio(p.r_m, state.omega_R_radps, v_x - omega * (y_l - p.w_m),
                           _SLIP_REPORT_REG_MPS)
        slip = stack_last(lam_L, lam_R, lam_R, lam_L)
        icr_x, icr_y = icr_from_velocity(v_x, state.v_y_mps, omega)
    return PlantOutputs(tau_applied_nm=np.array(tau), slip_ratio=slip, icr_x_m=icr_x,
                        icr_y_m=icr_y, brush=brush)
