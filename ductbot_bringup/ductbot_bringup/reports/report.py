"""Run report: PNG figures (matplotlib, Agg) and a markdown or HTML page with a metrics table.

ROS-free. ``write_report(runs, out_dir, fmt)`` takes one or more :class:`~bag_reader.BagRun`
and writes ``out_dir/report.md`` (or ``.html``), ``out_dir/metrics.json`` and
``out_dir/figures/*.png``. With several runs every figure has one column per run (shared y axes,
side by side) and the table one column per run. Metrics come from ``metrics.compute_metrics``:
the offline runner's one definition.

Figures (paper figure they mirror):
    path             driven path over the reference inside the duct walls, with the ultrasonic
                     wall readings as points
    tracking_errors  e_x, e_y, e_phi over time, Eq. (16) (Figs. 8, 11)
    velocity_errors  v_r - v_x, omega_r - omega, v_c - v_x, omega_c - omega (Figs. 9, 12)
    torques          applied (solid) and requested (dotted) tau_L, tau_R with +-T_max (Fig. 7)
    brush            brush normal force F_s, Eq. (13), and arm angle theta   [truth]
    slip_icr         slip ratios lambda_1..4, Eq. (9), true and used ICR_x, Eq. (8) (Fig. 10);
                     the ICR_x axis spans the 2nd-98th percentile (ICR_x = -v_y/omega spikes
                     as omega -> 0)                                           [truth]
A row (figure) whose columns no run has is left out (a real-robot bag without /sim/truth and
/brush/state: no slip row, no brush figure) and the report says so.

Ultrasonic points: the paper gives no sensor placement; we assume each sensor sits on the body's
side at ``sensor_offset_m`` (default w/2) from the CM and ranges along the body +-y axis, so a
reading r marks the wall at p + R(phi) [0, +-(sensor_offset_m + r)].
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ductbot_bringup.bags.reader import BagRun  # noqa: E402
from ductbot_bringup.offline.metrics import (  # noqa: E402
    SETTLE_BAND_M,
    compute_metrics,
    to_json_safe,
)

FIGURE_NAMES: tuple[str, ...] = (
    "path", "tracking_errors", "velocity_errors", "torques", "brush", "slip_icr",
)
# (column, label) rows of the time-series figures; a row is drawn if any run has its columns
_ROWS: dict[str, tuple[tuple[tuple[str, ...], str], ...]] = {
    "tracking_errors": ((("e_x_m",), "e_x [m]"), (("e_y_m",), "e_y [m]"),
                        (("e_yaw_rad",), "e_phi [rad]")),
    "velocity_errors": ((("e_v_r_mps",), "v_r - v_x [m/s]"),
                        (("e_omega_r_radps",), "omega_r - omega [rad/s]"),
                        (("e_v_c_mps",), "v_c - v_x [m/s]"),
                        (("e_omega_c_radps",), "omega_c - omega [rad/s]")),
    "brush": ((("F_s_n",), "F_s [N]"), (("theta_rad",), "theta [rad]")),
    "slip_icr": ((("slip_1", "slip_2", "slip_3", "slip_4"), "slip ratio [-]"),
                 (("icr_x_m", "icr_x_used_m"), "ICR_x [m]")),
}
_PATH_MARGIN_M = 0.15
_ROBUST_ROWS = {"ICR_x [m]"}  # y range from the 2nd-98th percentile: ICR_x spikes as omega -> 0
_LABELS = {"slip_1": "1 FL", "slip_2": "2 FR", "slip_3": "3 RR", "slip_4": "4 RL",
           "icr_x_m": "true", "icr_x_used_m": "controller"}


def _time(run: BagRun) -> np.ndarray:
    t = np.asarray(run.series["t_s"], dtype=float)
    return t - t[0]


def _grid(n_rows: int, n_runs: int, height: float = 2.2) -> tuple[Figure, np.ndarray]:
    fig, axes = plt.subplots(n_rows, n_runs, figsize=(4.8 * n_runs, height * n_rows + 0.6),
                             sharex="col", sharey="row", squeeze=False)
    return fig, axes


def _title_columns(axes: np.ndarray, runs: Sequence[BagRun]) -> None:
    for j, run in enumerate(runs):
        axes[0, j].set_title(run.name)
    for ax in axes[-1, :]:
        ax.set_xlabel("t - t0 [s]")


def _no_data(ax: Axes) -> None:
    ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes, color="0.5")


def _timeseries_figure(name: str, runs: Sequence[BagRun]) -> Figure | None:
    rows = [r for r in _ROWS[name] if any(c in run.series for run in runs for c in r[0])]
    if not rows:
        return None
    fig, axes = _grid(len(rows), len(runs))
    for i, (columns, label) in enumerate(rows):
        axes[i, 0].set_ylabel(label)
        for j, run in enumerate(runs):
            ax, t = axes[i, j], _time(run)
            present = [c for c in columns if c in run.series]
            for k, c in enumerate(columns):  # same colour for a column in every run
                if c in run.series:
                    ax.plot(t, run.series[c], lw=0.9, color=f"C{k}", label=_LABELS.get(c))
            if not present:
                _no_data(ax)
            elif len(columns) > 1:
                ax.legend(fontsize=7, loc="upper right")
            ax.grid(True, alpha=0.3)
        if label in _ROBUST_ROWS:
            values = np.concatenate([np.asarray(run.series[c], dtype=float) for run in runs
                                     for c in columns if c in run.series])
            values = values[np.isfinite(values)]
            if values.size:
                lo, hi = np.percentile(values, [2.0, 98.0])
                pad = 0.1 * (hi - lo) + 1e-3
                axes[i, 0].set_ylim(lo - pad, hi + pad)
                axes[i, 0].set_ylabel(f"{label}\n(2-98 % range)")
    _title_columns(axes, runs)
    fig.tight_layout()
    return fig


def _torque_figure(runs: Sequence[BagRun], tau_max_nm: float) -> Figure:
    fig, axes = _grid(1, len(runs), height=3.0)
    axes[0, 0].set_ylabel("motor torque [N m]")
    for j, run in enumerate(runs):
        ax, t, s = axes[0, j], _time(run), run.series
        for side, color in (("L", "C0"), ("R", "C1")):
            if f"tau_{side}_nm" in s:
                ax.plot(t, s[f"tau_{side}_nm"], color=color, lw=0.9, label=f"tau_{side}")
            if f"tau_req_{side}_nm" in s:
                ax.plot(t, s[f"tau_req_{side}_nm"], color=color, lw=0.7, ls=":",
                        label=f"tau_{side} requested")
        for sign in (1.0, -1.0):
            ax.axhline(sign * tau_max_nm, color="r", ls="--", lw=0.8)
        ax.text(0.01, 0.98, f"+-T_max = {tau_max_nm:g} N m", transform=ax.transAxes,
                va="top", fontsize=7, color="r")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    _title_columns(axes, runs)
    fig.tight_layout()
    return fig


def ultrasonic_points(series: Mapping[str, np.ndarray], sensor_offset_m: float,
                      side: str) -> np.ndarray:
    """Wall points (n, 2) [m] marked by the ``side`` ('L' or 'R') readings (module docstring);
    NaN rows where the reading dropped out."""
    sign = {"L": 1.0, "R": -1.0}[side]
    d = sign * (sensor_offset_m + np.asarray(series[f"range_{side}_m"], dtype=float))
    yaw = np.asarray(series["yaw_rad"], dtype=float)
    return np.stack([series["x_m"] - np.sin(yaw) * d, series["y_m"] + np.cos(yaw) * d], axis=-1)


def _path_figure(runs: Sequence[BagRun], sensor_offset_m: float) -> Figure:
    fig, axes = plt.subplots(1, len(runs), figsize=(4.8 * len(runs), 4.2), squeeze=False)
    for j, run in enumerate(runs):
        ax, s = axes[0, j], run.series
        for k, line in enumerate(run.wall_lines_xy):
            ax.plot(line[:, 0], line[:, 1], color="0.3", lw=1.5,
                    label="duct wall" if k == 0 else None)
        if run.reference_path_xy is not None and len(run.reference_path_xy):
            ax.plot(run.reference_path_xy[:, 0], run.reference_path_xy[:, 1], "k--", lw=0.8,
                    label="reference path")
        elif "x_r_m" in s:
            ax.plot(s["x_r_m"], s["y_r_m"], "k--", lw=0.8, label="reference")
        if "x_m" in s:
            ax.plot(s["x_m"], s["y_m"], "C0", lw=1.2, label="driven")
            for side, color in (("L", "C2"), ("R", "C3")):
                if f"range_{side}_m" in s:
                    pts = ultrasonic_points(s, sensor_offset_m, side)
                    ax.plot(pts[:, 0], pts[:, 1], ".", ms=1.5, color=color,
                            label=f"ultrasonic {side.lower()}")
        drawn = [np.column_stack([s[x], s[y]]) for x, y in (("x_m", "y_m"), ("x_r_m", "y_r_m"))
                 if x in s] + [ultrasonic_points(s, sensor_offset_m, side) for side in "LR"
                               if f"range_{side}_m" in s and "x_m" in s]
        box = np.concatenate(drawn) if drawn else np.zeros((0, 2))
        box = box[np.all(np.isfinite(box), axis=1)]
        if len(box):  # frame the run, not the whole duct
            lo, hi = box.min(axis=0) - _PATH_MARGIN_M, box.max(axis=0) + _PATH_MARGIN_M
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("X [m]")
        ax.set_title(run.name)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel("Y [m]")
    fig.tight_layout()
    return fig


def make_figures(runs: Sequence[BagRun], *, tau_max_nm: float,
                 sensor_offset_m: float) -> dict[str, Figure | None]:
    """Every figure of :data:`FIGURE_NAMES`; None for a figure no run has data for."""
    return {
        "path": _path_figure(runs, sensor_offset_m),
        "tracking_errors": _timeseries_figure("tracking_errors", runs),
        "velocity_errors": _timeseries_figure("velocity_errors", runs),
        "torques": _torque_figure(runs, tau_max_nm),
        "brush": _timeseries_figure("brush", runs),
        "slip_icr": _timeseries_figure("slip_icr", runs),
    }


def format_value(value: Any) -> str:
    """Table cell: 4 significant digits, '-' for a missing metric, 'inf' / 'nan' spelt out."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else (
            "nan" if math.isnan(value) else f"{value:.4g}")
    return str(value)


