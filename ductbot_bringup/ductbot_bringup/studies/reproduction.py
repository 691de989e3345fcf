"""``ductbot study reproduction [--out docs] [--duration S]``: the paper's Sec. 4.1 study.

Then (unless ``--tune-budget 0``) the fair comparison of ``fair_reproduction``: each law tuned
with the same budget on the same training set, compared on the same held-out set, and the
claims judged again with the tuned gains.

Runs both controllers x F_p in {20, 30, 40} N (arm period 2 s) and x arm period in
{2, 1.5, 1} s (F_p = 20 N), on both plant fidelities, with ONE gain set for all runs (the
defaults of ``ductbot_control/config/controller.yaml``), as parallel batches of the one
compiled closed loop (``runner.run_batch``). Writes figures
analogous to the paper's Figs. 7-12 to ``<out>/figures/`` and ``<out>/reproduction.md`` with a
metrics table and a claims table (each Sec. 4.1 claim, our number, verdict and reason).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ductbot_bringup.cli.simulate import Progress
from ductbot_bringup.offline.metrics import compute_metrics
from ductbot_bringup.offline.runner import RunResult, batch_key, run_batch
from ductbot_bringup.offline.scenario import Scenario, load_scenario
from ductbot_bringup.studies import fair_reproduction

CONTROLLERS = ("backstepping", "pd_backstepping")
FIDELITIES = ("slip", "rigid")
FORCES_N = (20.0, 30.0, 40.0)
PERIODS_S = (2.0, 1.5, 1.0)
FORCE_PERIOD_S = 2.0
PERIOD_FORCE_N = 20.0
TRANSIENT_S = 10.0
SETTLE_BAND_M = 0.005  # docs/metrics.md default: |e - e_ss| within 5 mm
LABEL = {"backstepping": "backstepping", "pd_backstepping": "PD-backstepping"}
COLOR = {"backstepping": "tab:red", "pd_backstepping": "tab:blue"}


@dataclass(frozen=True)
class Case:
    """One study run: plant fidelity, controller, brush force F_p [N], arm period [s]."""

    fidelity: str
    controller: str
    F_p_n: float
    arm_period_s: float

    @property
    def name(self) -> str:
        return (f"{self.fidelity}-{self.controller}-F{self.F_p_n:g}N-"
                f"T{self.arm_period_s:g}s")


@dataclass(frozen=True)
class Outcome:
    """A finished case: its series, metrics and the study-only overshoot figure."""

    case: Case
    result: RunResult
    metrics: Mapping[str, Any]
    overshoot_m: float


def cases() -> list[Case]:
    """Force sweep and period sweep, both controllers and fidelities, without duplicates."""
    out: dict[Case, None] = {}
    for fid in FIDELITIES:
        for ctrl in CONTROLLERS:
            for f in FORCES_N:
                out[Case(fid, ctrl, f, FORCE_PERIOD_S)] = None
            for p in PERIODS_S:
                out[Case(fid, ctrl, PERIOD_FORCE_N, p)] = None
    return list(out)


def scenario_for(case: Case, duration_s: float, twin: bool = False,
                 gains: Mapping[str, Any] | None = None) -> Scenario:
    """The default scenario with the case's fidelity, controller, F_p and arm period; a
    ``twin`` starts on the reference pose at t = 0 (same seed): its errors are the periodic
    steady state e_ss that settling is measured against (docs/metrics.md). ``gains``
    (controller -> gains) override the paper's gains (the fair comparison's tuned ones)."""
    tuned = [f"controller.gains={json.dumps(gains[case.controller])}"] if gains else []
    s = load_scenario("default", [
        f"plant.fidelity={case.fidelity}",
        f"controller.type={case.controller}",
        "controller.gain_set=paper_read",  # the paper's laws, not the product default
        f"brush.F_p_n={case.F_p_n}",
        f"brush.arm_period_s={case.arm_period_s}",
        f"duration_s={duration_s}",
        *tuned,
    ])
    s = s.with_overrides([f"name={case.name}{'-twin' if twin else ''}"])
    if twin:
        r0 = s.build_reference().sample(0.0)
        s = s.with_overrides([f"initial_pose.x_m={float(r0.x_m)}",
                              f"initial_pose.y_m={float(r0.y_m)}",
                              f"initial_pose.yaw_rad={float(r0.yaw_rad)}"])
    return s


def overshoot(series: Mapping[str, np.ndarray]) -> float:
    """Study-only reading of the paper's "overshoot": max |e_y| after e_y first changes sign
    (the lateral error crosses the reference once the initial offset is corrected). NaN if
    e_y never crosses zero."""
    e_y = np.asarray(series["e_y_m"])
    sign0 = np.sign(e_y[0])
    crossed = np.flatnonzero(np.sign(e_y) == -sign0) if sign0 != 0 else np.arange(e_y.size)
    return float(np.max(np.abs(e_y[crossed[0]:]))) if crossed.size else float("nan")


def run_study(duration_s: float,
              gains: Mapping[str, Any] | None = None) -> dict[Case, Outcome]:
    """Run every case and its twin (one batched call) and compute metrics; settling is
    measured against the twin's errors (the periodic steady state). ``gains``: see
    :func:`scenario_for`."""
    all_cases = cases()
    scenarios = [scenario_for(c, duration_s, twin, gains) for twin in (False, True)
                 for c in all_cases]
    results = run_batch(scenarios, progress=Progress("study reproduction"))
    runs, twins = results[:len(all_cases)], results[len(all_cases):]
    transient = min(TRANSIENT_S, 0.5 * duration_s)
    return {
        c: Outcome(c, r, compute_metrics(r.series, transient_s=transient,
                                         settle_band_m=SETTLE_BAND_M,
                                         steady_state=twin.series), overshoot(r.series))
        for c, r, twin in zip(all_cases, runs, twins, strict=True)
    }


# ----------------------------------------------------------------------------- figures
def _figure_grid(
    outcomes: Mapping[Case, Outcome],
    fidelity: str,
    sweep: str,
    panels: Sequence[Panel],
    title: str,
    path: Path,
    hline: float | None = None,
) -> Path:
    """One row per sweep value (F_p or period), one column per panel; both controllers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    values = FORCES_N if sweep == "force" else PERIODS_S
    fig, axes = plt.subplots(len(values), len(panels), figsize=(max(4.2 * len(panels), 7.0), 6.6),
                             sharex=True, squeeze=False)
    for row, value in enumerate(values):
        for ctrl in CONTROLLERS:
            case = (Case(fidelity, ctrl, value, FORCE_PERIOD_S) if sweep == "force"
                    else Case(fidelity, ctrl, PERIOD_FORCE_N, value))
            series = outcomes[case].result.series
            t = series["t_s"]
            for col, (_, extract, styles) in enumerate(panels):
                for y, style in zip(extract(series), styles, strict=True):
                    axes[row, col].plot(t, y, style, color=COLOR[ctrl], lw=0.8,
                                        label=LABEL[ctrl] if style == styles[0] else None)
        tag = f"F_p = {value:g} N" if sweep == "force" else f"period = {value:g} s"
        for col, (ylabel, _, _) in enumerate(panels):
            ax = axes[row, col]
            ax.set_ylabel(f"{ylabel}\n({tag})", fontsize=8)
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            if hline is not None:
                for sgn in (1, -1):
                    ax.axhline(sgn * hline, color="k", ls=":", lw=0.8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]", fontsize=8)
    axes[0, 0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{title} ({fidelity} plant)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


Extract = Callable[[Mapping[str, np.ndarray]], Sequence[np.ndarray]]
Panel = tuple[str, Extract, Sequence[str]]


def _mm(name: str) -> Extract:
    return lambda s: [1e3 * s[name]]


def write_figures(outcomes: Mapping[Case, Outcome], fig_dir: Path) -> list[Path]:
    """Figs. 7-12 analogues for each fidelity; returns the PNG paths."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for fid in FIDELITIES:
        tau: Panel = ("τ_L solid, τ_R dashed [N m]",
               lambda s: [s["tau_L_nm"], s["tau_R_nm"]], ("-", "--"))
        pos: list[Panel] = [("e_x [mm]", _mm("e_x_m"), ("-",)), ("e_y [mm]", _mm("e_y_m"), ("-",))]
        vel: list[Panel] = [("v_r - v_x [mm/s]", _mm("e_v_r_mps"), ("-",)),
               ("omega_r - omega [rad/s]", lambda s: [s["e_omega_r_radps"]], ("-",))]
        icr: list[Panel] = [("ICR_x [m]", lambda s: [s["icr_x_m"]], ("-",)),
               ("slip ratio wheel 1 (FL)", lambda s: [s["slip_1"]], ("-",))]
        specs: list[tuple[str, str, list[Panel], str, float | None]] = [
            ("fig7_torques", "force", [tau], "Motor torques vs brush force (cf. Fig. 7)", 0.95),
            ("fig8_position_errors", "force", pos, "Position errors vs brush force (cf. Fig. 8)",
             None),
            ("fig9_velocity_errors", "force", vel, "Velocity errors vs brush force (cf. Fig. 9)",
             None),
            ("fig10_icr_slip", "force", icr, "ICR_x and front-left slip (cf. Fig. 10)", None),
            ("fig11_position_errors_period", "period", pos,
             "Position errors vs arm period, 20 N (cf. Fig. 11)", None),
            ("fig12_velocity_errors_period", "period", vel,
             "Velocity errors vs arm period, 20 N (cf. Fig. 12)", None),
        ]
        for stem, sweep, panels, title, hline in specs:
            paths.append(_figure_grid(outcomes, fid, sweep, panels, title,
                                      fig_dir / f"{stem}_{fid}.png", hline))
    return paths


# ----------------------------------------------------------------------------- tables
def _dtau_rms(o: Outcome) -> float:
    s = o.result.series
    return float(np.sqrt(np.mean((s["tau_R_nm"] - s["tau_L_nm"]) ** 2)))


def _f(value: Any, scale: float = 1.0, spec: str = ".1f") -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    v = float(value) * scale
    if math.isinf(v):
        return "never"
    if math.isnan(v):
        return "n/a"
    return format(v, spec)


def metrics_table(outcomes: Mapping[Case, Outcome]) -> str:
    """Markdown table, one row per case."""
    head = ["plant", "controller", "F_p [N]", "period [s]", "peak \\|e_y\\| [mm]",
            "overshoot [mm]", "rms e_y [mm]", "settling [s]", "rms v_r−v_x [mm/s]",
            "rms ω_r−ω [rad/s]", "sat, whole run [%]", "rms τ_R−τ_L [N m]", "mean \\|slip\\|",
            "max \\|slip\\|", "ICR_x median (range) [m]", "wall"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for c, o in outcomes.items():
        m = o.metrics
        icr = (f"{_f(m['icr_x_median_m'], 1, '.3f')} ({_f(m['icr_x_min_m'], 1, '.3f')} … "
               f"{_f(m['icr_x_max_m'], 1, '.3f')})")
        cells = [c.fidelity, LABEL[c.controller], f"{c.F_p_n:g}", f"{c.arm_period_s:g}",
                 _f(m["peak_abs_e_y_m"], 1e3), _f(o.overshoot_m, 1e3),
                 _f(m["rms_e_y_m"], 1e3, ".2f"), _f(m["settling_time_s"]),
                 _f(m["rms_e_v_r_mps"], 1e3, ".2f"), _f(m["rms_e_omega_r_radps"], 1, ".4f"),
                 _f(m["saturation_fraction"], 100), f"{_dtau_rms(o):.3f}",
                 _f(m["mean_abs_slip"], 1, ".3f"), _f(m["max_abs_slip"], 1, ".3f"), icr,
                 _f(m["wall_contact_any"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(outcomes: Mapping[Case, Outcome], out_dir: Path, duration_s: float,
                 wall_s: float, figures: Sequence[Path]) -> Path:
    """``<out>/reproduction.md``: setup, claims per fidelity, metrics table, figure links."""
    from ductbot_bringup.studies.reproduction_claims import claims_table, evaluate_claims

    gains = load_scenario("default", ["controller.gain_set=paper_read"]).build_controller_gains()
    groups = len({batch_key(o.result.scenario) for o in outcomes.values()})
    parts = [
        "# Reproduction of the paper's numerical study (Sec. 4.1)",
        "",
        "Generated by `ductbot study reproduction` — do not edit by hand; rerun it.",
        "",
        "## Setup",
        f"- Scenario `default` (paper sine X_r = v_r t, Y_r = 0.2 sin(2π t / 60), v_r = 0.05 m/s, "
        f"start (−0.02 m, 0.05 m)), {duration_s:g} s per run, 100 Hz control, 1 kHz physics.",
        "- Both controllers × F_p ∈ {20, 30, 40} N (arm period 2 s) and × arm period ∈ "
        "{2, 1.5, 1} s (F_p = 20 N), on both plant fidelities (`slip`, `rigid`).",
        "- **One gain set for every run**: the defaults of "
        "`ductbot_control/config/controller.yaml`, ICR_x fixed at 0 in the controller:",
        *(f"  - `{name}`: `{json.dumps(section)}`" for name, section in gains.items()
          if name in CONTROLLERS),
        "- Platform parameter set `default` (`ductbot_control/config/platform.yaml`); nothing "
        "was tuned to match the paper.",
        f"- Metrics: docs/metrics.md (transient {min(TRANSIENT_S, 0.5 * duration_s):g} s, "
        f"settling: |e − e_ss| within {1e3 * SETTLE_BAND_M:g} mm for good, e_ss from a twin run "
        "that starts on the reference (same seed); unstable = growth or divergence, never a "
        "bounded error). *Overshoot* (study only): max |e_y| after "
        "e_y first crosses zero (the paper never defines it).",
        f"- {len(outcomes)} runs and as many twins in {groups} parallel batch(es) of the "
        "compiled closed loop "
        "(`runner.run_batch`: every parameter may differ inside a batch), "
        f"{wall_s:.0f} s wall time.",
        "",
    ]
    for fid in FIDELITIES:
        parts += [f"## Claims — {fid} plant", "", claims_table(evaluate_claims(outcomes, fid)),
                  ""]
    parts += ["## Metrics", "", metrics_table(outcomes), "", "## Figures", ""]
    parts += [f"![{p.stem}](figures/{p.name})" for p in figures]
    path = out_dir / "reproduction.md"
    path.write_text("\n".join(parts) + "\n")
    return path


# ----------------------------------------------------------------------------- CLI
def add_study(kinds: Any) -> None:
    """Register ``reproduction`` under ``ductbot study``."""
    from ductbot_bringup.studies import study_parser

    q = study_parser(kinds, "reproduction", "reproduce the paper's Sec. 4.1 study", __doc__,
                     "reproduction.md")
    fair_reproduction.add_arguments(q)
    q.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not args.duration > 0.0:
        raise ValueError(f"--duration must be > 0, got {args.duration}")
    fair_reproduction.check_arguments(args)
    start = time.perf_counter()
    outcomes = run_study(args.duration)
    wall = time.perf_counter() - start
    figures = write_figures(outcomes, args.out / "figures")
    report = write_report(outcomes, args.out, args.duration, wall, figures)
    if args.tune_budget:
        fair_reproduction.append_to(report, args, outcomes)
    print(f"wrote {report} and {len(figures)} figures ({len(outcomes)} runs, {wall:.0f} s)")
    return 0
