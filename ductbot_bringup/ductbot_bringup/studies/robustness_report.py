"""The robustness study's report: ``robustness.md`` and ``figures/robustness_*.png``, generated
from the sweep's rows (``sweep_output.read_results``) and nothing else.

Tables: the outcome of every (part, feedback) group, and again split by the draw's class
(``robustness.capacity_class``: within / beyond the lateral friction capacity on the slip
plant, rigid fidelity) so that the failures a reader sees are told apart from what no torque
law can hold; median / P10 / P90 / worst (largest
magnitude) per metric over the runs where the metric is finite, failures included (as the
sweep's summary); the share of runs that miss (fail or end above the goal) per parameter bin.
Figures: the failure map (parameter pairs, coloured by outcome) per feedback mode, and rms e_y
against each model-error parameter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ductbot_bringup.studies.robustness import (
    CAPACITY_CLASSES,
    FEEDBACKS,
    GOAL_RMS_E_Y_M,
    PARTS,
    TRANSIENT_S,
    WRONG_MODEL,
    Meta,
    capacity_class,
    outcome,
    part_of,
    training_random,
    wrong_model_random,
)
from ductbot_bringup.studies.sweep_output import metric_stats

REPORT = "robustness.md"
OUTCOMES = ("ok", "above_goal", "wall_contact", "diverged", "error", "invalid")
COLOURS = {"ok": "tab:green", "above_goal": "tab:orange", "wall_contact": "tab:red",
           "diverged": "k", "error": "tab:purple", "invalid": "tab:pink"}
MARKERS = {"slip": "o", "rigid": "^"}
# (label, metric, factor to the shown unit)
METRICS: tuple[tuple[str, str, float], ...] = (
    ("rms e_y [mm]", "rms_e_y_m", 1e3), ("peak abs e_y [mm]", "peak_abs_e_y_m", 1e3),
    ("mean e_y (bias) [mm]", "mean_e_y_m", 1e3), ("rms e_x [mm]", "rms_e_x_m", 1e3),
    ("rms e_yaw [mrad]", "rms_e_yaw_rad", 1e3), ("settling time [s]", "settling_time_s", 1.0),
    ("saturation [%]", "saturation_fraction", 1e2), ("ISE_xy [mm^2 s]", "ise_xy_m2s", 1e6),
    ("wall contact [% of time]", "wall_contact_fraction", 1e2),
)
# failure-map panels per part: (x key, y key)
PAIRS: dict[str, tuple[tuple[str, str], ...]] = {
    "training": (("plant.overrides.mu_y", "brush.F_p_n"), ("brush.arm_period_s", "brush.F_p_n"),
                 ("plant.overrides.c_rr", "plant.overrides.C_s"),
                 ("initial_pose.y_m", "initial_pose.x_m")),
    "wrong_model": (("plant.overrides.mu_y", "brush.F_p_n"),
                    ("plant.overrides.m_kg", "plant.overrides.mu_y"),
                    ("plant.overrides.c_rr", "controller.icr_x_m"),
                    ("brush.arm_period_s", "brush.F_p_n")),
}
# rms e_y panels per part: the parameters drawn in it
RMS_KEYS: dict[str, tuple[str, ...]] = {
    "training": ("plant.overrides.mu_y", "plant.overrides.c_rr", "plant.overrides.C_s",
                 "brush.F_p_n", "brush.arm_period_s"),
    "wrong_model": ("plant.overrides.mu_y", "plant.overrides.m_kg", "plant.overrides.c_rr",
                    "controller.icr_x_m", "brush.F_p_n"),
}
BINS = 4


def groups(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], list[Mapping[str, Any]]]:
    """Rows by (part, feedback), in :data:`PARTS` x :data:`FEEDBACKS` order, empty groups
    left out."""
    out: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for part in PARTS:
        for feedback in FEEDBACKS:
            members = [r for r in rows if part_of(r) == part and r.get("feedback") == feedback]
            if members:
                out[(part, feedback)] = members
    return out


def varied_keys(members: Sequence[Mapping[str, Any]]) -> list[str]:
    """The parameter columns (dotted scenario keys) that vary among ``members``, the feedback
    and model switches excluded."""
    skip = {"feedback", "controller.nominal_model"}
    keys = [k for k in (members[0] if members else {}) if "." in k and k not in skip]
    return [k for k in keys if len({str(r.get(k)) for r in members}) > 1]


def _fmt(value: Any, factor: float = 1.0) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    v = float(value) * factor
    return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"


def outcome_table(by_group: Mapping[tuple[str, str], Sequence[Mapping[str, Any]]]) -> list[str]:
    lines = ["| part | feedback | runs | " + " | ".join(OUTCOMES) + " | failed % | miss % |",
             "| --- | --- | --- |" + " --- |" * (len(OUTCOMES) + 2)]
    for (part, feedback), members in by_group.items():
        counts = {o: 0 for o in OUTCOMES}
        for r in members:
            counts[outcome(r)] = counts.get(outcome(r), 0) + 1
        failed = len(members) - counts["ok"] - counts["above_goal"]
        miss = len(members) - counts["ok"]
        lines.append(f"| {part} | {feedback} | {len(members)} | "
                     + " | ".join(str(counts[o]) for o in OUTCOMES)
                     + f" | {100 * failed / len(members):.1f} | "
                       f"{100 * miss / len(members):.1f} |")
    return lines


CLASS_LABELS = {"within_capacity": "slip, within capacity",
                 "beyond_capacity": "slip, beyond capacity", "rigid": "rigid"}


def capacity_table(by_group: Mapping[tuple[str, str], Sequence[Mapping[str, Any]]]
                   ) -> list[str]:
    """Outcomes per (part, feedback, capacity class), with the median saturation of the
    class's failed runs (a torque-limited failure saturates most of the time)."""
    lines = ["| part | feedback | draws | runs | " + " | ".join(OUTCOMES)
             + " | failed % | saturation of the failed runs, median [%] |",
             "| --- | --- | --- | --- |" + " --- |" * (len(OUTCOMES) + 2)]
    for (part, feedback), members in by_group.items():
        classes = [capacity_class(r) for r in members]
        for cls in CAPACITY_CLASSES:
            inside = [r for r, c in zip(members, classes, strict=True) if c == cls]
            if not inside:
                continue
            kinds = [outcome(r) for r in inside]
            failed = [r for r, k in zip(inside, kinds, strict=True)
                      if k not in ("ok", "above_goal")]
            sat = metric_stats(failed, "saturation_fraction").get("median") if failed else None
            lines.append(f"| {part} | {feedback} | {CLASS_LABELS[cls]} | {len(inside)} | "
                         + " | ".join(str(kinds.count(o)) for o in OUTCOMES)
                         + f" | {100 * len(failed) / len(inside):.1f} | {_fmt(sat, 100.0)} |")
    return lines


