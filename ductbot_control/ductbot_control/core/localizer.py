r"""Duct localizer: an EKF in the duct frame on wheel-encoder speed, gyro rate and side rangers.

State :math:`\mathbf{x} = [s, y_d, \psi_d, b_g, v_c, k_e]`: arc length along the duct map's
centre line [m], lateral offset of the CM (left +) [m], heading to the duct [rad], gyro bias
[rad/s], the lateral creep velocity of the CM in the body frame [m/s] (the slip the encoders
cannot see: the paper's v_y = -ICR_x omega plus the brush's push, Eqs. (2), (10)) and the
encoder scale k_e (true speed / encoder speed: wheel slip under the brush load).

Prediction, inputs the encoder speed v (the driver's twist v_x) and the gyro rate omega_g,
curvature kappa(s) of the map (bends), Euler over the period dt:

.. math::

    \dot s = \frac{k_e v\cos\psi_d - v_c\sin\psi_d}{1 - \kappa y_d},\quad
    \dot y_d = k_e v\sin\psi_d + v_c\cos\psi_d,\quad
    \dot\psi_d = (\omega_g - b_g) - \kappa(s)\dot s,\quad
    \dot b_g = w_b,\quad \dot v_c = -v_c/\tau_c + w_c,\quad \dot k_e = w_k

with white input noise on v (slip: ``sigma_v_mps`` + ``sigma_v_frac`` |v|) and omega_g, and
random walks w_b, w_c, w_k; P <- F P F^T + G Q G^T with F = I + A dt (A the Jacobian above,
with d kappa / ds: s is corrected where the curvature changes, at a bend's entry and exit).
In a bend the walls look the same at every s, but a wrong k_e makes the predicted psi_d drift
by kappa (k_e - 1) v: the rangers' psi_d separates the encoder scale from the gyro bias
(observable on straights only through the bias, in bends through both).

Measurement: each ranger reading r_i against :func:`range_model.predicted_range` (the cone's
first echo, H = [0, dr/dy_d, dr/dpsi_d, 0, 0, 0]), one scalar update per reading. A reading is
used only if it is finite (NaN, +inf "no echo" and -inf "too close" are counted and skipped),
is not stuck (``stuck_count`` identical readings in a row), passes the Mahalanobis gate
:math:`\nu^2 / S \le` ``gate_chi2`` (S = H P H^T + sigma_r^2), and its sensor is healthy (a
sensor with ``fault_count`` unusable readings in a row is quarantined until ``recover_count``
readings in a row pass the gate). With no reading used for ``reacquire_s`` while readings
arrive, the lateral covariance is reset to its initial value so the gate opens again.

Heading observability: a sensor at the CM station (x_i = 0) has dr/dpsi_d = 0 at psi_d = 0,
so one sensor per side measures y_d only; two per side (x_i = +-x) measure psi_d through their
difference. (While moving, psi_d also shows slowly in y_d's drift, dy_d/dt = v sin psi_d.)

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper), Eqs. (2), (8), (10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ductbot_control.core.duct_map import DuctMap, frenet_to_map, grid_lookup
from ductbot_control.core.range_model import predicted_range, ray_offsets

__all__ = ["DuctLocalizer", "LocalizerParams", "OUTCOMES", "RangerMount", "ekf_predict",
           "ekf_scalar_update"]

Array = NDArray[np.float64]
S, Y, PSI, B, VC, KE = range(6)
N_STATES = 6
OUTCOMES = ("accepted", "rejected_nan", "no_echo", "too_close", "stuck", "gated",
            "quarantined")
OK, WARN, ERROR = 0, 1, 2
# d kappa / ds by a central difference over +-this [m]: the sampled bends' curvature steps
# over one 5 cm segment, so the slope is spread over about the same length
DKAPPA_BASE_M = 0.025


@dataclass(frozen=True)
class RangerMount:
    """One side ranger as the localizer knows it (body mount, cone, noise)."""

    name: str
    x_m: float  # mount x in base_link [m]
    y_m: float  # mount y in base_link [m]
    yaw_rad: float  # beam axis in base_link [rad] (+pi/2 left, -pi/2 right)
    fov_rad: float = math.radians(15.0)  # cone width [rad]
    n_rays: int = 5  # rays sampling the cone (the simulator's first-echo model)
    noise_std_m: float = 0.003  # range noise std used as sigma_r [m]

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaw_rad", "fov_rad", "noise_std_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        if self.noise_std_m <= 0.0 or self.n_rays < 1 or not 0.0 <= self.fov_rad < math.pi:
            raise ValueError(f"ranger {self.name!r}: need noise_std_m > 0, n_rays >= 1, "
                             f"0 <= fov_rad < pi")


@dataclass(frozen=True)
class LocalizerParams:
    """Noise model, gates and fault handling of the duct EKF."""

    sigma_v_mps: float = 0.005  # encoder speed noise (slip) [m/s]
    sigma_v_frac: float = 0.05  # ... plus this fraction of |v| [-]
    sigma_omega_radps: float = 0.003  # gyro rate noise [rad/s]
    bias_walk_radps: float = 2e-4  # gyro bias random walk [rad/s/sqrt(s)]
    creep_walk_mps: float = 0.02  # creep-velocity random walk [m/s/sqrt(s)]
    tau_c_s: float = 1.0  # creep-velocity correlation time [s]
    range_sigma_floor_m: float = 0.005  # added to each sensor's noise (model error) [m]
    gate_chi2: float = 9.0  # Mahalanobis gate nu^2/S (9: 3 sigma, 1 dof) [-]
    stuck_count: int = 10  # identical readings in a row -> stuck
    fault_count: int = 10  # unusable readings in a row -> sensor quarantined
    recover_count: int = 5  # gate passes in a row -> sensor back in use
    reacquire_s: float = 1.0  # no reading used for this long -> reset lateral covariance [s]
    range_timeout_s: float = 0.5  # no reading used for this long -> WARN [s]
    max_lateral_std_m: float = 0.03  # lateral std above this -> ERROR [m]
    sigma_s0_m: float = 0.02  # initial std of s [m]
    sigma_y0_m: float = 0.05  # initial std of y_d [m]
    sigma_psi0_rad: float = 0.05  # initial std of psi_d [rad]
    sigma_b0_radps: float = 0.01  # initial std of the gyro bias [rad/s]
    sigma_vc0_mps: float = 0.01  # initial std of the creep velocity [m/s]
    sigma_ke0: float = 0.05  # initial std of the encoder scale [-]
    scale_walk: float = 0.002  # encoder-scale random walk [1/sqrt(s)]

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


def ekf_predict(x: Array, P: Array, dt_s: float, v_mps: float, omega_g_radps: float,
                kappa_1pm: float, dkappa_ds: float, q_v: float, q_omega: float, q_b: float,
                q_c: float, q_k: float, tau_c_s: float) -> None:
    r"""EKF prediction over ``dt_s`` in place (equations in the module docstring).

    Parameters
    ----------
    x : ndarray, shape (6,)
        [s, y_d, psi_d, b_g, v_c, k_e] [m, m, rad, rad/s, m/s, -], updated in place.
    P : ndarray, shape (6, 6)
        Covariance, updated in place.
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
    g_v = np.array([c / den, sn, -kappa_1pm * c / den, 0.0, 0.0, 0.0]) * (ke * dt_s)
    P[:] = F @ P @ F.T + q_v * np.outer(g_v, g_v)
    P[PSI, PSI] += q_omega * dt_s * dt_s
    P[B, B] += q_b * dt_s
    P[VC, VC] += q_c * dt_s
    P[KE, KE] += q_k * dt_s


