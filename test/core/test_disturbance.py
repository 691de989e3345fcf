"""Integral action and observers of ductbot_control.core.disturbance on models built here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core import disturbance as dist
from ductbot_control.core.jit import JIT_DISABLED

DT = 0.01


def _saturating_pi(anti_windup: bool, step: float, n: int = 4000) -> np.ndarray:
    """x' = clip(u, -0.5, 0.5), u = kp e + ki z, e = step - x: a step that saturates the
    actuator for ~2 s when ``step`` is 1, never when it is 0.01. Returns x / step over time.

    The increment is blocked while the actuator sits at the limit it pushes towards (as the
    controller does from the motor saturation flags)."""
    kp, ki, u_max = 4.0, 4.0, 0.5
    x = z = 0.0
    xs = np.empty(n)
    sat_up = sat_down = False
    for k in range(n):
        e = step - x
        z, _ = dist.integrator_step(z, e, DT, sat_up and anti_windup, sat_down and anti_windup,
                                    math.inf)
        u = kp * e + ki * z
        sat_up, sat_down = u >= u_max, u <= -u_max
        x += DT * min(max(u, -u_max), u_max)
        xs[k] = x / step
    return xs


def test_the_integrator_does_not_wind_up_while_saturated() -> None:
    linear = _saturating_pi(True, 0.01)  # never saturates: the loop's own overshoot
    with_aw, without = _saturating_pi(True, 1.0), _saturating_pi(False, 1.0)
    assert_allclose([linear[-1], with_aw[-1], without[-1]], 1.0, atol=1e-3)
    own = np.max(linear) - 1.0
    # stated bound: a saturating step overshoots no more than the unsaturated loop + 1 %
    assert np.max(with_aw) - 1.0 <= own + 0.01
    # without the block the integrator winds up during the 2 s at the limit
    assert np.max(without) - 1.0 > own + 0.2


def test_integral_separation_and_direction_of_the_block() -> None:
    z, gate = dist.integrator_step(0.0, 0.03, DT, False, False, 0.02)  # outside the band
    assert z == 0.0 and gate == 0.0
    z, gate = dist.integrator_step(0.0, 0.01, DT, False, False, 0.02)
    assert_allclose(z, 1e-4) and gate == 1.0
    # a block only stops increments in its own direction
    z_up, _ = dist.integrator_step(0.0, 0.01, DT, True, False, 0.02)
    z_down, _ = dist.integrator_step(0.0, -0.01, DT, True, False, 0.02)
    assert z_up == 0.0 and z_down == pytest.approx(-1e-4)
    # arrays: element-wise
    z, gate = dist.integrator_step(np.zeros(3), np.array([0.01, -0.01, 0.5]), DT,
                                   np.array([True, True, False]), np.zeros(3, bool), 0.02)
    assert_allclose(z, [0.0, -1e-4, 0.0])
    assert_allclose(gate, [0.0, 1.0, 0.0])


def test_integral_command_rate_is_the_derivative_of_the_command() -> None:
    t = np.arange(0.0, 2.0, DT)
    e_x, e_y = 0.01 * np.sin(t), 0.02 * np.cos(3 * t)
    v_r = 0.05 + 0.01 * np.sin(t)
    v_r_dot = 0.01 * np.cos(t)
    z_x = z_y = 0.0
    cmd, rate = [], []
    for k in range(t.size):
        z_x, g_x = dist.integrator_step(z_x, e_x[k], DT, False, False, math.inf)
        z_y, g_y = dist.integrator_step(z_y, e_y[k], DT, False, False, math.inf)
        cmd.append(dist.integral_command(z_x, z_y, v_r[k], 1.5, 20.0))
        rate.append(dist.integral_command_rate(e_x[k], e_y[k], z_y, g_x, g_y, v_r[k],
                                               v_r_dot[k], 1.5, 20.0))
    # z_k holds e_k dt: the backward difference is the discrete derivative
    bd = np.diff(np.asarray(cmd), axis=0) / DT
    assert_allclose(np.asarray(rate)[1:], bd, rtol=0.01, atol=1e-5)


def _creeping_unicycle(v_y_true: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A rigid unicycle on a straight reference along x at v_r, driven by the plain
    backstepping law of Eq. (16) (v = v_c exactly), sliding sideways at a constant v_y.

    Returns (v_y_hat, e_y) over time; the observer sees only e and omega."""
    v_r, k1, k2, k3 = 0.05, 2.0, 100.0, 16.0
    l1, l2 = dist.observer_gains(2.0, 1.0, DT)
    x, y, phi = -0.02, 0.05, 0.0
    e_y_hat = v_y_hat = None
    hats, e_ys = np.empty(n), np.empty(n)
    for k in range(n):
        x_r, y_r = v_r * k * DT, 0.0
        c, s = math.cos(phi), math.sin(phi)
        e_x = c * (x_r - x) + s * (y_r - y)
        e_y = -s * (x_r - x) + c * (y_r - y)
        e_yaw = -phi
        v = v_r * math.cos(e_yaw) + k1 * e_x
        omega = k2 * v_r * e_y + k3 * v_r * math.sin(e_yaw)
        if e_y_hat is None:  # bumpless start: the estimate starts at the measurement, v_y = 0
            e_y_hat, v_y_hat = e_y, 0.0
        e_y_hat, v_y_hat, _ = dist.creep_observer_step(e_y_hat, v_y_hat, e_x, e_y, e_yaw,
                                                       omega, v_r, DT, l1, l2)
        hats[k], e_ys[k] = v_y_hat, e_y
        x += DT * (v * c - v_y_true * s)
        y += DT * (v * s + v_y_true * c)
        phi += DT * omega
    return hats, e_ys


