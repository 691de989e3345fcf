"""The fair comparison of ``ductbot study reproduction``: each law tuned with the same budget on
a real LocalCluster (2 worker processes, tiny budget and short runs), the report's tables and
sentences, and its bad input."""

from __future__ import annotations

from pathlib import Path

import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.studies import fair_reproduction as fair
from ductbot_bringup.studies import tune
from ductbot_bringup.studies.sweep import open_client
from ductbot_bringup.studies.tune import ISE, REPORTED


def _report(cost: float) -> dict[str, object]:
    stats = {"median": 0.01, "p90": 0.02}
    return {"cost_m2s": cost, "runs": 4, "failed": 1,
            "metrics": {m: dict(stats) for m in REPORTED}}


def _tuned(label: str, as_read: float, tuned: float) -> fair.Tuned:
    c = next(c for c in fair.CONTESTANTS if c.label == label)
    return fair.Tuned(c, {"k1": 2.0}, {"k1": 3.0}, as_read, tuned,
                      {"as read": _report(as_read), "tuned": _report(tuned)})


def test_survives_names_the_lower_held_out_cost_for_each_gain_set() -> None:
    rows = [_tuned("backstepping", 2.0, 1.0), _tuned("PD-backstepping", 1.5, 1.2),
            _tuned("product default", 0.9, 0.8)]
    lines = fair.survives(rows)
    assert "is not settled" in lines[0]  # tuned gap 0.2 < one failed run (10 / 4 m^2 s)
    assert "**PD-backstepping is lower by 25 %**" in lines[1]  # as read: 1.5 vs 2.0
    assert "**backstepping is lower by 17 %**" in lines[2]  # tuned: 1.0 vs 1.2
    assert "0.9 as shipped, 0.8 m² s tuned, against 1 for the better tuned" in lines[3]
    # apart by more than one failed run over the 4 held-out runs (10 / 4 m^2 s)
    better_pd = [_tuned("backstepping", 2.0, 4.0), _tuned("PD-backstepping", 1.5, 1.0), rows[2]]
    assert "PD-backstepping better than backstepping, survives" in fair.survives(better_pd)[0]
    better_bs = [_tuned("backstepping", 2.0, 1.0), _tuned("PD-backstepping", 1.5, 4.0), rows[2]]
    assert "backstepping, is reversed" in fair.survives(better_bs)[0]
    table = fair.held_out_table(rows)
    assert table.count("\n") == 1 + 2 * len(rows)  # header, rule, two rows per law
    assert "| PD-backstepping | tuned | 1.2 | 1 of 4 | 10.0 / 20.0 |" in table


def test_each_law_is_tuned_with_the_same_budget_and_reported_on_held_out_draws() -> None:
    with open_client(None, 2) as client:
        tuned = fair.tune_all(client, duration_s=12.0, budget=3, train_runs=1, held_out_runs=2)
    assert [t.contestant.label for t in tuned] == [c.label for c in fair.CONTESTANTS]
    for t in tuned:
        assert t.best_train_cost_m2s <= t.start_train_cost_m2s  # the start is trial 0
        for label in ("as read", "tuned"):
            report = t.held_out[label]
            assert report["runs"] == 2 and report["cost_m2s"] > 0.0
            assert set(report["metrics"]) == set(REPORTED) and ISE in report["metrics"]
    bs, pd, product = tuned
    assert set(bs.start_gains) == {"k1", "k2", "k3", "k4"}
    assert set(pd.start_gains) == {"kp", "kd", "k4"} == set(product.start_gains)
    # the same search space, each from its own set's gains
    assert pd.start_gains["kp"] == [2.0, 100.0, 16.0]  # paper_read
    # the product's gains for the study's true pose (its feedback_overrides.truth)
    product_set = tune.merged_start_gains("default", ["controller.gain_set=product",
                                                      fair.TRUE_POSE], "pd_backstepping")
    assert product.start_gains["kp"] == product_set["kp"]


@pytest.mark.parametrize("argv, message", [
    (["--tune-budget", "-1"], "--tune-budget must be >= 0"),
    (["--tune-train-runs", "0"], "--tune-train-runs must be >= 1"),
    (["--workers", "0"], "--workers must be >= 1"),
])
def test_bad_fair_comparison_options_exit_2_and_write_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    out = tmp_path / "out"
    code = cli.main(["study", "reproduction", "--out", str(out), "--duration", "1", *argv])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
