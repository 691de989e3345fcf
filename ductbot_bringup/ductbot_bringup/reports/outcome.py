"""Did a recorded run reach its planned end? ("cut short": a lost driver, a dead node, a stall,
an interruption). ROS-free.

The recording says it by itself: ``reached_s`` is the reference time of the last tracking
error (the last odometry the controller answered, on the report's time axis) and
``planned_s`` the reference horizon of the bag's /reference/trajectory (its last sample; the
run length of ``ductbot run``). A run whose recording ends more than
:data:`COMPLETE_TOLERANCE_S` before its horizon was cut short. ``ductbot run`` also writes what
ended it into ``RUN/outcome.json`` (:func:`write_outcome`), which ``ductbot analyze`` of that
run directory (or of its ``bag/``) names; a run whose file gives a cause counts as cut short
even when its recording reached the horizon.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ductbot_bringup.bags.reader import BagRun

# a realtime run stops within a few control periods of its horizon; lockstep exactly on it
COMPLETE_TOLERANCE_S = 0.25
OUTCOME_FILE = "outcome.json"


@dataclass(frozen=True)
class Outcome:
    """How far a run got: ``reached_s`` of ``planned_s`` [s, reference time]; ``cause`` what
    ended it early (None: nothing known)."""

    reached_s: float
    planned_s: float | None
    cause: str | None = None

    @property
    def cut_short(self) -> bool:
        if self.cause is not None:
            return True
        return self.planned_s is not None and not (
            self.reached_s >= self.planned_s - COMPLETE_TOLERANCE_S)

    def describe(self) -> str:
        """``cut short at t = 12.3 s of 60.0 s planned (cause)`` or ``complete (...)``."""
        planned = f"{self.planned_s:.1f} s planned" if self.planned_s is not None else \
            "an unknown horizon"
        reached = f"t = {self.reached_s:.1f} s" if math.isfinite(self.reached_s) else \
            "no answered odometry"
        if not self.cut_short:
            return f"complete ({reached} of {planned})"
        return f"cut short at {reached} of {planned}" + (f" ({self.cause})" if self.cause else "")


def run_outcome(run: BagRun, cause: str | None = None) -> Outcome:
    """The :class:`Outcome` of a recorded run (``cause`` from :func:`read_cause`)."""
    t_s = np.asarray(run.series.get("t_s", ()), dtype=float)
    reached = float(t_s[-1]) if t_s.size else float("nan")
    return Outcome(reached, run.horizon_s, cause)


def write_outcome(directory: Path, outcome: Outcome, exit_code: int) -> None:
    """``directory/outcome.json``: the run's end as ``ductbot run`` saw it."""
    record = {"cut_short": outcome.cut_short, "cause": outcome.cause,
              "reached_s": outcome.reached_s if math.isfinite(outcome.reached_s) else None,
              "planned_s": outcome.planned_s, "exit_code": exit_code}
    (directory / OUTCOME_FILE).write_text(json.dumps(record, indent=2) + "\n")


def read_cause(source: Path | None) -> str | None:
    """The cause in the ``outcome.json`` of a run directory, given the directory or its bag
    (None: no such file, or it names no cause; a damaged file is ignored, the bag decides)."""
    if source is None:
        return None
    for directory in (source, source.parent):
        path = directory / OUTCOME_FILE
        if path.is_file():
            try:
                cause = json.loads(path.read_text()).get("cause")
            except (OSError, ValueError, AttributeError):
                return None
            return cause if isinstance(cause, str) and cause else None
    return None


def run_outcomes(runs: Sequence[BagRun], sources: Sequence[Path | None]) -> list[Outcome]:
    """The :class:`Outcome` of each run, with the cause its run directory names."""
    return [run_outcome(r, read_cause(p)) for r, p in zip(runs, sources, strict=True)]


def cut_short_note(names: Sequence[str], outcomes: Sequence[Outcome]) -> str:
    """The report's sentence on the runs that were cut short ('' if none)."""
    short = [f"{n}: {o.describe()}" for n, o in zip(names, outcomes, strict=True) if o.cut_short]
    return (" Cut short (the time axis ends early): " + "; ".join(short) + ".") if short else ""
