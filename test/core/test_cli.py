"""The ductbot CLI: simulate writes its files, bad input exits 2 without a traceback."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.offline.series import read_csv
from ductbot_bringup.studies import reproduction as study


def test_simulate_writes_series_metrics_and_resolved_scenario(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = cli.main(["simulate", "straight_no_brush", "--set", "duration_s=0.5",
                     "--transient-s", "0.1", "--out", str(tmp_path)])
    assert code == 0
    run_dir = tmp_path / "straight_no_brush"
    series = read_csv(run_dir / "timeseries.csv")
    assert len(series["t_s"]) == 50
    assert "e_y_m" in series and "tau_L_nm" in series
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["rms_e_y_m"] == pytest.approx(
        float(np.sqrt(np.mean(series["e_y_m"][series["t_s"] >= 0.1] ** 2))))
    resolved = load_scenario(run_dir / "scenario.yaml")
    assert resolved == load_scenario("straight_no_brush", ["duration_s=0.5"])
    out = capsys.readouterr().out
    assert "straight_no_brush" in out and "peak|e_y| mm" in out
    assert "note:" not in out  # 0.5 s run, 0.1 s transient


def test_summary_says_why_a_run_shorter_than_the_transient_has_nan(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = cli.main(["simulate", "straight_no_brush", "--set", "duration_s=0.5",
                     "--transient-s", "1", "--out", str(tmp_path)])
    assert code == 0
    out = capsys.readouterr().out
    assert "nan" in out
    assert "note: error statistics cover t > transient_s = 1 s" in out
    assert "(straight_no_brush)" in out


def test_simulate_grid_runs_the_product(tmp_path: Path) -> None:
    code = cli.main(["simulate", "default", "--set", "duration_s=0.3", "--transient-s", "0",
                     "--grid", "seed=1,2", "--grid", "brush.F_p_n=20,40", "--out", str(tmp_path)])
    assert code == 0
    dirs = sorted(p.name for p in tmp_path.iterdir())
    assert len(dirs) == 4
    for d in dirs:
        assert (tmp_path / d / "metrics.json").is_file()
    assert load_scenario(tmp_path / "default-seed=2-brush.F_p_n=40" / "scenario.yaml").seed == 2


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "no_such_scenario"],
        ["simulate", "default", "--set", "brush.F_p=40"],
        ["simulate", "default", "--set", "duration_s=-1"],
        ["simulate", "default", "--grid", "brush.F_p_n"],
        ["simulate"],
        [],
        ["bench", "offline", "--batch-size", "0"],
        ["bench", "graph", "--hogs", "-1"],
        ["study", "reproduction", "--duration", "0"],
    ],
)
def test_bad_input_exits_2_with_a_message_and_no_traceback(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "error" in err
    assert "Traceback" not in err


def test_help_exits_0(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    assert "simulate" in capsys.readouterr().out


def test_bench_offline_json(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["bench", "offline", "--json", "--duration-s", "0.2", "--batch-size", "3"])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    assert result["single_rtf"] > 0.0
    assert result["batch_scenario_s_per_s"] > 0.0
    assert result["batch_size"] == 3


def test_study_overshoot_is_the_peak_after_the_first_zero_crossing() -> None:
    e_y = np.array([-0.05, -0.03, -0.01, 0.004, 0.012, 0.006, -0.002, 0.001])
    assert study.overshoot({"e_y_m": e_y}) == pytest.approx(0.012)
    assert np.isnan(study.overshoot({"e_y_m": np.array([-0.05, -0.02, -0.01])}))


def test_study_reproduction_writes_report_and_figures(tmp_path: Path) -> None:
    assert cli.main(["study", "reproduction", "--duration", "0.3", "--out", str(tmp_path)]) == 0
    report = (tmp_path / "reproduction.md").read_text()
    assert "## Claims — slip plant" in report and "## Claims — rigid plant" in report
    assert report.count("| Fig.") >= 2 * 10  # about ten claims per plant fidelity
    pngs = sorted(p.name for p in (tmp_path / "figures").glob("*.png"))
    assert len(pngs) == 12
    for png in pngs:
        assert f"figures/{png}" in report
