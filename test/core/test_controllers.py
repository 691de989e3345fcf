"""Backstepping (Eqs. 16-17), PD-backstepping (Eq. 18), ICR estimator, controller interface."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_bringup.offline.closed_loop import closed_loop
from ductbot_control.core.backstepping import (
    BacksteppingGains,
    error_rate,
    tracking_error,
    velocity_command,
    velocity_command_dot,
    wrap_angle,
)
from ductbot_control.core.control_law import D_SAT_L, D_SAT_R
from ductbot_control.core.controller import (
    ControllerInput,
    load_controller_config,
    make_controller,
)
from ductbot_control.core.icr_estimator import IcrEstimator, IcrEstimatorConfig
from ductbot_control.core.model import (
    computed_torque,
    reduced_resistance,
    rigid_acceleration,
    static_side_loads,
)
from ductbot_control.core.params import PlatformParams, platform_row
from ductbot_control.core.pd_backstepping import (
    CS_D,
    CS_U,
    PDBacksteppingGains,
    filter_coefficient,
    pd_channels,
    saturation_block,
    velocity_command_pd,
)
from ductbot_control.core.references import (
    PaperSineReference,
    ReferenceSample,
    make_reference,
)
from ductbot_sim.core.brush import BrushParams
from ductbot_sim.core.plant import PlantParams, initial_state

PARAMS = PlatformParams()
ROW = platform_row(PARAMS)
CONFIG = load_controller_config(gain_set="paper_read")  # the paper's laws, no extension
GAINS = BacksteppingGains(k1=1.3, k2=40.0, k3=7.0, k4=4.0)
NAMES = ("backstepping", "pd_backstepping")


def _ref_at(x: float, y: float, yaw: float, v: float = 0.05, w: float = 0.0) -> ReferenceSample:
    a = np.asarray
    return ReferenceSample(a(0.0), a(x), a(y), a(yaw), a(v), a(w), a(0.0), a(0.0))


# --- Eq. (16) -------------------------------------------------------------------------------


def _error(pose: np.ndarray, ref: ReferenceSample) -> np.ndarray:
    return np.array(tracking_error(*pose, float(ref.x_m), float(ref.y_m), float(ref.yaw_rad)))


def test_tracking_error_is_in_the_body_frame() -> None:
    pose = np.array([1.0, 1.0, math.pi / 2])  # at (1, 1) facing +y
    ahead = _error(pose, _ref_at(1.0, 2.0, math.pi / 2))
    assert_allclose(ahead, [1.0, 0.0, 0.0], atol=1e-12)
    left = _error(pose, _ref_at(0.0, 1.0, math.pi / 2))  # -x is the robot's left
    assert_allclose(left, [0.0, 1.0, 0.0], atol=1e-12)
    turned = _error(pose, _ref_at(1.0, 1.0, -math.pi / 2 + 0.1))
    assert_allclose(turned[2], -math.pi + 0.1)  # wrapped into (-π, π]


def test_wrap_angle_range() -> None:
    a = [wrap_angle(x) for x in (math.pi, -math.pi, 3 * math.pi, 0.5, -7.0)]
    assert_allclose(a, [math.pi, math.pi, math.pi, 0.5, -7.0 + 2 * math.pi])


def _trajectory(t_end: float, n: int = 200_001) -> tuple[np.ndarray, np.ndarray]:
    """[x, y, φ, v_x, ω, v_y] of a slipping, turning body on a fine time grid (trapezoidal
    integration of smooth body velocities)."""
    t = np.linspace(0.0, t_end, n)
    v = np.stack([0.04 + 0.01 * np.sin(0.3 * t), 0.2 * np.cos(0.5 * t)], -1)
    v_y = 0.01 * np.sin(0.7 * t)
    phi = np.concatenate([[0.3], 0.3 + np.cumsum(0.5 * (v[1:, 1] + v[:-1, 1]) * np.diff(t))])
    xd = v[:, 0] * np.cos(phi) - v_y * np.sin(phi)
    yd = v[:, 0] * np.sin(phi) + v_y * np.cos(phi)
    x = np.concatenate([[0.1], 0.1 + np.cumsum(0.5 * (xd[1:] + xd[:-1]) * np.diff(t))])
    y = np.concatenate([[-0.05], -0.05 + np.cumsum(0.5 * (yd[1:] + yd[:-1]) * np.diff(t))])
    return t, np.stack([x, y, phi, v[:, 0], v[:, 1], v_y], -1)


def test_error_rate_and_velocity_command_dot_match_finite_differences() -> None:
    ref_model = PaperSineReference(v_r_mps=0.06, amplitude_m=0.2, f=6.0)
    t, traj = _trajectory(6.0)
    dt = t[1] - t[0]
    for i in (40_000, 120_000, 180_000):
        def at(j: int) -> tuple[np.ndarray, ReferenceSample]:
            ref = ref_model.sample(t[j])
            return _error(traj[j, :3], ref), ref

        def v_c(e: np.ndarray, ref: ReferenceSample) -> np.ndarray:
            return np.array(velocity_command(GAINS.k1, GAINS.k2, GAINS.k3, *e,
                                             float(ref.v_mps), float(ref.omega_radps)))

        (e, ref), (ep, refp), (em, refm) = at(i), at(i + 1), at(i - 1)
        v_x, omega, v_y = traj[i, 3:6]
        e_dot = np.array(error_rate(*e, v_x, omega, v_y, float(ref.v_mps),
                                    float(ref.omega_radps)))
        assert_allclose(e_dot, (ep - em) / (2 * dt), atol=1e-6)
        vc_fd = (v_c(ep, refp) - v_c(em, refm)) / (2 * dt)
        vc_dot = velocity_command_dot(GAINS.k1, GAINS.k2, GAINS.k3, e[1], e[2], *e_dot,
                                      float(ref.v_mps), float(ref.v_dot_mps2),
                                      float(ref.omega_dot_radps2))
        assert_allclose(vc_dot, vc_fd, atol=1e-6)


# --- Eq. (18) -------------------------------------------------------------------------------


def _pd_gains(
    kd: tuple[float, float, float] = (0.0, 0.0, 0.0), cutoff_hz: float = 2.0
) -> PDBacksteppingGains:
    return PDBacksteppingGains(
        kp=(GAINS.k1, GAINS.k2, GAINS.k3), kd=kd, k4=GAINS.k4,
        derivative_cutoff_hz=cutoff_hz,
    )


def test_pd_velocity_command_reduces_to_backstepping() -> None:
    rng = np.random.default_rng(1)
    e = rng.normal(scale=[0.05, 0.05, 0.3], size=(20, 3))
    ref = PaperSineReference().sample(rng.uniform(0, 60, 20))
    for i in range(20):
        v_r, w_r = ref.v_mps[i], ref.omega_radps[i]
        u = (GAINS.k1 * e[i, 0], GAINS.k2 * e[i, 1], GAINS.k3 * np.sin(e[i, 2]))
        assert_allclose(velocity_command_pd(e[i, 2], v_r, w_r, *u),
                        velocity_command(GAINS.k1, GAINS.k2, GAINS.k3, *e[i], v_r, w_r))


def _gains_config(kd: tuple[float, float, float]) -> dict[str, object]:
    g = _pd_gains(kd)
    return {
        "backstepping": {"k1": GAINS.k1, "k2": GAINS.k2, "k3": GAINS.k3, "k4": GAINS.k4},
        "pd_backstepping": {
            "kp": list(g.kp), "kd": list(g.kd), "k4": g.k4,
            "derivative_cutoff_hz": g.derivative_cutoff_hz,
        },
    }


def test_pd_controller_with_zero_d_gain_equals_backstepping_over_a_run() -> None:
    # the reduction holds while no torque saturates (saturation engages the anti-wind-up)
    cfg = _gains_config((0.0, 0.0, 0.0))
    unlimited = PlatformParams(tau_max_nm=1e6)
    bs = make_controller("backstepping", unlimited, cfg)
    pd = make_controller("pd_backstepping", unlimited, cfg)
    t, traj = _trajectory(20.0, n=1001)
    ref_model = PaperSineReference()
    for i in range(0, len(t), 5):
        x, y, phi, v_x, omega, v_y = traj[i]
        state = ControllerInput(x, y, phi, v_x, v_y, omega)
        ref = ref_model.sample(t[i])
        tau_bs, d_bs = bs.compute(state, ref, 0.1)
        tau_pd, d_pd = pd.compute(state, ref, 0.1)
        assert_allclose(d_pd.v_c, d_bs.v_c, atol=1e-12)
        assert_allclose(d_pd.tau_requested_nm, d_bs.tau_requested_nm, atol=1e-9)
        assert_allclose(tau_pd, tau_bs, atol=1e-9)


class _PD:
    """The three PD channels of a controller state row, stepped by the kernel."""

    def __init__(self, gains: PDBacksteppingGains) -> None:
        self.gains, self.cs = gains, np.zeros(10)

    def step(self, s: np.ndarray, s_dot: np.ndarray, dt: float,
             sat: tuple[float, float] = (0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        u_dot = np.empty(3)
        g = self.gains
        pd_channels(np.array(g.kp), np.array(g.kd), g.derivative_cutoff_hz, self.cs,
                    np.asarray(s, float), np.asarray(s_dot, float), dt, *sat, 0.05, u_dot)
        return self.cs[CS_U:CS_U + 3].copy(), u_dot


def test_derivative_filter_is_a_first_order_low_pass() -> None:
    dt, fc = 0.01, 0.5
    eta = filter_coefficient(fc, dt)
    assert_allclose(eta, 1 - math.exp(-2 * math.pi * fc * dt))
    pd = _PD(_pd_gains(kd=(1.0, 0.0, 0.0), cutoff_hz=fc))
    slope = 0.2  # s = slope t from rest: the filtered derivative rises to the slope with τ_f
    tau_f = 1 / (2 * math.pi * fc)
    pd.step(np.zeros(3), np.zeros(3), dt)
    n = round(tau_f / dt)
    for k in range(1, n + 1):
        u, _ = pd.step(np.array([slope * k * dt, 0, 0]), np.array([slope, 0, 0]), dt)
    d = (u[0] - GAINS.k1 * slope * n * dt) / 1.0  # u = kp s + kd d (kd = 1)
    assert 0.55 * slope < d < 0.7 * slope  # 1 - e^-1 ≈ 0.63 of the step after one τ_f
    with pytest.raises(ValueError, match="cutoff_hz"):
        filter_coefficient(0.0, dt)


def _blocks(sat_L: float, sat_R: float, v_r: float) -> tuple[list[bool], list[bool]]:
    pairs = [saturation_block(sat_L, sat_R, v_r, j) for j in range(3)]
    return [bool(p[0]) for p in pairs], [bool(p[1]) for p in pairs]


def test_saturation_blocks_follow_the_torque_signs() -> None:
    # both motors at +T_max: u_1 raises both -> its positive increments are useless
    up, down = _blocks(1.0, 1.0, 0.05)
    assert up == [True, False, False] and down == [False, False, False]
    # τ_L at -T_max, τ_R at +T_max: raising u_2/u_3 (more left turn) pushes both further
    up, down = _blocks(-1.0, 1.0, 0.05)
    assert up == [False, True, True] and down == [False, False, False]
    # reversing (v_r < 0) flips the yaw channels' effect
    up, down = _blocks(-1.0, 1.0, -0.05)
    assert up == [False, False, False] and down == [False, True, True]
    # one free motor: every increment still changes the applied torque
    up, down = _blocks(0.0, 1.0, 0.05)
    assert not any(up) and not any(down)


def test_anti_windup_holds_while_saturated_and_recovers_at_once() -> None:
    dt = 0.02
    pd = _PD(_pd_gains(kd=(0.5, 0.0, 0.0)))
    kp = GAINS.k1
    s = np.array([0.5, 0.0, 0.0])
    u_entry, _ = pd.step(s, np.zeros(3), dt)
    both_up = (1.0, 1.0)  # both motors at +T_max: u_1's rises are blocked
    # 20 s of saturation while the error keeps growing to 1.5: increments are dropped
    for k in range(1, 1001):
        s = np.array([0.5 + 0.001 * k, 0.0, 0.0])
        u, u_dot = pd.step(s, np.array([0.05, 0, 0]), dt, both_up)
        assert_allclose(u, u_entry)  # no wind-up
        assert_allclose(u_dot, 0.0)  # a held channel feeds no derivative through
    # the error falls below the entry level while still saturated: the output follows the
    # positional value on the first sample -- no unwinding delay, no undershoot
    s_rev = np.array([0.3, 0.0, 0.0])
    u, _ = pd.step(s_rev, np.zeros(3), dt, both_up)
    d = pd.cs[CS_D]
    assert_allclose(u[0], kp * 0.3 + 0.5 * d)
    # saturation clears: u stays the positional PD value (no permanent offset)
    for _ in range(200):
        u, _ = pd.step(s_rev, np.zeros(3), dt)
    assert_allclose(u[0], kp * 0.3, atol=1e-9)


def test_pd_controller_recovers_at_once_after_a_long_saturation() -> None:
    """20 s falling behind the reference (both motors at +T_max), then 1 m ahead: the torque
    reverses on the first sample instead of unwinding an accumulated increment."""
    ctrl = make_controller("pd_backstepping", PARAMS, CONFIG)
    ref = _ref_at(0.0, 0.0, 0.0)
    for k in range(1000):  # falling further behind, 0.5 m -> 1.5 m
        behind = ControllerInput(-0.5 - 0.001 * k, 0.0, 0.0, 0.0, 0.0, 0.0)
        tau, diag = ctrl.compute(behind, ref, 0.02)
        assert diag.saturated.all()
    tau, diag = ctrl.compute(ControllerInput(1.0, 0.0, 0.0, 0.0, 0.0, 0.0), ref, 0.02)
    assert np.all(tau < 0.0)


# --- controller interface ---------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("icr_x", [0.0, 0.04])
def test_zero_error_gives_feed_forward_torque(name: str, icr_x: float) -> None:
    ref_model = PaperSineReference()
    t = np.array([3.0, 17.0, 41.0])
    ref = ref_model.sample(t)
    ctrl = make_controller(name, PARAMS, CONFIG, icr_x_m=icr_x)
    state = ControllerInput(ref.x_m, ref.y_m, ref.yaw_rad, ref.v_mps, 0.0, ref.omega_radps)
    tau, diag = ctrl.compute(state, ref, 0.02)
    ff = np.array([computed_torque(ROW, v, w, v_dot, w_dot, icr_x,
                                   *reduced_resistance(ROW, v, w, icr_x))
                   for v, w, v_dot, w_dot in zip(ref.v_mps, ref.omega_radps, ref.v_dot_mps2,
                                                 ref.omega_dot_radps2, strict=True)])
    assert_allclose(diag.tau_requested_nm, ff, atol=1e-12)
    assert_allclose(tau, ff, atol=1e-12)
    assert_allclose(diag.icr_x_m, icr_x)
    assert diag.controller == name


@pytest.mark.parametrize("name", NAMES)
def test_saturation_is_clamped_and_reported(name: str) -> None:
    ctrl = make_controller(name, PARAMS, CONFIG)
    ref = _ref_at(0.0, 0.0, 0.0)
    state = ControllerInput(
        np.array([-2.0, 0.0]), np.array([0.0, 0.0]), 0.0, 0.0, 0.0, np.array([0.0, 0.0])
    )
    tau, diag = ctrl.compute(state, ref, 0.02)
    tmax = PARAMS.tau_max_nm
    assert np.all(np.abs(tau) <= tmax)
    assert diag.saturated[0].all()  # 2 m behind: both motors at +T_max
    assert_allclose(tau[0], [tmax, tmax])
    assert np.all(diag.tau_requested_nm[0] > tmax)
    assert not diag.saturated[1].any()


@pytest.mark.parametrize("name", NAMES)
def test_huge_finite_input_never_gives_non_finite_torque(name: str) -> None:
    ctrl = make_controller(name, PARAMS, CONFIG, icr_x_mode="estimated")
    ref = _ref_at(1e300, -1e300, 3.0, v=1e300, w=1e300)
    state = ControllerInput(-1e300, 1e300, 1e10, 1e300, -1e300, 1e300)
    for _ in range(3):
        tau, _ = ctrl.compute(state, ref, 0.02)
        assert np.all(np.isfinite(tau))
        assert np.all(np.abs(tau) <= PARAMS.tau_max_nm)
    # no NaN/inf is left in the internal state; reset() forgets the absurd history
    normal = _ref_at(0.0, 0.0, 0.0, v=0.05)
    on_ref = ControllerInput(0.0, 0.0, 0.0, 0.05, 0.0, 0.0)
    tau, diag = ctrl.compute(on_ref, normal, 0.02)
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(diag.icr_x_m))
    ctrl.reset()
    tau, diag = ctrl.compute(on_ref, normal, 0.02)
    assert not diag.saturated.any()


@pytest.mark.parametrize("kd_zero", [False, True])
def test_bumpless_switch_backstepping_to_pd(kd_zero: bool) -> None:
    cfg = _gains_config((0.0, 0.0, 0.0)) if kd_zero else CONFIG
    bs = make_controller("backstepping", PARAMS, cfg)
    ref = PaperSineReference().sample(7.0)
    state = ControllerInput(0.3, 0.12, 0.2, 0.04, 0.0, 0.05)
    tau_bs, d_bs = bs.compute(state, ref, 0.02)
    pd = make_controller("pd_backstepping", PARAMS, cfg, previous=bs)
    assert pd.icr_estimator is bs.icr_estimator
    tau_pd, d_pd = pd.compute(state, ref, 0.02)
    assert_allclose(d_pd.v_c, d_bs.v_c)  # kp = (k1, k2, k3): no step in the command
    if kd_zero:  # the D term's start-up only enters v̇'_c
        assert_allclose(tau_pd, tau_bs, atol=1e-9)


def test_make_controller_rejects_bad_names_and_keys() -> None:
    with pytest.raises(ValueError, match="pid"):
        make_controller("pid", PARAMS, CONFIG)
    with pytest.raises(ValueError, match="k9"):
        make_controller("backstepping", PARAMS, {"backstepping": {"k9": 1.0}})
    with pytest.raises(ValueError, match="extra"):
        make_controller("backstepping", PARAMS, {**CONFIG, "extra": {}})
    with pytest.raises(ValueError, match="icr_x_mode"):
        make_controller("backstepping", PARAMS, CONFIG, icr_x_mode="magic")
    with pytest.raises(ValueError, match="k2"):
        BacksteppingGains(k1=1.0, k2=-1.0, k3=1.0, k4=1.0)
    with pytest.raises(ValueError, match="kd"):
        _pd_gains(kd=(0.0, -1.0, 0.0))
    with pytest.raises(ValueError, match="dt_s"):
        make_controller("backstepping", PARAMS, CONFIG).compute(
            ControllerInput(0, 0, 0, 0, 0, 0), _ref_at(0, 0, 0), 0.0
        )


# --- ICR estimator ---------------------------------------------------------------------------


def test_icr_estimator_converges_and_holds_when_not_turning() -> None:
    est = IcrEstimator(IcrEstimatorConfig(time_constant_s=1.0, limit_m=0.15))
    rng = np.random.default_rng(3)
    true_icr = np.array([0.03, -0.06, 0.12])
    for k in range(1000):  # 10 s of turning with noisy odometry
        omega = 0.3 * np.sign(np.sin(0.5 * k * 0.01) + 0.1) * np.ones(3)
        v_y = -true_icr * omega + rng.normal(scale=1e-4, size=3)
        est.update(v_y, omega, 0.01)
    assert_allclose(est.icr_x_m, true_icr, atol=2e-3)
    held = est.icr_x_m
    for _ in range(500):  # straight motion with lateral noise: no update
        est.update(rng.normal(scale=1e-3, size=3), 1e-3 * np.ones(3), 0.01)
    assert_allclose(est.icr_x_m, held)
    est.update(np.full(3, 1.0), np.full(3, 0.5), 10.0)  # implausible ICR: clamped
    assert np.all(np.abs(est.icr_x_m) <= 0.15)
    est.reset()
    assert_allclose(est.icr_x_m, 0.0)


# --- closed loop -----------------------------------------------------------------------------

SINE = {"type": "paper_sine", "v_r_mps": 0.05, "amplitude_m": 0.2, "f": 1.0}


def _closed_loop(
    name: str, x0: np.ndarray, fidelity: str, t_end_s: float, dt_s: float = 0.01
) -> tuple[np.ndarray, int, int]:
    """Run a controller against the plant (brush off) on the paper sine in the one closed loop;
    returns the final error (B, 3), the number of periods with a saturated motor (summed over
    the batch), and of periods."""
    ref_model = make_reference(SINE)
    x0 = np.atleast_2d(x0)
    n_el, n_steps = len(x0), round(t_end_s / dt_s)
    pp = PlantParams(fidelity=fidelity, brush=BrushParams(enabled=False))
    ctrl = make_controller(name, pp.platform, CONFIG)
    state = initial_state(x0[:, 0], x0[:, 1], x0[:, 2], params=pp)
    rec = closed_loop([pp] * n_el, [ctrl] * n_el, [ref_model] * n_el, state,
                      np.zeros((n_el, n_steps)), n_steps, dt_s)
    final = rec.final
    ref = ref_model.sample(final[:, 10])
    e = np.array([tracking_error(*final[b, :3], ref.x_m[b], ref.y_m[b], ref.yaw_rad[b])
                  for b in range(n_el)])
    n_sat = int(np.any(rec.diag[:, :, D_SAT_L:D_SAT_R + 1] > 0.5, axis=-1).sum())
    return e, n_sat, n_steps


@pytest.mark.parametrize("fidelity", ["rigid", "slip"])
@pytest.mark.parametrize("name", NAMES)
def test_converges_from_the_paper_offset_on_the_paper_sine(name: str, fidelity: str) -> None:
    e, n_sat, n = _closed_loop(name, np.array([-0.02, 0.05, 0.0]), fidelity, 30.0)
    e = e[0]
    assert np.hypot(e[0], e[1]) < 2e-3  # 2 mm after 30 s from a 54 mm offset
    assert abs(e[2]) < 0.01
    assert n_sat < 0.02 * n  # torques mostly within the limit


def test_batch_of_runs_equals_single_runs() -> None:
    x0 = np.array([[-0.02, 0.05, 0.0], [0.03, -0.04, 0.2], [0.0, 0.0, -0.1]])
    batch, _, _ = _closed_loop("pd_backstepping", x0, "rigid", 3.0)
    for i in range(3):
        single, _, _ = _closed_loop("pd_backstepping", x0[i], "rigid", 3.0)
        np.testing.assert_array_equal(batch[i], single[0])


@pytest.mark.parametrize("mode", ["commanded", "measured"])
def test_resistance_at_commanded_velocity_lets_the_yaw_rate_follow(mode: str) -> None:
    """Enter a 0.5 m arc (ω_r = 0.1 rad/s) from straight motion on the rigid model: with R̄
    at v_c the yaw rate follows within 0.2 s and the heading error stays small; with R̄ at
    the measured v (Eq. 7 as printed) the near-Coulomb lateral resistance lets ω lag."""
    gains = {"k1": 2.0, "k2": 100.0, "k3": 16.0, "k4": 10.0}
    ctrl = make_controller(
        "backstepping", PARAMS, {"backstepping": {**gains, "resistance_velocity": mode}}
    )
    ref_model = make_reference(
        {"type": "duct_path", "segments": [{"arc": {"radius_m": 0.5, "angle_rad": 1.0}}]}
    )
    q, v, dt = np.zeros(3), np.array([0.05, 0.0]), 0.01
    omega_02, e_phi_max = 0.0, 0.0
    loads = static_side_loads(ROW)
    for k in range(100):  # 1 s, 10 explicit-Euler substeps per period
        ref = ref_model.sample(k * dt)
        tau, diag = ctrl.compute(ControllerInput(q[0], q[1], q[2], v[0], 0.0, v[1]), ref, dt)
        e_phi_max = max(e_phi_max, abs(float(diag.e_yaw_rad)))
        for _ in range(10):
            a = rigid_acceleration(ROW, PARAMS.c_rr, v[0], v[1], tau[0], tau[1], 0.0, *loads,
                                   PARAMS.t_m, 0.0, 0.0)
            q = q + dt / 10 * np.array([np.cos(q[2]) * v[0], np.sin(q[2]) * v[0], v[1]])
            v = v + dt / 10 * np.array(a)
        if k == 19:
            omega_02 = float(v[1])
    if mode == "commanded":
        assert omega_02 > 0.09 and e_phi_max < 0.005
    else:
        assert omega_02 < 0.07 and e_phi_max > 0.01
