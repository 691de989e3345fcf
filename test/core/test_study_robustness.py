"""``ductbot study robustness``: its design (training distribution + wrong models, both feedback
modes), failures kept as rows with reasons, and a report generated from the results (short runs,
a real embedded LocalCluster for the command)."""

from __future__ import annotations

import copy
import csv
import re
from pathlib import Path

import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.offline.scenario import load_scenario, scenario_from_dict
from ductbot_bringup.studies import robustness as study
from ductbot_bringup.studies import robustness_report as report
from ductbot_bringup.studies.design import RunSpec, run_id, set_key
from ductbot_bringup.studies.sweep import run_chunk
from ductbot_bringup.studies.sweep_output import metric_stats, read_results
from ductbot_bringup.studies.tune import load_tuning_config

NOMINAL = load_scenario(study.SCENARIO).build_platform_params()


def _by_part(runs: tuple[RunSpec, ...], part: str) -> list[RunSpec]:
    return [s for s in runs if study.part_of(s.params) == part]


def test_design_covers_the_training_distribution_and_the_wrong_models() -> None:
    runs = 40
    d = study.build_robustness_design(runs, seed=3, duration_s=20.0)
    assert len(d.runs) == runs * len(study.PARTS) * len(study.FEEDBACKS)
    assert len({s.run_id for s in d.runs}) == len(d.runs)
    trained = set(load_tuning_config()["training"]["random"])
    assert trained | set(study.WRONG_MODEL) <= set(d.keys)
    for part in study.PARTS:
        specs = _by_part(d.runs, part)
        assert {s.params["feedback"] for s in specs} == set(study.FEEDBACKS)
        assert all(s.data["duration_s"] == 20.0 for s in specs)
    training, wrong = _by_part(d.runs, "training"), _by_part(d.runs, "wrong_model")
    for spec in training:  # the controller's model follows the plant, nominal mass and ICR_x
        scenario = scenario_from_dict(spec.data)
        assert scenario.build_controller_params() == scenario.build_platform_params()
        assert spec.params["plant.overrides.m_kg"] == NOMINAL.m_kg
        assert spec.params["controller.icr_x_m"] == 0.0
    mass = [s.params["plant.overrides.m_kg"] for s in wrong]
    c_rr = [s.params["plant.overrides.c_rr"] for s in wrong]
    mu_y = [s.params["plant.overrides.mu_y"] for s in wrong]
    icr = [s.params["controller.icr_x_m"] for s in wrong]
    # the errors lie on both sides of the nominal model, inside the declared ranges
    assert 0.7 * NOMINAL.m_kg <= min(mass) < NOMINAL.m_kg < max(mass) <= 1.5 * NOMINAL.m_kg
    assert 0.5 * NOMINAL.c_rr <= min(c_rr) < NOMINAL.c_rr < max(c_rr) <= 2.0 * NOMINAL.c_rr
    assert min(mu_y) < NOMINAL.mu_y < max(mu_y)
    assert -0.05 <= min(icr) < 0.0 < max(icr) <= 0.05
    for spec in wrong:  # the plant has the drawn values, the controller keeps the nominal set
        scenario = scenario_from_dict(spec.data)
        plant, model = scenario.build_platform_params(), scenario.build_controller_params()
        assert model == NOMINAL and scenario.controller.nominal_model
        assert plant.m_kg == spec.params["plant.overrides.m_kg"] != model.m_kg
        assert plant.mu_y == spec.params["plant.overrides.mu_y"] != model.mu_y
        assert scenario.controller.icr_x_m == spec.params["controller.icr_x_m"]
    # common random numbers: draw i has the same force, period and seed in both parts
    first = {(s.draw, s.params["feedback"]): s.params for s in training}
    for spec in wrong:
        other = first[(spec.draw, spec.params["feedback"])]
        for shared in ("brush.F_p_n", "brush.arm_period_s", "seed", "initial_pose.y_m"):
            assert spec.params[shared] == other[shared]


def test_design_without_truth_is_the_product_feedback_only() -> None:
    d = study.build_robustness_design(3, duration_s=20.0, truth=False)
    assert {s.params["feedback"] for s in d.runs} == {"localizer"}
    assert load_scenario(study.SCENARIO).feedback == "localizer"  # the product as shipped