def stats_table(members: Sequence[Mapping[str, Any]], feedbacks: Sequence[str]) -> list[str]:
    """One part's metrics: median, P10, P90, worst per metric and feedback mode."""
    lines = ["| metric | feedback | n | median | P10 | P90 | worst |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for label, metric, factor in METRICS:
        for feedback in feedbacks:
            s = metric_stats([r for r in members if r.get("feedback") == feedback], metric)
            lines.append(f"| {label} | {feedback} | {s['n']} | {_fmt(s.get('median'), factor)} "
                         f"| {_fmt(s.get('p10'), factor)} | {_fmt(s.get('p90'), factor)} | "
                         f"{_fmt(s.get('worst'), factor)} |")
    return lines


def bins_of(members: Sequence[Mapping[str, Any]], key: str) -> list[tuple[str, int, int, int]]:
    """``(label, runs, misses, failures)`` per bin of ``key``: :data:`BINS` equal bins over the
    values drawn for a number, one per value for a category."""
    values = [r.get(key) for r in members]
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)
    out = []
    if numeric:
        x = np.array(values, dtype=float)
        edges = np.linspace(x.min(), x.max(), BINS + 1)
        index = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, BINS - 1)
        for b in range(BINS):
            inside = [r for r, i in zip(members, index, strict=True) if i == b]
            out.append((f"{edges[b]:.3g}-{edges[b + 1]:.3g}", *_counts(inside)))
    else:
        for value in sorted({str(v) for v in values}):
            out.append((value, *_counts([r for r in members if str(r.get(key)) == value])))
    return out


