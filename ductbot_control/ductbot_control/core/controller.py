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
the ICR_x estimate; an extension, e.g. an integral state, appends entries after ``N_CS`` and
reads them in :func:`control_period`). Its outputs are the ``D_*`` entries of one diagnostics
row. The classes below wrap it for the ROS node and for batches of any shape.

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

from ductbot_control.core import (
    backstepping,
    icr_estimator,
    jit,
    model,
    pd_backstepping,
    references,
)
from ductbot_control.core.backstepping import (
    BacksteppingGains,
    error_rate,
    tracking_error,
    velocity_command,
    velocity_command_dot,
)
from ductbot_control.core.disturbance import (
    N_DIST_ROW,
    N_DIST_STATE,
    DisturbanceConfig,
    disturbance_acceleration,
    disturbance_command,
    disturbance_row,
    resistance_update,
)
from ductbot_control.core.gain_sets import (
    default_controller_config_path,
    gain_set_names,
    load_controller_config,
)
from ductbot_control.core.icr_estimator import IcrEstimator, IcrEstimatorConfig, icr_update
from ductbot_control.core.jit import kernel
from ductbot_control.core.model import computed_torque, reduced_resistance
from ductbot_control.core.params import (
    N_PLATFORM,
    P_I,
    P_m,
    P_r,
    P_tau_max,
    P_w,
    PlatformParams,
    platform_row,
)
from ductbot_control.core.pd_backstepping import (
    CS_U,
    PDBacksteppingGains,
    pd_channels,
    velocity_command_pd,
    velocity_command_pd_dot,
)
from ductbot_control.core.references import LineReference, ReferenceSample

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "CONTROLLER_NAMES",
    "N_CONTROLLER",
    "N_CS",
    "N_DIAG",
    "RESISTANCE_VELOCITIES",
    "BacksteppingController",
    "ControllerDiagnostics",
    "ControllerInput",
    "PDBacksteppingController",
    "TrackingController",
    "control_period",
    "controller_row",
    "default_controller_config_path",
    "gain_set_names",
    "initial_controller_state",
    "load_controller_config",
    "make_controller",
]

CONTROLLER_NAMES = ("backstepping", "pd_backstepping")
# where the nominal model's resistance R̄ is evaluated (docs/control.md, "Resistance at v_c")
RESISTANCE_VELOCITIES = ("commanded", "measured")

# controller row: the nominal platform row, then
(C_TYPE, C_KP, C_KD, C_K4, C_CUTOFF, C_COMMANDED, C_ESTIMATED, C_ICR_X, C_EST_THRESHOLD,
 C_EST_TIME_CONSTANT, C_EST_LIMIT) = (N_PLATFORM + i for i in (0, 1, 4, 7, 8, 9, 10, 11, 12,
                                                               13, 14))
# then the disturbance extension: on/off, and its row (disturbance.D_*)
C_EXT, C_DIST = N_PLATFORM + 15, N_PLATFORM + 16
N_CONTROLLER = C_DIST + N_DIST_ROW
# controller state row: the PD channels (pd_backstepping.CS_*: 0-9), then
CS_SAT_L, CS_SAT_R, CS_ICR_X = 10, 11, 12
CS_DIST = 13  # the extension's state (disturbance.DS_*)
N_CS = CS_DIST + N_DIST_STATE
# diagnostics row
(D_E_X, D_E_Y, D_E_YAW, D_E_V_R, D_VC_ERR_X, D_VC_ERR_W, D_VC_X, D_VC_W, D_U_X, D_U_W,
 D_TAU_REQ_L, D_TAU_REQ_R, D_TAU_L, D_TAU_R, D_SAT_L, D_SAT_R, D_ICR_X) = range(17)
N_DIAG = 17


