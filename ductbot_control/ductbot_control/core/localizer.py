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
random walks w_b, w_c, w_k (w_c larger for the first ``startup_s``: the start's sideways
slide); P <- F P F^T + G Q G^T with F = I + A dt (A the Jacobian above,
with d kappa / ds). s is corrected where the curvature changes, at a bend's entry and exit:
there the rangers, each predicted at its own station of the map, see s (dr/ds in H).
In a bend the walls look the same at every s, but a wrong k_e makes the predicted psi_d drift
by kappa (k_e - 1) v: the rangers' psi_d separates the encoder scale from the gyro bias
(observable on straights only through the bias, in bends through both). On a straight
nothing the rangers see depends on s, so s is dead reckoning on k_e v (a reading there moves s
only through the cross-covariances of s with y_d and psi_d, and applies ``s_gain`` of that
gain: a partial update, docs/sensing.md): k_e starts from the
platform's odometry calibration ``encoder_scale_0`` (true / encoder distance on a straight,
as a driver's wheel-radius multiplier is calibrated; 0.977 for the simulated skid-steer,
whose wheels scrub while it turns) with the calibration's spread ``sigma_ke0``, not from 1.

Measurement: each ranger reading r_i against :func:`range_model.predicted_range` (the cone's
first echo at the sensor's own station of the map, H = [dr/ds, dr/dy_d, dr/dpsi_d, 0, 0, 0];
dr/ds = 0 on a straight and in a constant arc), one scalar update per reading. A reading is
used only if it is finite (NaN, +inf "no echo" and -inf "too close" are counted and skipped),
is not stuck (``stuck_count`` identical readings in a row), passes the Mahalanobis gate
:math:`\nu^2 / S \le` ``gate_chi2`` (S = H P H^T + sigma_r^2), and its sensor is healthy (a
sensor with ``fault_count`` unusable readings in a row is quarantined until ``recover_count``
readings in a row pass the gate). With no reading used for ``reacquire_s`` while readings
arrive, the lateral covariance is reset to its initial value so the gate opens again.

