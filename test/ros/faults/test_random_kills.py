"""The issue-14 goal for kills, checked whole: SIGKILL of each process of `ductbot run`
(supervisor included), KILLS times each at random moments. After every kill no graph process
is left 2 s after it became an orphan (by PID, ``pids.json`` and /proc: the bench's
``run_trial``), the bag is finalised or recoverable as expected for the target, and (a node
killed) the run exits 1 with a FAILED line naming it.

Every kill ends its graph (the supervisor stops a dead node's peers; a dead supervisor takes its
children with it), so each kill needs a graph of its own: a trial costs its start-up, about
9 s on the 2 shared cores (mostly waiting: start-up and discovery). The trials of every
selected target run in one pool, PARALLEL graphs at a time, each on a domain leased for it
(a module fixture: one pool keeps PARALLEL graphs going to the end, where a pool per target
ran its last trials with idle workers); each target's test asserts its own KILLS trials.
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
PARALLEL = 5  # graphs at once
WINDOW_S = 6.0  # kill moments in [0, 6) s after the target appeared
TEST = "test_five_random_sigkills_leave_no_orphan_after_2_s_a_usable_bag_and_name_the_cause"


@pytest.fixture(scope="module")
def trials(request: pytest.FixtureRequest,
           tmp_path_factory: pytest.TempPathFactory) -> dict[str, list[Trial]]:
    """The KILLS trials of every target whose test is selected in this session, by target."""
    targets = [item.callspec.params["target"] for item in request.session.items
               if getattr(item, "originalname", None) == TEST
               and Path(str(item.fspath)) == Path(__file__)]
    work = tmp_path_factory.mktemp("kills")
    jobs = []
    for target in targets:
        rng = random.Random(f"{SEED}-{target}")
        delays_s = [rng.uniform(0.0, WINDOW_S) for _ in range(KILLS)]
        print(f"DUCTBOT_KILL_SEED={SEED}: {target} killed at {[round(d, 3) for d in delays_s]} s")
        jobs += [(target, k, d) for k, d in enumerate(delays_s)]

    def trial(job: tuple[str, int, float]) -> Trial:
        target, k, delay_s = job
        trial_dir = work / f"{target}-{k}"
        trial_dir.mkdir()
        return run_trial(target, delay_s, trial_dir)  # its own leased domain

    with ThreadPoolExecutor(max_workers=PARALLEL) as pool:
        done = list(pool.map(trial, jobs))
    return {t: [x for x in done if x.target == t] for t in targets}


@pytest.mark.parametrize("target", TARGETS)
def test_five_random_sigkills_leave_no_orphan_after_2_s_a_usable_bag_and_name_the_cause(
        target: str, trials: dict[str, list[Trial]]) -> None:
    mine = trials[target]
    for t in mine:
        print(json.dumps(asdict(t)))
    assert len(mine) == KILLS
    for t in mine:
        assert t.killed, t.problems  # it was running at the chosen moment
        assert t.passed, t.problems  # no orphan at 15 s, the expected bag, the cause named
        assert t.orphans_gone_s is not None and t.orphans_gone_s <= ORPHAN_GOAL_S, asdict(t)