@kernel
def control_period(cr, cs, x_m, y_m, yaw_rad, v_x, v_y, omega, ref, dt_s, out):
    """One control period of one element (module docstring): torque and diagnostics.

    Parameters
    ----------
    cr : (N_CONTROLLER,) float64
        Controller row (:func:`controller_row`).
    cs : (N_CS,) float64
        Controller state row, updated in place.
    x_m, y_m, yaw_rad, v_x, v_y, omega : float
        Measured odometry: CM pose [m, m, rad], body velocity [m/s, m/s, rad/s].
    ref : (references.N_SAMPLE,) float64
        Reference sample (``references.reference_sample``).
    dt_s : float
        Control period [s] (> 0, checked by the caller).
    out : (N_DIAG,) float64
        Diagnostics row (``D_*``); D_TAU_L/R is the saturated torque [N m].
    """
    x_r, y_r, yaw_r, v_r, omega_r, v_r_dot, omega_r_dot = (ref[0], ref[1], ref[2], ref[3],
                                                           ref[4], ref[5], ref[6])
    e_x, e_y, e_yaw = tracking_error(x_m, y_m, yaw_rad, x_r, y_r, yaw_r)
    ex_dot, ey_dot, eyaw_dot = error_rate(e_x, e_y, e_yaw, v_x, omega, v_y, v_r, omega_r)
    if cr[C_ESTIMATED] != 0.0:
        cs[CS_ICR_X] = icr_update(cr[C_EST_THRESHOLD], cr[C_EST_TIME_CONSTANT], cr[C_EST_LIMIT],
                                  cs[CS_ICR_X], v_y, omega, dt_s)
        icr = cs[CS_ICR_X]
    else:
        icr = cr[C_ICR_X]
    k1, k2, k3 = cr[C_KP], cr[C_KP + 1], cr[C_KP + 2]
    if cr[C_TYPE] == 0.0:  # backstepping, Eq. (16)
        vc_x, vc_w = velocity_command(k1, k2, k3, e_x, e_y, e_yaw, v_r, omega_r)
        vcd_x, vcd_w = velocity_command_dot(k1, k2, k3, e_y, e_yaw, ex_dot, ey_dot, eyaw_dot,
                                            v_r, v_r_dot, omega_r_dot)
    else:  # PD-backstepping, Eq. (18')
        sig = np.empty(3)
        sig_dot = np.empty(3)
        u_dot = np.empty(3)
        sig[0], sig[1], sig[2] = e_x, e_y, np.sin(e_yaw)
        sig_dot[0], sig_dot[1], sig_dot[2] = ex_dot, ey_dot, np.cos(e_yaw) * eyaw_dot
        pd_channels(cr[C_KP:C_KP + 3], cr[C_KD:C_KD + 3], cr[C_CUTOFF], cs, sig, sig_dot, dt_s,
                    cs[CS_SAT_L], cs[CS_SAT_R], v_r, u_dot)
        vc_x, vc_w = velocity_command_pd(e_yaw, v_r, omega_r, cs[CS_U], cs[CS_U + 1],
                                         cs[CS_U + 2])
        vcd_x, vcd_w = velocity_command_pd_dot(e_yaw, eyaw_dot, v_r, v_r_dot, omega_r_dot,
                                               u_dot[0], cs[CS_U + 1], cs[CS_U + 2], u_dot[1],
                                               u_dot[2])
    # disturbance rejection (docs/control.md): off = the paper's laws exactly
    ext = cr[C_EXT] != 0.0
    dr, ds = cr[C_DIST:C_DIST + N_DIST_ROW], cs[CS_DIST:CS_DIST + N_DIST_STATE]
    if ext:
        dvc_x, dvc_w, dvcd_x, dvcd_w = disturbance_command(
            dr, ds, e_x, e_y, e_yaw, v_x, omega, v_r, v_r_dot, k3, cs[CS_SAT_L], cs[CS_SAT_R],
            dt_s)
        vc_x, vc_w, vcd_x, vcd_w = vc_x + dvc_x, vc_w + dvc_w, vcd_x + dvcd_x, vcd_w + dvcd_w
    k4 = cr[C_K4]
    u_x, u_w = vcd_x + k4 * (vc_x - v_x), vcd_w + k4 * (vc_w - omega)  # Eq. (17)
    if ext:
        a_x, a_w = disturbance_acceleration(dr, ds)
        u_x, u_w = u_x - a_x, u_w - a_w
    if cr[C_COMMANDED] != 0.0:  # R̄ at v_c instead of v (docs/control.md)
        R_x, R_w = reduced_resistance(cr, vc_x, vc_w, icr)
    else:
        R_x, R_w = reduced_resistance(cr, v_x, omega, icr)
    tau_max = cr[P_tau_max]
    tau_L, tau_R = computed_torque(cr, v_x, omega, u_x, u_w, icr, R_x, R_w)  # Eq. (7)
    out[D_TAU_REQ_L], out[D_TAU_REQ_R] = tau_L, tau_R
    for j in range(2):
        tau = out[D_TAU_REQ_L + j]
        # never emit a non-finite torque (the node checks its inputs; this guards the maths)
        out[D_TAU_L + j] = min(max(tau, -tau_max), tau_max) if np.isfinite(tau) else 0.0
        saturated = abs(tau) >= tau_max  # NaN -> False, ±inf -> True
        out[D_SAT_L + j] = 1.0 if saturated else 0.0
        cs[CS_SAT_L + j] = np.sign(tau) if saturated else 0.0
    if ext:
        # nominal acceleration of the applied τ: M̄⁻¹(B̄τ - C̄v - R̄(v)) = u + M̄⁻¹(ΔR̄ + B̄Δτ)
        Rv_x, Rv_w = reduced_resistance(cr, v_x, omega, icr)
        dtau_L, dtau_R = out[D_TAU_L] - tau_L, out[D_TAU_R] - tau_R
        m = cr[P_m]
        a_nom_x = u_x + (R_x - Rv_x + (dtau_L + dtau_R) / cr[P_r]) / m
        a_nom_w = u_w + (R_w - Rv_w + 0.5 * cr[P_w] * (dtau_R - dtau_L) / cr[P_r]) / (
            cr[P_I] + m * icr * icr)
        resistance_update(dr, ds, v_x, omega, a_nom_x, a_nom_w, dt_s)
    out[D_E_X], out[D_E_Y], out[D_E_YAW], out[D_E_V_R] = e_x, e_y, e_yaw, v_r - v_x
    out[D_VC_ERR_X], out[D_VC_ERR_W] = vc_x - v_x, vc_w - omega
    out[D_VC_X], out[D_VC_W], out[D_U_X], out[D_U_W] = vc_x, vc_w, u_x, u_w
    out[D_ICR_X] = icr


