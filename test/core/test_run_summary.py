"""The end-of-run summary of `ductbot run` (graph/summary.py) on early-ended and broken runs."""

from __future__ import annotations

from pathlib import Path

import pytest
from bag_samples import REQUIRED, synthetic_series, write_bag

from ductbot_bringup.graph import summary
from ductbot_bringup.graph.bringup import GraphRun
from ductbot_bringup.offline.scenario import load_scenario


def _graph(tmp_path: Path) -> GraphRun:
    return GraphRun(load_scenario("default"), tmp_path, "lockstep", external_plant=False,
                    record=True)


def test_a_run_that_died_after_one_answer_gets_its_summary(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_bag(tmp_path / "bag", synthetic_series(1), topics=REQUIRED,
              every={"/odom": 2, "/wheel_torques": 2})  # no /odom, no /wheel_torques
    summary.print_summary(_graph(tmp_path))
    out, err = capsys.readouterr()
    assert "summary unavailable" not in err
    assert out.splitlines()[0].startswith("scenario")  # the metrics table
    assert (tmp_path / "metrics.json").is_file()


def test_a_defect_in_the_summary_is_one_line_not_an_exception(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from ductbot_bringup.offline import metrics

    def broken(*args: object, **kwargs: object) -> None:
        raise IndexError("boolean index did not match")

    monkeypatch.setattr(metrics, "compute_metrics", broken)
    write_bag(tmp_path / "bag", synthetic_series(5), topics=REQUIRED)
    summary.print_summary(_graph(tmp_path))  # does not raise
    err = capsys.readouterr().err
    assert err.strip() == "summary unavailable: IndexError: boolean index did not match"


COUNTERS = {"steps": "1000", "rejected_stale": "0", "lockstep_misses": "0",
            "watchdog_trips": "0", "watchdog_time_s": "0.000", "deadline_misses": "0",
            "worst_lateness_s": "0.004", "latency_p99_ms": "3.1"}


@pytest.mark.parametrize("counter, value", [("deadline_misses", "210"), ("watchdog_trips", "2")])
def test_a_run_that_could_not_keep_up_is_reported_and_warned(counter: str, value: str) -> None:
    """Issue 14, case 11: a realtime run with late steps or zero-torque watchdog time says so."""
    clean = summary.simulator_summary(COUNTERS)
    assert "warning" not in clean and "deadline misses 0" in clean and "watchdog trips 0" in clean
    late = summary.simulator_summary({**COUNTERS, counter: value, "watchdog_time_s": "2.000"})
    assert late.splitlines()[1].startswith("warning: the run could not keep up")
    assert f"{counter.replace('_', ' ')} {value}" in late and "2.000 s of zero torque" in late
