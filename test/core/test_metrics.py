"""Metrics on synthetic series whose answers are constructed here."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_bringup.offline.metrics import compute_metrics, settling_time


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


def test_settling_time_is_when_the_norm_enters_the_band_for_good() -> None:
    s = _base()
    t = s["t_s"]
    # leaves the 0.01 m band until t = 3 s, comes back at 3 s, pops out again at 5 s for
    # one sample, inside for good from t = 5.01 s
    rho = np.where(t < 3.0, 0.05, 0.001)
    rho[np.argmin(np.abs(t - 5.0))] = 0.02
    s["e_x_m"] = rho * 0.6
    s["e_y_m"] = rho * 0.8  # hypot = rho
    m = compute_metrics(s, transient_s=0.0, settle_band_m=0.01)
    assert_allclose(m["settling_time_s"], 5.01, atol=1e-9)
    assert m["settled"] is True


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