def test_the_creep_observer_converges_to_a_constant_lateral_push() -> None:
    v_y_true = -0.004  # the brush pushes the platform to its right at 4 mm/s
    hats, e_ys = _creeping_unicycle(v_y_true, 3000)
    assert_allclose(hats[-500:], v_y_true, rtol=0.01)
    # and it explains the offset the plain law keeps: e_y = -(k3/k2) v_y / v_r
    assert_allclose(e_ys[-1], -(16.0 / 100.0) * v_y_true / 0.05, rtol=0.02)


def test_creep_compensation_cancels_the_offset_it_explains() -> None:
    assert dist.creep_compensation(-0.004, 16.0) == pytest.approx(0.064)
    assert_allclose(dist.creep_compensation(np.array([0.0, 0.01]), 4.0), [0.0, -0.04])


def test_the_acceleration_observer_finds_an_unknown_constant_resistance() -> None:
    """v' = a_nom + a_d with a_d = -0.3 m/s² (an unmodelled drag of m * 0.3 N)."""
    l1, l2 = dist.observer_gains(5.0, 1.0, DT)
    v = v_hat = 0.0
    a_hat = 0.0
    for k in range(1500):
        a_nom = 0.5 * math.sin(0.5 * k * DT)  # what the nominal model predicts
        v_hat, a_hat = dist.acceleration_observer_step(v_hat, a_hat, v, a_nom, DT, l1, l2)
        v += DT * (a_nom - 0.3)
    assert_allclose(a_hat, -0.3, rtol=1e-3)


def test_observer_gains_and_their_bounds() -> None:
    assert dist.observer_gains(2.0, 0.7, DT) == pytest.approx((2.8, 4.0))
    with pytest.raises(ValueError, match="too high"):
        dist.observer_gains(60.0, 1.0, DT)
    with pytest.raises(ValueError, match="damping"):
        dist.observer_gains(2.0, -1.0, DT)


def _row(**config: float) -> np.ndarray:
    return dist.disturbance_row(dist.DisturbanceConfig(**config))  # type: ignore[arg-type]


