"""Offline runner (one control period per row, batch == single runs, grouping, seeds) and
the series I/O."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from ductbot_bringup.offline.runner import batch_key, run_batch, run_scenario
from ductbot_bringup.offline.scenario import Scenario, load_scenario
from ductbot_bringup.offline.series import (
    COLUMN_NAMES,
    read_csv,
    read_npz,
    validate,
    write_csv,
    write_npz,
)
from ductbot_control.ros.topics import RANGER_LAYOUT_NAMES

SHORT = ["duration_s=1.0"]


def _variant(base: Scenario, i: int) -> Scenario:
    return base.with_overrides([f"name=v{i}", f"seed={10 + i}", f"initial_pose.y_m={0.02 * i}",
                                f"initial_pose.yaw_rad={0.05 * i}"])


SENSED_ONLY = {"x_est_m", "y_est_m", "yaw_est_rad", "y_d_m", "y_d_est_m", "std_y_d_m",
               "localizer_status", "lateral_est_error_m", "yaw_est_error_rad",
               *(f"range_{name}_m" for name in RANGER_LAYOUT_NAMES
                 if name not in ("left", "right"))}  # the truth mode has the left/right pair


def test_series_has_every_column_one_row_per_control_period() -> None:
    s = load_scenario("default", [*SHORT, "feedback=truth"])
    series = run_scenario(s).series
    assert set(series) == set(COLUMN_NAMES) - SENSED_ONLY
    sensed = run_scenario(s.with_overrides(["feedback=localizer"])).series
    left_right = {"range_left_m", "range_right_m"}  # the truth mode's left/right pair
    assert set(sensed) == set(COLUMN_NAMES) - left_right
    assert validate(series) == s.n_steps == 100
    assert_allclose(series["t_s"], np.arange(100) * 0.01)
    assert_allclose(series["x_m"][0], -0.02)
    assert_allclose(series["y_m"][0], 0.05)


def test_recorded_errors_torques_and_flags_are_consistent() -> None:
    s = load_scenario("rigid_default", SHORT)
    r = run_scenario(s).series
    dx, dy = r["x_r_m"] - r["x_m"], r["y_r_m"] - r["y_m"]
    c, sn = np.cos(r["yaw_rad"]), np.sin(r["yaw_rad"])
    assert_allclose(r["e_x_m"], c * dx + sn * dy, atol=1e-12)
    assert_allclose(r["e_y_m"], -sn * dx + c * dy, atol=1e-12)
    assert_allclose(r["e_v_r_mps"], r["v_r_mps"] - r["v_x_mps"], atol=1e-12)
    tau_max = s.build_platform_params().tau_max_nm
    for side in ("L", "R"):
        req, applied = r[f"tau_req_{side}_nm"], r[f"tau_{side}_nm"]
        assert_allclose(applied, np.clip(req, -tau_max, tau_max))
        assert_array_equal(r[f"sat_{side}"] > 0.5, np.abs(req) >= tau_max)
    assert_allclose(r["icr_x_used_m"], s.controller.icr_x_m)


def test_batch_equals_single_runs() -> None:
    base = load_scenario("default", SHORT)
    scenarios = [_variant(base, i) for i in range(3)]
    assert len({batch_key(s) for s in scenarios}) == 1
    batch = run_batch(scenarios)
    assert [r.batch_size for r in batch] == [3, 3, 3]
    for s, rb in zip(scenarios, batch, strict=True):
        single = run_scenario(s).series
        assert rb.scenario == s
        for name in single:  # the same kernels on the same rows: bit-identical
            assert_array_equal(rb.series[name], single[name], err_msg=name)


def test_scenarios_group_by_duration_and_rate_and_keep_input_order() -> None:
    a = load_scenario("default", [*SHORT, "name=a"])
    b = load_scenario("default", [*SHORT, "name=b", "brush.F_p_n=20", "plant.fidelity=rigid",
                                  "controller.type=backstepping"])
    c = load_scenario("default", ["duration_s=0.5", "name=c", "seed=5"])
    results = run_batch([a, b, c])
    assert [r.scenario.name for r in results] == ["a", "b", "c"]
    assert [r.batch_size for r in results] == [2, 2, 1]
    for r in results:  # every parameter may differ inside a batch: each equals its single run
        single = run_scenario(r.scenario).series
        for name in single:
            assert_array_equal(r.series[name], single[name], err_msg=name)


def test_without_ranges_only_the_range_columns_are_left_out() -> None:
    s = load_scenario("duct_bend", [*SHORT, "feedback=truth"])  # ranges after the loop
    full = run_batch([s])[0].series
    lean = run_batch([s], with_ranges=False)[0].series
    assert set(full) - set(lean) == {"range_left_m", "range_right_m"}
    for name in lean:  # the ranges never feed back: every other column is the same
        assert_array_equal(lean[name], full[name], err_msg=name)
    sensed = load_scenario("duct_bend", [*SHORT, "feedback=localizer"])
    readings = {k for k in run_batch([sensed])[0].series if k.startswith("range_")}
    assert readings and readings <= set(run_batch([sensed], with_ranges=False)[0].series)


def test_seed_reproducibility() -> None:
    s = load_scenario("default", SHORT)
    first, again = run_scenario(s).series, run_scenario(s).series
    other = run_scenario(s.with_overrides(["seed=2"])).series
    assert_array_equal(first["F_s_n"], again["F_s_n"])
    assert not np.allclose(first["F_s_n"], other["F_s_n"])


def test_no_duct_leaves_the_duct_columns_out_and_progress_reaches_the_end() -> None:
    s = load_scenario("straight_no_brush", [*SHORT, "duct.enabled=false"])
    calls: list[tuple[int, int]] = []
    series = run_scenario(s, progress=lambda done, total: calls.append((done, total))).series
    assert not {"range_left_m", "range_right_m", "wall_contact"} & set(series)
    assert calls[-1] == (s.n_steps, s.n_steps)
    assert len(calls) >= 2 and [c[0] for c in calls] == sorted({c[0] for c in calls})


@pytest.mark.parametrize("name", ["straight_no_brush", "rigid_default"])
def test_rigid_brush_free_line_tracking_converges(name: str) -> None:
    # the nominal case the controller was designed for: error shrinks from the Table 1 offset
    s = load_scenario(name, ["duration_s=8.0", "plant.fidelity=rigid", "brush.enabled=false"])
    r = run_scenario(s).series
    rho = np.hypot(r["e_x_m"], r["e_y_m"])
    assert rho[-1] < 0.25 * rho[0]


def test_series_csv_and_npz_round_trip(tmp_path: Path) -> None:
    series = run_scenario(load_scenario("default", ["duration_s=0.2"])).series
    series["range_front_left_m"][3] = np.inf  # no echo (NaN elsewhere: did not fire)
    series["icr_x_m"][0] = np.nan  # undefined while not turning
    header = write_csv(series, tmp_path / "timeseries.csv").read_text().splitlines()[0]
    assert header.split(",")[0] == "t_s" and "e_y_m" in header.split(",")
    npz = write_npz(series, tmp_path / "timeseries.npz")
    for back in (read_csv(tmp_path / "timeseries.csv"), read_npz(npz)):
        assert set(back) == set(series)
        for name, values in series.items():
            assert_array_equal(back[name], values, err_msg=name)


def test_series_validation_names_the_column() -> None:
    with pytest.raises(ValueError, match="'bogus'"):
        validate({"t_s": np.zeros(2), "bogus": np.zeros(2)})
    with pytest.raises(ValueError, match="'e_x_m'"):
        validate({"t_s": np.zeros(2), "e_x_m": np.zeros(3)})