@kernel
def _control_all(cr, cs, odom, ref, dt_s, out):
    for b in range(cs.shape[0]):
        control_period(cr, cs[b], odom[b, 0], odom[b, 1], odom[b, 2], odom[b, 3], odom[b, 4],
                       odom[b, 5], ref[b], dt_s, out[b])


_SOURCES = [str(m.__file__) for m in (backstepping, icr_estimator, jit, model, pd_backstepping,
                                      references)] + [__file__]


def _warm_up() -> None:
    """Load (or compile) the kernels a controller and a reference run (``jit.warm_up``)."""
    ref = LineReference().sample(np.zeros(1))
    row = controller_row("pd_backstepping", PlatformParams(),
                         PDBacksteppingGains((1.0, 1.0, 1.0), (0.0, 0.0, 0.0), 1.0, 1.0))
    odom = np.zeros((1, 6))
    refs = np.stack([getattr(ref, f) for f in references.SAMPLE_FIELDS], axis=-1)
    _control_all(row, initial_controller_state(1), odom, refs, 0.01, np.empty((1, N_DIAG)))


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

    def compute(
        self, state: ControllerInput, reference: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, ControllerDiagnostics]: ...

    def reset(self) -> None: ...


def controller_row(
    name: str,
    params: PlatformParams,
    gains: BacksteppingGains | PDBacksteppingGains,
    icr_x_mode: str = "fixed",
    icr_x_m: float = 0.0,
    icr_config: IcrEstimatorConfig | None = None,
    resistance_velocity: str = "commanded",
    disturbance: DisturbanceConfig | None = None,
) -> FloatArray:
    """The controller as the kernel takes it: (N_CONTROLLER,) float64 (module docstring)."""
    if icr_x_mode not in ("fixed", "estimated"):
        raise ValueError(f"icr_x_mode must be 'fixed' or 'estimated', got {icr_x_mode!r}")
    if not math.isfinite(icr_x_m):
        raise ValueError(f"icr_x_m must be finite, got {icr_x_m!r}")
    if resistance_velocity not in RESISTANCE_VELOCITIES:
        raise ValueError(f"resistance_velocity must be one of {RESISTANCE_VELOCITIES}, "
                         f"got {resistance_velocity!r}")
    est = icr_config or IcrEstimatorConfig()
    if isinstance(gains, BacksteppingGains):
        kp, kd, cutoff = (gains.k1, gains.k2, gains.k3), (0.0, 0.0, 0.0), 1.0
    else:
        kp, kd, cutoff = gains.kp, gains.kd, gains.derivative_cutoff_hz
    ctrl = [0.0 if name == "backstepping" else 1.0, *kp, *kd, gains.k4, cutoff,
            float(resistance_velocity == "commanded"), float(icr_x_mode == "estimated"),
            icr_x_m, est.omega_threshold_radps, est.time_constant_s, est.limit_m]
    dist = disturbance or DisturbanceConfig()
    return np.concatenate([platform_row(params), ctrl, [float(dist.enabled)],
                           disturbance_row(dist)])


