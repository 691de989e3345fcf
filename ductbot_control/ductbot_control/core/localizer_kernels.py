r"""The duct EKF as compiled kernels: prediction, gated range update, status, outputs.

The equations are those of :mod:`ductbot_control.core.localizer` (its docstring); these
kernels are their one implementation, called by the ``duct_localizer`` node (through
``localizer.DuctLocalizer``) and by the offline closed loop. Each element has a localizer row
(``localizer.localizer_row``: noise model, gates, fault handling, the initial encoder scale
and covariance, the map's width and table step, and one block of ``LM_*`` entries per ranger
mount) and its state: ``x`` (6,) = [s, y_d, psi_d, b_g, v_c, k_e], ``P`` (6, 6) and the row ``ls``
(``LS_*``: filter time, time of the last reading used, the NIS average, the last inputs, the
outcome counters ``LS_COUNTS + OUTCOMES.index(...)`` and per ranger the health ``LH_*``:
quarantined, unusable / usable / identical readings in a row, the last reading). The map is
its table (``duct_map.DuctMap.table``, (n, 4)).

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper), Eqs. (2), (8), (10).
"""

from __future__ import annotations

import math

import numpy as np

from ductbot_control.core.duct_map import frenet_to_map, grid_lookup
from ductbot_control.core.jit import kernel
from ductbot_control.core.range_model import predicted_range

S, Y, PSI, B, VC, KE = range(6)
N_STATES = 6
MAX_MOUNTS = 4  # ranger mounts of a row
MAX_RAYS = 9  # rays per cone at most
OUTCOMES = ("accepted", "rejected_nan", "no_echo", "too_close", "stuck", "gated",
            "quarantined")
(ACCEPTED, REJECTED_NAN, NO_ECHO, TOO_CLOSE, STUCK, GATED, QUARANTINED) = range(7)
REJECTED_INPUTS, REACQUISITIONS = 7, 8
COUNTERS = (*OUTCOMES, "rejected_inputs", "reacquisitions")
# status codes of localizer_status (level: OK 0, WARN 1, ERROR 2)
ST_OK, ST_QUARANTINED, ST_TIMEOUT, ST_LATERAL_STD, ST_NOT_FINITE = range(5)
STATUS_LEVEL = (0, 1, 1, 2, 2)
# d kappa / ds by a central difference over +-this [m]: the sampled bends' curvature steps
# over one 5 cm segment, so the slope is spread over about the same length
DKAPPA_BASE_M = 0.025
# a reading with |dr/ds| at most this does not see s (straights, constant arcs: 0 up to the
# difference's rounding; a bend's entry: 0.05-0.09) [-]
H_S_BLIND = 1e-3

# localizer row
(LR_SIGMA_V, LR_SIGMA_V_FRAC, LR_SIGMA_OMEGA, LR_BIAS_WALK, LR_CREEP_WALK, LR_TAU_C,
 LR_SCALE_WALK, LR_GATE, LR_STUCK, LR_FAULT, LR_RECOVER, LR_REACQUIRE, LR_TIMEOUT,
 LR_MAX_LAT_STD, LR_HALF_W, LR_STEP, LR_N_MOUNTS, LR_KE0, LR_S_GAIN, LR_CREEP_WALK_START,
 LR_STARTUP) = range(21)
LR_P0 = 21  # initial variances of the 6 states
LR_MOUNTS = LR_P0 + N_STATES
(LM_X, LM_Y, LM_YAW, LM_R_VAR, LM_N_RAYS) = range(5)
LM_ALPHAS = 5  # MAX_RAYS ray offsets in the cone [rad]
N_LM = LM_ALPHAS + MAX_RAYS
N_LOCALIZER_ROW = LR_MOUNTS + MAX_MOUNTS * N_LM
# localizer state row
LS_T, LS_LAST_USED, LS_NIS, LS_LAST_V, LS_LAST_W = range(5)
LS_COUNTS = 5
LS_HEALTH = LS_COUNTS + len(COUNTERS)
(LH_QUARANTINED, LH_BAD, LH_GOOD, LH_SAME, LH_LAST) = range(5)
N_LH = 5
N_LOCALIZER_STATE = LS_HEALTH + MAX_MOUNTS * N_LH


@kernel
def _sandwich(A, P):
    """A P A^T of 6 x 6 matrices, into P (loops: no BLAS in the compiled core)."""
    AP = np.zeros((N_STATES, N_STATES))
    for i in range(N_STATES):
        for k in range(N_STATES):
            a = A[i, k]
            if a != 0.0:
                for j in range(N_STATES):
                    AP[i, j] += a * P[k, j]
    for i in range(N_STATES):
        for j in range(N_STATES):
            acc = 0.0
            for k in range(N_STATES):
                acc += AP[i, k] * A[j, k]
            P[i, j] = acc


