"""Report figures (matplotlib, Agg): full-width, one colour per run, several runs overlaid.

ROS-free. ``make_figures(runs, ...)`` returns one :class:`~matplotlib.figure.Figure` (or None)
per name of :data:`FIGURE_NAMES`; ``save_png(fig, path)`` writes it at 2x (``FIG_WIDTH_IN`` x
``DPI`` = 2560 px for a 1280 px page). Run ``k`` is drawn in ``run_color(k)`` in every figure
(and the report's tables use the same colour), so several runs overlay on shared axes; within a
run, line styles tell the signals apart (applied solid, requested dotted; wheels 1..4 solid,
dashed, dash-dot, dotted).

Figures (paper figure they mirror):
    path             driven paths over the reference inside the duct walls, with the ultrasonic
                     wall readings as points; framed tight to the duct (X: the drawn data, Y: the
                     walls) and, for a long narrow duct, Y stretched (the axis label says by how
                     much) so the figure fits the report's first screen
    tracking_errors  e_x, e_y, e_phi over time, Eq. (16) (Figs. 8, 11)
    velocity_errors  v_r - v_x, omega_r - omega, v_c - v_x, omega_c - omega (Figs. 9, 12)
    torques          applied (solid) and requested (dotted) tau_L, tau_R with +-T_max (Fig. 7)
    brush            brush normal force F_s, Eq. (13), and arm angle theta   [truth]
    slip_icr         slip ratios lambda_1..4, Eq. (9), true and used ICR_x, Eq. (8) (Fig. 10);
                     the ICR_x axis spans the 2nd-98th percentile (ICR_x = -v_y/omega spikes
                     as omega -> 0)                                           [truth]
A row no run has columns for is left out; a figure with no row is None ("not drawn").
The time-series figures shade the transient (t < t0 + transient_s) the metrics leave out.

Ultrasonic points: the paper gives no sensor placement; we assume each sensor sits on the body's
side at ``sensor_offset_m`` (default w/2) from the CM and ranges along the body +-y axis, so a
reading r marks the wall at p + R(phi) [0, +-(sensor_offset_m + r)].

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ductbot_bringup.bags.reader import BagRun  # noqa: E402
from ductbot_control.ros.topics import REFERENCE_TRAJECTORY  # noqa: E402

FIGURE_NAMES: tuple[str, ...] = (
    "path", "tracking_errors", "velocity_errors", "torques", "brush", "slip_icr",
)
FIG_WIDTH_IN = 12.8  # at DPI: 2560 px, twice a 1280 px page
DPI = 200
_ROW_HEIGHT_IN = 1.9
_STYLES = ("-", "--", "-.", ":")
_PATH_MARGIN_M = 0.05
_PATH_ASPECT = (0.2, 0.28)  # path figure height / width: fits the first screen with the summary
# (columns, label, line styles) rows of the time-series figures
_ROWS: dict[str, tuple[tuple[tuple[str, ...], str], ...]] = {
    "tracking_errors": ((("e_x_m",), "e_x [mm]"), (("e_y_m",), "e_y [mm]"),
                        (("e_yaw_rad",), "e_phi [deg]")),
    "velocity_errors": ((("e_v_r_mps",), "v_r - v_x [mm/s]"),
                        (("e_omega_r_radps",), "omega_r - omega [deg/s]"),
                        (("e_v_c_mps",), "v_c - v_x [mm/s]"),
                        (("e_omega_c_radps",), "omega_c - omega [deg/s]")),
    "torques": ((("tau_L_nm", "tau_req_L_nm"), "tau_L [N m]"),
                (("tau_R_nm", "tau_req_R_nm"), "tau_R [N m]")),
    "brush": ((("F_s_n",), "F_s [N]"), (("theta_rad",), "theta [deg]")),
    "slip_icr": ((("slip_1", "slip_2", "slip_3", "slip_4"), "slip ratio [%]"),
                 (("icr_x_m", "icr_x_used_m"), "ICR_x [mm]")),
}
_SCALE = {"mm": 1e3, "mm/s": 1e3, "deg": 180.0 / np.pi, "deg/s": 180.0 / np.pi, "%": 100.0}
# y range from the 2nd-98th percentile: ICR_x spikes as omega -> 0, slip as the wheels start
_ROBUST_ROWS = {"ICR_x [mm]", "slip ratio [%]"}
_LABELS = {"slip_1": "wheel 1 FL", "slip_2": "wheel 2 FR", "slip_3": "wheel 3 RR",
           "slip_4": "wheel 4 RL", "icr_x_m": "true", "icr_x_used_m": "controller",
           "tau_L_nm": "applied", "tau_R_nm": "applied", "tau_req_L_nm": "requested",
           "tau_req_R_nm": "requested"}
_WIDTHS = {"tau_req_L_nm": 0.8, "tau_req_R_nm": 0.8}
_LINESTYLES = {"tau_req_L_nm": ":", "tau_req_R_nm": ":"}  # requested torque dotted


def run_color(k: int) -> str:
    """Colour of run ``k`` in every figure and table (matplotlib's tab10 cycle)."""
    return str(matplotlib.colors.to_hex(f"C{k % 10}"))


def has_reference_time(run: BagRun) -> bool:
    """True if ``t_s`` is the reference's time (offline series, or a bag with the trajectory)."""
    return not run.topics or REFERENCE_TRAJECTORY.name in run.topics


def time_s(run: BagRun) -> np.ndarray:
    """The report's time axis: ``t_s`` if it is the reference's time, else ``t_s - t_s[0]``."""
    t = np.asarray(run.series["t_s"], dtype=float)
    return t if has_reference_time(run) else t - t[0]


def _scale(label: str) -> float:
    unit = label[label.rfind("[") + 1:label.rfind("]")]
    return _SCALE.get(unit, 1.0)


def _timeseries_figure(name: str, runs: Sequence[BagRun], transient_s: float,
                       tau_max_nm: float) -> Figure | None:
    rows = [r for r in _ROWS[name] if any(c in run.series for run in runs for c in r[0])]
    if not rows:
        return None
    fig, axes = plt.subplots(len(rows), 1, figsize=(FIG_WIDTH_IN, _ROW_HEIGHT_IN * len(rows)
                                                    + 0.7), sharex=True, squeeze=False)
    for ax, (columns, label) in zip(axes[:, 0], rows, strict=True):
        scale = _scale(label)
        for k, run in enumerate(runs):
            t = time_s(run)
            for j, c in enumerate(columns):
                if c in run.series:
                    tag = _LABELS.get(c)
                    ax.plot(t, scale * np.asarray(run.series[c], dtype=float),
                            color=run_color(k), ls=_LINESTYLES.get(c, _STYLES[j % 4]),
                            lw=_WIDTHS.get(c, 1.1),
                            label=(f"{run.name}: {tag}" if len(runs) > 1 else tag) if tag
                            else run.name)
        if name == "torques":
            for sign in (1.0, -1.0):
                ax.axhline(sign * tau_max_nm, color="r", ls="--", lw=0.9,
                           label=f"+-T_max = {tau_max_nm:g} N m" if sign > 0 else None)
        if label in _ROBUST_ROWS:
            _robust_ylim(ax, [scale * np.asarray(run.series[c], dtype=float) for run in runs
                              for c in columns if c in run.series])
            label = f"{label}\n(2-98 % range)"
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        _shade_transient(ax, runs, transient_s)
        if len(ax.get_legend_handles_labels()[0]) > 1:  # outside: never over the data
            ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def _shade_transient(ax: Axes, runs: Sequence[BagRun], transient_s: float) -> None:
    t0 = min(float(time_s(run)[0]) for run in runs)
    ax.axvspan(t0, t0 + transient_s, color="0.9", zorder=0)


def _robust_ylim(ax: Axes, arrays: Sequence[np.ndarray]) -> None:
    values = np.concatenate(arrays) if arrays else np.zeros(0)
    values = values[np.isfinite(values)]
    if values.size:
        lo, hi = np.percentile(values, [2.0, 98.0])
        pad = 0.1 * (hi - lo) + 1.0
        ax.set_ylim(lo - pad, hi + pad)


def ultrasonic_points(series: Mapping[str, np.ndarray], sensor_offset_m: float,
                      side: str) -> np.ndarray:
    """Wall points (n, 2) [m] marked by the ``side`` ('left' or 'right') readings (module
    docstring); NaN rows where the reading dropped out."""
    sign = {"left": 1.0, "right": -1.0}[side]
    d = sign * (sensor_offset_m + np.asarray(series[f"range_{side}_m"], dtype=float))
    yaw = np.asarray(series["yaw_rad"], dtype=float)
    return np.stack([series["x_m"] - np.sin(yaw) * d, series["y_m"] + np.cos(yaw) * d], axis=-1)


def _finite(points: np.ndarray) -> np.ndarray:
    return points[np.all(np.isfinite(points), axis=1)] if len(points) else points


def path_frame(runs: Sequence[BagRun], sensor_offset_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners [m] of the path figure: X spans the driven and reference paths and the
    wall points, Y the duct walls within that X span (else the same data), plus a margin."""
    drawn, walls = [], []
    for run in runs:
        s = run.series
        drawn += [np.column_stack([s[x], s[y]]) for x, y in (("x_m", "y_m"), ("x_r_m", "y_r_m"))
                  if x in s]
        drawn += [ultrasonic_points(s, sensor_offset_m, side) for side in ("left", "right")
                  if f"range_{side}_m" in s and "x_m" in s]
        walls += list(run.wall_lines_xy)
    box = _finite(np.concatenate(drawn)) if drawn else np.zeros((0, 2))
    if not len(box):
        box = _finite(np.concatenate(walls)) if walls else np.zeros((1, 2))
    lo, hi = box.min(axis=0), box.max(axis=0)
    inside = [_densify(w) for w in walls]
    inside = [w[(w[:, 0] >= lo[0]) & (w[:, 0] <= hi[0])] for w in inside]
    ys = np.concatenate([w[:, 1] for w in inside] + [box[:, 1]])
    lo[1], hi[1] = min(lo[1], float(np.min(ys))), max(hi[1], float(np.max(ys)))
    return lo - _PATH_MARGIN_M, hi + _PATH_MARGIN_M


def _densify(line: np.ndarray, step_m: float = 0.05) -> np.ndarray:
    """A polyline with points every ``step_m`` (a straight wall has only its two end points)."""
    line = _finite(np.asarray(line, dtype=float))
    if len(line) < 2:
        return line
    pieces = [np.linspace(a, b, max(2, int(np.hypot(*(b - a)) / step_m) + 1))
              for a, b in zip(line[:-1], line[1:], strict=True)]
    return np.concatenate(pieces)


def _path_figure(runs: Sequence[BagRun], sensor_offset_m: float) -> Figure:
    lo, hi = path_frame(runs, sensor_offset_m)
    span = np.maximum(hi - lo, 1e-3)
    aspect = float(np.clip(span[1] / span[0], *_PATH_ASPECT))
    stretch = aspect * span[0] / span[1]  # Y scale relative to X
    fig, ax = plt.subplots(figsize=(FIG_WIDTH_IN, FIG_WIDTH_IN * aspect))
    for k, line in enumerate(runs[0].wall_lines_xy):
        ax.plot(line[:, 0], line[:, 1], color="0.25", lw=2.0,
                label="duct wall" if k == 0 else None)
    ref = runs[0]
    if ref.reference_path_xy is not None and len(ref.reference_path_xy):
        ax.plot(ref.reference_path_xy[:, 0], ref.reference_path_xy[:, 1], "k--", lw=1.0,
                label="reference path")
    elif "x_r_m" in ref.series:
        ax.plot(ref.series["x_r_m"], ref.series["y_r_m"], "k--", lw=1.0, label="reference")
    for k, run in enumerate(runs):
        s, color = run.series, run_color(k)
        if "x_m" not in s:
            continue
        ax.plot(s["x_m"], s["y_m"], color=color, lw=1.6, label=f"{run.name}: driven")
        sides = [side for side in ("left", "right") if f"range_{side}_m" in s]
        for i, side in enumerate(sides):
            pts = ultrasonic_points(s, sensor_offset_m, side)
            ax.plot(pts[:, 0], pts[:, 1], ".", ms=1.5, color=color, alpha=0.35,
                    label=f"{run.name}: ultrasonic wall points" if i == 0 else None)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]" if abs(stretch - 1.0) < 0.05 else f"Y [m] (scale x{stretch:.1f})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return fig


def make_figures(runs: Sequence[BagRun], *, tau_max_nm: float, sensor_offset_m: float,
                 transient_s: float = 10.0) -> dict[str, Figure | None]:
    """Every figure of :data:`FIGURE_NAMES`; None for a figure no run has data for."""
    figures: dict[str, Figure | None] = {"path": _path_figure(runs, sensor_offset_m)}
    for name in FIGURE_NAMES[1:]:
        figures[name] = _timeseries_figure(name, runs, transient_s, tau_max_nm)
    return figures


def save_png(fig: Figure, target: Path | BinaryIO) -> None:
    """Write ``fig`` as a 2x PNG (``FIG_WIDTH_IN * DPI`` px wide) to a path or file; close it."""
    fig.savefig(target, dpi=DPI, format="png")
    plt.close(fig)
