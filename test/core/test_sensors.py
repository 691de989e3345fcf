"""Driver-like sensor models: encoder odometry, gyro, ranger layout and timing."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.duct import straight_duct
from ductbot_sim.core.sensors import (
    EncoderParams,
    GyroParams,
    RangerParams,
    SensorSuite,
    driver_noise,
    encoder_count,
    gyro_sample,
    period_steps,
    ranger_due,
    ranger_layout,
    ranger_phases,
    wheel_odometry_increment,
)

P = PlatformParams()


def test_encoder_count_floors_to_whole_ticks():
    assert encoder_count(0.0, 4096) == 0
    assert encoder_count(2.0 * math.pi * (10.5 / 4096), 4096) == 10
    assert encoder_count(-1e-9, 4096) == -1


def _suite(gyro=None, rangers=None, duct=None, pose=(1.0, 2.0, 0.3), seed=0) -> SensorSuite:
    return SensorSuite(EncoderParams(), gyro or GyroParams(), rangers or RangerParams(), P, duct,
                       0.01, pose, driver_noise(seed))


def test_straight_rolling_odometry_matches_distance_and_reports_no_lateral_speed():
    suite = _suite()
    dt, v = 0.01, 0.05
    for k in range(0, 501):
        theta = v * k * dt / P.r_m
        odo = suite.sample(0.0, 0.0, 0.0, 0.0, theta, theta).odometry
    tick_m = 2.0 * math.pi * P.r_m / 4096
    travelled = math.hypot(odo.x_m - 1.0, odo.y_m - 2.0)
    assert abs(travelled - v * 5.0) <= tick_m
    assert odo.yaw_rad == pytest.approx(0.3, abs=1e-12)
    assert math.atan2(odo.y_m - 2.0, odo.x_m - 1.0) == pytest.approx(0.3, abs=1e-12)
    # the twist is quantised to whole ticks per period: within one tick / dt of the truth
    assert abs(odo.v_x_mps - v) <= tick_m / dt
    assert odo.omega_radps == 0.0


def test_turn_rate_scales_with_wheel_separation_multiplier():
    dn = 100.0
    out1 = wheel_odometry_increment(0, 0, 0, -dn, dn, 0.01, 4096, P.r_m, P.w_m)
    out2 = wheel_odometry_increment(0, 0, 0, -dn, dn, 0.01, 4096, P.r_m, 2.0 * P.w_m)
    expected = 2.0 * P.r_m * 2.0 * math.pi * dn / 4096 / P.w_m
    assert out1[2] == pytest.approx(expected)
    assert out2[2] == pytest.approx(0.5 * expected)
    assert out1[0] == pytest.approx(0.0, abs=1e-15) and out1[3] == 0.0


def test_exact_arc_integration_closes_a_circle():
    # constant wheel increments: the pose runs on a circle and returns after 2 pi
    r, w, n = P.r_m, P.w_m, 4096
    dn_L, dn_R = 10.0, 30.0
    dyaw = r * 2 * math.pi * (dn_R - dn_L) / n / w
    steps = round(2 * math.pi / dyaw)
    x = y = yaw = 0.0
    for _ in range(steps):
        x, y, yaw, _, _ = wheel_odometry_increment(x, y, yaw, dn_L, dn_R, 0.01, n, r, w)
    # not an integer number of steps per turn: the remaining angle's chord
    gap = abs(2 * math.pi - steps * dyaw) * (r * 2 * math.pi * 20 / n / dyaw)
    assert math.hypot(x, y) <= gap + 1e-9


def test_gyro_bias_noise_and_walk_statistics():
    rng = np.random.default_rng(3)
    suite = _suite(GyroParams(bias_radps=0.01, bias_walk_radps=0.0, noise_std_radps=0.002))
    rates = np.array([suite.sample(0, 0, 0, 0.5, 0, 0).gyro_radps for _ in range(20_000)])
    assert rates.mean() == pytest.approx(0.51, abs=1e-4)
    assert rates.std() == pytest.approx(0.002, rel=0.05)
    # random walk: var(b_T - b_0) = sigma_b^2 T, over 2000 independent walks of 1 s
    n1, n2 = rng.standard_normal((2, 2000, 100))
    b = np.zeros(2000)
    for k in range(100):
        _, b = gyro_sample(0.0, b, 0.01, 0.0, 1e-3, n1[:, k], n2[:, k])
    assert b.var() == pytest.approx(1e-6, rel=0.1)


def test_layout_two_per_side_front_and_rear():
    s = ranger_layout(RangerParams(), P)
    assert [x.name for x in s] == ["front_left", "rear_left", "front_right", "rear_right"]
    assert [x.x_m for x in s] == [0.1, -0.1, 0.1, -0.1]
    assert [x.yaw_rad for x in s] == [math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2]
    one = ranger_layout(RangerParams(n_per_side=1), P)
    assert [(x.name, x.x_m) for x in one] == [("left", 0.0), ("right", 0.0)]


def test_rangers_fire_at_their_rate_staggered():
    steps = period_steps(20.0, 0.01)
    phases = ranger_phases(4, steps)
    assert steps == 5 and len(set(phases)) == 4
    fired = np.array([[ranger_due(k, steps, ph) for ph in phases] for k in range(100)])
    assert fired.sum(axis=0).tolist() == [20, 20, 20, 20]  # 20 Hz over 1 s
    assert fired.sum(axis=1).max() == 1  # never two in one control period


@pytest.mark.parametrize("bad", [{"n_per_side": 3}, {"rate_hz": 0.0},
                                 {"dropout_prob": 1.5}, {"noise_std_m": math.nan}])
def test_bad_ranger_params_are_refused(bad):
    with pytest.raises(ValueError):
        RangerParams(**bad)


def test_suite_readings_in_a_duct_and_rep117_infinities():
    duct = straight_duct(0.8, 10.0, x0_m=-1.0)
    suite = _suite(rangers=RangerParams(noise_std_m=0.0), duct=duct, pose=(0.0, 0.1, 0.0))
    seen = {}
    for _ in range(5):
        seen.update(dict(suite.sample(0.0, 0.1, 0.0, 0.0, 0.0, 0.0).ranges))
    assert sorted(seen) == [0, 1, 2, 3]
    assert seen[0] == pytest.approx(0.4 - 0.1 - P.t_m)  # left wall
    assert seen[2] == pytest.approx(0.4 + 0.1 - P.t_m)  # right wall
    short = _suite(rangers=RangerParams(max_range_m=0.2), duct=duct, pose=(0.0, 0.1, 0.0))
    far = [r for _ in range(5) for i, r in short.sample(0.0, 0.1, 0.0, 0.0, 0, 0).ranges
           if i >= 2]
    assert far and all(r == math.inf for r in far)  # beyond max range: +inf


def test_noise_drawn_in_chunks_is_the_block_an_offline_run_draws():
    block = driver_noise(7).draw(2500)
    noise = driver_noise(7)
    chunks = np.concatenate([noise.draw(n) for n in (1, 999, 1000, 500)])
    np.testing.assert_array_equal(chunks, block)
    assert not np.array_equal(driver_noise(8).draw(10), block[:10])  # seeded per run


@pytest.mark.parametrize("fault, expected", [("dead", math.inf), ("stuck", 0.25),
                                             ("nan", math.nan)])
def test_injected_ranger_fault_in_its_window_only(fault, expected):
    duct = straight_duct(0.8, 10.0, x0_m=-1.0)
    suite = _suite(rangers=RangerParams(fault=fault, fault_ranger="rear_left", fault_start_s=0.1,
                                        fault_duration_s=0.2), duct=duct, pose=(0.0, 0.0, 0.0))
    readings = [(k * 0.01, i, r) for k in range(50)
                for i, r in suite.sample(0.0, 0.0, 0.0, 0.0, 0.0, 0.0).ranges]
    inside = [r for t, i, r in readings if i == 1 and 0.1 <= t < 0.3]
    outside = [r for t, i, r in readings if i != 1 or not 0.1 <= t < 0.3]
    assert inside and all(r == expected or (math.isnan(expected) and math.isnan(r))
                          for r in inside)
    assert all(0.2 < r < 0.4 for r in outside)
