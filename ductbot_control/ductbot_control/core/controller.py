"""One tracking-controller interface for backstepping (Eqs. 16-17) and PD-backstepping
(Eq. 18), torque by the nominal model (Eq. 7), saturation at ±T_max.

Per control period (arrays ``(...,)``, one code path for one platform and a batch):

    e      = tracking_error(pose, ref)                          Eq. (16)
    ė      = error_rate(e, v, ref, v_y)                         Eq. (16) + lateral slip
    v_c    = backstepping (16) or PD-backstepping (18')
    u      = v̇_c + k4 (v_c - v)                                 Eq. (17)
    τ_req  = computed_torque(params, v, u, ICR_x)               Eq. (7)
             + B̄⁻¹ (R̄(v_c) - R̄(v))   (resistance_velocity="commanded", the default)
    τ      = clip(τ_req, -T_max, T_max)

The default evaluates the nominal resistance R̄ at the commanded velocity v_c instead of the
measured v (Eq. 7 prints F(q, q̇)): the wheel resistances are nearly Coulomb (tanh with a
5-10 mm/s smoothing velocity), so with R̄(v) a held torque only moves v to where the
resistance balances it and v hardly follows v_c (docs/control.md, "Resistance at v_c").

ICR_x is fixed (``icr_x_mode="fixed"``) or estimated online from odometry
(``"estimated"``, :mod:`ductbot_control.core.icr_estimator`).

Switching at runtime: :func:`make_controller` is cheap (no precomputation); pass
``previous=`` to carry over the ICR estimate and the last saturation state. Backstepping
-> PD-backstepping is bumpless in v_c (the PD starts at u = kp s, d = 0; with the default
kp = (k1, k2, k3) v'_c = v_c at the switch); PD -> backstepping drops the PD's D-term and
any held anti-wind-up value in one step.
"""

from __future__ import annotations

import dataclasses
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.backstepping import (
    BacksteppingGains,
    control_input,
    error_rate,
    tracking_error,
    velocity_command,
    velocity_command_dot,
)
from ductbot_control.core.disturbance import DisturbanceConfig, DisturbanceRejection
from ductbot_control.core.gain_sets import (
    default_controller_config_path,
    gain_set_names,
    load_controller_config,
)
from ductbot_control.core.icr_estimator import IcrEstimator, IcrEstimatorConfig
from ductbot_control.core.model import (
    computed_torque_from_resistance,
    input_matrix,
    reduced_resistance,
    stack_last,
)
from ductbot_control.core.params import PlatformParams
from ductbot_control.core.pd_backstepping import (
    IncrementalPD,
    PDBacksteppingGains,
    pd_signal,
    pd_signal_rate,
    saturation_blocks,
    velocity_command_pd,
    velocity_command_pd_dot,
)
from ductbot_control.core.references import ReferenceSample

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "CONTROLLER_NAMES",
    "BacksteppingController",
    "ControllerDiagnostics",
    "ControllerInput",
    "PDBacksteppingController",
    "RESISTANCE_VELOCITIES",
    "TrackingController",
    "default_controller_config_path",
    "gain_set_names",
    "load_controller_config",
    "make_controller",
]

CONTROLLER_NAMES = ("backstepping", "pd_backstepping")
# where the nominal model's resistance R̄ is evaluated (docs/control.md, "Resistance at v_c")
RESISTANCE_VELOCITIES = ("commanded", "measured")


@dataclass(frozen=True)
class ControllerInput:
    """Measured odometry: CM pose in ``odom`` and body velocities, arrays ``(...,)``."""

    x_m: ArrayLike
    y_m: ArrayLike
    yaw_rad: ArrayLike
    v_x_mps: ArrayLike
    v_y_mps: ArrayLike
    omega_radps: ArrayLike

    @property
    def pose(self) -> FloatArray:
        """[x, y, φ], ``(..., 3)``."""
        return stack_last(self.x_m, self.y_m, self.yaw_rad)

    @property
    def v(self) -> FloatArray:
        """[v_x, ω], ``(..., 2)``."""
        return stack_last(self.v_x_mps, self.omega_radps)


