"""Metrics on synthetic series whose answers are constructed here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_bringup.offline.metrics import compute_metrics, fold_periodic, settling_time


def _base(n: int = 1001, dt: float = 0.01) -> dict[str, np.ndarray]:
    t = np.arange(n) * dt
    return {"t_s": t}


def test_peak_and_rms_skip_the_transient() -> None:
    s = _base()  # t = 0 .. 10 s
    t = s["t_s"]
    s["e_x_m"] = np.where(t < 2.0, 5.0, 0.003)  # huge during the transient only
    s["e_y_m"] = np.where(t < 2.0, 5.0, np.where(np.arange(t.size) % 2 == 0, 0.004, -0.004))
    s["e_yaw_rad"] = np.where(t < 2.0, 1.0, -0.02)
    m = compute_metrics(s, transient_s=2.0)
    assert_allclose(m["peak_abs_e_x_m"], 0.003)
    assert_allclose(m["rms_e_x_m"], 0.003)
    assert_allclose(m["peak_abs_e_y_m"], 0.004)
    assert_allclose(m["rms_e_y_m"], 0.004)
    assert_allclose(m["peak_abs_e_yaw_rad"], 0.02)


def test_settling_time_is_when_the_error_enters_the_band_about_e_ss_for_good() -> None:
    s = _base()
    t = s["t_s"]
    # leaves the band until t = 3 s, comes back at 3 s, pops out again at 5 s for one sample,
    # inside for good from t = 5.01 s; e_ss = 0 given by a run that starts on the reference
    rho = np.where(t < 3.0, 0.05, 0.001)
    rho[np.argmin(np.abs(t - 5.0))] = 0.02
    s["e_x_m"] = rho * 0.6
    s["e_y_m"] = rho * 0.8  # hypot = rho
    zero = {"t_s": t, "e_x_m": np.zeros(t.size), "e_y_m": np.zeros(t.size)}
    m = compute_metrics(s, transient_s=0.0, settle_band_m=0.01, steady_state=zero)
    assert_allclose(m["settling_time_s"], 5.01, atol=1e-9)
    assert m["settled"] is True
    assert m["settling_reference"] == "run"


def _biased_periodic(t: np.ndarray, tau_s: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """e_y = e_ss + 0.05 exp(-t / tau): a 15 mm bias with a +-10 mm wave of period 2 s (always
    outside a 10 mm band around zero) plus a decaying start-up offset."""
    e_ss = 0.015 + 0.010 * np.sin(2.0 * np.pi * t / 2.0)
    return e_ss, e_ss + 0.05 * np.exp(-t / tau_s)


def test_bias_and_fluctuation_are_reported_separately() -> None:
    s = _base(n=6001)  # 60 s
    t = s["t_s"]
    s["e_x_m"] = np.full(t.size, -0.004)
    s["e_y_m"] = _biased_periodic(t)[0]
    m = compute_metrics(s, transient_s=10.0)
    assert_allclose(m["mean_e_y_m"], 0.015, atol=1e-5)
    assert_allclose(m["std_e_y_m"], 0.010 / np.sqrt(2.0), rtol=1e-3)
    assert_allclose(m["rms_e_y_m"], np.hypot(0.015, 0.010 / np.sqrt(2.0)), rtol=1e-3)
    assert_allclose(m["mean_e_x_m"], -0.004)
    assert_allclose(m["std_e_x_m"], 0.0, atol=1e-12)


def test_settling_against_the_periodic_steady_state_not_a_fixed_band() -> None:
    s = _base(n=6001)
    t = s["t_s"]
    e_ss, e_y = _biased_periodic(t)
    s["e_x_m"], s["e_y_m"] = np.zeros(t.size), e_y
    expected = 2.0 * np.log(0.05 / 0.005)  # 0.05 exp(-t / 2) = 5 mm at t = 4.61 s
    # the old definition (|e| <= 10 mm for good) never settles: the wave leaves the band
    assert math.isinf(settling_time(t, np.abs(e_y), 0.01))
    twin = {"t_s": t, "e_x_m": np.zeros(t.size), "e_y_m": e_ss}
    by_run = compute_metrics(s, steady_state=twin, settle_band_m=0.005)
    assert_allclose(by_run["settling_time_s"], expected, atol=0.011)
    folded = compute_metrics(s, period_s=2.0, fold_periods=3, settle_band_m=0.005)
    assert folded["settling_reference"] == "folded"
    assert_allclose(folded["settling_time_s"], expected, atol=0.011)
    # a constant-bias reference cannot absorb the 10 mm wave: "settles" only at the last
    # zero crossing of the wave, which says nothing about the start-up transient
    assert compute_metrics(s, settle_band_m=0.005)["settling_time_s"] > 59.0


def test_settling_against_the_mean_when_nothing_else_is_known() -> None:
    s = _base(n=3001)
    t = s["t_s"]
    s["e_x_m"], s["e_y_m"] = np.zeros(t.size), 0.02 + 0.05 * np.exp(-t / 1.0)
    m = compute_metrics(s, settle_band_m=0.005)
    assert m["settling_reference"] == "mean"
    assert_allclose(m["settling_time_s"], np.log(10.0), atol=0.011)


def test_a_steady_state_run_shorter_than_the_run_never_settles_beyond_it() -> None:
    s = _base(n=1001)
    t = s["t_s"]
    s["e_x_m"] = s["e_y_m"] = np.zeros(t.size)
    short = {"t_s": t[:500], "e_x_m": np.zeros(500), "e_y_m": np.zeros(500)}
    assert compute_metrics(s, transient_s=1.0, steady_state=short)["settled"] is False


def test_fold_periodic_recovers_a_periodic_profile() -> None:
    t = np.arange(4000) * 0.01
    e = 0.01 * np.sin(2.0 * np.pi * t / 1.5) + 0.002
    assert_allclose(fold_periodic(t, e, 1.5, 4), e, atol=3e-4)  # one bin = one sample period


def test_a_bounded_error_is_not_unstable_growth_is() -> None:
    s = _base(n=6001)
    t = s["t_s"]
    s["e_x_m"] = np.zeros(t.size)
    s["e_y_m"] = 0.03 + 0.01 * np.sin(2.0 * np.pi * t / 2.0)  # large but bounded
    bounded = compute_metrics(s)
    assert bounded["unstable"] is False and bounded["diverged"] is False
    assert_allclose(bounded["envelope_ratio"], 1.0, atol=1e-3)
    s["e_y_m"] = 0.002 * np.exp(t / 15.0) * np.sin(2.0 * np.pi * t / 2.0)  # growing envelope
    growing = compute_metrics(s)
    assert growing["error_growing"] is True and growing["unstable"] is True
    assert growing["diverged"] is False
    s["e_y_m"] = 1e-5 * np.exp(t / 15.0)  # grows, but stays far inside the band
    assert compute_metrics(s)["unstable"] is False
    s["e_y_m"] = np.where(t > 50.0, np.nan, 0.0)  # the run blew up
    assert compute_metrics(s)["diverged"] is True
    s["e_y_m"] = np.where(t > 50.0, 0.8, 0.0)  # left the duct
    assert compute_metrics(s)["unstable"] is True


def test_never_leaving_the_band_is_zero_and_never_settling_is_inf() -> None:
    t = np.linspace(0.0, 1.0, 11)
    assert settling_time(t, np.full(11, 0.001), 0.01) == 0.0
    rho = np.full(11, 0.001)
    rho[-1] = 0.5
    assert math.isinf(settling_time(t, rho, 0.01))
    s = {"t_s": t, "e_x_m": rho, "e_y_m": np.zeros(11)}
    assert compute_metrics(s, transient_s=0.0)["settled"] is False


def test_velocity_errors_per_channel() -> None:
    s = _base()
    n = s["t_s"].size
    s["e_v_r_mps"] = np.full(n, 0.01)
    s["e_omega_r_radps"] = np.full(n, -0.2)
    s["e_v_c_mps"] = np.where(np.arange(n) % 2 == 0, 0.03, -0.03)
    s["e_omega_c_radps"] = np.zeros(n)
    m = compute_metrics(s, transient_s=1.0)
    assert_allclose(m["rms_e_v_r_mps"], 0.01)
    assert_allclose(m["rms_e_omega_r_radps"], 0.2)
    assert_allclose(m["rms_e_v_c_mps"], 0.03)
    assert_allclose(m["rms_e_omega_c_radps"], 0.0)


def test_saturation_slip_icr_and_wall_contact() -> None:
    s = _base(n=100)
    n = 100
    sat_l = np.zeros(n)
    sat_r = np.zeros(n)
    sat_l[:10] = 1  # samples 0-9
    sat_r[5:20] = 1  # samples 5-19 -> union 0-19 = 20 %
    s["sat_L"], s["sat_R"] = sat_l, sat_r
    # huge while spinning up (transient, ignored), -0.3 .. 0.1 afterwards
    s["slip_1"] = np.concatenate([np.full(50, 5.0), np.linspace(-0.3, 0.1, 50)])
    s["slip_2"] = np.full(n, 0.2)
    s["slip_3"] = np.full(n, np.nan)
    s["icr_x_m"] = np.linspace(-0.1, 0.2, n)
    s["icr_x_m"][50] = np.nan
    s["icr_x_m"][99] = 40.0  # nearly straight: -v_y / omega blows up, dropped by the omega cut
    s["omega_radps"] = np.where(np.arange(n) == 99, 1e-4, 0.1)
    contact = np.zeros(n)
    contact[[3, 4, 7]] = 1
    s["wall_contact"] = contact
    m = compute_metrics(s, transient_s=0.5)  # steady window = samples 50..99
    assert_allclose(m["saturation_fraction"], 0.20)
    assert_allclose(m["max_abs_slip"], 0.3)
    assert_allclose(m["icr_x_min_m"], s["icr_x_m"][51])
    assert_allclose(m["icr_x_max_m"], s["icr_x_m"][98])
    assert_allclose(m["icr_x_median_m"], np.median(s["icr_x_m"][51:99]))
    steady_abs = np.abs(np.concatenate([s["slip_1"][50:], s["slip_2"][50:]]))
    assert_allclose(m["mean_abs_slip"], np.mean(steady_abs))
    assert m["wall_contact_any"] is True
    assert_allclose(m["wall_contact_fraction"], 0.03)


def test_real_robot_series_without_truth_columns_gives_none() -> None:
    s = _base(n=200)
    s["e_x_m"] = np.zeros(200)
    s["e_y_m"] = np.zeros(200)
    s["e_yaw_rad"] = np.zeros(200)
    m = compute_metrics(s, transient_s=0.5)
    for key in ("max_abs_slip", "icr_x_min_m", "icr_x_max_m", "wall_contact_any",
                "wall_contact_fraction", "saturation_fraction", "rms_e_v_c_mps"):
        assert m[key] is None, key
    assert m["settling_time_s"] == 0.0


def test_bad_input() -> None:
    with pytest.raises(ValueError, match="t_s"):
        compute_metrics({"e_x_m": np.zeros(3)})
    with pytest.raises(ValueError, match="e_x_m"):
        compute_metrics({"t_s": np.zeros(3), "e_x_m": np.zeros(4)})
    with pytest.raises(ValueError, match="transient_s"):
        compute_metrics({"t_s": np.zeros(3)}, transient_s=-1.0)
    s = {"t_s": np.arange(10.0), "e_x_m": np.zeros(10), "e_y_m": np.zeros(10)}
    with pytest.raises(ValueError, match="period_s"):
        compute_metrics(s, period_s=0.0)
    with pytest.raises(ValueError, match="missing column 'e_y_m'"):
        compute_metrics(s, steady_state={"t_s": np.arange(10.0), "e_x_m": np.zeros(10)})
    with pytest.raises(ValueError, match="increasing"):
        compute_metrics(s, steady_state={"t_s": np.zeros(10), "e_x_m": np.zeros(10),
                                         "e_y_m": np.zeros(10)})
    with pytest.raises(ValueError, match="growth_ratio"):
        compute_metrics(s, growth_ratio=0.0)


def _short_run(n: int) -> dict[str, np.ndarray]:
    """``n`` samples 10 ms apart of every column compute_metrics reads (a run that died early)."""
    t = np.arange(n) * 0.01
    ones = np.ones(n)
    s = {"t_s": t, "e_x_m": 0.002 * ones, "e_y_m": 0.001 * ones, "e_yaw_rad": -0.01 * ones,
         "sat_L": ones, "sat_R": 0.0 * ones, "icr_x_m": 0.03 * ones, "omega_radps": 0.1 * ones,
         "wall_contact": 0.0 * ones}
    s.update({name: 0.5 * ones for name in ("e_v_r_mps", "e_omega_r_radps", "e_v_c_mps",
                                            "e_omega_c_radps", "slip_1", "slip_2", "slip_3",
                                            "slip_4")})
    return s


def test_a_series_without_samples_gives_nan_statistics_and_no_flags() -> None:
    for kwargs in ({}, {"period_s": 2.0}):
        m = compute_metrics(_short_run(0), transient_s=0.0, **kwargs)
        assert math.isnan(m["duration_s"]) and math.isnan(m["settling_time_s"])
        for key in ("rms_e_y_m", "peak_abs_e_x_m", "rms_e_v_r_mps", "saturation_fraction",
                    "max_abs_slip", "icr_x_median_m", "wall_contact_fraction"):
            assert math.isnan(m[key]), key
        for key in ("settled", "diverged", "error_growing", "unstable", "wall_contact_any"):
            assert m[key] is None, key


@pytest.mark.parametrize("n", [1, 2])
def test_one_or_two_samples_give_their_statistics(n: int) -> None:
    for kwargs in ({}, {"period_s": 2.0}):
        m = compute_metrics(_short_run(n), transient_s=0.0, **kwargs)
        assert_allclose(m["duration_s"], 0.01 * (n - 1))
        assert_allclose([m["rms_e_x_m"], m["peak_abs_e_yaw_rad"], m["saturation_fraction"]],
                        [0.002, 0.01, 1.0])
        assert m["settling_time_s"] == 0.0 and m["settled"] is True  # inside the band at once
        assert m["unstable"] is False and m["wall_contact_any"] is False
    # with the default 10 s transient, the error statistics have an empty window: NaN
    assert math.isnan(compute_metrics(_short_run(n))["rms_e_y_m"])
