"""Tuning without a cluster: the search space from tuning.yaml, gains <-> Optuna parameters, the
cost of a run, the training / held-out split (the study on a LocalCluster: test_sweep_cluster)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ductbot_bringup.offline.scenario import scenario_from_dict
from ductbot_bringup.studies import tune
from ductbot_bringup.studies.sweep import ISE

OBJECTIVE = {"transient_s": 1.0, "saturation_weight_m2s": 0.5, "wall_contact_m2s": 2.0,
             "failure_m2s": 10.0}


def test_shipped_ranges_cover_every_controller_and_contain_the_starting_gains() -> None:
    config = tune.load_tuning_config()
    for controller in ("backstepping", "pd_backstepping"):
        space = tune.search_space(config, controller)
        start = tune.merged_start_gains("default", [], controller)
        params = tune.starting_params(space, start)
        for g in space:
            raw = start[g.name] if g.index is None else start[g.name][g.index]
            assert g.low <= raw <= g.high, g.label  # no clipping of the shipped gains
            assert params[g.label] == raw
        assert tune.gains_from_params(space, params) == {
            k: start[k] for k in {g.name for g in space}}
    labels = [g.label for g in tune.search_space(config, "pd_backstepping")]
    assert labels == ["kp[0]", "kp[1]", "kp[2]", "kd[0]", "kd[1]", "kd[2]", "k4"]


def test_gains_from_a_trial_make_a_valid_scenario_with_new_run_ids() -> None:
    config = tune.load_tuning_config()
    sets = tune.training_sets(["default"], ["duration_s=0.5"], config, seed=3, runs=2,
                              validation_runs=3)
    assert len(sets.train) == 2 and len(sets.held_out) == 3
    assert {s.draw for s in sets.held_out} == {2, 3, 4}
    space = tune.search_space(config, "pd_backstepping")
    params = {g.label: (g.low + g.high) / 2 for g in space}
    gains = tune.gains_from_params(space, params)
    runs = tune.with_gains(sets.train, "pd_backstepping", gains)
    scenario = scenario_from_dict(runs[0].data)
    assert scenario.controller.type == "pd_backstepping"
    assert scenario.build_controller_gains()["pd_backstepping"]["kp"] == gains["kp"]
    assert {r.run_id for r in runs}.isdisjoint({s.run_id for s in sets.train})
    other = tune.with_gains(sets.train, "backstepping", {"k1": 1.0})
    assert scenario_from_dict(other[0].data).controller.gains == {"k1": 1.0}


def test_run_cost_is_ise_plus_penalties_and_failures_cost_the_failure_price() -> None:
    ok = {"status": "ok", "reason": "", ISE: 0.25, "saturation_fraction": 0.2,
          "wall_contact_any": False}
    assert tune.run_cost(ok, OBJECTIVE) == pytest.approx(0.25 + 0.5 * 0.2)
    wall = {**ok, "status": "failed", "reason": "wall_contact", "wall_contact_any": True}
    assert tune.run_cost(wall, OBJECTIVE) == pytest.approx(0.35 + 2.0)
    for reason in ("diverged", "error: boom", "invalid: x"):
        assert tune.run_cost({**ok, "status": "failed", "reason": reason}, OBJECTIVE) == 10.0
    assert tune.run_cost({**ok, ISE: float("nan")}, OBJECTIVE) == 10.0
    assert tune.trial_cost([ok, {**ok, "status": "failed", "reason": "diverged"}],
                           OBJECTIVE) == pytest.approx((0.35 + 10.0) / 2)


@pytest.mark.parametrize("gains, message", [
    ({"backstepping": {"k1": {"low": 2.0, "high": 1.0}}}, "need finite low < high"),
    ({"backstepping": {"k1": {"low": 0.0, "high": 1.0, "log": True}}}, "log range needs low"),
    ({"backstepping": {"k1": 3.0}}, "expected {low, high, log}"),
    ({"pd_backstepping": {"k4": {"low": 1.0, "high": 2.0}}}, "no gain ranges for controller"),
])
def test_bad_ranges_are_rejected(tmp_path: Path, gains: dict, message: str) -> None:
    data = tune.load_tuning_config()
    data["gains"] = gains
    path = tmp_path / "tuning.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=message):
        tune.search_space(tune.load_tuning_config(path), "backstepping")


def test_tuning_file_without_objective_terms_is_rejected(tmp_path: Path) -> None:
    data = tune.load_tuning_config()
    del data["objective"]["failure_m2s"]
    path = tmp_path / "tuning.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="objective lacks"):
        tune.load_tuning_config(path)


def test_report_table_has_one_row_per_metric_and_both_gain_sets() -> None:
    rows = [{"status": "ok", "reason": "", ISE: 0.1 * i, "saturation_fraction": 0.0,
             "wall_contact_any": False, "rms_e_y_m": 0.01 * i} for i in range(1, 4)]
    report = tune.validation_report({"start": rows, "best": rows[:1]}, OBJECTIVE)
    assert report["start"]["metrics"]["rms_e_y_m"]["median"] == pytest.approx(0.02)
    assert report["best"]["cost_m2s"] == pytest.approx(0.1)
    text = tune.report_markdown(report, "backstepping")
    assert "| rms_e_y_m | 0.02 |" in text and "| failed runs | 0 of 3 |  | 0 of 1 |  |" in text
    assert len({line.count("|") for line in text.splitlines() if line.startswith("|")}) == 1