def unique_names(runs: Sequence[BagRun]) -> list[str]:
    """Run names made unique by a ``#k`` suffix on repeats (for table columns)."""
    seen: dict[str, int] = {}
    names = []
    for run in runs:
        seen[run.name] = seen.get(run.name, 0) + 1
        names.append(run.name if seen[run.name] == 1 else f"{run.name}#{seen[run.name]}")
    return names


def _markdown(names: Sequence[str], metrics: Sequence[Mapping[str, Any]],
              figures: Mapping[str, str | None], topics: Sequence[Mapping[str, int]]) -> str:
    lines = ["# ductbot run report", "", "## Runs", ""]
    for name, tops in zip(names, topics, strict=True):
        listed = ", ".join(f"`{t}` ({n})" for t, n in sorted(tops.items())) or "offline series"
        lines.append(f"- **{name}**: {listed}")
    lines += ["", "## Metrics", "", "| metric | " + " | ".join(names) + " |",
              "| --- |" + " --- |" * len(names)]
    for key in metrics[0]:
        lines.append(f"| `{key}` | " + " | ".join(format_value(m[key]) for m in metrics) + " |")
    lines += ["", "Definitions: docs/metrics.md (`-`: the bag lacks the topic the metric needs).",
              "", "## Figures", ""]
    for name, file in figures.items():
        lines.append(f"### {name}")
        lines.append("")
        lines.append(f"![{name}]({file})" if file else "_not drawn: no run has these columns_")
        lines.append("")
    return "\n".join(lines)