Heading observability: a sensor at the CM station (x_i = 0) has dr/dpsi_d = 0 at psi_d = 0,
so one sensor per side measures y_d only; two per side (x_i = +-x) measure psi_d through their
difference. (While moving, psi_d also shows slowly in y_d's drift, dy_d/dt = v sin psi_d.)

The kernels (one implementation, for the node and the offline closed loop) are in
:mod:`ductbot_control.core.localizer_kernels`; :class:`DuctLocalizer` wraps one element's
rows for the node.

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

from ductbot_control.core import duct_map as duct_map_module
from ductbot_control.core import jit, range_model
from ductbot_control.core import localizer_kernels as lk
from ductbot_control.core.duct_map import DuctMap, grid_lookup, make_duct_map, map_to_frenet
from ductbot_control.core.localizer_kernels import (
    COUNTERS,
    OUTCOMES,
    STATUS_LEVEL,
    localizer_feedback,
    localizer_predict,
    localizer_status,
    localizer_update,
)
from ductbot_control.core.range_model import ray_offsets

__all__ = ["DuctLocalizer", "LocalizerParams", "OUTCOMES", "RangerMount",
           "initial_localizer_state", "localizer_row"]

Array = NDArray[np.float64]
OK, WARN, ERROR = 0, 1, 2
Y, PSI = lk.Y, lk.PSI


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
    """Noise model, gates and fault handling of the duct EKF.

    The noise terms marked (tuned) are issue 10 round 4's Optuna trial 18 on the robustness
    study's design-seed-1 draws with the nominal seeds as the constraint (docs/sensing.md
    "Round 4"), kept to the trial's three digits."""

    sigma_v_mps: float = 0.005  # encoder speed noise (slip) [m/s]
    sigma_v_frac: float = 0.0237  # ... plus this fraction of |v| [-] (tuned)
    sigma_omega_radps: float = 0.00543  # gyro rate noise [rad/s] (tuned)
    bias_walk_radps: float = 2e-4  # gyro bias random walk [rad/s/sqrt(s)]
    creep_walk_mps: float = 0.0126  # creep-velocity random walk [m/s/sqrt(s)] (tuned)
    tau_c_s: float = 0.984  # creep-velocity correlation time [s] (tuned)
    # the start: the first turn towards the reference slides the robot sideways at up to
    # 0.2 m/s within 0.3 s (docs/sensing.md); the creep walk is larger until startup_s
    creep_walk_start_mps: float = 0.0378  # creep random walk at the start [m/s/sqrt(s)] (tuned)
    startup_s: float = 1.23  # length of the start (filter time) [s] (tuned)
    # partial update of s (docs/sensing.md): a reading that does not see s (|dr/ds| <= 1e-3)
    # applies this fraction of its optimal s gain (it moves s through cross-covariances only)
    s_gain: float = 0.126  # fraction of a blind reading's s gain applied [-] (tuned)
    range_sigma_floor_m: float = 0.00495  # added to each sensor's noise (model error) [m] (tuned)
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
    # the odometry calibration: true / encoder distance on a straight (docs/sensing.md)
    encoder_scale_0: float = 0.977  # initial encoder scale (calibrated) [-]
    sigma_ke0: float = 0.0107  # initial std of the encoder scale [-] (tuned)
    scale_walk: float = 0.000166  # encoder-scale random walk [1/sqrt(s)] (tuned)

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if self.s_gain > 1.0:
            raise ValueError(f"s_gain must be <= 1, got {self.s_gain!r}")


def localizer_row(params: LocalizerParams, mounts: tuple[RangerMount, ...],
                  duct_map: DuctMap) -> Array:
    """The localizer row of the kernels (``localizer_kernels.LR_*``, ``LM_*`` per mount)."""
    if not 1 <= len(mounts) <= lk.MAX_MOUNTS:
        raise ValueError(f"need 1 to {lk.MAX_MOUNTS} ranger mounts, got {len(mounts)}")
    p = params
    row = np.zeros(lk.N_LOCALIZER_ROW)
    row[:lk.LR_MOUNTS] = (
        p.sigma_v_mps, p.sigma_v_frac, p.sigma_omega_radps, p.bias_walk_radps,
        p.creep_walk_mps, p.tau_c_s, p.scale_walk, p.gate_chi2, p.stuck_count, p.fault_count,
        p.recover_count, p.reacquire_s, p.range_timeout_s, p.max_lateral_std_m,
        0.5 * duct_map.width_m, duct_map.step_m, len(mounts), p.encoder_scale_0,
        p.s_gain, p.creep_walk_start_mps, p.startup_s,
        *np.square([p.sigma_s0_m, p.sigma_y0_m, p.sigma_psi0_rad, p.sigma_b0_radps,
                    p.sigma_vc0_mps, p.sigma_ke0]))
    for j, m in enumerate(mounts):
        if m.n_rays > lk.MAX_RAYS:
            raise ValueError(f"ranger {m.name!r}: n_rays must be <= {lk.MAX_RAYS}")
        b = lk.LR_MOUNTS + j * lk.N_LM
        row[b:b + lk.LM_ALPHAS] = (m.x_m, m.y_m, m.yaw_rad,
                                   (m.noise_std_m + p.range_sigma_floor_m) ** 2, m.n_rays)
        row[b + lk.LM_ALPHAS:b + lk.LM_ALPHAS + m.n_rays] = ray_offsets(m.fov_rad, m.n_rays)
    return row


def initial_localizer_state(row: Array, duct_map: DuctMap,
                            initial_pose: tuple[float, float, float]
                            ) -> tuple[Array, Array, Array]:
    """``(x, P, ls)`` at the start: the duct-frame pose of ``initial_pose`` (map), no bias
    and creep, the calibrated encoder scale, the initial covariance, every ranger healthy."""
    x = np.array([*map_to_frenet(duct_map.table, duct_map.step_m, *initial_pose), 0.0, 0.0,
                  row[lk.LR_KE0]])
    P = np.diag(row[lk.LR_P0:lk.LR_P0 + lk.N_STATES])
    ls = np.zeros(lk.N_LOCALIZER_STATE)
    ls[lk.LS_HEALTH + lk.LH_LAST::lk.N_LH] = math.nan
    return x, P, ls


class DuctLocalizer:
    """One duct EKF (module docstring) for the node: ``predict`` each period, ``update_range``
    per reading; the state is ``x``, ``P`` and the row ``ls`` of the kernels."""

    def __init__(self, duct_map: DuctMap, mounts: tuple[RangerMount, ...],
                 params: LocalizerParams, initial_pose: tuple[float, float, float]) -> None:
        self.map, self.mounts, self.params = duct_map, mounts, params
        self.row = localizer_row(params, mounts, duct_map)
        self.x, self.P, self.ls = initial_localizer_state(self.row, duct_map, initial_pose)
        # kernels loaded (or compiled) now, not on a node's first step of a lockstep graph
        jit.warm_up("localizer")

    @property
    def counts(self) -> dict[str, int]:
        """Range outcomes (``OUTCOMES``), ``rejected_inputs`` and ``reacquisitions``."""
        return {name: int(self.ls[lk.LS_COUNTS + i]) for i, name in enumerate(COUNTERS)}

    @property
    def since_range_used_s(self) -> float:
        return float(self.ls[lk.LS_T] - self.ls[lk.LS_LAST_USED])

    def quarantined(self) -> list[str]:
        """Names of the rangers in quarantine."""
        return [m.name for j, m in enumerate(self.mounts)
                if self.ls[lk.LS_HEALTH + j * lk.N_LH + lk.LH_QUARANTINED] != 0.0]

    def predict(self, dt_s: float, v_mps: float, omega_g_radps: float) -> None:
        """Propagate over ``dt_s`` [s] with encoder speed [m/s] and gyro rate [rad/s]."""
        localizer_predict(self.row, self.map.table, self.x, self.P, self.ls, float(dt_s),
                          float(v_mps), float(omega_g_radps))

    def update_range(self, index: int, range_m: float) -> str:
        """Fuse reading ``range_m`` [m] of ranger ``index``; returns its outcome (OUTCOMES)."""
        if not 0 <= index < len(self.mounts):
            raise ValueError(f"ranger index {index} out of range")
        return OUTCOMES[localizer_update(self.row, self.map.table, self.x, self.P, self.ls,
                                         int(index), float(range_m))]

    def feedback(self) -> tuple[float, float, float, float, float, float]:
        """Pose in ``map`` and body twist, as the controller takes them."""
        out = localizer_feedback(self.row, self.map.table, self.x, self.ls)
        return tuple(float(v) for v in out)  # type: ignore[return-value]

    def map_pose(self) -> tuple[float, float, float]:
        """Estimated CM pose in ``map`` (x_m, y_m, yaw_rad)."""
        return self.feedback()[:3]

    def twist(self) -> tuple[float, float, float]:
        """(v_x, v_y, omega) in base_link: encoder speed, creep, bias-corrected gyro rate."""
        return self.feedback()[3:]

    def pose_covariance(self) -> Array:
        """(3, 3) covariance of (x, y, yaw) in ``map``: J P_sy_psi J^T with J the Jacobian of
        :func:`duct_map.frenet_to_map`."""
        _, _, th, kappa = grid_lookup(self.map.table, self.map.step_m, float(self.x[0]))
        c, sn, f = math.cos(th), math.sin(th), 1.0 - kappa * float(self.x[Y])
        J = np.array([[c * f, -sn, 0.0], [sn * f, c, 0.0], [kappa, 0.0, 1.0]])
        return J @ self.P[:3, :3] @ J.T

    def twist_variances(self) -> tuple[float, float, float]:
        p = self.params
        sigma_v = p.sigma_v_mps + p.sigma_v_frac * abs(float(self.ls[lk.LS_LAST_V]))
        return (sigma_v ** 2, float(self.P[lk.VC, lk.VC]),
                p.sigma_omega_radps ** 2 + float(self.P[lk.B, lk.B]))

    def status(self) -> tuple[int, str]:
        """(level OK/WARN/ERROR, message) for /diagnostics."""
        code = localizer_status(self.row, self.x, self.P, self.ls)
        p = self.params
        messages = {
            lk.ST_OK: "localized",
            lk.ST_QUARANTINED: f"rangers quarantined: {', '.join(self.quarantined())}",
            lk.ST_TIMEOUT: f"no range reading used for {self.since_range_used_s:.1f} s",
            lk.ST_LATERAL_STD: (f"lateral std {math.sqrt(self.P[Y, Y]) * 1e3:.0f} mm > "
                                f"{p.max_lateral_std_m * 1e3:.0f} mm"),
            lk.ST_NOT_FINITE: "estimate is not finite"}
        return STATUS_LEVEL[code], messages[code]

    def diagnostics(self) -> dict[str, object]:
        """Innovation statistics, rejection counts and standard deviations."""
        return {**self.counts, "nis_mean": f"{self.ls[lk.LS_NIS]:.3f}",
                "std_s_m": f"{math.sqrt(self.P[0, 0]):.4f}",
                "std_y_d_m": f"{math.sqrt(self.P[Y, Y]):.4f}",
                "std_psi_d_rad": f"{math.sqrt(self.P[PSI, PSI]):.4f}",
                "gyro_bias_radps": f"{self.x[lk.B]:.5f}",
                "encoder_scale": f"{self.x[lk.KE]:.4f}",
                "since_range_used_s": f"{self.since_range_used_s:.2f}",
                "quarantined_rangers": ",".join(self.quarantined())}


_SOURCES = [str(m.__file__) for m in (duct_map_module, jit, lk, range_model)] + [__file__]


def _warm_up() -> None:
    """Every kernel of :class:`DuctLocalizer` on a tiny map, with the node's argument types."""
    loc = DuctLocalizer(make_duct_map([(0.0, 0.0), (1.0, 0.0)], 0.8),
                        (RangerMount("warm_up", 0.0, 0.1, 0.5 * math.pi),), LocalizerParams(),
                        (0.2, 0.0, 0.0))
    loc.update_range(0, 0.3)
    loc.predict(0.01, 0.0, 0.0)
    loc.status()
    loc.feedback()


jit.register_warm_up("localizer", _SOURCES, _warm_up, 10.0)