def _with(spec: RunSpec, key: str, value: object) -> RunSpec:
    data = copy.deepcopy(dict(spec.data))
    set_key(data, key, value)
    return RunSpec(run_id(data), spec.name, spec.scenario, spec.draw, spec.params, data)


def test_failures_are_rows_with_reasons_and_outcomes() -> None:
    d = study.build_robustness_design(1, duration_s=11.0, truth=False)
    ok_spec = _by_part(d.runs, "training")[0]
    wall = _with(_by_part(d.runs, "wrong_model")[0], "duct.width_m", 0.2)
    bad = _with(ok_spec, "brush.F_p_n", -5.0)
    rows = {r["run_id"]: r for r in run_chunk([ok_spec, wall, bad], study.TRANSIENT_S)}
    assert len(rows) == 3  # every run is a row, the failed ones too
    assert rows[wall.run_id]["reason"] == "wall_contact"
    assert study.outcome(rows[wall.run_id]) == "wall_contact"
    assert rows[bad.run_id]["status"] == "failed"
    assert study.outcome(rows[bad.run_id]) == "invalid"
    good = rows[ok_spec.run_id]
    assert good["status"] == "ok"
    expected = "ok" if good["rms_e_y_m"] <= study.GOAL_RMS_E_Y_M else "above_goal"
    assert study.outcome(good) == expected
    assert study.outcome({**good, "rms_e_y_m": 2 * study.GOAL_RMS_E_Y_M}) == "above_goal"
    assert study.outcome({**good, "rms_e_y_m": 0.5 * study.GOAL_RMS_E_Y_M}) == "ok"
    assert study.outcome({**good, "status": "failed", "reason": "diverged"}) == "diverged"
    assert study.outcome({**good, "status": "failed", "reason": "error: X: y"}) == "error"


def _table_counts(text: str, row: str) -> dict[tuple[str, str], list[int]]:
    """The integer cells of the report's rows matching ``row`` (two key groups, then the
    integer groups), by (first key, second key)."""
    out = {}
    for line in text.splitlines():
        m = re.match(row, line)
        if m:
            out[(m[1], m[2])] = [int(v) for v in m.groups()[2:]]
    return out


def _outcome_counts(text: str) -> dict[tuple[str, str], list[int]]:
    return _table_counts(text, r"\| (training|wrong_model) \| (localizer|truth)"
                               + r" \| (\d+)" * 7 + r" \|")


def test_report_is_generated_from_the_rows() -> None:
    d = study.build_robustness_design(2, duration_s=11.0, truth=False)
    rows = [{"run_id": s.run_id, **s.params, "status": "ok", "reason": "",
             "rms_e_y_m": 0.001 * (i + 1), "wall_contact_fraction": 0.0}
            for i, s in enumerate(d.runs)]
    rows[-1].update(status="failed", reason="wall_contact", wall_contact_fraction=0.25)
    meta = study.Meta(2, 0, 11.0, 1.0, 1.0, 3.0, (1.0, 1.0, 1.0), (2.0, 2.0, 2.0), 2, 0, "x")
    text = report.render(rows, meta, [])
    counts = _outcome_counts(text)
    assert counts[("training", "localizer")] == [2, 2, 0, 0, 0, 0, 0]
    assert counts[("wrong_model", "localizer")] == [2, 1, 0, 1, 0, 0, 0]
    # rms e_y of wrong_model: 3 and 4 mm -> median 3.5 mm, worst 4 mm
    assert "| rms e_y [mm] | localizer | 2 | 3.5 | 3.1 | 3.9 | 4 |" in text
    rows[0]["rms_e_y_m"] = 0.02  # above the 6 mm goal: the report follows the rows
    assert _outcome_counts(report.render(rows, meta, []))[("training", "localizer")] == [
        2, 1, 1, 0, 0, 0, 0]


def _class_counts(text: str) -> dict[tuple[str, str], list[int]]:
    return _table_counts(text, r"\| (training|wrong_model) \| localizer \| ([a-z, ]+)"
                               + r" \| (\d+)" * 5 + r" \|")


