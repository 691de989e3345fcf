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

Kernels (numba, ``ductbot_control.core.jit``): :func:`plant_period` advances one element's state
row (``X_*`` indices: the PlantState fields in order) given its plant row (:func:`plant_row`:
platform, brush, then ``K_FIDELITY``, ``K_ICR_X``, ``K_PHYSICS_DT``); the rigid fidelity's
right-hand side is the nominal model's ``model.rigid_acceleration`` and both fidelities take
their rolling and lateral resistances from ``model.resistances``. ``step``/``observe`` wrap
them for PlantState batches of any shape (0-d for one platform).

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eqs. (1)-(15).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core import jit, model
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
    PlatformParams,
    platform_row,
)
from ductbot_sim.core import brush
from ductbot_sim.core.brush import (
    N_BRUSH,
    N_PLATFORM,
    BrushLoads,
    BrushParams,
    brush_components,
    brush_loads,
    brush_row,
)

__all__ = ["FIDELITIES", "N_PLANT", "N_STATE", "PlantInputs", "PlantOutputs", "PlantParams",
           "PlantState", "initial_state", "observe", "plant_period", "plant_row",
           "saturate_torque", "state_array", "step"]

Array = NDArray[np.float64]
FIDELITIES = ("rigid", "slip")
_INTEGRATORS = ("rk4",)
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


@kernel
def saturate(tau_nm, tau_max_nm):
    """Applied motor torque: clip to +-tau_max_nm; NaN (no valid command) -> 0 [N m]."""
    if tau_nm != tau_nm:
        return 0.0
    return min(max(tau_nm, -tau_max_nm), tau_max_nm)


def saturate_torque(tau_nm: ArrayLike, tau_max_nm: float) -> Array:
    """:func:`saturate` on an array of any shape."""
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
    """State at pose (x, y, yaw) moving straight at ``v_x_mps`` with rolling wheels.

    The first call in a process also loads (or compiles) the plant's kernels (``jit.warm_up``),
    so a simulator's first period does not."""
    jit.warm_up("plant", [model.__file__, brush.__file__, __file__], _warm_up, 3.0)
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


@functools.lru_cache(maxsize=64)
def _plant_row(params: PlantParams) -> Array:
    row = np.concatenate([platform_row(params.platform), brush_row(params.brush),
                          [0.0 if params.fidelity == "rigid" else 1.0, params.icr_x_m,
                           params.physics_dt_s]])
    row.flags.writeable = False
    return row


def plant_row(params: PlantParams) -> Array:
    """The plant configuration as the kernels take it: (N_PLANT,) float64 (read-only)."""
    return _plant_row(params)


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
def _step_all(row, xs, tau, r_n, n_sub):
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
def _truth_all(row, xs, out):
    for b in range(xs.shape[0]):
        truth(row, xs[b], out[b])


def state_array(state: PlantState) -> Array:
    """(N, N_STATE) float64 rows of a PlantState of batch shape (...,), N = its size."""
    shape = state.batch_shape
    return np.stack([np.broadcast_to(np.asarray(getattr(state, f.name), float), shape).ravel()
                     for f in dataclasses.fields(PlantState)], axis=-1)


def _state_of(xs: Array, shape: tuple[int, ...]) -> PlantState:
    return PlantState(**{f.name: xs[:, j].reshape(shape).copy()
                         for j, f in enumerate(dataclasses.fields(PlantState))})


def _warm_up() -> None:
    """Load (or compile) the kernels :func:`step` and :func:`observe` run."""
    row = plant_row(PlantParams())
    xs = np.zeros((1, N_STATE))
    _step_all(row, xs, np.zeros((1, 2)), np.zeros(1), 1)
    _truth_all(row, xs, np.empty((1, 6)))
    brush_loads(BrushParams(), PlatformParams(), np.zeros(1), np.zeros(1))


def step(
    state: PlantState,
    inputs: PlantInputs,
    dt_s: float,
    params: PlantParams,
    rng: np.random.Generator,
) -> PlantState:
    """Advance one control period ``dt_s`` (an integer multiple of physics_dt_s) with RK4
    (:func:`plant_period` per element). Without ``inputs.r_n`` one r_n per element is drawn from
    ``rng`` (a scalar draw for one platform)."""
    n_sub = _substeps(dt_s, params.physics_dt_s)
    shape = state.batch_shape
    tau = np.ascontiguousarray(np.broadcast_to(np.asarray(inputs.tau_cmd_nm, float),
                                               shape + (2,))).reshape(-1, 2)
    if inputs.r_n is not None:
        r_n = np.broadcast_to(np.asarray(inputs.r_n, float), shape)
    else:
        r_n = np.asarray(rng.uniform() if shape == () else rng.uniform(0.0, 1.0, size=shape))
    xs = state_array(state)
    _step_all(plant_row(params), xs, tau, np.ascontiguousarray(r_n, float).reshape(-1), n_sub)
    return _state_of(xs, shape)


def observe(state: PlantState, inputs: PlantInputs, params: PlantParams) -> PlantOutputs:
    """Truth at ``state``: applied torque, Eq. (9) slip ratios, Eq. (8) ICR, brush loads.

    The brush is evaluated at ``state.t_s`` with ``state.r_n`` (the last period's draw).
    """
    shape = state.batch_shape
    tau = np.broadcast_to(saturate_torque(inputs.tau_cmd_nm, params.platform.tau_max_nm),
                          shape + (2,))
    xs = state_array(state)
    out = np.empty((xs.shape[0], 6))
    _truth_all(plant_row(params), xs, out)
    brush = brush_loads(params.brush, params.platform, np.broadcast_to(state.t_s, shape),
                        np.broadcast_to(state.r_n, shape))
    return PlantOutputs(tau_applied_nm=np.array(tau), slip_ratio=out[:, :4].reshape(shape + (4,)),
                        icr_x_m=out[:, 4].reshape(shape), icr_y_m=out[:, 5].reshape(shape),
                        brush=brush)