def test_the_start_up_error_limit_clamps_beyond_the_limit_and_is_released_for_good() -> None:
    row = _row(error_limit_m=0.03, error_limit_s=1.0)
    ds = np.zeros(dist.N_DIST_STATE)  # a controller that has not run

    def step(e_x: float, e_y: float) -> tuple[float, float, float, float]:
        out = dist.limited_error(row, ds, e_x, e_y, 0.2, -0.3, 0.5)
        ds[dist.DS_STARTED] = 1.0  # as disturbance_command marks the first period
        return out

    assert step(-0.05, 0.08) == (-0.03, 0.03, 0.0, 0.0)  # t = 0: both clamped, rates held
    assert step(0.01, -0.029) == (0.01, -0.029, 0.2, -0.3)  # within: passes
    assert step(0.04, 0.0) == (0.03, 0.0, 0.05, -0.3)  # t = T, e_x beyond: b grows at r
    assert step(0.01, 0.0) == (0.01, 0.0, 0.2, -0.3)  # after the window and within: released
    assert step(0.5, -0.5) == (0.5, -0.5, 0.2, -0.3)  # ... for good: Eq. (16)'s errors
    # off (the default): every error passes, and the limit alone switches the extension on
    assert dist.limited_error(_row(), np.zeros(dist.N_DIST_STATE), 5.0, -7.0, 1.0, 2.0,
                              0.01) == (5.0, -7.0, 1.0, 2.0)
    assert not dist.DisturbanceConfig().enabled
    assert dist.DisturbanceConfig(error_limit_m=0.03).enabled
    for key in ("error_limit_m", "error_limit_s"):
        for bad in (0.0, -0.03, math.nan):
            with pytest.raises(ValueError, match=key):
                dist.DisturbanceConfig(**{key: bad})  # type: ignore[arg-type]


def test_the_sliding_crab_engages_on_a_sustained_slide_and_steers_into_it() -> None:
    """``crab_command``: nothing before ``crab_after_s`` or while the mean slide is below the
    threshold; once engaged the heading target is the crab angle asin(-v̄_y / v_r) (bumpless:
    the first command is ω_r, the angle taken from the heading it finds), the turn towards it
    is clipped at the rate limit, it stays engaged, and a reset starts over."""
    row = _row(crab=True, crab_engage_mps=0.015, crab_time_constant_s=1.0, crab_after_s=1.0,
               crab_kp_radpm=10.0, crab_ki_radpms=1.0, crab_heading_gain_1ps=2.5,
               crab_rate_limit_radps=0.15)
    ds = np.zeros(dist.N_DIST_STATE)
    ds[dist.DS_STARTED] = 1.0
    v_r, w_r, dt = 0.05, 0.01, 0.01

    def step(t_s: float, v_y: float, e_y: float = 0.0, e_yaw: float = 0.0
             ) -> tuple[float, float, float]:
        ds[dist.DS_LIMIT_T] = t_s  # the extension's clock (limited_error advances it)
        return dist.crab_command(row, ds, e_y, e_yaw, 0.0, 0.0, v_y, v_r, w_r, 0.0, dt)

    for k in range(300):  # 3 s sliding at 30 mm/s, but the first second is the start-up
        t = k * dt
        engaged = step(t, -0.03, e_yaw=-0.1)
        if t < 1.0 or ds[dist.DS_CRAB_VY] > -0.015:
            assert engaged == (0.0, 0.0, 0.0)
        else:
            break
    assert t >= 1.0 and engaged[0] == 1.0
    assert engaged[1] == pytest.approx(w_r, abs=1e-12)  # bumpless: α = −e_φ on engaging
    # far from the crab angle the turn is the rate limit, in the direction of the angle
    assert step(t, -0.03, e_yaw=0.5)[1] == pytest.approx(w_r + 0.15)
    assert step(t, -0.03, e_yaw=-1.5)[1] == pytest.approx(w_r - 0.15)
    assert step(t, 0.0)[0] == 1.0  # engaged for good, whatever the slide does next
    ds[:] = 0.0  # a reset: the start-up again
    assert step(0.5, -0.05)[0] == 0.0
    # within the threshold, a creep of a few mm/s never engages it
    ds[:] = 0.0
    assert all(step(k * dt, -0.005)[0] == 0.0 for k in range(2000))
    assert dist.DisturbanceConfig(crab=True).enabled
    for key in ("crab_engage_mps", "crab_time_constant_s", "crab_rate_limit_radps"):
        for bad in (0.0, -1.0, math.nan):
            with pytest.raises(ValueError, match=key):
                dist.DisturbanceConfig(**{key: bad})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="crab"):
        dist.DisturbanceConfig(crab=1)  # type: ignore[arg-type]