def test_the_report_splits_the_draws_by_what_the_platform_can_hold() -> None:
    """A slip draw whose push exceeds the lateral friction capacity, a rigid one and one
    within capacity land in their own rows of the capacity table, with their outcomes."""
    d = study.build_robustness_design(3, duration_s=11.0, truth=False)
    training = _by_part(d.runs, "training")
    rows = [{"run_id": s.run_id, **s.params, "status": "ok", "reason": "",
             "rms_e_y_m": 0.001, "saturation_fraction": 0.5} for s in training]
    rows[0].update({"plant.fidelity": "slip", "plant.overrides.mu_y": 0.2, "brush.F_p_n": 40.0,
                    "status": "failed", "reason": "wall_contact"})
    rows[1].update({"plant.fidelity": "rigid", "status": "failed", "reason": "diverged"})
    rows[2].update({"plant.fidelity": "slip", "plant.overrides.mu_y": 0.4, "brush.F_p_n": 20.0})
    assert [study.capacity_class(r) for r in rows] == ["beyond_capacity", "rigid",
                                                       "within_capacity"]
    assert study.push_ratio(rows[0]) > 1.0 > study.push_ratio(rows[2])
    # a heavier platform has more friction to resist the same push
    assert study.push_ratio({**rows[0], "plant.overrides.m_kg": 12.0}) < study.push_ratio(rows[0])
    meta = study.Meta(3, 0, 11.0, 1.0, 1.0, 3.0, (1.0, 1.0, 1.0), (2.0, 2.0, 2.0), 2, 0, "x")
    counts = _class_counts(report.render(rows, meta, []))  # runs, ok, above, wall, diverged
    assert counts[("training", "slip, beyond capacity")] == [1, 0, 0, 1, 0]
    assert counts[("training", "rigid")] == [1, 0, 0, 0, 1]
    assert counts[("training", "slip, within capacity")] == [1, 1, 0, 0, 0]


def test_study_robustness_runs_on_the_sweep_engine_and_writes_the_doc(tmp_path: Path) -> None:
    sweep_out, docs = tmp_path / "sweep", tmp_path / "docs"
    assert cli.main(["study", "robustness", "--runs", "2", "--duration", "11", "--workers", "2",
                     "--out", str(docs), "--sweep-out", str(sweep_out)]) == 0
    rows = read_results(sweep_out)
    assert len(rows) == 2 * len(study.PARTS) * len(study.FEEDBACKS)
    with (sweep_out / "results.csv").open() as f:
        assert len(list(csv.DictReader(f))) == len(rows)
    text = (docs / "robustness.md").read_text()
    assert f"**{len(rows)} runs** of 11 s" in text and "load average" in text
    counts = _outcome_counts(text)
    for (part, feedback), members in report.groups(rows).items():
        kinds = [study.outcome(r) for r in members]
        assert counts[(part, feedback)] == [len(kinds), *(kinds.count(o)
                                                          for o in report.OUTCOMES)]
        s = metric_stats(members, "peak_abs_e_y_m")
        assert f"| peak abs e_y [mm] | {feedback} | {s['n']} | " in text
    assert {p.name for p in (docs / "figures").iterdir()} == {
        "robustness_failure_map_localizer.png", "robustness_failure_map_truth.png",
        "robustness_rms_e_y.png"}


def test_the_default_sweep_directory_changes_with_the_code(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A rerun after a change of the compiled core reads back no rows of the old code (they
    would be reported as this version's results)."""
    from ductbot_control.core import jit

    ids = "".join(s.run_id for s in study.build_robustness_design(4, 0, 20.0, False).runs)
    before = study.default_sweep_out(ids)
    assert study.default_sweep_out(ids) == before  # the same command resumes
    monkeypatch.setattr(jit, "cache_dir", lambda: Path("/cache/src-0123456789abcdef"))
    assert study.default_sweep_out(ids) != before


@pytest.mark.parametrize(("argv", "message"), [
    (["--runs", "0"], "--runs must be >= 1"),
    (["--duration", "5"], "--duration must be > 10"),
    (["--batch-size", "0"], "--batch-size must be >= 1"),
    (["--workers", "0"], "--workers must be >= 1"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    code = cli.main(["study", "robustness", "--out", str(tmp_path / "docs"),
                     "--sweep-out", str(tmp_path / "sweep"), *argv])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "docs").exists() and not (tmp_path / "sweep").exists()
