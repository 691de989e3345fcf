"""Report summary: engineering units, thresholds (file, override, bad input), verdict, the
differences against the first run, the run identity read from a run directory, t = 0."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from bag_samples import synthetic_series, write_bag

from ductbot_bringup.bags.reader import BagRun, load_run, read_bag
from ductbot_bringup.cli import analyze as verb_analyze
from ductbot_bringup.cli import simulate
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.reports.identity import NOT_RECORDED, identify
from ductbot_bringup.reports.report import time_note, write_report
from ductbot_bringup.reports.summary import (
    FAIL,
    HEADLINES,
    PASS,
    difference,
    judge,
    load_thresholds,
    read_thresholds,
    value_text,
    verdict,
)

BY_KEY = {h.key: h for h in HEADLINES}


def test_values_in_engineering_units() -> None:
    assert value_text(BY_KEY["rms_e_y_m"], 0.01915) == "19.1 mm"
    assert value_text(BY_KEY["rms_e_v_r_mps"], 0.0013) == "1.3 mm/s"
    assert value_text(BY_KEY["saturation_fraction"], 0.0015) == "0.1 %"
    assert value_text(BY_KEY["rms_e_yaw_rad"], math.pi / 180) == "1.00 deg"
    assert value_text(BY_KEY["settling_time_s"], float("inf")) == "never"
    assert value_text(BY_KEY["rms_e_y_m"], float("nan")) == "no samples"
    assert value_text(BY_KEY["max_abs_slip"], None) == "not recorded"
    assert value_text(BY_KEY["unstable"], False) == "no"


def test_judge_against_limits_and_verdict() -> None:
    limits = {"rms_e_y_mm": 20.0, "settling_time_s": 5.0, "unstable": False}
    metrics = {"rms_e_y_m": 0.0199, "settling_time_s": float("inf"), "unstable": False,
               "max_abs_slip": 0.4}
    cells = dict(zip([h.key for h in HEADLINES], judge(metrics, limits), strict=True))
    assert cells["rms_e_y_m"].status == PASS
    assert cells["settling_time_s"].status == FAIL  # never settled fails a limit
    assert cells["unstable"].status == PASS
    assert cells["max_abs_slip"].status == ""  # no limit: shown, not judged
    assert cells["rms_e_x_m"].text == "not recorded" and cells["rms_e_x_m"].status == ""
    assert verdict(list(cells.values())) == "FAIL"
    ok = judge({**metrics, "settling_time_s": 3.0}, limits)
    assert verdict(ok) == "PASS"
    assert verdict(judge({}, limits)) == "NOT JUDGED"


def test_difference_absolute_and_relative() -> None:
    h = BY_KEY["rms_e_y_m"]
    assert difference(h, 0.0216, 0.0165) == ("+5.1 mm", "+31 %")
    assert difference(h, 0.0165, 0.0165) == ("+0.0 mm", "+0 %")
    assert difference(BY_KEY["wall_contact_fraction"], 0.1, 0.0) == ("+10.0 %", "-")
    assert difference(h, None, 0.01) == ("-", "-")
    assert difference(BY_KEY["unstable"], True, False) == ("differs", "-")


def test_thresholds_defaults_override_and_bad_files(tmp_path: Path) -> None:
    defaults = load_thresholds()
    assert set(defaults) == {h.limit_key for h in HEADLINES}
    assert defaults["rms_e_y_mm"] == 30.0 and defaults["unstable"] is False
    override = tmp_path / "limits.yaml"
    override.write_text("rms_e_y_mm: 12\nmax_abs_slip_pct: 50\n")
    merged = load_thresholds(override)
    assert merged["rms_e_y_mm"] == 12.0 and merged["max_abs_slip_pct"] == 50.0
    assert merged["peak_abs_e_y_mm"] == defaults["peak_abs_e_y_mm"]
    for text, match in (("rms_e_y_m: 0.01\n", "unknown threshold 'rms_e_y_m'"),
                        ("rms_e_y_mm: twelve\n", "finite number or null"),
                        ("unstable: 0\n", "true, false or null"),
                        ("[1, 2]\n", "must be a mapping, got list"),
                        ("rms_e_y_mm: [\n", "limits.yaml: not YAML")):
        override.write_text(text)
        with pytest.raises(ValueError, match=match):
            read_thresholds(override)
    with pytest.raises(ValueError, match="^thresholds file .*missing.yaml: cannot read"):
        read_thresholds(tmp_path / "missing.yaml")


def test_analyze_bad_thresholds_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = write_bag(tmp_path / "bag", synthetic_series(40))
    bad = tmp_path / "limits.yaml"
    bad.write_text("rms_e_y_mm: -inf\n")
    args = argparse.Namespace(inputs=[bag], out=tmp_path / "out", format="html",
                              transient_s=1.0, settle_band_m=0.01, tau_max_nm=0.95,
                              sensor_offset_m=0.115, thresholds=bad, layout=False)
    assert verb_analyze.run(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "finite number" in err[0]
    assert not (tmp_path / "foxglove-layout.json").exists()


def _simulated(tmp_path: Path, scenario: str, *overrides: str) -> Path:
    args = argparse.Namespace(scenarios=[scenario], overrides=["duration_s=2", *overrides],
                              grid=[], out=tmp_path / "sim", transient_s=1.0,
                              settle_band_m=0.005)
    assert simulate.run(args) == 0
    return tmp_path / "sim" / scenario


def test_identity_of_an_offline_run(tmp_path: Path) -> None:
    source = _simulated(tmp_path, "default", "seed=7", "brush.F_p_n=35",
                        "controller.gains.k4=12")
    ident = identify(source, load_run(source))
    assert ident.scenario.startswith("default: ")
    assert ident.controller == "pd_backstepping, ICR_x fixed 0 m"
    kp = load_scenario("default").build_controller_gains()["pd_backstepping"]["kp"]
    shipped_kp = "kp=[" + ", ".join(f"{v:.3g}" for v in kp) + "]"
    # merged with the yaml; floats shown to 3 significant digits (reports/identity.py)
    assert "k4=12" in ident.gains and shipped_kp in ident.gains
    assert ident.brush == "F_p = 35 N, arm period 2 s"
    assert ident.seed == "7" and ident.plant == "slip (parameter set default)"
    assert ident.duration.startswith("2.0 s (")
    # the scenario records its feedback key (docs/sensing.md): the localizer in `default`
    assert ident.feedback == "localizer" and ident.source == str(source)
    data = yaml.safe_load((source / "scenario.yaml").read_text())
    data["feedback"] = {"mode": "estimated"}  # another branch adds this key
    (source / "scenario.yaml").write_text(yaml.safe_dump(data))
    assert identify(source, load_run(source)).feedback == "mode=estimated"


def test_hostile_scenario_file_gives_a_report_not_a_traceback(tmp_path: Path) -> None:
    source = _simulated(tmp_path, "default")
    (source / "scenario.yaml").write_text(
        "name: x\ncontroller: backstepping\nbrush: {F_p_n: lots, arm_period_s: .inf}\n"
        "plant: [1, 2]\nduration_s: soon\nreference: 3\n")
    ident = identify(source, load_run(source))
    assert ident.scenario == "x" and ident.brush == "F_p = lots N, arm period inf s"
    assert ident.controller.startswith("not recorded") and ident.reference == "3"
    assert ident.duration == "2.0 s recorded"
    report = write_report([load_run(source)], tmp_path / "out", "html", sources=[source],
                          transient_s=1.0)
    assert "F_p = lots N" in report.read_text()


def test_identity_without_scenario_says_not_recorded(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag", synthetic_series(30))
    ident = identify(bag, read_bag(bag))
    assert ident.scenario == NOT_RECORDED and ident.gains == NOT_RECORDED
    assert ident.source == str(bag) and ident.duration == "2.9 s recorded"


def test_offline_report_gets_the_scenario_duct_and_time_note(tmp_path: Path) -> None:
    source = _simulated(tmp_path, "default")
    text = write_report([load_run(source)], tmp_path / "out", "md", sources=[source],
                        transient_s=1.0).read_text()
    assert "| scenario | default: " in text and "| brush | F_p = 30 N, arm period 2 s |" in text
    assert "t = 0 is simulation start" in text
    assert "**default: PASS**" in text or "**default: FAIL**" in text


def test_time_note_names_each_kind_of_time_axis() -> None:
    t = {"t_s": np.arange(3.0)}
    offline = BagRun("sim", t)
    with_ref = BagRun("a", t, topics={"/reference/trajectory": 1, "/odom": 3})
    stamps = BagRun("b", t, topics={"/odom": 3})
    assert "simulation start" in time_note([offline], 10.0)
    assert "reference trajectory's start" in time_note([with_ref], 10.0)
    note = time_note([with_ref, stamps], 5.0)
    assert "first /controller/tracking_error sample" in note and "first 5 s" in note