@dataclass(frozen=True)
class ControllerDiagnostics:
    """Everything one control period computed (arrays ``(...,)`` or ``(..., 2)``)."""

    controller: str
    e_x_m: FloatArray
    e_y_m: FloatArray
    e_yaw_rad: FloatArray
    e_v_r_mps: FloatArray  # v_r - v_x
    v_c_error: FloatArray  # v_c - v, [m/s, rad/s]
    v_c: FloatArray  # [v_xc, ω_c]
    u: FloatArray  # Eq. (17) control input [m/s², rad/s²]
    tau_requested_nm: FloatArray  # [τ_L, τ_R] before saturation
    tau_nm: FloatArray  # [τ_L, τ_R] applied
    saturated: BoolArray  # [left, right]
    icr_x_m: FloatArray


def _broadcast(a: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    """``np.broadcast_to`` that skips the view when ``a`` has the shape already (hot path)."""
    arr = np.asarray(a, dtype=float)
    return arr if arr.shape == shape else np.broadcast_to(arr, shape)


class TrackingController(Protocol):
    """What the offline runner and the ROS node call."""

    name: str
    icr_estimator: IcrEstimator

    def compute(
        self, state: ControllerInput, reference: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, ControllerDiagnostics]: ...

    def reset(self) -> None: ...


class _ControllerBase(ABC):
    """Shared pipeline; subclasses provide the velocity command and its derivative."""

    name = ""

    def __init__(
        self,
        params: PlatformParams,
        k4: float,
        icr_x_mode: str,
        icr_x_m: float,
        icr_estimator: IcrEstimator,
        resistance_velocity: str,
    ) -> None:
        if icr_x_mode not in ("fixed", "estimated"):
            raise ValueError(f"icr_x_mode must be 'fixed' or 'estimated', got {icr_x_mode!r}")
        if not math.isfinite(icr_x_m):
            raise ValueError(f"icr_x_m must be finite, got {icr_x_m!r}")
        self.params = params
        self.k4 = k4
        self.icr_x_mode = icr_x_mode
        self.icr_x_m = icr_x_m
        self.icr_estimator = icr_estimator
        if resistance_velocity not in RESISTANCE_VELOCITIES:
            raise ValueError(
                f"resistance_velocity must be one of {RESISTANCE_VELOCITIES}, "
                f"got {resistance_velocity!r}"
            )
        self.resistance_velocity = resistance_velocity
        self._B = input_matrix(params)
        self._B_inv = np.linalg.inv(self._B)
        self._sat_sign: FloatArray = np.zeros(2)
        self.disturbance = DisturbanceRejection(DisturbanceConfig())  # off: the paper's laws

    def reset(self) -> None:
        """Forget all internal state (filters, ICR estimate, saturation)."""
        self.icr_estimator.reset()
        self._sat_sign = np.zeros(2)
        self.disturbance.reset()

    @property
    @abstractmethod
    def heading_gain(self) -> float:
        """The gain on sin e_φ in ω_c [1/m] (k3 or kp_φ): the creep compensation's."""

    @abstractmethod
    def _command(
        self, e: FloatArray, e_dot: FloatArray, ref: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, FloatArray]:
        """(v_c, v̇_c), each ``(..., 2)``."""

    def compute(
        self, state: ControllerInput, reference: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, ControllerDiagnostics]:
        """Torque [τ_L, τ_R] ``(..., 2)`` for one control period of ``dt_s`` and diagnostics."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
        # huge finite inputs may overflow; the result is guarded below, so stay quiet
        with np.errstate(over="ignore", invalid="ignore"):
            return self._compute(state, reference, dt_s)

    def _compute(
        self, state: ControllerInput, reference: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, ControllerDiagnostics]:
        pose, v = state.pose, state.v
        v_y = np.asarray(state.v_y_mps, dtype=float)
        e = tracking_error(pose, reference)
        e_dot = error_rate(e, v, reference, v_y)
        if self.icr_x_mode == "estimated":
            icr_x = self.icr_estimator.update(v_y, v[..., 1], dt_s)
        else:
            icr_x = np.full(e.shape[:-1], self.icr_x_m)
        v_c, v_c_dot = self._command(e, e_dot, reference, dt_s)
        extension = self.disturbance.config.enabled  # docs/control.md "Disturbance rejection"
        if extension:
            block_up, block_down = saturation_blocks(
                _broadcast(self._sat_sign, e.shape[:-1] + (2,)), reference.v_mps)
            dv_c, dv_c_dot = self.disturbance.command(
                e, v, reference.v_mps, reference.v_dot_mps2, dt_s, block_up, block_down,
                self.heading_gain)
            v_c, v_c_dot = v_c + dv_c, v_c_dot + dv_c_dot
        u = control_input(v_c, v_c_dot, v, self.k4)
        if extension:
            u = u - self.disturbance.acceleration()
        R_v = reduced_resistance(self.params, v, icr_x)  # once: Eq. (7) and the v_c correction
        tau_req = computed_torque_from_resistance(self.params, v, u, icr_x, R_v)
        dR: FloatArray | float = 0.0
        if self.resistance_velocity == "commanded":
            # R̄ at v_c instead of the measured v (docs/control.md, "Resistance at v_c")
            dR = reduced_resistance(self.params, v_c, icr_x) - R_v
            tau_req = tau_req + np.einsum("ij,...j->...i", self._B_inv, dR)
        tau_max = self.params.tau_max_nm
        # never emit a non-finite torque (the node checks its inputs; this guards the maths)
        tau = np.where(np.isfinite(tau_req), np.clip(tau_req, -tau_max, tau_max), 0.0)
        saturated = np.abs(tau_req) >= tau_max  # NaN -> False, ±inf -> True
        self._sat_sign = np.where(saturated, np.sign(tau_req), 0.0)
        if extension:
            # nominal acceleration of the applied τ: M̄⁻¹(B̄τ - C̄v - R̄(v)) = u + M̄⁻¹(dR + B̄Δτ)
            q = dR + np.einsum("ij,...j->...i", self._B, tau - tau_req)
            inertia = stack_last(np.full(icr_x.shape, self.params.m_kg),
                                 self.params.I_kgm2 + self.params.m_kg * icr_x**2)
            self.disturbance.update_resistance(v, u + q / inertia, dt_s)
        shape = e.shape[:-1]
        v_r = _broadcast(reference.v_mps, shape)
        diag = ControllerDiagnostics(
            controller=self.name,
            e_x_m=e[..., 0],
            e_y_m=e[..., 1],
            e_yaw_rad=e[..., 2],
            e_v_r_mps=v_r - v[..., 0],
            v_c_error=v_c - v,
            v_c=v_c,
            u=u,
            tau_requested_nm=tau_req,
            tau_nm=tau,
            saturated=saturated,
            icr_x_m=np.array(_broadcast(icr_x, shape)),
        )
        return tau, diag


class BacksteppingController(_ControllerBase):
    """Eqs. (16)-(17); stateless apart from the ICR estimate."""

    name = "backstepping"

    def __init__(
        self,
        params: PlatformParams,
        gains: BacksteppingGains,
        icr_x_mode: str = "fixed",
        icr_x_m: float = 0.0,
        icr_estimator: IcrEstimator | None = None,
        resistance_velocity: str = "commanded",
    ) -> None:
        super().__init__(
            params, gains.k4, icr_x_mode, icr_x_m, icr_estimator or IcrEstimator(),
            resistance_velocity,
        )
        self.gains = gains

    @property
    def heading_gain(self) -> float:
        return self.gains.k3

    def _command(
        self, e: FloatArray, e_dot: FloatArray, ref: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, FloatArray]:
        return velocity_command(e, ref, self.gains), velocity_command_dot(e, e_dot, ref, self.gains)


class PDBacksteppingController(_ControllerBase):
    """Eq. (18') with incremental PD channels and anti-wind-up, then Eq. (17)."""

    name = "pd_backstepping"

    def __init__(
        self,
        params: PlatformParams,
        gains: PDBacksteppingGains,
        icr_x_mode: str = "fixed",
        icr_x_m: float = 0.0,
        icr_estimator: IcrEstimator | None = None,
        resistance_velocity: str = "commanded",
    ) -> None:
        super().__init__(
            params, gains.k4, icr_x_mode, icr_x_m, icr_estimator or IcrEstimator(),
            resistance_velocity,
        )
        self.gains = gains
        self.pd = IncrementalPD(gains)

    @property
    def heading_gain(self) -> float:
        return self.gains.kp[2]

    def reset(self) -> None:
        super().reset()
        self.pd.reset()

    def _command(
        self, e: FloatArray, e_dot: FloatArray, ref: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, FloatArray]:
        sat = _broadcast(self._sat_sign, e.shape[:-1] + (2,))
        block_up, block_down = saturation_blocks(sat, ref.v_mps)
        u_pid, u_pid_dot = self.pd.step(
            pd_signal(e), pd_signal_rate(e, e_dot), dt_s, block_up, block_down
        )
        return (
            velocity_command_pd(e, ref, u_pid),
            velocity_command_pd_dot(e, e_dot, ref, u_pid, u_pid_dot),
        )


def _section(
    gains: Mapping[str, Any],
    name: str,
    cls: type,
    required: bool,
    extra: frozenset[str] = frozenset(),
) -> dict[str, Any]:
    known = {f.name for f in dataclasses.fields(cls)} | extra
    if name not in gains:
        if required:
            raise ValueError(f"gains has no section {name!r} (sections: {sorted(gains)})")
        return {}
    section = dict(gains[name] or {})
    unknown = sorted(set(section) - known)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in gains section {name!r}")
    return section


_RV = "resistance_velocity"


def make_controller(
    name: str,
    params: PlatformParams,
    gains: Mapping[str, Any] | None = None,
    icr_x_mode: str = "fixed",
    icr_x_m: float = 0.0,
    previous: TrackingController | None = None,
) -> TrackingController:
    """Build ``"backstepping"`` or ``"pd_backstepping"``.

    ``gains`` is the controller configuration (as :func:`load_controller_config` returns it,
    the default file when None): the section named ``name`` is required (its gains plus an
    optional ``resistance_velocity``: ``commanded`` (default) or ``measured``),
    ``icr_estimator`` is optional (its ``limit_m`` defaults to L/2), so is ``disturbance``
    (:class:`DisturbanceConfig`, all off by default: the paper's laws). ``previous`` hands
    over the ICR estimator, the disturbance estimates and the last saturation state for a
    runtime switch."""
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"unknown controller {name!r} (expected one of {CONTROLLER_NAMES})")
    cfg = load_controller_config() if gains is None else gains
    unknown = sorted(set(cfg) - {*CONTROLLER_NAMES, "icr_estimator", "disturbance"})
    if unknown:
        raise ValueError(f"unknown gains section(s) {unknown}")
    icr_cfg = {"limit_m": 0.5 * params.L_m}
    icr_cfg.update(_section(cfg, "icr_estimator", IcrEstimatorConfig, required=False))
    if previous is not None:
        estimator = previous.icr_estimator
    else:
        estimator = IcrEstimator(IcrEstimatorConfig(**icr_cfg))
    gains_cls = BacksteppingGains if name == "backstepping" else PDBacksteppingGains
    section = _section(cfg, name, gains_cls, required=True, extra=frozenset({_RV}))
    resistance_velocity = str(section.pop(_RV, "commanded"))
    controller: _ControllerBase
    if name == "backstepping":
        controller = BacksteppingController(
            params, BacksteppingGains(**section), icr_x_mode, icr_x_m, estimator,
            resistance_velocity,
        )
    else:
        controller = PDBacksteppingController(
            params, PDBacksteppingGains(**section), icr_x_mode, icr_x_m, estimator,
            resistance_velocity,
        )
    disturbance = DisturbanceConfig(**_section(cfg, "disturbance", DisturbanceConfig, False))
    controller.disturbance = DisturbanceRejection(disturbance)
    if isinstance(previous, _ControllerBase):
        controller._sat_sign = previous._sat_sign.copy()
        controller.disturbance.carry_from(previous.disturbance)
    return controller