def ekf_scalar_update(x: Array, P: Array, h_y: float, h_psi: float, nu: float, r_var: float,
                      gate_chi2: float) -> tuple[bool, float]:
    r"""Gated scalar EKF update with H = [0, h_y, h_psi, 0, 0, 0], in place if accepted.

    .. math::

        S = H P H^T + \sigma_r^2,\quad d^2 = \nu^2 / S,\quad
        K = P H^T / S,\quad \mathbf{x} \leftarrow \mathbf{x} + K\nu,\quad
        P \leftarrow (I - K H) P (I - K H)^T + K \sigma_r^2 K^T

    (Joseph form: stays symmetric positive definite in float64).

    Parameters
    ----------
    x : ndarray, shape (6,)
        State, updated in place when accepted.
    P : ndarray, shape (6, 6)
        Covariance, updated in place when accepted.
    h_y, h_psi : float
        dr/dy_d [-] and dr/dpsi_d [m/rad].
    nu : float
        Innovation z - h(x) [m].
    r_var : float
        Measurement variance sigma_r^2 [m^2].
    gate_chi2 : float
        Gate on d^2 [-].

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
    ph = P[:, Y] * h_y + P[:, PSI] * h_psi
    s_var = h_y * ph[Y] + h_psi * ph[PSI] + r_var
    d2 = nu * nu / s_var
    if not d2 <= gate_chi2:
        return False, d2
    k = ph / s_var
    x += k * nu
    ikh = np.eye(N_STATES)
    ikh[:, Y] -= k * h_y
    ikh[:, PSI] -= k * h_psi
    P[:] = ikh @ P @ ikh.T + r_var * np.outer(k, k)
    return True, d2


class _SensorHealth:
    """Per-ranger state machine: in use <-> quarantined, and the stuck-reading detector."""

    def __init__(self) -> None:
        self.quarantined = False
        self.bad_in_row = self.good_in_row = self.same_in_row = 0
        self.last_m = math.nan

    def stuck(self, z: float, count: int) -> bool:
        """True once ``count`` identical readings came in a row."""
        self.same_in_row = self.same_in_row + 1 if z == self.last_m else 0
        self.last_m = z
        return self.same_in_row + 1 >= count

    def record(self, usable: bool, p: LocalizerParams) -> None:
        if usable:
            self.bad_in_row, self.good_in_row = 0, self.good_in_row + 1
            if self.quarantined and self.good_in_row >= p.recover_count:
                self.quarantined = False
        else:
            self.bad_in_row, self.good_in_row = self.bad_in_row + 1, 0
            if self.bad_in_row >= p.fault_count:
                self.quarantined = True


class DuctLocalizer:
    """The duct EKF (module docstring): ``predict`` each period, ``update_range`` per reading."""

    def __init__(self, duct_map: DuctMap, mounts: tuple[RangerMount, ...],
                 params: LocalizerParams, initial_pose: tuple[float, float, float]) -> None:
        self.map, self.mounts, self.params = duct_map, mounts, params
        self.half_width_m = 0.5 * duct_map.width_m
        self.alphas = tuple(ray_offsets(m.fov_rad, m.n_rays) for m in mounts)
        self.r_var = tuple((m.noise_std_m + params.range_sigma_floor_m) ** 2 for m in mounts)
        self.x = np.array([*duct_map.to_duct(*initial_pose), 0.0, 0.0, 1.0])
        self.P0 = np.diag(np.square([params.sigma_s0_m, params.sigma_y0_m,
                                     params.sigma_psi0_rad, params.sigma_b0_radps,
                                     params.sigma_vc0_mps, params.sigma_ke0]))
        self.P = self.P0.copy()
        self.health = [_SensorHealth() for _ in mounts]
        self.counts = dict.fromkeys(OUTCOMES, 0) | {"rejected_inputs": 0, "reacquisitions": 0}
        self.t_s = self.last_used_t_s = 0.0
        self.nis_mean = 0.0  # EWMA of d^2 of the used readings (1 when consistent)
        self.last_inputs = (0.0, 0.0)

    # --- prediction ---------------------------------------------------------------------------
    def predict(self, dt_s: float, v_mps: float, omega_g_radps: float) -> None:
        """Propagate over ``dt_s`` [s] with encoder speed [m/s] and gyro rate [rad/s]; a
        non-finite input is replaced by the previous one (counted)."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            self.counts["rejected_inputs"] += 1
            return
        if not (math.isfinite(v_mps) and math.isfinite(omega_g_radps)):
            self.counts["rejected_inputs"] += 1
            v_mps, omega_g_radps = self.last_inputs
        self.last_inputs = (v_mps, omega_g_radps)
        p = self.params
        s_m, table, step = float(self.x[S]), self.map.table, self.map.step_m
        kappa = grid_lookup(table, step, s_m)[3]
        h = DKAPPA_BASE_M
        dkappa = (grid_lookup(table, step, s_m + h)[3] - grid_lookup(table, step, s_m - h)[3]) / (
            2.0 * h)
        sigma_v = p.sigma_v_mps + p.sigma_v_frac * abs(v_mps)
        ekf_predict(self.x, self.P, dt_s, v_mps, omega_g_radps, kappa, dkappa,
                    sigma_v * sigma_v, p.sigma_omega_radps ** 2, p.bias_walk_radps ** 2,
                    p.creep_walk_mps ** 2, p.scale_walk ** 2, p.tau_c_s)
        self.t_s += dt_s
        if self.t_s - self.last_used_t_s > p.reacquire_s and any(
                h.bad_in_row for h in self.health):
            self.P[Y, Y] = max(self.P[Y, Y], self.P0[Y, Y])
            self.P[PSI, PSI] = max(self.P[PSI, PSI], self.P0[PSI, PSI])
            self.counts["reacquisitions"] += 1
            self.last_used_t_s = self.t_s

    # --- measurement --------------------------------------------------------------------------
    def update_range(self, index: int, range_m: float) -> str:
        """Fuse reading ``range_m`` [m] of ranger ``index``; returns its outcome (OUTCOMES)."""
        outcome = self._update(index, float(range_m))
        self.counts[outcome] += 1
        return outcome

    def _update(self, i: int, z: float) -> str:
        health, p = self.health[i], self.params
        if math.isnan(z) or math.isinf(z):
            health.record(False, p)
            return "rejected_nan" if math.isnan(z) else ("no_echo" if z > 0 else "too_close")
        if health.stuck(z, p.stuck_count):
            health.record(False, p)
            return "stuck"
        m = self.mounts[i]
        kappa = grid_lookup(self.map.table, self.map.step_m, float(self.x[S]))[3]
        h, h_y, h_psi = predicted_range(float(self.x[Y]), float(self.x[PSI]), kappa,
                                        self.half_width_m, m.x_m, m.y_m, m.yaw_rad,
                                        self.alphas[i])
        if not math.isfinite(h):
            health.record(False, p)
            return "gated"
        if health.quarantined:  # test only: fuse again after recover_count passes
            passes = (z - h) ** 2 / (h_y * h_y * self.P[Y, Y] + 2 * h_y * h_psi * self.P[Y, PSI]
                                     + h_psi * h_psi * self.P[PSI, PSI] + self.r_var[i])
            health.record(passes <= p.gate_chi2, p)
            return "quarantined"
        accepted, d2 = ekf_scalar_update(self.x, self.P, h_y, h_psi, z - h, self.r_var[i],
                                         p.gate_chi2)
        health.record(accepted, p)
        if not accepted:
            return "gated"
        self.last_used_t_s = self.t_s
        self.nis_mean += 0.02 * (d2 - self.nis_mean)
        return "accepted"

    # --- outputs ------------------------------------------------------------------------------
    def map_pose(self) -> tuple[float, float, float]:
        """Estimated CM pose in ``map`` (x_m, y_m, yaw_rad)."""
        return frenet_to_map(self.map.table, self.map.step_m, float(self.x[S]),
                             float(self.x[Y]), float(self.x[PSI]))

    def pose_covariance(self) -> Array:
        """(3, 3) covariance of (x, y, yaw) in ``map``: J P_sy_psi J^T with J the Jacobian of
        :func:`duct_map.frenet_to_map`."""
        _, _, th, kappa = grid_lookup(self.map.table, self.map.step_m, float(self.x[S]))
        c, sn, f = math.cos(th), math.sin(th), 1.0 - kappa * float(self.x[Y])
        J = np.array([[c * f, -sn, 0.0], [sn * f, c, 0.0], [kappa, 0.0, 1.0]])
        Pp = self.P[:3, :3]
        return J @ Pp @ J.T

    def twist(self) -> tuple[float, float, float]:
        """(v_x, v_y, omega) in base_link: encoder speed, creep, bias-corrected gyro rate."""
        v, w = self.last_inputs
        return float(self.x[KE]) * v, float(self.x[VC]), w - float(self.x[B])

    def twist_variances(self) -> tuple[float, float, float]:
        p = self.params
        sigma_v = p.sigma_v_mps + p.sigma_v_frac * abs(self.last_inputs[0])
        return sigma_v ** 2, float(self.P[VC, VC]), p.sigma_omega_radps ** 2 + float(self.P[B, B])

    def status(self) -> tuple[int, str]:
        """(level OK/WARN/ERROR, message) for /diagnostics."""
        p = self.params
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P))):
            return ERROR, "estimate is not finite"
        lateral_std = math.sqrt(max(self.P[Y, Y], 0.0))
        if lateral_std > p.max_lateral_std_m:
            return ERROR, (f"lateral std {lateral_std * 1e3:.0f} mm > "
                           f"{p.max_lateral_std_m * 1e3:.0f} mm")
        quarantined = [m.name for m, h in zip(self.mounts, self.health, strict=True)
                       if h.quarantined]
        if quarantined:
            return WARN, f"rangers quarantined: {', '.join(quarantined)}"
        if self.t_s - self.last_used_t_s > p.range_timeout_s:
            return WARN, f"no range reading used for {self.t_s - self.last_used_t_s:.1f} s"
        return OK, "localized"

    def diagnostics(self) -> dict[str, object]:
        """Innovation statistics, rejection counts and standard deviations."""
        return {**self.counts, "nis_mean": f"{self.nis_mean:.3f}",
                "std_s_m": f"{math.sqrt(self.P[S, S]):.4f}",
                "std_y_d_m": f"{math.sqrt(self.P[Y, Y]):.4f}",
                "std_psi_d_rad": f"{math.sqrt(self.P[PSI, PSI]):.4f}",
                "gyro_bias_radps": f"{self.x[B]:.5f}",
                "encoder_scale": f"{self.x[KE]:.4f}",
                "since_range_used_s": f"{self.t_s - self.last_used_t_s:.2f}",
                "quarantined_rangers": ",".join(m.name for m, h in zip(self.mounts, self.health,
                                                               strict=True) if h.quarantined)}