def _mu_y_minus_30(crab: bool, period_s: float, duration_s: float) -> dict[str, np.ndarray]:
    from ductbot_bringup.offline.runner import run_scenario
    from ductbot_bringup.offline.scenario import load_scenario

    return run_scenario(load_scenario("default", [
        "controller.gain_set=product", "feedback=truth", "brush.F_p_n=40",
        f"brush.arm_period_s={period_s}", f"duration_s={duration_s}",
        "plant.overrides.mu_y=0.21", "controller.nominal_model=true",
        f"controller.gains.disturbance.crab={str(crab).lower()}"])).series


def test_the_sliding_crab_keeps_the_platform_off_the_wall_where_the_law_alone_slides() -> None:
    """The plant's μ_y 30 % below the model's (beyond the lateral capacity at 40 N, T = 1.5 s):
    the product without the crab spins and slides into the wall; with it the platform settles
    on a crab angle into the push, stays off the wall and its lateral error is a fraction."""
    off, on = (_mu_y_minus_30(c, 1.5, 60.0) for c in (False, True))
    steady = off["t_s"] >= 10.0
    rms = {k: float(np.sqrt(np.mean(s["e_y_m"][steady] ** 2))) for k, s in (("off", off),
                                                                             ("on", on))}
    assert np.any(off["wall_contact"] > 0.5) and not np.any(on["wall_contact"] > 0.5)
    assert rms["on"] < 0.5 * rms["off"]
    late = on["t_s"] >= 40.0  # crabbing: heading turned into the push, no spin
    assert np.mean(on["e_yaw_rad"][late]) < -0.3
    spin = {k: float(np.mean(np.abs(s["omega_radps"][late]))) for k, s in (("off", off),
                                                                             ("on", on))}
    assert spin["on"] < 0.2 < spin["off"]


def test_within_the_capacity_the_crab_never_engages_and_changes_nothing() -> None:
    """At the nominal μ_y the product with the crab switched on runs bit for bit the run
    without it (the mean slide stays the creep, below the threshold)."""
    from ductbot_bringup.offline.runner import run_batch
    from ductbot_bringup.offline.scenario import load_scenario

    runs = run_batch([load_scenario("default", [
        "controller.gain_set=product", "feedback=truth", "brush.F_p_n=40", "duration_s=30",
        f"controller.gains.disturbance.crab={c}"]) for c in ("false", "true")])
    for key in ("x_m", "y_m", "yaw_rad", "tau_L_nm", "tau_R_nm"):
        np.testing.assert_array_equal(runs[0].series[key], runs[1].series[key])


def test_the_step_functions_are_compiled_kernels_that_agree_with_their_python() -> None:
    if JIT_DISABLED:
        pytest.skip("NUMBA_DISABLE_JIT=1: the kernels run as plain Python")
    cases = [
        (dist.integrator_step, (0.0, 0.01, DT, False, True, 0.02)),
        (dist.creep_observer_step, (0.001, 0.002, 0.01, 0.004, 0.05, 0.03, 0.05, DT, 4.0, 4.0)),
        (dist.acceleration_observer_step, (0.05, -0.1, 0.051, 0.2, DT, 10.0, 25.0)),
        (dist.integral_command_rate, (0.01, 0.02, 0.3, 1.0, 0.0, 0.05, 0.0, 1.5, 20.0)),
        (dist.limited_error, (_row(error_limit_m=0.03), np.zeros(dist.N_DIST_STATE), 0.05,
                              -0.01, 0.1, 0.2, DT)),
    ]
    for fn, args in cases:
        assert hasattr(fn, "py_func"), fn
        assert_allclose(fn(*args), fn.py_func(*args))
