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

from ductbot_control.core.duct_map import frenet_to_map, grid_lookup
from ductbot_control.core.jit import inline_kernel, kernel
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


@inline_kernel
def _dot_row(f, P, i):
    """f . P[i, :] of a 6-tuple f, skipping f's zeros."""
    acc = 0.0
    for k in range(N_STATES):
        if f[k] != 0.0:
            acc += f[k] * P[i, k]
    return acc


@inline_kernel
def _row_times_p(f, P):
    """f^T P of a 6-tuple f, as a tuple, skipping f's zeros."""
    a0 = a1 = a2 = a3 = a4 = a5 = 0.0
    for k in range(N_STATES):
        fk = f[k]
        if fk != 0.0:
            a0 += fk * P[k, 0]
            a1 += fk * P[k, 1]
            a2 += fk * P[k, 2]
            a3 += fk * P[k, 3]
            a4 += fk * P[k, 4]
            a5 += fk * P[k, 5]
    return a0, a1, a2, a3, a4, a5


@inline_kernel
def propagate_covariance(P, f_s, f_y, f_psi, f_vc, g, q_g):
    r"""P <- F P F^T + q_g g g^T in place for ekf_predict's F: rows s, y_d, psi_d the 6-tuples
    ``f_s``, ``f_y``, ``f_psi``, row v_c ``f_vc`` e_vc, rows b_g and k_e the identity's; g a
    6-tuple.

    No allocation (the three full rows of F P are tuples), no work for F's zeros: F P's rows are
    those three, P's b_g and k_e rows and f_vc times its v_c row; then each row of F P times
    F^T in place (its s, y_d and psi_d columns, f_vc its v_c column). The upper triangle is
    mirrored, so P stays exactly symmetric.
    """
    r_s, r_y, r_psi = _row_times_p(f_s, P), _row_times_p(f_y, P), _row_times_p(f_psi, P)
    for k in range(N_STATES):
        P[S, k], P[Y, k], P[PSI, k] = r_s[k], r_y[k], r_psi[k]
        P[VC, k] *= f_vc
    for i in range(N_STATES):
        c_s, c_y, c_psi = _dot_row(f_s, P, i), _dot_row(f_y, P, i), _dot_row(f_psi, P, i)
        P[i, S], P[i, Y], P[i, PSI] = c_s, c_y, c_psi
        P[i, VC] *= f_vc
    for i in range(N_STATES):
        for j in range(i, N_STATES):
            p_ij = P[i, j] + q_g * g[i] * g[j]
            P[i, j] = p_ij
            P[j, i] = p_ij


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
    # F = I + A dt: its rows s, y_d, psi_d and F[v_c, v_c] (the other rows: the identity's)
    f_s = (1.0, ds_dy * dt_s, ds_dpsi * dt_s, 0.0, ds_dvc * dt_s, ds_dke * dt_s)
    f_y = (0.0, 1.0, (v * c - vc * sn) * dt_s, 0.0, c * dt_s, v_mps * sn * dt_s)
    f_psi = (-dkappa_ds * s_dot * dt_s, -kappa_1pm * ds_dy * dt_s,
             1.0 - kappa_1pm * ds_dpsi * dt_s, -dt_s, -kappa_1pm * ds_dvc * dt_s,
             -kappa_1pm * ds_dke * dt_s)
    g = (c / den * ke * dt_s, sn * ke * dt_s, -kappa_1pm * c / den * ke * dt_s, 0.0, 0.0, 0.0)
    propagate_covariance(P, f_s, f_y, f_psi, 1.0 - dt_s / tau_c_s, g, q_v)
    P[PSI, PSI] += q_omega * dt_s * dt_s
    P[B, B] += q_b * dt_s
    P[VC, VC] += q_c * dt_s
    P[KE, KE] += q_k * dt_s


@kernel
def _p_h(P, h_s, h_y, h_psi):
    """P H^T for H = [h_s, h_y, h_psi, 0, 0, 0], a tuple (no allocation)."""
    return (P[0, S] * h_s + P[0, Y] * h_y + P[0, PSI] * h_psi,
            P[1, S] * h_s + P[1, Y] * h_y + P[1, PSI] * h_psi,
            P[2, S] * h_s + P[2, Y] * h_y + P[2, PSI] * h_psi,
            P[3, S] * h_s + P[3, Y] * h_y + P[3, PSI] * h_psi,
            P[4, S] * h_s + P[4, Y] * h_y + P[4, PSI] * h_psi,
            P[5, S] * h_s + P[5, Y] * h_y + P[5, PSI] * h_psi)


@kernel
def _gain(ph, i, s_var, s_gain):
    """Gain K_i = (P H^T)_i / S, times beta_s for s."""
    k = ph[i] / s_var
    return k * s_gain if i == S else k


@kernel
def ekf_scalar_update(x, P, h_s, h_y, h_psi, nu, r_var, gate_chi2, s_gain):
    r"""Gated scalar EKF update with H = [h_s, h_y, h_psi, 0, 0, 0], in place if accepted.

    .. math::

        S = H P H^T + \sigma_r^2,\quad d^2 = \nu^2 / S,\quad
        K = P H^T / S,\quad K_s \leftarrow \beta_s K_s,\quad
        \mathbf{x} \leftarrow \mathbf{x} + K\nu,\quad
        P \leftarrow (I - K H) P (I - K H)^T + K \sigma_r^2 K^T
          = P - K (P H^T)^T - (P H^T) K^T + S K K^T

    The Joseph form is the covariance of any gain, so the partial update of s (its gain
    scaled by ``s_gain`` = beta_s, a partial-update Schmidt-Kalman filter) keeps P that of the
    estimate; it stays symmetric positive definite in float64. It is evaluated expanded (the
    right-hand side above, exact for any K since P is symmetric): O(n^2) with P H^T in
    registers, no matrix products and no allocation; the upper triangle is computed and
    mirrored, so P stays exactly symmetric.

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
    ph = _p_h(P, h_s, h_y, h_psi)
    s_var = h_s * ph[S] + h_y * ph[Y] + h_psi * ph[PSI] + r_var
    d2 = nu * nu / s_var
    if not d2 <= gate_chi2:
        return False, d2
    for i in range(N_STATES):
        x[i] += _gain(ph, i, s_var, s_gain) * nu
    # the Joseph form expanded (P H^T = ph, H P H^T + r_var = s_var), upper triangle mirrored
    for i in range(N_STATES):
        k_i = _gain(ph, i, s_var, s_gain)
        for j in range(i, N_STATES):
            k_j = _gain(ph, j, s_var, s_gain)
            p_ij = P[i, j] - k_i * ph[j] - ph[i] * k_j + s_var * k_i * k_j
            P[i, j] = p_ij
            P[j, i] = p_ij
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
    # 0 * v is 0 for a finite v and NaN for inf or NaN: one test, no branch per entry (a sum
    # per row: short dependency chains)
    zero = 0.0
    for i in range(N_STATES):
        row = 0.0 * x[i]
        for j in range(N_STATES):
            row += 0.0 * P[i, j]
        zero += row
    if zero != 0.0:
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
