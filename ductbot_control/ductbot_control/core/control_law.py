"""The tracking-control period as one compiled kernel, and its row layouts (Eqs. (7), (16)-(18)).

:func:`control_period` is the whole pipeline of ``ductbot_control.core.controller`` for one
element (error, error rate, ICR_x, v_c and v̇_c, Eq. (17), Eq. (7), saturation). It takes the
controller row (:func:`controller_row`: the nominal platform row, then the ``C_*`` entries:
type, gains, resistance velocity, ICR_x mode and the estimator's settings) and updates the
element's controller state row in place (``CS_*``: the PD channels of
``pd_backstepping.CS_*``, the last saturation signs, the ICR_x estimate, then the disturbance
extension's state ``disturbance.DS_*`` from ``CS_DIST``); the extension's switch and row follow
the gains in the controller row (``C_EXT``, ``C_DIST``), then the arm-state feed-forward's mode
(``C_ARM_FF``, :mod:`ductbot_control.core.arm_feedforward`), which acts only where the period's
measured arm row is valid. Outputs: the ``D_*`` entries of one
diagnostics row.

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eqs. (7), (16)-(18).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core import (
    arm_feedforward,
    backstepping,
    disturbance,
    icr_estimator,
    jit,
    model,
    pd_backstepping,
    references,
)
from ductbot_control.core.arm_feedforward import (
    ARM_VALID,
    N_ARM,
    ArmFeedforwardConfig,
    arm_feedforward_resistance,
    sliding_resistance,
)
from ductbot_control.core.backstepping import (
    BacksteppingGains,
    error_rate,
    tracking_error,
    velocity_command,
    velocity_command_dot,
)
from ductbot_control.core.disturbance import (
    D_CRAB,
    DS_CRAB_VY,
    N_DIST_ROW,
    N_DIST_STATE,
    DisturbanceConfig,
    crab_command,
    disturbance_acceleration,
    disturbance_command,
    disturbance_row,
    limited_error,
    resistance_update,
)
from ductbot_control.core.icr_estimator import IcrEstimatorConfig, icr_update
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
from ductbot_control.core.references import LineReference

FloatArray = NDArray[np.float64]

__all__ = ["CONTROLLER_NAMES", "N_CONTROLLER", "N_CS", "N_DIAG", "RESISTANCE_VELOCITIES",
           "control_batch", "control_period", "controller_row", "initial_controller_state",
           "warm_up"]

CONTROLLER_NAMES = ("backstepping", "pd_backstepping")
# where the nominal model's resistance R̄ is evaluated (docs/control.md, "Resistance at v_c")
RESISTANCE_VELOCITIES = ("commanded", "measured")

# controller row: the nominal platform row, then
(C_TYPE, C_KP, C_KD, C_K4, C_CUTOFF, C_COMMANDED, C_ESTIMATED, C_ICR_X, C_EST_THRESHOLD,
 C_EST_TIME_CONSTANT, C_EST_LIMIT) = (N_PLATFORM + i for i in (0, 1, 4, 7, 8, 9, 10, 11, 12,
                                                               13, 14))
# then the disturbance extension: on/off, and its row (disturbance.D_*)
C_EXT, C_DIST = N_PLATFORM + 15, N_PLATFORM + 16
# then the arm-state feed-forward's mode (arm_feedforward.ARM_FEEDFORWARD_MODES: 0 none)
C_ARM_FF = C_DIST + N_DIST_ROW
N_CONTROLLER = C_ARM_FF + 1
# controller state row: the PD channels (pd_backstepping.CS_*: 0-9), then
CS_SAT_L, CS_SAT_R, CS_ICR_X = 10, 11, 12
CS_DIST = 13  # the extension's state (disturbance.DS_*)
N_CS = CS_DIST + N_DIST_STATE
# diagnostics row
(D_E_X, D_E_Y, D_E_YAW, D_E_V_R, D_VC_ERR_X, D_VC_ERR_W, D_VC_X, D_VC_W, D_U_X, D_U_W,
 D_TAU_REQ_L, D_TAU_REQ_R, D_TAU_L, D_TAU_R, D_SAT_L, D_SAT_R, D_ICR_X) = range(17)
N_DIAG = 17


@kernel
def control_period(cr, cs, x_m, y_m, yaw_rad, v_x, v_y, omega, ref, arm, dt_s, out):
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
    arm : (arm_feedforward.N_ARM,) float64
        Measured arm state (``arm_feedforward.ARM_*``); zeros (not valid): no feed-forward.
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
    # disturbance rejection (docs/control.md): off = the paper's laws exactly
    ext = cr[C_EXT] != 0.0
    dr, ds = cr[C_DIST:C_DIST + N_DIST_ROW], cs[CS_DIST:CS_DIST + N_DIST_STATE]
    e_meas_x, e_meas_y = e_x, e_y  # reported; the law may see them clamped
    crab = 0.0  # the sliding crab engaged this period
    if ext:  # bounded start-up (docs/control.md "Round 4")
        e_x, e_y, ex_dot, ey_dot = limited_error(dr, ds, e_x, e_y, ex_dot, ey_dot, dt_s)
    if cr[C_TYPE] == 0.0:  # backstepping, Eq. (16)
        vc_x, vc_w = velocity_command(k1, k2, k3, e_x, e_y, e_yaw, v_r, omega_r)
        vcd_x, vcd_w = velocity_command_dot(k1, k2, k3, e_y, e_yaw, ex_dot, ey_dot, eyaw_dot,
                                            v_r, v_r_dot, omega_r_dot)
    else:  # PD-backstepping, Eq. (18')
        # the channels' signal and rate as tuples (no allocation per period)
        sig = (e_x, e_y, np.sin(e_yaw))
        sig_dot = (ex_dot, ey_dot, np.cos(e_yaw) * eyaw_dot)
        u_dot = np.empty(3)
        pd_channels(cr[C_KP:C_KP + 3], cr[C_KD:C_KD + 3], cr[C_CUTOFF], cs, sig, sig_dot, dt_s,
                    cs[CS_SAT_L], cs[CS_SAT_R], v_r, u_dot)
        vc_x, vc_w = velocity_command_pd(e_yaw, v_r, omega_r, cs[CS_U], cs[CS_U + 1],
                                         cs[CS_U + 2])
        vcd_x, vcd_w = velocity_command_pd_dot(e_yaw, eyaw_dot, v_r, v_r_dot, omega_r_dot,
                                               u_dot[0], cs[CS_U + 1], cs[CS_U + 2], u_dot[1],
                                               u_dot[2])
    if ext:
        dvc_x, dvc_w, dvcd_x, dvcd_w = disturbance_command(
            dr, ds, e_x, e_y, e_yaw, v_x, omega, v_r, v_r_dot, k3, cs[CS_SAT_L], cs[CS_SAT_R],
            dt_s)
        vc_x, vc_w, vcd_x, vcd_w = vc_x + dvc_x, vc_w + dvc_w, vcd_x + dvcd_x, vcd_w + dvcd_w
        if dr[D_CRAB] != 0.0:  # beyond the lateral capacity (docs/control.md "Sliding crab")
            ey_meas_dot = -omega * e_meas_x + v_r * math.sin(e_yaw) - v_y
            crab, w_c, w_c_dot = crab_command(dr, ds, e_meas_y, e_yaw, ey_meas_dot, eyaw_dot,
                                              v_y, v_r, omega_r, omega_r_dot, dt_s)
            if crab != 0.0:
                vc_w, vcd_w = w_c, w_c_dot
    k4 = cr[C_K4]
    u_x, u_w = vcd_x + k4 * (vc_x - v_x), vcd_w + k4 * (vc_w - omega)  # Eq. (17)
    if ext:
        a_x, a_w = disturbance_acceleration(dr, ds)
        u_x, u_w = u_x - a_x, u_w - a_w
    r_vx, r_w = (vc_x, vc_w) if cr[C_COMMANDED] != 0.0 else (v_x, omega)  # R̄ at v_c or v
    if crab != 0.0:  # sliding: R̄ at the mean slide (docs/control.md "Sliding crab")
        R_x, R_w = sliding_resistance(cr, arm, r_vx, r_w, ds[DS_CRAB_VY], icr, dt_s)
    elif cr[C_ARM_FF] != 0.0 and arm[ARM_VALID] != 0.0:  # the brush's loads (docs/control.md)
        R_x, R_w = arm_feedforward_resistance(cr, arm, cr[C_ARM_FF], r_vx, r_w, icr, dt_s)
    else:
        R_x, R_w = reduced_resistance(cr, r_vx, r_w, icr)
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
        if cr[C_ARM_FF] != 0.0 and arm[ARM_VALID] != 0.0:
            Rv_x, Rv_w = arm_feedforward_resistance(cr, arm, cr[C_ARM_FF], v_x, omega, icr, dt_s)
        else:
            Rv_x, Rv_w = reduced_resistance(cr, v_x, omega, icr)
        dtau_L, dtau_R = out[D_TAU_L] - tau_L, out[D_TAU_R] - tau_R
        m = cr[P_m]
        a_nom_x = u_x + (R_x - Rv_x + (dtau_L + dtau_R) / cr[P_r]) / m
        a_nom_w = u_w + (R_w - Rv_w + 0.5 * cr[P_w] * (dtau_R - dtau_L) / cr[P_r]) / (
            cr[P_I] + m * icr * icr)
        resistance_update(dr, ds, v_x, omega, a_nom_x, a_nom_w, dt_s)
    out[D_E_X], out[D_E_Y], out[D_E_YAW] = e_meas_x, e_meas_y, e_yaw
    out[D_E_V_R] = v_r - v_x
    out[D_VC_ERR_X], out[D_VC_ERR_W] = vc_x - v_x, vc_w - omega
    out[D_VC_X], out[D_VC_W], out[D_U_X], out[D_U_W] = vc_x, vc_w, u_x, u_w
    out[D_ICR_X] = icr


@kernel
def control_batch(cr, cs, odom, ref, arm, dt_s, out):
    """:func:`control_period` for every row b of cs (N, N_CS), odom (N, 6) = (x, y, yaw, v_x,
    v_y, omega), ref (N, N_SAMPLE), arm (N, N_ARM), into out (N, N_DIAG)."""
    for b in range(cs.shape[0]):
        control_period(cr, cs[b], odom[b, 0], odom[b, 1], odom[b, 2], odom[b, 3], odom[b, 4],
                       odom[b, 5], ref[b], arm[b], dt_s, out[b])


def controller_row(
    name: str,
    params: PlatformParams,
    gains: BacksteppingGains | PDBacksteppingGains,
    icr_x_mode: str = "fixed",
    icr_x_m: float = 0.0,
    icr_config: IcrEstimatorConfig | None = None,
    resistance_velocity: str = "commanded",
    disturbance: DisturbanceConfig | None = None,
    arm_ff: ArmFeedforwardConfig | None = None,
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
                           disturbance_row(dist), [(arm_ff or ArmFeedforwardConfig()).code]])


def initial_controller_state(n: int, icr_x_m: ArrayLike = 0.0) -> FloatArray:
    """(n, N_CS) state rows of controllers that have not run: PD at rest, no saturation."""
    cs = np.zeros((n, N_CS))
    cs[:, CS_ICR_X] = icr_x_m
    return cs


_SOURCES = [str(m.__file__) for m in (arm_feedforward, backstepping, icr_estimator, jit, model,
                                      pd_backstepping, references, disturbance)] + [__file__]


def warm_up() -> None:
    """Load (or compile) the kernels once per process (``jit.warm_up``): controllers call it
    when built, so a node's first control period does not compile."""
    jit.warm_up("controller")


def _warm_up() -> None:
    """Load (or compile) the kernels a controller and a reference run (``jit.warm_up``)."""
    ref = LineReference().sample(np.zeros(1))
    row = controller_row("pd_backstepping", PlatformParams(),
                         PDBacksteppingGains((1.0, 1.0, 1.0), (0.0, 0.0, 0.0), 1.0, 1.0))
    odom = np.zeros((1, 6))
    refs = np.stack([getattr(ref, f) for f in references.SAMPLE_FIELDS], axis=-1)
    control_batch(row, initial_controller_state(1), odom, refs, np.zeros((1, N_ARM)), 0.01,
                  np.empty((1, N_DIAG)))


jit.register_warm_up("controller", _SOURCES, _warm_up, 3.0)
