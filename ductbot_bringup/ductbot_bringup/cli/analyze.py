"""``ductbot analyze BAG_OR_RUN... [--out DIR] [--format md|html]``.

Reads each bag (rosbag2 dir, ``.mcap`` or ``.db3``; our recorder's or ``ros2 bag record``'s) or
offline run dir (``timeseries.csv``), computes the offline runner's metrics (one definition,
``metrics.compute_metrics``) and writes a report with PNG figures; with several inputs, a
side-by-side comparison and one metrics table. Default ``--out``: ``runs/<timestamp>-analysis``.
Bad input (not a bag, missing topics, truncated bag) exits with code 2 and one line on stderr.
A run that was cut short (its recording ends before the reference horizon, or its run
directory's ``outcome.json`` names what ended it: reports/outcome.py) still gets its full
report, which says so, and a line on stderr; the exit code is then 1 (the run failed, the
analysis did not), so that a script does not take a cut-short run for a good one.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from ductbot_bringup.bags.reader import load_run
from ductbot_bringup.errors import RUNTIME_FAILURE, guarded
from ductbot_bringup.offline.metrics import SETTLE_BAND_M, check_settings
from ductbot_bringup.reports.foxglove import layout_directory, write_layout
from ductbot_bringup.reports.outcome import run_outcomes
from ductbot_bringup.reports.render import format_value
from ductbot_bringup.reports.report import unique_names, write_report
from ductbot_bringup.reports.summary import load_thresholds


def add_parser(subparsers: Any) -> None:
    from ductbot_control.core.params import PlatformParams

    defaults = PlatformParams()
    p = subparsers.add_parser("analyze", help="report and metrics of recorded bags",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", metavar="BAG_OR_RUN", type=Path,
                   help="bag directory, .mcap / .db3 file, or run directory")
    p.add_argument("--out", type=Path, default=None, help="output directory")
    p.add_argument("--format", choices=("md", "html"), default="md", help="report format")
    p.add_argument("--transient-s", type=float, default=10.0,
                   help="metrics skip this initial transient [s] (default 10)")
    p.add_argument("--settle-band-m", type=float, default=SETTLE_BAND_M,
                   help="settling band of |e - e_ss| [m] (default %(default)s)")
    p.add_argument("--tau-max-nm", type=float, default=defaults.tau_max_nm,
                   help=f"torque limit drawn on the torque figure (default {defaults.tau_max_nm})")
    p.add_argument("--sensor-offset-m", type=float, default=defaults.w_m / 2,
                   help="lateral offset of the ultrasonic sensors from the CM [m] (default w/2)")
    p.add_argument("--thresholds", type=Path, default=None, metavar="FILE",
                   help="YAML of summary limits over config/report_thresholds.yaml")
    p.add_argument("--no-layout", dest="layout", action="store_false",
                   help="write no foxglove-layout.json next to the bags")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Analyze ``args.inputs``; 0 on success, 1 when a run was cut short (its report is
    written), 2 (one line on stderr) on bad input."""
    return guarded("ductbot", lambda: _analyze(args))


def _analyze(args: argparse.Namespace) -> int:
    check_settings(args.transient_s, args.settle_band_m)  # before any bag is read
    runs = [load_run(path) for path in args.inputs]
    thresholds = load_thresholds(args.thresholds)
    out = args.out or Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-analysis"
    report = write_report(runs, out, args.format, sources=args.inputs, thresholds=thresholds,
                          transient_s=args.transient_s, settle_band_m=args.settle_band_m,
                          tau_max_nm=args.tau_max_nm, sensor_offset_m=args.sensor_offset_m)
    print(f"report: {report}")
    if args.layout:
        write_layouts(args.inputs, args.tau_max_nm)
    for name, metrics in zip(unique_names(runs), report_metrics(report), strict=True):
        if metrics.get("settled") is False:  # JSON null = inf: never settled
            metrics["settling_time_s"] = float("inf")
        summary = ", ".join(f"{k}={format_value(metrics.get(k))}" for k in SUMMARY_KEYS)
        print(f"  {name}: {summary}")
    short = [(name, o) for name, o in zip(unique_names(runs), run_outcomes(runs, args.inputs),
                                          strict=True) if o.cut_short]
    for name, outcome in short:
        print(f"ductbot analyze: {name}: run {outcome.describe()}", file=sys.stderr)
    return RUNTIME_FAILURE if short else 0


def write_layouts(inputs: list[Path], tau_max_nm: float) -> None:
    """A Foxglove layout next to each input bag; a directory we cannot write to is a warning."""
    for directory in dict.fromkeys(d for d in map(layout_directory, inputs) if d is not None):
        try:
            print(f"foxglove layout: {write_layout(directory, tau_max_nm)}")
        except OSError as exc:
            print(f"ductbot: warning: no foxglove layout in {directory}: {exc.strerror}",
                  file=sys.stderr)


SUMMARY_KEYS = ("settling_time_s", "rms_e_y_m", "rms_e_v_r_mps", "saturation_fraction")


def report_metrics(report: Path) -> list[dict[str, Any]]:
    """The per-run metrics written next to ``report`` (``metrics.json``), in run order."""
    return list(json.loads((report.parent / "metrics.json").read_text()).values())