@kernel
def ekf_predict(x, P, dt_s, v_mps, omega_g_radps, kappa_1pm, dkappa_ds, q_v, q_omega, q_b,
                q_c, q_k, tau_c_s):
    r"""EKF prediction over ``dt_s`` in place (equations: ``localizer`` module docstring).

    Parameters
    ----------
    x : ndarray, shape (6,)
        [s, y_d, psi_d, b_g, v_c, k_e] [m, m, rad, rad/s, m/s, -], updated in place.
    P : ndarray, shape (6, 6)
        Covariance, updated in place: F P F^T + G Q G^T with F = I + A dt.
    dt_s : float
        Period [s].
    v_mps, omega_g_radps : float
        Encoder speed [m/s], gyro rate [rad/s].
    kappa_1pm, dkappa_ds : float
        Map curvature at s [1/m] and its slope [1/m^2].
    q_v, q_omega : float
        Variances of v [(m/s)^2] and omega_g [(rad/s)^2].
    q_b, q_c, q_k : float
        Random-walk intensities of b_g [(rad/s)^2/s], v_c [(m/s)^2/s] and k_e [1/s].
    tau_c_s : float
        Creep correlation time [s].

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper), Eq. (2).
    """
    y, psi, b, vc, ke = x[Y], x[PSI], x[B], x[VC], x[KE]
    c, sn = math.cos(psi), math.sin(psi)
    den = 1.0 - kappa_1pm * y
    if den < 0.1:  # beyond the bend's centre of curvature: not a pose inside a duct
        den = 0.1
    v = ke * v_mps
    s_dot = (v * c - vc * sn) / den
    ds_dy, ds_dpsi = s_dot * kappa_1pm / den, (-v * sn - vc * c) / den
    ds_dvc, ds_dke = -sn / den, v_mps * c / den
    x[S] += s_dot * dt_s
    x[Y] += (v * sn + vc * c) * dt_s
    x[PSI] += (omega_g_radps - b - kappa_1pm * s_dot) * dt_s
    x[VC] -= vc / tau_c_s * dt_s
    F = np.eye(N_STATES)
    F[S, Y], F[S, PSI], F[S, VC], F[S, KE] = (ds_dy * dt_s, ds_dpsi * dt_s, ds_dvc * dt_s,
                                              ds_dke * dt_s)
    F[Y, PSI], F[Y, VC], F[Y, KE] = (v * c - vc * sn) * dt_s, c * dt_s, v_mps * sn * dt_s
    F[PSI, S] = -dkappa_ds * s_dot * dt_s
    F[PSI, Y], F[PSI, PSI] = -kappa_1pm * ds_dy * dt_s, 1.0 - kappa_1pm * ds_dpsi * dt_s
    F[PSI, B], F[PSI, VC] = -dt_s, -kappa_1pm * ds_dvc * dt_s
    F[PSI, KE] = -kappa_1pm * ds_dke * dt_s
    F[VC, VC] = 1.0 - dt_s / tau_c_s
    _sandwich(F, P)
    g = np.zeros(N_STATES)
    g[S], g[Y], g[PSI] = c / den * ke * dt_s, sn * ke * dt_s, -kappa_1pm * c / den * ke * dt_s
    for i in range(3):
        for j in range(3):
            P[i, j] += q_v * g[i] * g[j]
    P[PSI, PSI] += q_omega * dt_s * dt_s
    P[B, B] += q_b * dt_s
    P[VC, VC] += q_c * dt_s
    P[KE, KE] += q_k * dt_s


