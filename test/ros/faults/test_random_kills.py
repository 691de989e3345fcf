"""SIGKILL of each process of `ductbot run` at a random moment (one kill per process per run;
``python -m ductbot_bringup.bench.kill_sweep`` does the full 5x sweep): no orphan, a finalised
or recoverable bag, and (a node killed) the run exits 1 naming it. The seed is printed; set
``DUCTBOT_KILL_SEED`` to replay a run's kill moments."""

from __future__ import annotations

import json
import os
import random
from dataclasses import asdict
from pathlib import Path

import pytest

from ductbot_bringup.bench.kill_sweep import TARGETS, run_trial

SEED = int(os.environ.get("DUCTBOT_KILL_SEED", random.SystemRandom().randrange(2**31)))
WINDOW_S = 6.0  # kill moments in [0, 6) s after the target started: start-up and stepping


@pytest.mark.parametrize("target", TARGETS)
def test_a_random_sigkill_leaves_no_orphan_a_usable_bag_and_names_the_cause(
        target: str, ros_env: dict[str, str], tmp_path: Path) -> None:
    delay_s = random.Random(f"{SEED}-{target}").uniform(0.0, WINDOW_S)
    print(f"DUCTBOT_KILL_SEED={SEED}: {target} killed {delay_s:.3f} s after it started")
    trial = run_trial(target, delay_s, tmp_path, env=ros_env)
    print(json.dumps(asdict(trial)))
    assert trial.killed, trial.problems  # it was running at the chosen moment
    # no orphan within the 15 s liveness bound, the bag as expected for the target, the cause
    # named (the 2 s goal is the sweep script's measurement, not asserted here)
    assert trial.passed, trial.problems
