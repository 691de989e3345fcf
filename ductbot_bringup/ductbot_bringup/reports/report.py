"""Run report: figures, a summary judged against thresholds, the run's identity. ROS-free.

``write_report(runs, out_dir, fmt, sources=...)`` takes one or more :class:`~bag_reader.BagRun`
(and the paths they were read from, for the run's identity) and writes ``out_dir/report.md``
(or one self-contained ``report.html``), ``out_dir/metrics.json`` and
``out_dir/figures/*.png`` (2x). Metrics come from ``metrics.compute_metrics``, the offline
runner's one definition, folded by the brush arm period when the scenario names one (as
``ductbot simulate`` does). Pieces: ``figures`` (matplotlib), ``summary`` (headline metrics in
engineering units and thresholds), ``identity`` (what was run), ``render`` (the pages).
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ductbot_bringup.bags.reader import BagRun
from ductbot_bringup.offline.metrics import SETTLE_BAND_M, compute_metrics, to_json_safe
from ductbot_bringup.offline.scenario import scenario_from_dict
from ductbot_bringup.reports.figures import (
    FIGURE_NAMES,
    has_reference_time,
    make_figures,
    run_color,
    save_png,
)
from ductbot_bringup.reports.identity import identify, read_scenario, software_version
from ductbot_bringup.reports.outcome import cut_short_note, run_outcomes
from ductbot_bringup.reports.render import Page, html_page, markdown
from ductbot_bringup.reports.summary import judge, load_thresholds, verdict

__all__ = ["FIGURE_NAMES", "time_note", "unique_names", "write_report"]

_T0 = {
    "offline": "simulation start (the reference's t = 0)",
    "trajectory": "the reference trajectory's start (its /reference/trajectory header stamp: "
                  "sim time 0 in the simulator, the reference publisher's start on a robot)",
    "anchored": "the first odometry the controller answered, where the reference was placed at "
                "the robot's pose (reference.start: at_robot; the /reference/trajectory header "
                "stamp)",
    "stamps": "the first /controller/tracking_error sample (the bag has no "
              "/reference/trajectory)",
}


def unique_names(runs: Sequence[BagRun]) -> list[str]:
    """Run names made unique by a ``#k`` suffix on repeats (for table columns)."""
    seen: dict[str, int] = {}
    names = []
    for run in runs:
        seen[run.name] = seen.get(run.name, 0) + 1
        names.append(run.name if seen[run.name] == 1 else f"{run.name}#{seen[run.name]}")
    return names


def time_note(runs: Sequence[BagRun], transient_s: float) -> str:
    """The sentence defining the figures' t = 0 (one clause per kind of run) and the shading."""
    kinds = dict.fromkeys("offline" if not r.topics else
                          ("anchored" if r.reference_start == "anchored" else "trajectory")
                          if has_reference_time(r) else "stamps" for r in runs)
    return ("Time axis: t = 0 is " + "; or ".join(_T0[k] for k in kinds) + ". Shaded: the "
            f"first {transient_s:g} s, which the metrics leave out.")


def _arm_period_s(source: Path | None) -> float | None:
    """The brush arm period of the scenario next to ``source`` (None: no brush / no scenario)."""
    brush = (read_scenario(source)[1] or {}).get("brush")
    if not isinstance(brush, Mapping) or not brush.get("enabled", True):
        return None
    period = brush.get("arm_period_s")
    if isinstance(period, bool) or not isinstance(period, (int, float)):
        return None
    return float(period) if math.isfinite(period) and period > 0 else None


def with_scenario_duct(run: BagRun, source: Path | None) -> BagRun:
    """``run`` with the duct walls of its scenario when it has none of its own (an offline
    run: ``timeseries.csv`` holds no geometry); unchanged if the scenario does not load."""
    raw = read_scenario(source)[1]
    if run.wall_lines_xy or raw is None:
        return run
    try:
        duct = scenario_from_dict(raw).build_duct()
    except (ValueError, TypeError, AttributeError, KeyError):  # a hand-edited scenario
        return run
    return run if duct is None else replace(run, wall_lines_xy=tuple(np.asarray(duct.walls_m)))


def write_report(runs: Sequence[BagRun], out_dir: str | Path, fmt: str = "md", *,
                 sources: Sequence[str | Path | None] | None = None,
                 thresholds: Mapping[str, Any] | None = None,
                 transient_s: float = 10.0, settle_band_m: float = SETTLE_BAND_M,
                 tau_max_nm: float = 0.95, sensor_offset_m: float = 0.115) -> Path:
    """Write figures, ``metrics.json`` and ``report.<fmt>`` into ``out_dir``; return the report.

    ``sources``: the path each run was read from (its identity and scenario; None: unknown);
    ``thresholds``: the limits (default: ``summary.load_thresholds()``)."""
    if fmt not in ("md", "html"):
        raise ValueError(f"format must be 'md' or 'html', got {fmt!r}")
    if not runs:
        raise ValueError("write_report: no runs given")
    paths = [None if s is None else Path(s) for s in (sources or [None] * len(runs))]
    if len(paths) != len(runs):
        raise ValueError(f"write_report: {len(runs)} runs but {len(paths)} sources")
    limits = dict(load_thresholds() if thresholds is None else thresholds)
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    names = unique_names(runs)
    metrics = [compute_metrics(r.series, transient_s=transient_s, settle_band_m=settle_band_m,
                               period_s=_arm_period_s(p)) for r, p in zip(runs, paths, strict=True)]
    shown = [replace(with_scenario_duct(r, p), name=n)
             for r, n, p in zip(runs, names, paths, strict=True)]
    figures: dict[str, tuple[str, bytes] | None] = {}
    for name, fig in make_figures(shown, tau_max_nm=tau_max_nm, sensor_offset_m=sensor_offset_m,
                                  transient_s=transient_s).items():
        if fig is None:
            figures[name] = None
            continue
        buffer = io.BytesIO()
        save_png(fig, buffer)
        (out / "figures" / f"{name}.png").write_bytes(buffer.getvalue())
        figures[name] = (f"figures/{name}.png", buffer.getvalue())
    (out / "metrics.json").write_text(json.dumps(
        {n: to_json_safe(m) for n, m in zip(names, metrics, strict=True)}, indent=2) + "\n")
    cells = [judge(m, limits) for m in metrics]
    page = Page(names=names, colors=[run_color(k) for k in range(len(runs))],
                identities=[identify(p, r) for p, r in zip(paths, runs, strict=True)],
                cells=cells, verdicts=[verdict(c) for c in cells], thresholds=limits,
                metrics=metrics, figures=figures, time_note=time_note(runs, transient_s)
                + cut_short_note(names, run_outcomes(runs, paths)),
                software=software_version(), topics=[r.topics for r in runs])
    report = out / f"report.{fmt}"
    report.write_text(markdown(page) if fmt == "md" else html_page(page))
    return report
