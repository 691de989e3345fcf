"""Bag -> series: known columns back from synthetic bags, the one metrics definition, errors."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
from bag_samples import REQUIRED, synthetic_series, write_bag
from numpy.testing import assert_allclose
from rosbags.rosbag2 import StoragePlugin

from ductbot_bringup.bags.bag_files import BagError, resolve_bag
from ductbot_bringup.bags.reader import load_run, read_bag, read_messages
from ductbot_bringup.cli import analyze as verb_analyze
from ductbot_bringup.offline.metrics import compute_metrics
from ductbot_bringup.offline.series import COLUMNS, TRUTH_COLUMNS, write_csv

ATOL = 1e-6  # Range is float32


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_bag_yields_the_columns_written(tmp_path: Path, storage: StoragePlugin) -> None:
    series = synthetic_series(60)
    run = read_bag(write_bag(tmp_path / "bag", series, storage=storage))
    assert set(run.series) == set(series)
    for name, values in series.items():
        assert_allclose(run.series[name], values, atol=ATOL, err_msg=name)


def test_time_is_counted_from_the_trajectory_start_and_the_reference_rebuilt(
        tmp_path: Path) -> None:
    """A robot bag on wall-clock stamps: t_s = stamp - /reference/trajectory's header stamp,
    and the reference columns are the spec's reference sampled at that t."""
    series = synthetic_series(30)  # stamps 1.0 .. 3.9 s
    wall_ns = 1_797_000_000 * 10**9
    shifted = {**series, "t_s": series["t_s"] + wall_ns * 1e-9}
    start_ns = wall_ns + 500_000_000  # the reference started 1.5 s before the first sample
    bag = write_bag(tmp_path / "bag", shifted, topics=REQUIRED,
                    trajectory=(start_ns, "{type: line, speed_mps: 0.05}"))
    run = read_bag(bag)
    assert_allclose(run.series["t_s"], series["t_s"] - 0.5, atol=1e-6)
    assert_allclose(run.series["x_r_m"], 0.05 * (series["t_s"] - 0.5), atol=1e-9)
    assert_allclose(run.series["v_r_mps"], 0.05)


def test_single_mcap_file_reads_like_its_directory(tmp_path: Path) -> None:
    series = synthetic_series(20)
    bag = write_bag(tmp_path / "bag", series)
    run = read_bag(next(bag.glob("*.mcap")))
    assert_allclose(run.series["e_y_m"], series["e_y_m"])


def test_metrics_from_a_bag_have_the_known_answers(tmp_path: Path) -> None:
    n = 200
    series = synthetic_series(n)  # e_y = 0.02, e_phi = -0.03, sat_L every 4th, contact last 10
    metrics = compute_metrics(read_bag(write_bag(tmp_path / "bag", series)).series)
    assert metrics["rms_e_y_m"] == pytest.approx(0.02)
    assert metrics["peak_abs_e_yaw_rad"] == pytest.approx(0.03)
    assert metrics["rms_e_v_r_mps"] == pytest.approx(0.004)
    assert metrics["rms_e_omega_r_radps"] == pytest.approx(0.002)
    assert metrics["saturation_fraction"] == pytest.approx(0.25)
    assert metrics["max_abs_slip"] == pytest.approx(0.2)
    assert metrics["wall_contact_fraction"] == pytest.approx(10 / n)
    assert metrics["mean_e_y_m"] == pytest.approx(0.02)
    # e_x = 0.01 sin t swings about its mean beyond the 5 mm band: never settles
    assert metrics["settled"] is False


def test_bag_without_truth_has_no_truth_columns_and_none_metrics(tmp_path: Path) -> None:
    run = read_bag(write_bag(tmp_path / "bag", synthetic_series(150), topics=REQUIRED))
    assert not TRUTH_COLUMNS & set(run.series)
    assert not {"range_left_m", "omega_r_radps", "e_omega_r_radps"} & set(run.series)
    metrics = compute_metrics(run.series)
    assert metrics["max_abs_slip"] is None and metrics["wall_contact_any"] is None
    assert metrics["rms_e_omega_r_radps"] is None
    assert metrics["rms_e_y_m"] == pytest.approx(0.02)


def test_reference_pose_without_reference_topic_inverts_eq16(tmp_path: Path) -> None:
    series = synthetic_series(50)
    c, s = np.cos(series["yaw_rad"]), np.sin(series["yaw_rad"])
    dx, dy = series["x_r_m"] - series["x_m"], series["y_r_m"] - series["y_m"]
    series["e_x_m"], series["e_y_m"] = c * dx + s * dy, -s * dx + c * dy  # Eq. (16)
    series["e_yaw_rad"] = series["yaw_r_rad"] - series["yaw_rad"]
    series["e_v_r_mps"] = series["v_r_mps"] - series["v_x_mps"]
    run = read_bag(write_bag(tmp_path / "bag", series, topics=REQUIRED))
    for name in ("x_r_m", "y_r_m", "yaw_r_rad", "v_r_mps"):
        assert_allclose(run.series[name], series[name], atol=1e-12, err_msg=name)