def _counts(members: Sequence[Mapping[str, Any]]) -> tuple[int, int, int]:
    kinds = [outcome(r) for r in members]
    return (len(kinds), sum(k != "ok" for k in kinds),
            sum(k not in ("ok", "above_goal") for k in kinds))


def bins_table(members: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> list[str]:
    """Per parameter, the misses (and failures) per bin: ``miss % (failed %) of n``."""
    lines = ["| parameter | " + " | ".join(f"bin {b + 1}" for b in range(BINS)) + " |",
             "| --- |" + " --- |" * BINS]
    for key in keys:
        cells = [f"{label}: {_pct(m, n)} ({_pct(f, n)}) of {n}"
                 for label, n, m, f in bins_of(members, key)]
        lines.append(f"| {key} | " + " | ".join(cells + [""] * (BINS - len(cells))) + " |")
    return lines


def _pct(k: int, n: int) -> str:
    return f"{100 * k / n:.0f} %" if n else "–"


def strongest(members: Sequence[Mapping[str, Any]], keys: Sequence[str],
              top: int = 2) -> list[str]:
    """The ``top`` parameters whose bins' miss share spreads most: one sentence each."""
    spread = []
    for key in keys:
        rates = [(m / n, label, n) for label, n, m, _ in bins_of(members, key) if n]
        if len(rates) > 1:
            lo, hi = min(rates), max(rates)
            spread.append((hi[0] - lo[0], key, lo, hi))
    spread.sort(key=lambda s: -s[0])
    return [f"`{key}`: {100 * hi[0]:.0f} % of the runs miss at {hi[1]} against "
            f"{100 * lo[0]:.0f} % at {lo[1]}" for _, key, lo, hi in spread[:top]]


def _scatter(ax: Any, members: Sequence[Mapping[str, Any]], xkey: str, ykey: str) -> None:
    for kind in OUTCOMES:
        for fidelity, marker in MARKERS.items():
            pts = [(r[xkey], r[ykey]) for r in members
                   if outcome(r) == kind and r.get("plant.fidelity") == fidelity]
            if pts:
                x, y = zip(*pts, strict=True)
                ax.scatter(x, y, s=9, c=COLOURS[kind], marker=marker, linewidths=0,
                           label=f"{kind} ({fidelity})")
    ax.set_xlabel(xkey, fontsize=7)
    ax.set_ylabel(ykey, fontsize=7)
    ax.tick_params(labelsize=6)


def write_figures(by_group: Mapping[tuple[str, str], Sequence[Mapping[str, Any]]],
                  fig_dir: Path) -> list[Path]:
    """``robustness_failure_map_<feedback>.png`` and ``robustness_rms_e_y.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for feedback in FEEDBACKS:
        present = [p for p in PARTS if (p, feedback) in by_group]
        if not present:
            continue
        fig, axes = plt.subplots(len(present), 4, figsize=(14, 3.3 * len(present)),
                                 squeeze=False)
        for row, part in zip(axes, present, strict=True):
            members = by_group[(part, feedback)]
            for ax, (xkey, ykey) in zip(row, PAIRS[part], strict=True):
                _scatter(ax, members, xkey, ykey)
            row[0].set_title(f"{part}, {feedback} feedback", fontsize=8, loc="left")
        handles, labels = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=6, fontsize=7)
        fig.suptitle(f"failure map ({feedback} feedback): outcome per run, "
                     f"goal rms e_y <= {1e3 * GOAL_RMS_E_Y_M:g} mm", fontsize=9)
        fig.tight_layout(rect=(0, 0.06, 1, 0.97))
        path = fig_dir / f"robustness_failure_map_{feedback}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    present = [p for p in PARTS if any(k[0] == p for k in by_group)]
    width = max(len(RMS_KEYS[p]) for p in present)
    fig, axes = plt.subplots(len(present), width, figsize=(3 * width, 3 * len(present)),
                             squeeze=False, sharey=True)
    for row, part in zip(axes, present, strict=True):
        for ax, key in zip(row, RMS_KEYS[part], strict=True):
            for feedback, colour, cross in zip(FEEDBACKS, ("tab:blue", "tab:gray"),
                                               ("tab:red", "tab:pink"), strict=True):
                members = by_group.get((part, feedback), [])
                for failed, style, c in ((False, ".", colour), (True, "x", cross)):
                    pts = [r for r in members if (r.get("status") != "ok") == failed]
                    ax.plot([r[key] for r in pts], [1e3 * _finite(r["rms_e_y_m"]) for r in pts],
                            style, ms=3 if not failed else 4, color=c,
                            label=f"{feedback}, failed" if failed else feedback)
            ax.axhline(1e3 * GOAL_RMS_E_Y_M, color="tab:orange", lw=0.8)
            ax.set_yscale("log")
            ax.set_xlabel(key, fontsize=7)
            ax.tick_params(labelsize=6)
        row[0].set_ylabel(f"{part}: rms e_y [mm]", fontsize=7)
    axes[0][0].legend(fontsize=6)
    fig.tight_layout()
    path = fig_dir / "robustness_rms_e_y.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [*paths, path]


def _finite(value: Any) -> float:
    return float(value) if isinstance(value, float) and math.isfinite(value) else math.nan


def _load(load: Sequence[float]) -> str:
    return " / ".join(f"{v:.1f}" for v in load)


def render(rows: Sequence[Mapping[str, Any]], meta: Meta, figures: Sequence[Path]) -> str:
    """The report's Markdown."""
    by_group = groups(rows)
    feedbacks = [f for f in FEEDBACKS if any(k[1] == f for k in by_group)]
    training = ", ".join(f"`{k}` {v}" for k, v in training_random().items())
    wrong = ", ".join(f"`{k}` {wrong_model_random()[k]}" for k in WRONG_MODEL)
    resumed = (f" ({meta.resumed} of them read back from an earlier, interrupted invocation: "
               "the wall time covers the rest)" if meta.resumed else "")
    lines = [
        "# Robustness of the product default (generated by `ductbot study robustness`; "
        "do not edit)", "",
        f"**{len(rows)} runs** of {meta.duration_s:g} s ({meta.runs_per_part} draws x "
        f"{len(PARTS)} parts x {len(feedbacks)} feedback mode(s), seed {meta.seed}){resumed}: "
        f"sweep **{meta.wall_s:.0f} s** wall + {meta.engine_start_s:.1f} s engine start, "
        f"{meta.command_s:.0f} s for the command up to the report, on {meta.workers} worker "
        f"threads (embedded `LocalCluster` unless `--scheduler`); load average (1 / 5 / 15 min) "
        f"{_load(meta.load_before)} before, {_load(meta.load_after)} after. The rows are in "
        f"`{meta.sweep_dir}/results.csv` (schema beside it, docs/sweeps.md; the command "
        "writes them again).", "",
        "**What runs.** The `default` scenario as shipped: PD-backstepping with the `product` "
        "gain set, **`feedback: localizer`** (the controller on the duct localizer, the "
        "product's default)"
        + (", and every draw again on the true pose (`truth`, the paper's setup) for "
           "comparison" if "truth" in feedbacks else "")
        + ". Metrics are of the true pose after a "
        f"{TRANSIENT_S:g} s transient (docs/metrics.md). Every run goes through the sweep "
        "engine (`ductbot sweep`'s code path, `studies/sweep.py`).", "",
        f"- **training**: the tuning study's training distribution (`tuning.yaml` "
        f"`training.random`): {training}; scenario seed 1 + draw. The controller's model "
        "follows the plant (`controller.nominal_model: false`): parameter spread the "
        "controller is told about.",
        "- **wrong_model**: the same draws (common random numbers: draw i has the same force, "
        "period, offsets, seed in both parts) with the controller's model left at the nominal "
        "parameter set (`controller.nominal_model: true`), so the drawn μ_y, c_rr and C_s "
        f"are model errors, plus {wrong} (plant mass x0.7-x1.5, c_rr widened to x0.5-x2, "
        "the ICR_x the controller assumes ±5 cm).", "",
        "**Outcome of a run.** `wall_contact`, `diverged`, `error`, `invalid`: the sweep's "
        f"failures (docs/sweeps.md); `above_goal`: finished but rms e_y > "
        f"{1e3 * GOAL_RMS_E_Y_M:g} mm (the sensing issue's goal for the localizer and the "
        "control study's for the wrong models and the bend, used for every force here); "
        "`ok` otherwise. *failed %* counts the failures, *miss %* failures and above-goal.", "",
        "## Outcomes", "", *outcome_table(by_group), "",
        "## Outcomes by what the platform can hold", "",
        "The same runs by the draw's class. *slip, beyond capacity*: the brush's lateral push "
        "F_s cos θ exceeds the most the wheels can resist, μ_y (m g + F_s sin θ), somewhere in "
        "the stroke (ρ > 1 at the stroke's largest force, Eq. 13's noise at its largest; "
        "`control_physics.stroke_push_to_capacity` with the draw's F_p, μ_y and mass): no "
        "torque law holds the path there (docs/control.md \"Lateral friction capacity\"). "
        "*rigid*: the rigid fidelity cannot slide sideways (v_y = −ICR_x ω), so the push is no "
        "limit; what limits it is the motors' torque (the skid's yaw friction grows with the "
        "loads), which the saturation of its failed runs shows. *slip, within capacity*: the "
        "draws the gains should hold.", "",
        *capacity_table(by_group), "",
    ]
    for part in PARTS:
        members = [r for (p, _), m in by_group.items() if p == part for r in m]
        if not members:
            continue
        lines += [f"## {part}: median / P10 / P90 / worst", "",
                  "Over the runs where the metric is finite, failures included; worst = "
                  "largest magnitude.", "", *stats_table(members, feedbacks), ""]
    lines += ["## Where it misses", "",
              f"Share of runs that miss (in brackets: that fail) per bin of each drawn "
              f"parameter ({BINS} equal bins over the values drawn); the table for the product's "
              "localizer feedback, the largest spreads for each feedback mode.", ""]
    for part in PARTS:
        present = [(f, by_group[(part, f)]) for f in FEEDBACKS if (part, f) in by_group]
        if not present:
            continue
        lines += [f"### {part}", ""]
        for feedback, members in present:
            found = strongest(members, varied_keys(members))
            lines.append(f"- {feedback}: largest spread "
                         + ("; ".join(found) if found else "none") + ".")
        feedback, members = present[0]
        lines += ["", f"{feedback} feedback:", "",
                  *bins_table(members, varied_keys(members)), ""]
    lines += ["## Figures", "",
              "Failure map: each run at its drawn parameters, coloured by outcome (circle: "
              "slip plant, triangle: rigid). rms e_y against the drawn parameters (log scale): "
              "failed runs as crosses, the goal as the orange line.", "",
              *[f"![{p.stem}](figures/{p.name})" for p in figures], ""]
    return "\n".join(lines)


def write(rows: Sequence[Mapping[str, Any]], meta: Meta,
          out: Path) -> tuple[Path, list[Path]]:
    """Write ``<out>/robustness.md`` and its figures; return their paths."""
    if not rows:
        raise ValueError("the robustness sweep has no rows to report")
    figures = write_figures(groups(rows), out / "figures")
    path = out / REPORT
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(render(rows, meta, figures))
    return path, figures