def initial_controller_state(n: int, icr_x_m: ArrayLike = 0.0) -> FloatArray:
    """(n, N_CS) state rows of controllers that have not run: PD at rest, no saturation."""
    cs = np.zeros((n, N_CS))
    cs[:, CS_ICR_X] = icr_x_m
    return cs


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
    ) -> None:
        self.params = params
        self.disturbance = disturbance or DisturbanceConfig()
        self.gains = gains
        self.icr_x_mode = icr_x_mode
        self.icr_x_m = icr_x_m
        self.resistance_velocity = resistance_velocity
        self.icr_estimator = icr_estimator or IcrEstimator()
        self.row = controller_row(self.name, params, gains, icr_x_mode, icr_x_m,
                                  self.icr_estimator.config, resistance_velocity,
                                  self.disturbance)
        self._sat: FloatArray = np.zeros(2)  # the last saturation signs (..., 2)
        self._cs: FloatArray | None = None
        jit.warm_up("controller", _SOURCES, _warm_up, 3.0)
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
        self, state: ControllerInput, reference: ReferenceSample, dt_s: float
    ) -> tuple[FloatArray, ControllerDiagnostics]:
        """Torque [τ_L, τ_R] ``(..., 2)`` for one control period of ``dt_s`` and diagnostics."""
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
        _control_all(self.row, self._cs, odom, np.ascontiguousarray(ref), float(dt_s), out)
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
    (:class:`DisturbanceConfig`, all off by default: the paper's laws). ``previous`` hands
    over the ICR estimator, the last saturation state and the extension's state (integral,
    estimates) for a runtime switch."""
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
    disturbance = DisturbanceConfig(**_section(cfg, "disturbance", DisturbanceConfig, False))
    controller: _Controller
    if name == "backstepping":
        controller = BacksteppingController(
            params, BacksteppingGains(**section), icr_x_mode, icr_x_m, estimator,
            resistance_velocity, disturbance,
        )
    else:
        controller = PDBacksteppingController(
            params, PDBacksteppingGains(**section), icr_x_mode, icr_x_m, estimator,
            resistance_velocity, disturbance,
        )
    if isinstance(previous, _Controller):
        controller._sat = previous._sat.copy()
        controller._carry = previous.disturbance_state  # integral and estimates carry over
    return controller