def _html(names: Sequence[str], metrics: Sequence[Mapping[str, Any]],
          figures: Mapping[str, str | None], topics: Sequence[Mapping[str, int]]) -> str:
    e = html.escape
    rows = ["<tr><th>metric</th>" + "".join(f"<th>{e(n)}</th>" for n in names) + "</tr>"]
    for key in metrics[0]:
        rows.append(f"<tr><td><code>{e(key)}</code></td>"
                    + "".join(f"<td>{e(format_value(m[key]))}</td>" for m in metrics) + "</tr>")
    runs = "".join(
        f"<li><b>{e(n)}</b>: " + (", ".join(f"{e(t)} ({c})" for t, c in sorted(tops.items()))
                                 or "offline series") + "</li>"
        for n, tops in zip(names, topics, strict=True))
    figs = "".join(
        f"<h3>{e(n)}</h3>" + (f'<img src="{e(f)}" alt="{e(n)}">' if f
                              else "<p><i>not drawn: no run has these columns</i></p>")
        for n, f in figures.items())
    return ("<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>ductbot run report"
            "</title><style>body{font-family:sans-serif}table{border-collapse:collapse}"
            "td,th{border:1px solid #aaa;padding:2px 6px}img{max-width:100%}</style></head>"
            f"<body><h1>ductbot run report</h1><h2>Runs</h2><ul>{runs}</ul><h2>Metrics</h2>"
            f"<table>{''.join(rows)}</table><p>Definitions: docs/metrics.md.</p>"
            f"<h2>Figures</h2>{figs}</body></html>\n")


def write_report(runs: Sequence[BagRun], out_dir: str | Path, fmt: str = "md", *,
                 transient_s: float = 10.0, settle_band_m: float = SETTLE_BAND_M,
                 tau_max_nm: float = 0.95, sensor_offset_m: float = 0.115) -> Path:
    """Write figures, ``metrics.json`` and ``report.<fmt>`` into ``out_dir``; return the report."""
    if fmt not in ("md", "html"):
        raise ValueError(f"format must be 'md' or 'html', got {fmt!r}")
    if not runs:
        raise ValueError("write_report: no runs given")
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    names = unique_names(runs)
    metrics = [compute_metrics(r.series, transient_s=transient_s, settle_band_m=settle_band_m)
               for r in runs]
    files: dict[str, str | None] = {}
    for name, fig in make_figures(runs, tau_max_nm=tau_max_nm,
                                  sensor_offset_m=sensor_offset_m).items():
        if fig is None:
            files[name] = None
            continue
        fig.savefig(out / "figures" / f"{name}.png", dpi=90)
        plt.close(fig)
        files[name] = f"figures/{name}.png"
    (out / "metrics.json").write_text(json.dumps(
        {n: to_json_safe(m) for n, m in zip(names, metrics, strict=True)}, indent=2) + "\n")
    topics = [r.topics for r in runs]
    render = _markdown if fmt == "md" else _html
    report = out / f"report.{fmt}"
    report.write_text(render(names, metrics, files, topics))
    return report
