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

Kernel: :func:`control_period` is the whole pipeline for one element, compiled. It takes the
controller row (:func:`controller_row`: the nominal platform row, then the ``C_*`` entries:
type, gains, resistance velocity, ICR_x mode and the estimator's settings) and updates the
element's controller state row in place (``CS_*``: the PD channels, the last saturation signs,
the ICR_x estimate, then from ``CS_DIST`` the disturbance extension's state; the row's
``C_EXT`` flag and ``C_DIST`` entries configure it, :mod:`ductbot_control.core.disturbance`,
docs/control.md "Disturbance rejection"; off, the paper's laws exactly). Its outputs are
the ``D_*`` entries of one diagnostics row. The classes below wrap it for the ROS node and
for batches of any shape.

Switching at runtime: :func:`make_controller` is cheap (no precomputation); pass
``previous=`` to carry over the ICR estimate and the last saturation state. Backstepping
-> PD-backstepping is bumpless in v_c (the PD starts at u = kp s, d = 0; with the default
kp = (k1, k2, k3) v'_c = v_c at the switch); PD -> backstepping drops the PD's D-term and
any held anti-wind-up value in one step.

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eqs. (7), (16)-(18).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.arm_feedforward import ArmFeedforwardConfig, ArmMeasurement, arm_row
from ductbot_control.core.backstepping import BacksteppingGains
from ductbot_control.core.control_law import (
    CONTROLLER_NAMES,
    CS_DIST,
    CS_ICR_X,
    CS_SAT_L,
    CS_SAT_R,
    D_E_V_R,
    D_E_X,
    D_E_Y,
    D_E_YAW,
    D_ICR_X,
    D_SAT_L,
    D_TAU_L,
    D_TAU_REQ_L,
    D_U_X,
    D_VC_ERR_X,
    D_VC_X,
    N_DIAG,
    control_batch,
    controller_row,
    initial_controller_state,
    warm_up,
)
from ductbot_control.core.disturbance import DisturbanceConfig
from ductbot_control.core.gain_sets import (
    default_controller_config_path,
    gain_set_names,
    load_controller_config,
)
from ductbot_control.core.icr_estimator import IcrEstimator, IcrEstimatorConfig
from ductbot_control.core.params import PlatformParams
from ductbot_control.core.pd_backstepping import PDBacksteppingGains
from ductbot_control.core.references import ReferenceSample

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "CONTROLLER_NAMES",
    "BacksteppingController",
    "ControllerDiagnostics",
    "ControllerInput",
    "PDBacksteppingController",
    "TrackingController",
    "default_controller_config_path",
    "gain_set_names",
    "load_controller_config",
    "make_controller",
]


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
        return np.stack(np.broadcast_arrays(*(np.asarray(a, float) for a in (
            self.x_m, self.y_m, self.yaw_rad))), axis=-1)

    @property
    def v(self) -> FloatArray:
        """[v_x, ω], ``(..., 2)``."""
        return np.stack(np.broadcast_arrays(np.asarray(self.v_x_mps, float),
                                            np.asarray(self.omega_radps, float)), axis=-1)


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


class TrackingController(Protocol):
    """What the offline runner and the ROS node call."""

    name: str
    icr_estimator: IcrEstimator
    arm_ff: ArmFeedforwardConfig

    def compute(
        self, state: ControllerInput, reference: ReferenceSample, dt_s: float,
        arm: ArmMeasurement | None = None,
    ) -> tuple[FloatArray, ControllerDiagnostics]: ...

    def reset(self) -> None: ...


class _Controller:
    """One tracking controller (a kernel row) and its state rows for a batch of any shape."""

    name = ""

    def __init__(
        self,
        params: PlatformParams,
        gains: Any,
        icr_x_mode: str = "fixed",
        icr_x_m: float = 0.0,
        icr_estimator: IcrEstimator | None = None,
        resistance_velocity: str = "commanded",
        disturbance: DisturbanceConfig | None = None,
        arm_ff: ArmFeedforwardConfig | None = None,
    ) -> None:
        self.params = params
        self.disturbance = disturbance or DisturbanceConfig()
        self.arm_ff = arm_ff or ArmFeedforwardConfig()
        self.gains = gains
        self.icr_x_mode = icr_x_mode
        self.icr_x_m = icr_x_m
        self.resistance_velocity = resistance_velocity
        self.icr_estimator = icr_estimator or IcrEstimator()
        self.row = controller_row(self.name, params, gains, icr_x_mode, icr_x_m,
                                  self.icr_estimator.config, resistance_velocity,
                                  self.disturbance, self.arm_ff)
        self._sat: FloatArray = np.zeros(2)  # the last saturation signs (..., 2)
        self._cs: FloatArray | None = None
        warm_up()
        self._carry: FloatArray | None = None  # extension state handed over by a switch

    def reset(self) -> None:
        """Forget all internal state (filters, ICR estimate, saturation)."""
        self.icr_estimator.reset()
        self._sat = np.zeros(2)
        self._cs = None
        self._carry = None

    @property
    def disturbance_state(self) -> FloatArray | None:
        """The extension's state rows (n, N_DIST_STATE) (``disturbance.DS_*``), None before
        the first period."""
        return None if self._cs is None else self._cs[:, CS_DIST:].copy()

    def compute(
        self, state: ControllerInput, reference: ReferenceSample, dt_s: float,
        arm: ArmMeasurement | None = None,
    ) -> tuple[FloatArray, ControllerDiagnostics]:
        """Torque [τ_L, τ_R] ``(..., 2)`` for one control period of ``dt_s`` and diagnostics;
        ``arm`` (the measured arm state, None: not measured) feeds the arm-state feed-forward
        when the gain set turns it on."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
        odom_in = [np.asarray(getattr(state, f.name), float)
                   for f in dataclasses.fields(ControllerInput)]
        ref_in = [np.asarray(getattr(reference, f), float) for f in (
            "x_m", "y_m", "yaw_rad", "v_mps", "omega_radps", "v_dot_mps2", "omega_dot_radps2")]
        shape = np.broadcast_shapes(*(a.shape for a in odom_in + ref_in))
        n = math.prod(shape)
        odom = np.stack([np.broadcast_to(a, shape).ravel() for a in odom_in], axis=-1)
        ref = np.stack([np.broadcast_to(a, shape).ravel() for a in ref_in], axis=-1)
        if self._cs is None or self._cs.shape[0] != n:
            if self._cs is not None and self._cs.shape[0] != 1:
                raise ValueError(f"batch size changed from {self._cs.shape[0]} to {n}; "
                                 "call reset()")
            cs = initial_controller_state(
                n, np.broadcast_to(self.icr_estimator.icr_x_m, shape).ravel())
            cs[:, CS_SAT_L:CS_SAT_R + 1] = np.broadcast_to(self._sat, shape + (2,)).reshape(-1, 2)
            if self._carry is not None and self._carry.shape[0] == n:
                cs[:, CS_DIST:] = self._carry
            self._cs = cs
        elif self.icr_x_mode == "estimated":  # the estimator may have been handed over
            self._cs[:, CS_ICR_X] = np.broadcast_to(self.icr_estimator.icr_x_m, shape).ravel()
        out = np.empty((n, N_DIAG))
        control_batch(self.row, self._cs, odom, np.ascontiguousarray(ref), arm_row(arm, shape),
                      float(dt_s), out)
        if self.icr_x_mode == "estimated":
            self.icr_estimator.set(self._cs[:, CS_ICR_X].reshape(shape))
        self._sat = self._cs[:, CS_SAT_L:CS_SAT_R + 1].reshape(shape + (2,)).copy()

        def col(j: int) -> FloatArray:
            return out[:, j].reshape(shape)

        def pair(j: int) -> FloatArray:
            return out[:, j:j + 2].reshape(shape + (2,))

        tau = pair(D_TAU_L)
        diag = ControllerDiagnostics(
            controller=self.name, e_x_m=col(D_E_X), e_y_m=col(D_E_Y), e_yaw_rad=col(D_E_YAW),
            e_v_r_mps=col(D_E_V_R), v_c_error=pair(D_VC_ERR_X), v_c=pair(D_VC_X), u=pair(D_U_X),
            tau_requested_nm=pair(D_TAU_REQ_L), tau_nm=tau, saturated=pair(D_SAT_L) > 0.5,
            icr_x_m=col(D_ICR_X))
        return tau, diag


class BacksteppingController(_Controller):
    """Eqs. (16)-(17); stateless apart from the ICR estimate and the saturation signs."""

    name = "backstepping"


class PDBacksteppingController(_Controller):
    """Eq. (18') with incremental PD channels and anti-wind-up, then Eq. (17)."""

    name = "pd_backstepping"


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
    (:class:`DisturbanceConfig`, all off by default: the paper's laws), and so is
    ``arm_feedforward`` (:class:`ArmFeedforwardConfig`, ``mode: none`` by default).
    ``previous`` hands over the ICR estimator, the last saturation state and the extension's
    state (integral, estimates) for a runtime switch."""
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"unknown controller {name!r} (expected one of {CONTROLLER_NAMES})")
    cfg = load_controller_config() if gains is None else gains
    unknown = sorted(set(cfg) - {*CONTROLLER_NAMES, "icr_estimator", "disturbance",
                                 "arm_feedforward"})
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
    disturbance = DisturbanceConfig(**_section(cfg, "disturbance", DisturbanceConfig, False))
    arm_ff = ArmFeedforwardConfig(**_section(cfg, "arm_feedforward", ArmFeedforwardConfig,
                                             False))
    controller: _Controller
    if name == "backstepping":
        controller = BacksteppingController(
            params, BacksteppingGains(**section), icr_x_mode, icr_x_m, estimator,
            resistance_velocity, disturbance, arm_ff,
        )
    else:
        controller = PDBacksteppingController(
            params, PDBacksteppingGains(**section), icr_x_mode, icr_x_m, estimator,
            resistance_velocity, disturbance, arm_ff,
        )
    if isinstance(previous, _Controller):
        controller._sat = previous._sat.copy()
        controller._carry = previous.disturbance_state  # integral and estimates carry over
    return controller
