"""Report: every figure and the metrics table, for one run, a comparison and a bag without truth."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
from bag_samples import REQUIRED, synthetic_series, write_bag
from numpy.testing import assert_allclose

from ductbot_bringup.bags.reader import read_bag
from ductbot_bringup.cli import analyze as verb_analyze
from ductbot_bringup.offline.metrics import compute_metrics
from ductbot_bringup.reports.figures import FIGURE_NAMES, ultrasonic_points
from ductbot_bringup.reports.render import format_value
from ductbot_bringup.reports.report import write_report

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _pngs(out: Path) -> set[str]:
    files = {p.stem for p in (out / "figures").glob("*.png")}
    for name in files:
        assert (out / "figures" / f"{name}.png").read_bytes()[:8] == PNG_MAGIC
    return files


def test_comparison_report_has_every_figure_and_a_column_per_run(tmp_path: Path) -> None:
    a = read_bag(write_bag(tmp_path / "backstepping", synthetic_series(150)))
    series_b = synthetic_series(150)
    series_b["e_y_m"] = series_b["e_y_m"] * 2.0
    b = read_bag(write_bag(tmp_path / "pd_backstepping", series_b))
    report = write_report([a, b], tmp_path / "out", "md")
    text = report.read_text()
    assert _pngs(tmp_path / "out") == set(FIGURE_NAMES)
    for name in FIGURE_NAMES:
        assert f"(figures/{name}.png)" in text
    assert "| metric | backstepping | pd_backstepping |" in text
    expected = [compute_metrics(r.series) for r in (a, b)]
    for key in expected[0]:
        row = f"| `{key}` | {format_value(expected[0][key])} | {format_value(expected[1][key])} |"
        assert row in text
    saved = json.loads((tmp_path / "out" / "metrics.json").read_text())
    rms = {name: m["rms_e_y_m"] for name, m in saved.items()}
    assert rms["pd_backstepping"] == pytest.approx(2 * rms["backstepping"])


def test_real_robot_bag_gets_no_ground_truth_figures(tmp_path: Path) -> None:
    run = read_bag(write_bag(tmp_path / "robot", synthetic_series(120), topics=REQUIRED))
    report = write_report([run], tmp_path / "out", "html")
    assert _pngs(tmp_path / "out") == set(FIGURE_NAMES) - {"brush"}
    text = report.read_text()
    assert "not drawn" in text and "<th>robot</th>" in text
    # self-contained: every figure embedded, nothing referenced by file or URL
    assert text.count('<img src="data:image/png;base64,') == len(FIGURE_NAMES) - 1
    assert 'src="figures/' not in text and "http" not in text.split("</style>")[0]


def test_analyze_verb_writes_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_bag(tmp_path / "bag", synthetic_series(120))
    args = argparse.Namespace(inputs=[bag], out=tmp_path / "out", format="md", transient_s=5.0,
                              settle_band_m=0.01, tau_max_nm=0.95, sensor_offset_m=0.115,
                              thresholds=None, layout=True)
    assert verb_analyze.run(args) == 0
    out = capsys.readouterr().out
    assert str(tmp_path / "out" / "report.md") in out
    assert f"foxglove layout: {tmp_path / 'foxglove-layout.json'}" in out  # next to the bag
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["bag"]["transient_s"] == 5.0


def test_ultrasonic_points_lie_beside_the_body() -> None:
    series = {"x_m": np.array([0.0, 1.0]), "y_m": np.array([0.0, 2.0]),
              "yaw_rad": np.array([0.0, np.pi / 2]), "range_left_m": np.array([0.1, 0.3]),
              "range_right_m": np.array([np.nan, 0.3])}
    assert_allclose(ultrasonic_points(series, 0.1, "left"), [[0.0, 0.2], [0.6, 2.0]], atol=1e-12)
    right = ultrasonic_points(series, 0.1, "right")
    assert np.all(np.isnan(right[0]))
    assert_allclose(right[1], [1.4, 2.0], atol=1e-12)


def test_format_value_and_bad_format(tmp_path: Path) -> None:
    assert [format_value(v) for v in (None, True, float("inf"), float("nan"), 0.123456)] == [
        "-", "yes", "inf", "nan", "0.1235"]
    run = read_bag(write_bag(tmp_path / "bag", synthetic_series(5)))
    with pytest.raises(ValueError, match="'pdf'"):
        write_report([run], tmp_path / "out", "pdf")