def test_slower_topic_is_held_and_nan_before_its_first_message(tmp_path: Path) -> None:
    series = synthetic_series(40)
    run = read_bag(write_bag(tmp_path / "bag", series, every={"/brush/state": 4}))
    held = ((np.arange(40) + 1) // 4) * 4 - 1  # last row written at or before each row
    assert np.all(np.isnan(run.series["F_s_n"][held < 0]))
    assert_allclose(run.series["F_s_n"][held >= 0], series["F_s_n"][held[held >= 0]])


@pytest.mark.parametrize("n", [1, 2])
def test_a_run_that_died_early_reads_with_nan_for_the_topics_without_messages(
        tmp_path: Path, n: int) -> None:
    """The driver died before its first /odom reached the bag: the controller's answers are
    there, the pose columns are NaN, and the metrics are computed (no crash)."""
    silent = n + 1  # "every (n + 1)th row" of n rows: no message at all on these topics
    bag = write_bag(tmp_path / "bag", synthetic_series(n), topics=REQUIRED,
                    every={"/odom": silent, "/wheel_torques": silent})
    run = read_bag(bag)
    assert run.topics["/odom"] == 0 and run.topics["/controller/tracking_error"] == n
    assert run.series["t_s"].size == n
    assert np.all(np.isnan(run.series["x_m"])) and np.all(np.isnan(run.series["tau_L_nm"]))
    assert_allclose(run.series["e_y_m"], 0.02)
    metrics = compute_metrics(run.series, transient_s=0.0)
    assert metrics["rms_e_y_m"] == pytest.approx(0.02)
    assert math.isnan(metrics["saturation_fraction"])  # no /wheel_torques: unknown, not 0


def test_reading_a_topic_the_bag_lacks_gives_nothing_not_every_topic(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag", synthetic_series(3), topics=REQUIRED)
    assert read_messages(bag, ["/diagnostics"]) == {}


def test_ultrasonic_dropout_is_nan(tmp_path: Path) -> None:
    series = synthetic_series(20)
    series["range_right_m"] = np.where(np.arange(20) == 3, 9.0, 0.15)  # beyond max_range 4 m
    run = read_bag(write_bag(tmp_path / "bag", series))
    assert np.isnan(run.series["range_left_m"][5]) and np.isnan(run.series["range_right_m"][3])
    assert np.isfinite(run.series["range_right_m"][2])


def test_load_run_reads_offline_run_dirs_and_run_dirs_holding_a_bag(tmp_path: Path) -> None:
    series = synthetic_series(15)
    offline = tmp_path / "offline"
    offline.mkdir()
    write_csv(series, offline / "timeseries.csv")
    assert_allclose(load_run(offline).series["e_x_m"], series["e_x_m"])
    (tmp_path / "run").mkdir()
    write_bag(tmp_path / "run" / "bag", series)
    run = load_run(tmp_path / "run")
    assert run.name == "run"
    assert_allclose(run.series["tau_L_nm"], series["tau_L_nm"])


def _analyze(paths: list[Path], out: Path) -> int:
    args = argparse.Namespace(inputs=paths, out=out, format="md", transient_s=10.0,
                              settle_band_m=0.01, tau_max_nm=0.95, sensor_offset_m=0.115)
    return verb_analyze.run(args)


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    empty = tmp_path / "empty"
    empty.mkdir()
    bag = write_bag(tmp_path / "good", synthetic_series(3000))
    mcap = next(bag.glob("*.mcap"))
    killed = tmp_path / "killed"
    killed.mkdir()
    (killed / "killed_0.mcap").write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(mcap.read_bytes()[:-100])
    partial = write_bag(tmp_path / "partial", synthetic_series(5),
                        topics=["/odom", "/wheel_torques"])
    return {
        "missing path": (tmp_path / "nope", "no such file"),
        "not a bag file": (text, "not a bag"),
        "not a bag dir": (empty, "not a bag"),
        "killed dir": (killed, "ductbot recover"),
        "cut mcap": (cut, "ductbot recover"),
        "missing topics": (partial, "/controller/tracking_error"),
    }


def test_bad_inputs_raise_bag_error_naming_the_problem(tmp_path: Path) -> None:
    for case, (path, needle) in _bad_inputs(tmp_path).items():
        with pytest.raises(BagError) as info:
            load_run(path)
        assert needle in str(info.value), case


def test_analyze_exits_2_with_one_line_for_each_bad_input(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for case, (path, needle) in _bad_inputs(tmp_path).items():
        assert _analyze([path], tmp_path / "out") == 2, case
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err and "Traceback" not in err, (case, err)


def test_resolve_bag_accepts_dir_mcap_and_db3(tmp_path: Path) -> None:
    mcap_bag = write_bag(tmp_path / "m", synthetic_series(3))
    db3_bag = write_bag(tmp_path / "s", synthetic_series(3), storage=StoragePlugin.SQLITE3)
    assert resolve_bag(mcap_bag) == mcap_bag
    for file in (next(mcap_bag.glob("*.mcap")), next(db3_bag.glob("*.db3"))):
        assert resolve_bag(file) == file


@pytest.mark.parametrize("topic", ["/sim/truth", "/brush/state", "/joint_states",
                                   "/ultrasonic/left", "/ultrasonic/right"])
def test_each_column_comes_from_the_topic_series_declares(tmp_path: Path, topic: str) -> None:
    declared = {c.name for c in COLUMNS if c.topic == topic}
    assert declared
    with_topic = read_bag(write_bag(tmp_path / "with", synthetic_series(60),
                                    topics=(*REQUIRED, topic)))
    without = read_bag(write_bag(tmp_path / "without", synthetic_series(60), topics=REQUIRED))
    assert declared <= set(with_topic.series)
    assert not declared & set(without.series)
