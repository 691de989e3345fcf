"""The issue-14 goal for kills, checked whole: SIGKILL of each process of `ductbot run`
(supervisor included), KILLS times each at random moments. After every kill no graph process
is left 2 s after it became an orphan (by PID, ``pids.json`` and /proc: the bench's
``run_trial``), the bag is finalised or recoverable as expected for the target, and (a node
killed) the run exits 1 with a FAILED line naming it.

Every kill ends its graph (the supervisor stops a dead node's peers; a dead supervisor takes its
children with it), so each kill needs a graph of its own: a trial costs its start-up, about
9 s on the 2 shared cores (mostly waiting: start-up and discovery). A target's trials run
PARALLEL at a time, each graph on a domain leased for it, to keep the suite within its 5 min.
The moments are drawn from ``random.Random(f"{SEED}-{target}")`` in [0, WINDOW_S) after the
target appeared (start-up and stepping); the seed is printed, ``DUCTBOT_KILL_SEED`` replays it.
The bench (``python -m ductbot_bringup.bench.kill_sweep``) sweeps longer windows."""

from __future__ import annotations

import json
import os
import random
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

import pytest

from ductbot_bringup.bench.kill_sweep import ORPHAN_GOAL_S, TARGETS, Trial, run_trial

SEED = int(os.environ.get("DUCTBOT_KILL_SEED", random.SystemRandom().randrange(2**31)))
KILLS = 5  # per target: the goal's count
PARALLEL = 3  # graphs at once
WINDOW_S = 6.0  # kill moments in [0, 6) s after the target appeared


@pytest.mark.parametrize("target", TARGETS)
def test_five_random_sigkills_leave_no_orphan_after_2_s_a_usable_bag_and_name_the_cause(
        target: str, tmp_path: Path) -> None:
    rng = random.Random(f"{SEED}-{target}")
    delays_s = [rng.uniform(0.0, WINDOW_S) for _ in range(KILLS)]
    print(f"DUCTBOT_KILL_SEED={SEED}: {target} killed at {[round(d, 3) for d in delays_s]} s")

    def trial(k: int) -> Trial:
        work = tmp_path / f"kill{k}"
        work.mkdir()
        return run_trial(target, delays_s[k], work)  # its own leased domain

    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        trials = list(pool.map(trial, range(KILLS)))
    for t in trials:
        print(json.dumps(asdict(t)))
    for t in trials:
        assert t.killed, t.problems  # it was running at the chosen moment
        assert t.passed, t.problems  # no orphan at 15 s, the expected bag, the cause named
        assert t.orphans_gone_s is not None and t.orphans_gone_s <= ORPHAN_GOAL_S, asdict(t)
