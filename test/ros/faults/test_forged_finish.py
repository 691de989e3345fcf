"""A rogue process claims on /diagnostics that the simulator finished, during a `ductbot run`:
the supervisor ends a run only on the simulator's own ``finished`` status, tagged with the run's
key (docs/security.md, "Authenticated commands"), so the run goes to its full duration and
reports the forgeries (a WARN line, ``RUN/supervision.json``). Before the tag, the first forged
status ended the run at once.

No race: the rogue publishes once its publisher matched the supervisor's subscription, and the
test checks that every forgery was acknowledged before the run began to stop (the supervisor
listening); the supervisor counts what arrived after its last spin too (``Probe.drain``; before
it, forgeries that arrived while the nodes stopped were acknowledged but never counted)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ductbot_bringup.graph.processes import ProcessGroup, wait_until

HERE = Path(__file__).resolve().parents[1]
FORGED = 20  # statuses in one burst, once the rogue saw the simulator's first status
# realtime: the run lasts 10 s of wall time however fast the graph steps (a lockstep run took
# 4.7 s on the loaded machine, and the rogue's burst was acknowledged 3.2 s after its start)
DURATION_S = 10.0
TIMEOUT_S = 300.0  # a 10 s run on 2 shared cores, kernels compiled after a change


def test_forged_finished_statuses_do_not_end_the_run_and_are_reported(
        ros_env: dict[str, str], ros_domain: int, processes: ProcessGroup,
        tmp_path: Path) -> None:
    run_dir, log = tmp_path / "run", tmp_path / "run.log"
    run = processes.start("ductbot run", [
        sys.executable, "-m", "ductbot_bringup.cli", "run", "default", "--time-mode", "realtime",
        "--duration", str(DURATION_S), "--domain-id", str(ros_domain), "--out", str(run_dir),
        "--quiet"],
        ros_env, log_path=log)
    rogue_log = tmp_path / "rogue.log"
    rogue = processes.start("rogue", [sys.executable, str(HERE / "rogue_status.py"),
                                      str(FORGED)], ros_env, log_path=rogue_log)
    assert wait_until(lambda: run.poll() is not None, TIMEOUT_S), log.read_text()
    assert run.poll() == 0, log.read_text()
    assert wait_until(lambda: "ACKED" in rogue_log.read_text(), 30.0), rogue_log.read_text()
    acked = next(ln for ln in rogue_log.read_text().splitlines() if "ACKED" in ln).split()
    assert acked[:2] == ["ACKED", str(FORGED)], acked  # all delivered to every matched reader
    processes.stop(rogue, grace_s=5.0)
    timeline = json.loads((run_dir / "stop_timeline.json").read_text())
    # delivered while the run was running: they were forgeries of a run in progress
    assert float(acked[2]) < timeline["stop_started_monotonic_s"], (acked, timeline)
    outcome = json.loads((run_dir / "outcome.json").read_text())
    assert not outcome["cut_short"] and outcome["reached_s"] == DURATION_S, outcome
    counts = json.loads((run_dir / "supervision.json").read_text())
    # the rogue's and nothing else: the simulator's own statuses are all authentic
    assert counts == {"forged_statuses": FORGED, "forged_finished": FORGED,
                      "clock_publishers": 1}, counts
    assert f"ignored {FORGED} platform_sim statuses" in log.read_text()
