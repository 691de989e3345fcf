"""The end-of-run summary of `ductbot run`: metrics of the recording, its loss report and the
simulator's counters (rejections, lockstep misses, watchdog time, realtime deadline misses)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ductbot_bringup.reports.outcome import Outcome, run_outcome

if TYPE_CHECKING:
    from ductbot_bringup.graph.bringup import GraphRun


def preload() -> None:
    """Imports what :func:`print_summary` needs (~0.4 s on a loaded machine), at the start of
    a run rather than on the way out of a failed one."""
    import ductbot_bringup.bags.reader  # noqa: F401
    import ductbot_bringup.cli.simulate  # noqa: F401
    import ductbot_bringup.offline.metrics  # noqa: F401


def print_summary(graph: GraphRun, cause: str | None = None) -> Outcome | None:
    """Metrics of the recording (same definitions as `ductbot simulate`), its loss report and,
    for a run cut short (``cause``: what ended it early), how far it got; returns the run's
    :class:`Outcome` (None: the bag could not be read).

    Never raises: whatever goes wrong here is one line on stderr, so it can never mask the
    run's own outcome (a node that died, an interruption) printed after it."""
    try:
        return _print_summary(graph, cause)
    except Exception as exc:  # a defect here must not replace the run's own cause
        print(f"summary unavailable: {type(exc).__name__}: {exc}", file=sys.stderr)
        return None


def _print_summary(graph: GraphRun, cause: str | None) -> Outcome | None:
    from ductbot_bringup.bags.reader import read_bag
    from ductbot_bringup.bags.recorder import report_path
    from ductbot_bringup.cli.simulate import summary_table
    from ductbot_bringup.offline.metrics import compute_metrics, to_json_safe

    report_file = report_path(graph.bag)
    if report_file.is_file():
        report = json.loads(report_file.read_text())
        total = sum(report.get("messages", {}).values())
        print(f"bag: {graph.bag} ({total} messages, {report.get('lost_total', 0)} lost)")
    try:
        recorded = read_bag(graph.bag, name=graph.scenario.name)
    except (ValueError, OSError) as exc:
        print(f"summary unavailable: {exc}", file=sys.stderr)
        return None
    outcome = run_outcome(recorded, cause)
    if outcome.cut_short:
        print(f"run {outcome.describe()}")
    metrics = compute_metrics(recorded.series)
    # what the controller ran on; the metrics are of the truth (/sim/truth/odom)
    metrics["feedback"] = graph.scenario.feedback
    (graph.directory / "metrics.json").write_text(
        json.dumps(to_json_safe(metrics), indent=2, sort_keys=True))
    print(summary_table([(graph.scenario.name, metrics)]))
    status = {} if graph.external_plant else simulator_status(graph.bag)  # no simulator
    if status:
        print(simulator_summary(status))
    return outcome


SIM_STATUS = "platform_sim: command"


def simulator_status(bag: Path) -> dict[str, str]:
    """The values of the simulator's last /diagnostics status in ``bag`` ({} if none)."""
    from ductbot_bringup.bags.reader import read_messages
    from ductbot_control.ros.topics import DIAGNOSTICS

    try:
        arrays = read_messages(bag, [DIAGNOSTICS.name]).get(DIAGNOSTICS.name, [])
    except (ValueError, OSError):
        return {}
    statuses = [st for a in arrays for st in a.status if st.name == SIM_STATUS]
    return {kv.key: kv.value for kv in statuses[-1].values} if statuses else {}


def simulator_summary(v: dict[str, str]) -> str:
    """The simulator's counters (docs/interfaces.md), and a warning if it could not keep up
    with the wall clock (realtime deadline misses) or applied zero torque (watchdog)."""
    rejected = ", ".join(f"{k.removeprefix('rejected_')} {v[k]}" for k in sorted(v)
                         if k.startswith("rejected_"))
    lines = [f"simulator: {v.get('steps', '?')} steps; rejected commands: {rejected}; "
             f"lockstep misses {v.get('lockstep_misses', '?')}; watchdog trips "
             f"{v.get('watchdog_trips', '?')} ({v.get('watchdog_time_s', '?')} s of zero "
             f"torque); deadline misses {v.get('deadline_misses', '?')} (worst lateness "
             f"{v.get('worst_lateness_s', '?')} s); latency p99 {v.get('latency_p99_ms', '-')} ms"]
    if v.get("deadline_misses", "0") != "0" or v.get("watchdog_trips", "0") != "0":
        lines.append("warning: the run could not keep up (deadline misses or watchdog trips): "
                     "its results include steps with late or zero torque")
    return "\n".join(lines)