@kernel
def ekf_scalar_update(x, P, h_s, h_y, h_psi, nu, r_var, gate_chi2, s_gain):
    r"""Gated scalar EKF update with H = [h_s, h_y, h_psi, 0, 0, 0], in place if accepted.

    .. math::

        S = H P H^T + \sigma_r^2,\quad d^2 = \nu^2 / S,\quad
        K = P H^T / S,\quad K_s \leftarrow \beta_s K_s,\quad
        \mathbf{x} \leftarrow \mathbf{x} + K\nu,\quad
        P \leftarrow (I - K H) P (I - K H)^T + K \sigma_r^2 K^T

    The Joseph form is the covariance of any gain, so the partial update of s (its gain
    scaled by ``s_gain`` = beta_s, a partial-update Schmidt-Kalman filter) keeps P that of the
    estimate; it stays symmetric positive definite in float64.

    Parameters
    ----------
    x : ndarray, shape (6,)
        State, updated in place when accepted.
    P : ndarray, shape (6, 6)
        Covariance, updated in place when accepted.
    h_s, h_y, h_psi : float
        dr/ds [-], dr/dy_d [-] and dr/dpsi_d [m/rad].
    nu : float
        Innovation z - h(x) [m].
    r_var : float
        Measurement variance sigma_r^2 [m^2].
    gate_chi2 : float
        Gate on d^2 [-].
    s_gain : float
        beta_s, the fraction of the optimal gain applied to s [-] (1: the plain EKF).

    Returns
    -------
    tuple
        ``(accepted, d2)``: whether the reading was fused and its normalised innovation
        squared.

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper).
    """
    ph = np.empty(N_STATES)
    for i in range(N_STATES):
        ph[i] = P[i, S] * h_s + P[i, Y] * h_y + P[i, PSI] * h_psi
    s_var = h_s * ph[S] + h_y * ph[Y] + h_psi * ph[PSI] + r_var
    d2 = nu * nu / s_var
    if not d2 <= gate_chi2:
        return False, d2
    k = ph / s_var
    k[S] *= s_gain
    for i in range(N_STATES):
        x[i] += k[i] * nu
    ikh = np.eye(N_STATES)
    for i in range(N_STATES):
        ikh[i, S] -= k[i] * h_s
        ikh[i, Y] -= k[i] * h_y
        ikh[i, PSI] -= k[i] * h_psi
    _sandwich(ikh, P)
    for i in range(N_STATES):
        for j in range(N_STATES):
            P[i, j] += r_var * k[i] * k[j]
    return True, d2


@kernel
def _record_health(lr, ls, j, usable):
    """Ranger j's health after a usable or unusable reading: quarantine after ``fault_count``
    unusable in a row, back in use after ``recover_count`` gate passes in a row."""
    h = LS_HEALTH + j * N_LH
    if usable:
        ls[h + LH_BAD], ls[h + LH_GOOD] = 0.0, ls[h + LH_GOOD] + 1.0
        if ls[h + LH_QUARANTINED] != 0.0 and ls[h + LH_GOOD] >= lr[LR_RECOVER]:
            ls[h + LH_QUARANTINED] = 0.0
    else:
        ls[h + LH_BAD], ls[h + LH_GOOD] = ls[h + LH_BAD] + 1.0, 0.0
        if ls[h + LH_BAD] >= lr[LR_FAULT]:
            ls[h + LH_QUARANTINED] = 1.0


@kernel
def _range_outcome(lr, table, x, P, ls, j, z):
    h = LS_HEALTH + j * N_LH
    if math.isnan(z) or math.isinf(z):
        _record_health(lr, ls, j, False)
        return REJECTED_NAN if math.isnan(z) else (NO_ECHO if z > 0.0 else TOO_CLOSE)
    ls[h + LH_SAME] = ls[h + LH_SAME] + 1.0 if z == ls[h + LH_LAST] else 0.0
    ls[h + LH_LAST] = z
    if ls[h + LH_SAME] + 1.0 >= lr[LR_STUCK]:
        _record_health(lr, ls, j, False)
        return STUCK
    m = LR_MOUNTS + j * N_LM
    pred, h_s, h_y, h_psi = predicted_range(
        table, lr[LR_STEP], x[S], x[Y], x[PSI], lr[LR_HALF_W], lr[m + LM_X], lr[m + LM_Y],
        lr[m + LM_YAW], lr[m + LM_ALPHAS:m + LM_ALPHAS + int(lr[m + LM_N_RAYS])])
    if not math.isfinite(pred):
        _record_health(lr, ls, j, False)
        return GATED
    r_var = lr[m + LM_R_VAR]
    if ls[h + LH_QUARANTINED] != 0.0:  # test only: fuse again after recover_count passes
        s_var = r_var
        for a, ha in ((S, h_s), (Y, h_y), (PSI, h_psi)):
            for b, hb in ((S, h_s), (Y, h_y), (PSI, h_psi)):
                s_var += ha * P[a, b] * hb
        _record_health(lr, ls, j, (z - pred) ** 2 / s_var <= lr[LR_GATE])
        return QUARANTINED
    # a reading blind to s moves s only through its cross-covariances: partial update
    s_gain = lr[LR_S_GAIN] if abs(h_s) <= H_S_BLIND else 1.0
    accepted, d2 = ekf_scalar_update(x, P, h_s, h_y, h_psi, z - pred, r_var, lr[LR_GATE],
                                       s_gain)
    _record_health(lr, ls, j, accepted)
    if not accepted:
        return GATED
    ls[LS_LAST_USED] = ls[LS_T]
    ls[LS_NIS] += 0.02 * (d2 - ls[LS_NIS])
    return ACCEPTED


