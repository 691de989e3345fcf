"""Duct map, range model and the duct EKF without ROS: geometry, convergence, observability,
faults (dead, stuck, dropout, NaN)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_bringup.offline.runner import run_scenario
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.offline.sensing import ranger_mounts
from ductbot_control.core.duct_map import (
    frenet_to_map_rows,
    make_duct_map,
    map_to_frenet_rows,
    nearest_index,
    nearest_index_from,
)
from ductbot_control.core.localizer import (
    ERROR,
    OK,
    WARN,
    DuctLocalizer,
    LocalizerParams,
)
from ductbot_control.core.localizer_kernels import ekf_scalar_update
from ductbot_control.core.params import PlatformParams
from ductbot_control.core.range_model import predicted_range, ray_offsets, sensor_range
from ductbot_sim.core.duct import polyline_duct, ranges
from ductbot_sim.core.sensors import RangerParams, ranger_layout

P = PlatformParams()
SENSORS = ranger_layout(RangerParams(noise_std_m=0.0), P)
STRAIGHT = make_duct_map([(-1.0, 0.0), (9.0, 0.0)], 0.8)


@pytest.fixture(scope="module")
def bend():
    sc = load_scenario("duct_bend")
    return sc.build_duct_map(), sc.build_duct()


def _predicted(m, s, y, psi, sensors=SENSORS):
    return np.array([predicted_range(m.table, m.step_m, s, y, psi, 0.5 * m.width_m, q.x_m,
                                     q.y_m, q.yaw_rad, ray_offsets(q.fov_rad, q.n_rays))[0]
                     for q in sensors])


def test_map_round_trip_and_bend_curvature(bend):
    m, _ = bend
    for s, y, psi in [(0.5, 0.1, 0.2), (3.5, -0.15, -0.1), (6.0, 0.05, 0.0)]:
        back = m.to_duct(*m.to_map(s, y, psi))
        assert back == pytest.approx((s, y, psi), abs=1e-6)
    # the 90 deg arc of radius 0.8 m of duct_bend
    assert m.curvature(3.6) == pytest.approx(1.0 / 0.8, rel=0.01)
    assert m.curvature(1.0) == 0.0
    assert m.to_map(0.0, 0.0, 0.0)[:2] == pytest.approx(tuple(m.centreline_m[0]))


def test_row_kernels_equal_the_per_sample_conversions(bend):
    m, _ = bend
    rng = np.random.default_rng(4)
    frenet = np.stack([rng.uniform(-0.5, m.length_m + 0.5, 200), rng.uniform(-0.3, 0.3, 200),
                       rng.uniform(-3.0, 3.0, 200)], axis=-1)
    poses = frenet_to_map_rows(m.table, m.step_m, frenet)
    assert poses.shape == (200, 3)
    assert np.array_equal(poses, [m.to_map(*row) for row in frenet])
    assert np.array_equal(map_to_frenet_rows(m.table, m.step_m, poses),
                          [m.to_duct(*row) for row in poses])


def test_nearest_index_from_a_guess_is_the_full_pass_index(bend):
    m, _ = bend
    rng = np.random.default_rng(7)
    points = np.stack([rng.uniform(-3.0, 8.0, 300), rng.uniform(-3.0, 6.0, 300)], axis=-1)
    n = m.table.shape[0]
    for (x, y), hint in zip(points, rng.integers(-5, n + 5, 300), strict=True):
        assert nearest_index_from(m.table, m.step_m, x, y, int(hint)) == nearest_index(
            m.table, x, y)
    # ties (points 4 and 5 equally near, exactly): the first, as the full pass; a NaN point: 0
    line = np.zeros((12, 4))
    line[:, 0] = 0.25 * np.arange(12)
    for hint in (0, 4, 5, 11):
        assert nearest_index_from(line, 0.25, 1.125, 0.3, hint) == 4 == nearest_index(
            line, 1.125, 0.3)
        assert nearest_index_from(line, 0.25, math.nan, 0.3, hint) == 0


def test_bad_map_is_refused():
    with pytest.raises(ValueError):
        make_duct_map([(0.0, 0.0)], 0.8)
    with pytest.raises(ValueError):
        make_duct_map([(0.0, 0.0), (1.0, math.nan)], 0.8)
    with pytest.raises(ValueError):
        make_duct_map([(0.0, 0.0), (1.0, 0.0)], -1.0)


def test_predicted_ranges_match_ray_casting_straight():
    duct = polyline_duct(STRAIGHT.centreline_m, STRAIGHT.width_m)
    rng = np.random.default_rng(1)
    for s, y, psi in zip(rng.uniform(0.5, 9.0, 50), rng.uniform(-0.2, 0.2, 50),
                         rng.uniform(-0.3, 0.3, 50), strict=True):
        cast = ranges(duct, np.array(STRAIGHT.to_map(s, y, psi)), SENSORS)
        assert _predicted(STRAIGHT, s, y, psi) == pytest.approx(cast, abs=1e-9)


def test_predicted_ranges_match_ray_casting_in_the_bend(bend):
    m, duct = bend
    errors = []
    for s in np.linspace(2.7, 4.8, 43):  # the entry straight, the arc and the exit straight
        for y in (-0.1, 0.0, 0.1):
            for psi in (-0.1, 0.0, 0.1):
                cast = ranges(duct, np.array(m.to_map(s, y, psi)), SENSORS)
                errors.append(_predicted(m, s, y, psi) - cast)
    errors = np.abs(np.array(errors))
    # each sensor at its own station: no error peak where the curvature changes
    assert errors.max() < 0.002
    assert np.sqrt(np.mean(errors ** 2)) < 0.0005


def test_range_slope_along_the_duct_is_the_walls(bend):
    """The model's range change along the duct is the ray casting's where the bend begins
    (the rangers see s there), and dr/ds is 0 on a straight."""
    m, duct = bend
    h = 0.025  # over one 5 cm segment of the simulator's polyline walls (no chord ripple)
    slopes = []
    for s in np.linspace(2.83, 3.23, 9):
        cast = (ranges(duct, np.array(m.to_map(s + h, 0.02, 0.05)), SENSORS)
                - ranges(duct, np.array(m.to_map(s - h, 0.02, 0.05)), SENSORS)) / (2 * h)
        model = (_predicted(m, s + h, 0.02, 0.05) - _predicted(m, s - h, 0.02, 0.05)) / (2 * h)
        slopes.append((model, cast))
    model, cast = np.array(slopes).transpose(1, 0, 2)
    assert np.abs(cast).max() > 0.05  # the walls do change with s at the entry
    assert model == pytest.approx(cast, abs=0.01)
    q = SENSORS[0]
    assert predicted_range(STRAIGHT.table, STRAIGHT.step_m, 3.0, 0.02, 0.05, 0.4, q.x_m, q.y_m,
                           q.yaw_rad, ray_offsets(q.fov_rad, q.n_rays))[1] == 0.0


@pytest.mark.parametrize("s, y, psi", [(1.5, 0.05, 0.02), (3.6, -0.1, -0.05),
                                       (2.95, 0.03, 0.1)])
def test_range_jacobian_matches_finite_differences(bend, s, y, psi):
    m, _ = bend
    for q in SENSORS:
        alphas = ray_offsets(q.fov_rad, q.n_rays)

        def f(ss, yy, pp, q=q, a=alphas):
            return sensor_range(m.table, m.step_m, ss, yy, pp, 0.4, q.x_m, q.y_m, q.yaw_rad, a)

        _, d_s, d_y, d_psi = predicted_range(m.table, m.step_m, s, y, psi, 0.4, q.x_m, q.y_m,
                                             q.yaw_rad, alphas)
        h = 1e-4
        slope = (f(s + 0.005, y, psi) - f(s - 0.005, y, psi)) / 0.01  # the curve's, not a cell's
        assert d_s == pytest.approx(slope, abs=5e-3)
        assert d_y == pytest.approx((f(s, y + h, psi) - f(s, y - h, psi)) / (2 * h), rel=1e-3)
        assert d_psi == pytest.approx((f(s, y, psi + h) - f(s, y, psi - h)) / (2 * h),
                                      rel=1e-3, abs=1e-4)


def _run_straight(loc, truth_y, truth_psi, seconds, v=0.05, sensors=SENSORS, seed=0,
                  encoder_scale=1.0):
    """Drive the true pose straight along the duct; feed the EKF noisy encoder speed (the true
    speed over ``encoder_scale``), gyro and the simulator's ranges (4 rangers at 20 Hz,
    staggered)."""
    duct = polyline_duct(STRAIGHT.centreline_m, STRAIGHT.width_m)
    noisy = tuple(q.__class__(**{**q.__dict__, "noise_std_m": 0.003}) for q in sensors)
    rng = np.random.default_rng(seed)
    s = 1.0
    for k in range(round(seconds / 0.01)):
        s += v * math.cos(truth_psi) * 0.01
        truth_y += v * math.sin(truth_psi) * 0.01
        loc.predict(0.01, v / encoder_scale + 0.002 * rng.standard_normal(),
                    0.002 * rng.standard_normal())
        i = k % 5
        if i < len(noisy):
            r = ranges(duct, np.array(STRAIGHT.to_map(s, truth_y, truth_psi)), noisy[i:i + 1],
                       rng)
            loc.update_range(i, float(r[0]))
    return truth_y


def test_converges_from_a_wrong_initial_offset():
    mounts = ranger_mounts(SENSORS)
    # believes it starts on the centre line; it is 6 cm left, turned 0.05 rad
    loc = DuctLocalizer(STRAIGHT, mounts, LocalizerParams(), STRAIGHT.to_map(1.0, 0.0, 0.0))
    y_end = _run_straight(loc, 0.06, 0.05, 3.0)
    assert abs(loc.x[1] - y_end) < 0.005
    assert abs(loc.x[2] - 0.05) < 0.01
    assert loc.status()[0] == OK
    assert loc.counts["accepted"] > 0.9 * sum(loc.counts[k] for k in ("accepted", "gated"))


def test_calibrated_encoder_scale_keeps_s_on_a_straight():
    """The encoders read 1 / 0.977 of the distance (the skid-steer's slip; docs/sensing.md):
    on a straight the rangers do not see s. From the calibrated encoder scale the
    dead-reckoned s stays within 5 mm over 1 m, from 1 it is 2.3 cm off; both within 3 std."""
    true_scale = 0.977
    errors = {}
    for scale_0 in (LocalizerParams().encoder_scale_0, 1.0):
        loc = DuctLocalizer(STRAIGHT, ranger_mounts(SENSORS),
                            LocalizerParams(encoder_scale_0=scale_0),
                            STRAIGHT.to_map(1.0, 0.0, 0.0))
        _run_straight(loc, 0.0, 0.0, 20.0, encoder_scale=true_scale)
        errors[scale_0] = loc.x[0] - (1.0 + 0.05 * 20.0)
        assert abs(errors[scale_0]) < 3.0 * math.sqrt(loc.P[0, 0])
    assert abs(errors[LocalizerParams().encoder_scale_0]) < 0.005
    assert abs(errors[1.0]) > 0.015


def test_partial_update_of_s_scales_its_gain_and_keeps_that_gains_covariance():
    """With s_gain = beta the s correction is beta times the EKF's, every other state's is the
    EKF's, and P is the Joseph covariance of that gain: s keeps more of its variance."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    P0 = a @ a.T * 1e-4 + np.eye(6) * 1e-5
    h = np.array([0.07, -1.0, 0.1, 0.0, 0.0, 0.0])
    nu, r_var, beta = 0.004, 6.4e-5, 0.05
    out = {}
    for gain in (1.0, beta):
        x, P = np.zeros(6), P0.copy()
        assert ekf_scalar_update(x, P, h[0], h[1], h[2], nu, r_var, 9.0, gain)[0]
        out[gain] = x, P
    k = P0 @ h / (h @ P0 @ h + r_var)
    k_partial = k.copy()
    k_partial[0] *= beta
    np.testing.assert_allclose(out[1.0][0], k * nu, rtol=1e-12)
    np.testing.assert_allclose(out[beta][0], k_partial * nu, rtol=1e-12)
    ikh = np.eye(6) - np.outer(k_partial, h)
    np.testing.assert_allclose(out[beta][1], ikh @ P0 @ ikh.T + r_var * np.outer(k_partial,
                                                                                k_partial),
                               rtol=1e-10, atol=1e-18)
    assert out[1.0][1][0, 0] < out[beta][1][0, 0] < P0[0, 0]


def _s_step(duct_map, s, s_gain):
    """The s correction of one front-left reading 1 cm shorter than predicted, from a
    covariance in which s is correlated with y_d and psi_d, and that reading's dr/ds."""
    loc = DuctLocalizer(duct_map, ranger_mounts(SENSORS), LocalizerParams(s_gain=s_gain),
                        duct_map.to_map(s, 0.0, 0.0))
    loc.P[0, 1] = loc.P[1, 0] = 0.5 * math.sqrt(loc.P[0, 0] * loc.P[1, 1])
    loc.P[0, 2] = loc.P[2, 0] = 0.3 * math.sqrt(loc.P[0, 0] * loc.P[2, 2])
    q = SENSORS[0]
    pred, h_s, *_ = predicted_range(duct_map.table, duct_map.step_m, s, 0.0, 0.0,
                                    0.5 * duct_map.width_m, q.x_m, q.y_m, q.yaw_rad,
                                    ray_offsets(q.fov_rad, q.n_rays))
    assert loc.update_range(0, pred - 0.01) == "accepted"
    return loc.x[0] - s, h_s


def test_partial_update_of_s_only_where_the_reading_is_blind_to_s(bend):
    """On a straight (dr/ds = 0) a reading moves s by s_gain of the EKF's step; at the bend's
    entry (dr/ds > 0.05) by the EKF's step, whatever s_gain."""
    m, _ = bend
    for duct_map, s, blind in ((STRAIGHT, 3.0, True), (m, 2.95, False)):
        full, h_s = _s_step(duct_map, s, 1.0)
        partial, _ = _s_step(duct_map, s, 0.05)
        assert (abs(h_s) <= 1e-3) == blind
        assert abs(full) > 1e-4
        assert partial == pytest.approx(0.05 * full if blind else full, rel=1e-9)


def test_creep_walk_is_the_starts_until_startup_s():
    """The creep variance grows by the start's walk for the first startup_s of filter time,
    then by the run's: P_vc <- (1 - dt / tau_c)^2 P_vc + q dt (no readings, at rest)."""
    params = LocalizerParams(startup_s=1.0)
    loc = DuctLocalizer(STRAIGHT, ranger_mounts(SENSORS), params, STRAIGHT.to_map(1.0, 0.0, 0.0))
    dt_s, decay = 0.01, (1.0 - 0.01 / params.tau_c_s) ** 2
    for t_s in np.arange(0.0, 2.0, dt_s):
        before = loc.P[4, 4]
        loc.predict(dt_s, 0.0, 0.0)
        if abs(t_s - 1.0) < 1e-6:  # the step at startup_s: either walk (rounding of time)
            continue
        walk = params.creep_walk_start_mps if t_s < 1.0 else params.creep_walk_mps
        assert loc.P[4, 4] == pytest.approx(decay * before + walk ** 2 * dt_s, rel=1e-12)
    assert params.creep_walk_start_mps > params.creep_walk_mps


@pytest.mark.parametrize("s_gain", [0.0, -0.1, 1.5, math.nan])
def test_s_gain_outside_0_1_is_refused(s_gain):
    with pytest.raises(ValueError, match="s_gain"):
        LocalizerParams(s_gain=s_gain)


def test_heading_observable_with_two_rangers_per_side_only():
    """Standing still: dr/dpsi_d = 0 for rangers at the CM station, x_i for the pairs."""
    results = {}
    for n in (1, 2):
        sensors = ranger_layout(RangerParams(n_per_side=n, noise_std_m=0.0), P)
        loc = DuctLocalizer(STRAIGHT, ranger_mounts(sensors), LocalizerParams(),
                            STRAIGHT.to_map(1.0, 0.0, 0.0))
        p0 = loc.P[2, 2]
        _run_straight(loc, 0.0, 0.0, 2.0, v=0.0, sensors=sensors)
        results[n] = (p0, loc.P[2, 2], loc.P[1, 1])
    p0, one, _ = results[1]
    assert one >= p0  # one per side: the heading variance does not shrink
    assert results[2][1] < 0.05 * p0  # two per side: it does
    assert results[1][2] < 1e-4 and results[2][2] < 1e-4  # y_d observable in both


# --- faults, in the closed loop on the localizer (straight duct, 40 N) ------------------------
FAULT_T = (8.0, 10.0)
_WINDOW = [f"sensors.ranger_fault_start_s={FAULT_T[0]}",
           f"sensors.ranger_fault_duration_s={FAULT_T[1] - FAULT_T[0]}"]
FAULTS = {"dead": ["sensors.ranger_fault=dead", "sensors.ranger_fault_ranger=front_left"],
          "stuck": ["sensors.ranger_fault=stuck", "sensors.ranger_fault_ranger=rear_left",
                    "sensors.ranger_fault_value_m=0.25"],
          "dropout": ["sensors.ranger_fault=dead", *_WINDOW],
          "nan": ["sensors.ranger_fault=nan", *_WINDOW]}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_faults_flagged_survived_and_recovered(fault):
    o = run_scenario(load_scenario("default", ["brush.F_p_n=40", "duration_s=16",
                                               "feedback=localizer", *FAULTS[fault]])).series
    t = o["t_s"]
    for key in ("x_est_m", "y_est_m", "yaw_est_rad", "std_y_d_m"):
        assert np.all(np.isfinite(o[key])), key
    assert not o["wall_contact"].any()
    during = (t >= FAULT_T[0]) & (t < FAULT_T[1])
    fired = ~np.isnan(o["range_front_left_m"])
    if fault == "dead":  # the simulator injected it
        assert np.all(o["range_front_left_m"][fired] == math.inf)
    if fault in ("dead", "stuck"):  # a permanent single-sensor fault: flagged, the rest carry on
        assert np.any(o["localizer_status"][t > 2.0] >= WARN)
        late = t > 4.0
    else:  # all rangers lost for 2 s: the covariance grows, WARN/ERROR, then recovery
        before = o["std_y_d_m"][np.searchsorted(t, FAULT_T[0]) - 1]
        assert o["std_y_d_m"][during].max() > 2.0 * before
        assert np.all(o["localizer_status"][during][-50:] >= WARN)
        assert np.all(o["localizer_status"][t > FAULT_T[1] + 2.0] <= WARN)
        assert o["localizer_status"][-1] == OK
        late = t > FAULT_T[1] + 2.0
    assert np.sqrt(np.mean(o["lateral_est_error_m"][late] ** 2)) < 0.005
    assert np.max(np.abs(o["lateral_est_error_m"][late])) < 0.015


def test_error_level_when_lateral_std_exceeds_the_limit():
    loc = DuctLocalizer(STRAIGHT, ranger_mounts(SENSORS), LocalizerParams(max_lateral_std_m=0.01),
                        STRAIGHT.to_map(1.0, 0.0, 0.0))
    assert loc.status()[0] == ERROR  # initial std 5 cm
    for _ in range(100):
        loc.predict(0.01, math.nan, 0.0)  # hostile input: counted, replaced
    assert loc.counts["rejected_inputs"] == 100
    assert np.all(np.isfinite(loc.x)) and np.all(np.isfinite(loc.P))
