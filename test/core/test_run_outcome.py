"""Cut short or complete: a recorded run against its reference horizon, and the cause its run
directory names (reports/outcome.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ductbot_bringup.bags.reader import BagRun
from ductbot_bringup.reports.outcome import (
    COMPLETE_TOLERANCE_S,
    Outcome,
    cut_short_note,
    read_cause,
    run_outcome,
    write_outcome,
)


def recorded(t_end_s: float, horizon_s: float | None) -> BagRun:
    return BagRun(name="r", series={"t_s": np.arange(0.0, t_end_s + 1e-9, 0.01)},
                  horizon_s=horizon_s)


@pytest.mark.parametrize("t_end_s, horizon_s, short", [
    (60.0, 60.0, False),                              # lockstep: ends on the horizon
    (60.0 - COMPLETE_TOLERANCE_S + 0.02, 60.0, False),  # realtime: a few periods before it
    (62.5, 60.0, False),                              # past it (a reference started early)
    (12.3, 60.0, True),                               # the driver died at 12.3 s
    (12.3, None, False),                              # no horizon in the bag: not judged
])
def test_a_run_is_cut_short_when_its_recording_ends_before_the_horizon(
        t_end_s: float, horizon_s: float | None, short: bool) -> None:
    outcome = run_outcome(recorded(t_end_s, horizon_s))
    assert outcome.reached_s == pytest.approx(t_end_s, abs=0.01)
    assert outcome.cut_short is short
    assert outcome.describe().startswith("cut short" if short else "complete")


def test_a_named_cause_makes_it_cut_short_and_is_said() -> None:
    outcome = run_outcome(recorded(59.9, 60.0), cause="interrupted")
    assert outcome.cut_short
    assert outcome.describe() == "cut short at t = 59.9 s of 60.0 s planned (interrupted)"


def test_an_empty_recording_reached_nothing() -> None:
    outcome = run_outcome(BagRun(name="r", series={"t_s": np.array([])}, horizon_s=20.0))
    assert outcome.cut_short and "no answered odometry of 20.0 s planned" in outcome.describe()


def test_the_cause_is_read_from_the_run_directory_or_next_to_its_bag(tmp_path: Path) -> None:
    write_outcome(tmp_path, Outcome(12.3, 60.0, "driver lost: no /odom"), exit_code=1)
    record = json.loads((tmp_path / "outcome.json").read_text())
    assert record == {"cut_short": True, "cause": "driver lost: no /odom", "reached_s": 12.3,
                      "planned_s": 60.0, "exit_code": 1}
    (tmp_path / "bag").mkdir()
    assert read_cause(tmp_path) == read_cause(tmp_path / "bag") == "driver lost: no /odom"
    assert read_cause(None) is None


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"cause": 7}', '{"cause": ""}'])
def test_a_damaged_outcome_file_names_no_cause(tmp_path: Path, text: str) -> None:
    (tmp_path / "outcome.json").write_text(text)
    assert read_cause(tmp_path) is None


def test_the_report_note_lists_only_the_runs_cut_short() -> None:
    note = cut_short_note(["a", "b"], [Outcome(60.0, 60.0), Outcome(12.3, 60.0, "stall")])
    assert note == " Cut short (the time axis ends early): b: cut short at t = 12.3 s of " \
                   "60.0 s planned (stall)."
    assert cut_short_note(["a"], [Outcome(60.0, 60.0)]) == ""