@kernel
def localizer_update(lr, table, x, P, ls, j, z):
    """Fuse reading ``z`` [m] of ranger j (gates and faults: ``localizer`` module docstring);
    counts and returns its outcome (``OUTCOMES`` index)."""
    outcome = _range_outcome(lr, table, x, P, ls, j, z)
    ls[LS_COUNTS + outcome] += 1.0
    return outcome


@kernel
def localizer_predict(lr, table, x, P, ls, dt_s, v_mps, omega_g_radps):
    """Propagate over ``dt_s`` [s] with encoder speed [m/s] and gyro rate [rad/s]; a
    non-finite input is replaced by the previous one, a bad period skipped (both counted)."""
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        ls[LS_COUNTS + REJECTED_INPUTS] += 1.0
        return
    if not (math.isfinite(v_mps) and math.isfinite(omega_g_radps)):
        ls[LS_COUNTS + REJECTED_INPUTS] += 1.0
        v_mps, omega_g_radps = ls[LS_LAST_V], ls[LS_LAST_W]
    ls[LS_LAST_V], ls[LS_LAST_W] = v_mps, omega_g_radps
    step = lr[LR_STEP]
    kappa = grid_lookup(table, step, x[S])[3]
    dkappa = (grid_lookup(table, step, x[S] + DKAPPA_BASE_M)[3]
              - grid_lookup(table, step, x[S] - DKAPPA_BASE_M)[3]) / (2.0 * DKAPPA_BASE_M)
    sigma_v = lr[LR_SIGMA_V] + lr[LR_SIGMA_V_FRAC] * abs(v_mps)
    # the start slides sideways faster than the run's creep walk follows (docs/sensing.md)
    start = ls[LS_T] < lr[LR_STARTUP]
    creep_walk = lr[LR_CREEP_WALK_START] if start else lr[LR_CREEP_WALK]
    ekf_predict(x, P, dt_s, v_mps, omega_g_radps, kappa, dkappa, sigma_v * sigma_v,
                lr[LR_SIGMA_OMEGA] ** 2, lr[LR_BIAS_WALK] ** 2, creep_walk ** 2,
                lr[LR_SCALE_WALK] ** 2, lr[LR_TAU_C])
    ls[LS_T] += dt_s
    if ls[LS_T] - ls[LS_LAST_USED] > lr[LR_REACQUIRE]:
        failing = False
        for j in range(int(lr[LR_N_MOUNTS])):
            failing = failing or ls[LS_HEALTH + j * N_LH + LH_BAD] > 0.0
        if failing:  # readings arrive but none is used: open the gate again
            P[Y, Y] = max(P[Y, Y], lr[LR_P0 + Y])
            P[PSI, PSI] = max(P[PSI, PSI], lr[LR_P0 + PSI])
            ls[LS_COUNTS + REACQUISITIONS] += 1.0
            ls[LS_LAST_USED] = ls[LS_T]


@kernel
def localizer_status(lr, x, P, ls):
    """Status code ``ST_*`` (its level: ``STATUS_LEVEL``): ERROR for a non-finite estimate or
    a lateral std above ``max_lateral_std_m``, WARN for a quarantined ranger or no reading
    used for ``range_timeout_s``."""
    for i in range(N_STATES):
        if not math.isfinite(x[i]):
            return ST_NOT_FINITE
        for j in range(N_STATES):
            if not math.isfinite(P[i, j]):
                return ST_NOT_FINITE
    if math.sqrt(max(P[Y, Y], 0.0)) > lr[LR_MAX_LAT_STD]:
        return ST_LATERAL_STD
    for j in range(int(lr[LR_N_MOUNTS])):
        if ls[LS_HEALTH + j * N_LH + LH_QUARANTINED] != 0.0:
            return ST_QUARANTINED
    if ls[LS_T] - ls[LS_LAST_USED] > lr[LR_TIMEOUT]:
        return ST_TIMEOUT
    return ST_OK


@kernel
def localizer_feedback(lr, table, x, ls):
    """What the controller runs on: the CM pose in ``map`` (x, y, yaw) [m, m, rad] and the
    body twist (v_x, v_y, omega) = (k_e v, v_c, omega_g - b_g) [m/s, m/s, rad/s]."""
    px, py, pyaw = frenet_to_map(table, lr[LR_STEP], x[S], x[Y], x[PSI])
    return px, py, pyaw, x[KE] * ls[LS_LAST_V], x[VC], ls[LS_LAST_W] - x[B]
