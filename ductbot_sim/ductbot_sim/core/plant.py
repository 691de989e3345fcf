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

Kernels (numba, ``ductbot_sim.core.plant_kernels``): ``block_period`` advances a block of
elements' state rows (SIMD lanes; ``X_*`` indices: the PlantState fields in order) given their
plant rows (:func:`plant_row`: platform, brush, then ``K_FIDELITY``, ``K_ICR_X``,
``K_PHYSICS_DT``); the rigid fidelity's right-hand side is the nominal model's
``model.rigid_acceleration`` and both fidelities take their rolling and lateral resistances
from ``model.resistances``. ``step``/``observe`` wrap them for PlantState batches of any shape
(0-d for one platform).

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

from ductbot_control.core import jit, model, vector_math
from ductbot_control.core.params import PlatformParams, platform_row
from ductbot_sim.core import brush, plant_kernels
from ductbot_sim.core.brush import BrushLoads, BrushParams, brush_loads, brush_row
from ductbot_sim.core.plant_kernels import N_STATE, step_all, truth_all

__all__ = ["FIDELITIES", "PlantInputs", "PlantOutputs", "PlantParams", "PlantState",
           "initial_state", "observe", "plant_row", "saturate_torque", "state_array", "step"]

Array = NDArray[np.float64]
FIDELITIES = ("rigid", "slip")
_INTEGRATORS = ("rk4",)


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
    """``plant_kernels.saturate`` on an array of any shape [N m]."""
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
    jit.warm_up("plant")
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


_STATE_FIELDS = tuple(f.name for f in dataclasses.fields(PlantState))


def state_array(state: PlantState) -> Array:
    """(N, N_STATE) float64 rows of a PlantState of batch shape (...,), N = its size (fields
    broadcast by assignment: no per-field broadcast_to, which cost ~20 µs each per step of a
    node)."""
    shape = state.batch_shape
    out = np.empty(shape + (N_STATE,))
    for j, name in enumerate(_STATE_FIELDS):
        out[..., j] = getattr(state, name)
    return out.reshape(-1, N_STATE)


def _state_of(xs: Array, shape: tuple[int, ...]) -> PlantState:
    return PlantState(**{name: xs[:, j].reshape(shape).copy()
                         for j, name in enumerate(_STATE_FIELDS)})


def _warm_up() -> None:
    """Load (or compile) the kernels :func:`step` and :func:`observe` run."""
    row = plant_row(PlantParams())
    xs = np.zeros((1, N_STATE))
    step_all(row, xs, np.zeros((1, 2)), np.zeros(1), 1)
    truth_all(row, xs, np.empty((1, 6)))
    brush_loads(BrushParams(), PlatformParams(), np.zeros(1), np.zeros(1))


def step(
    state: PlantState,
    inputs: PlantInputs,
    dt_s: float,
    params: PlantParams,
    rng: np.random.Generator,
) -> PlantState:
    """Advance one control period ``dt_s`` (an integer multiple of physics_dt_s) with RK4
    (``plant_kernels.step_all``: blocks of ``plant_kernels.LANES`` elements). Without
    ``inputs.r_n`` one r_n per element is drawn from ``rng`` (a scalar draw for one platform)."""
    n_sub = _substeps(dt_s, params.physics_dt_s)
    shape = state.batch_shape
    tau = np.ascontiguousarray(np.broadcast_to(np.asarray(inputs.tau_cmd_nm, float),
                                               shape + (2,))).reshape(-1, 2)
    if inputs.r_n is not None:
        r_n = np.broadcast_to(np.asarray(inputs.r_n, float), shape)
    else:
        r_n = np.asarray(rng.uniform() if shape == () else rng.uniform(0.0, 1.0, size=shape))
    xs = state_array(state)
    step_all(plant_row(params), xs, tau, np.ascontiguousarray(r_n, float).reshape(-1), n_sub)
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
    truth_all(plant_row(params), xs, out)
    brush = brush_loads(params.brush, params.platform, np.broadcast_to(state.t_s, shape),
                        np.broadcast_to(state.r_n, shape))
    return PlantOutputs(tau_applied_nm=np.array(tau), slip_ratio=out[:, :4].reshape(shape + (4,)),
                        icr_x_m=out[:, 4].reshape(shape), icr_y_m=out[:, 5].reshape(shape),
                        brush=brush)


jit.register_warm_up("plant", [model.__file__, vector_math.__file__, brush.__file__,
                                  plant_kernels.__file__, __file__], _warm_up, 3.0)
