"""``ductbot simulate SCENARIO... [--set k=v ...] [--grid k=v1,v2 ...] [--out DIR]``.

Runs scenarios offline (no ROS) as one compiled batch (any ``feedback``: truth, wheel_odometry,
localizer; metrics always of the truth) and writes, per scenario,
``<out>/<name>/timeseries.csv``, ``metrics.json`` and ``scenario.yaml`` (the resolved scenario);
prints a metrics summary table. Default ``--out``: ``runs/<timestamp>-<name>``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from ductbot_bringup.cli.scenario_arguments import add_scenario_arguments
from ductbot_bringup.offline.metrics import (
    SETTLE_BAND_M,
    check_settings,
    compute_metrics,
    to_json_safe,
)
from ductbot_bringup.offline.runner import RunResult, run_batch
from ductbot_bringup.offline.scenario import Scenario, expand_grid, load_scenario
from ductbot_bringup.offline.series import write_csv


class Progress:
    """Throttled progress on stderr: sim time %, at most every ``interval_s`` wall seconds,
    and only once a run has taken longer than ``interval_s`` (short runs stay quiet)."""

    def __init__(self, label: str, interval_s: float = 1.0, stream: Any = None) -> None:
        self.label = label
        self.interval_s = interval_s
        self.stream = stream if stream is not None else sys.stderr
        self._start = time.monotonic()
        self._last = self._start

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        if now - self._last >= self.interval_s or (done == total and self._last > self._start):
            self._last = now
            # a terminal gets one updating line, a log file one line per update
            tty = hasattr(self.stream, "isatty") and self.stream.isatty()
            end = "\n" if done == total or not tty else "\r"
            print(f"{self.label}: {100.0 * done / total:5.1f} % sim time", end=end,
                  file=self.stream, flush=True)


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("simulate", help="run scenarios offline (no ROS)",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(
        p, "scenario file or shipped name (default, duct_bend, ...)",
        "override a scenario key, e.g. brush.F_p_n=40 (repeatable)",
        "run the cartesian product of these values (repeatable)")
    p.add_argument("--out", type=Path, default=None, help="output directory")
    p.add_argument("--transient-s", type=float, default=10.0,
                   help="metrics skip this initial transient [s] (default 10)")
    p.add_argument("--settle-band-m", type=float, default=SETTLE_BAND_M,
                   help="settling band of |e - e_ss| [m] (default %(default)s)")
    p.set_defaults(run=run)


def resolve_scenarios(names: Sequence[str], overrides: Sequence[str],
                      grid: Sequence[str]) -> list[Scenario]:
    """Load each scenario with ``overrides``, then expand ``grid``; names must be unique."""
    scenarios: list[Scenario] = []
    for name in names:
        base = load_scenario(name, overrides)
        scenarios.extend(expand_grid(base, grid) if grid else [base])
    seen = [s.name for s in scenarios]
    duplicates = sorted({n for n in seen if seen.count(n) > 1})
    if duplicates:
        raise ValueError(f"scenario names must be unique in one run, duplicated: {duplicates}")
    return scenarios


def write_run(result: RunResult, metrics: Mapping[str, Any], directory: Path) -> Path:
    """Write ``timeseries.csv``, ``metrics.json``, ``scenario.yaml`` into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    write_csv(result.series, directory / "timeseries.csv")
    (directory / "metrics.json").write_text(json.dumps(to_json_safe(metrics), indent=2) + "\n")
    (directory / "scenario.yaml").write_text(
        yaml.safe_dump(result.scenario.to_dict(), sort_keys=False)
    )
    return directory


def _fmt(value: Any, scale: float = 1.0, spec: str = ".1f") -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return format(float(value) * scale, spec)


SUMMARY_COLUMNS: tuple[tuple[str, str, float, str], ...] = (
    ("peak|e_y| mm", "peak_abs_e_y_m", 1e3, ".1f"),
    ("rms e_y mm", "rms_e_y_m", 1e3, ".2f"),
    ("rms e_x mm", "rms_e_x_m", 1e3, ".2f"),
    ("settle s", "settling_time_s", 1.0, ".1f"),
    ("rms v_r-v mm/s", "rms_e_v_r_mps", 1e3, ".2f"),
    ("sat %", "saturation_fraction", 100.0, ".1f"),
    ("max|slip|", "max_abs_slip", 1.0, ".3f"),
    ("wall", "wall_contact_any", 1.0, ""),
)


def summary_table(rows: Sequence[tuple[str, Mapping[str, Any]]]) -> str:
    """Plain-text table of the main metrics, one row per (name, metrics); ``feedback`` says
    what the controller ran on (the metrics are of the truth)."""
    header = ["scenario", "feedback", *(c[0] for c in SUMMARY_COLUMNS)]
    body = [[name, str(m.get("feedback", "truth")),
             *(_fmt(m[key], scale, spec) for _, key, scale, spec in SUMMARY_COLUMNS)]
            for name, m in rows]
    widths = [max(len(r[i]) for r in [header, *body]) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in
                       enumerate(zip(r, widths, strict=True))) for r in [header, *body]]
    short = [name for name, m in rows if m["duration_s"] <= m["transient_s"]]
    if short:
        lines.append(f"note: error statistics cover t > transient_s = {rows[0][1]['transient_s']:g}"
                     f" s; shorter runs ({', '.join(short)}) have none (nan)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    check_settings(args.transient_s, args.settle_band_m)  # before anything runs
    scenarios = resolve_scenarios(args.scenarios, args.overrides, args.grid)
    label = scenarios[0].name if len(scenarios) == 1 else f"{scenarios[0].name}-batch"
    out: Path = args.out or Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{label}"
    results = run_batch(scenarios, progress=Progress(f"simulate {label}"))
    rows = []
    for result in results:
        brush = result.scenario.brush  # e_ss folded by the arm period (docs/metrics.md)
        metrics = compute_metrics(result.series, transient_s=args.transient_s,
                                  settle_band_m=args.settle_band_m,
                                  period_s=brush.arm_period_s if brush.enabled else None)
        # what the controller ran on; every metric is of the truth (docs/sensing.md)
        metrics["feedback"] = result.scenario.feedback
        write_run(result, metrics, out / result.scenario.name)
        rows.append((result.scenario.name, metrics))
    print(summary_table(rows))
    print(f"wrote {len(results)} run(s) to {out}")
    return 0
