"""``ductbot study control [--out docs] [--duration S]``: holding the duct path while brushing.

The goal table of issue 9 for the paper's laws (Eq. 16 as read, Eq. 18 as printed and as read)
and the product default (``product`` gain set: Eq. 18 as read, creep-tuned lateral loop,
integral), on the slip plant with the true pose fed back, at arm periods 2, 1.5 and 1 s: rms
e_y at 40 / 20 N, the bias mean e_y, rms e_x, settling to the periodic steady state (from a twin
run that starts on the reference), saturation after the transient, the wrong-model cases (mass
+50 %, c_rr x2, mu_y -/+30 %, ICR_x offset in the controller's model) and ``duct_bend`` at 40 N
(its clothoid-eased reference and the exact arc). Plus a sensitivity table of the plant's
regularisation constants. Every run goes through one ``run_batch`` call (one parallel batch
per duration). Writes ``<out>/control-study.md`` and ``<out>/figures/control_*.png``; metrics
as in docs/metrics.md. The creep-slope, lateral friction capacity and sliding-crab tables come from
``studies.control_physics``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ductbot_bringup.cli.simulate import Progress
from ductbot_bringup.offline.metrics import compute_metrics
from ductbot_bringup.offline.runner import RunResult, run_batch
from ductbot_bringup.offline.scenario import Scenario, load_scenario
from ductbot_bringup.studies.control_physics import creep_slope, push_to_capacity, stroke_slide

# label -> (controller.type, controller.gain_set)
LAWS: dict[str, tuple[str, str]] = {
    "BS (Eq. 16, read)": ("backstepping", "paper_read"),
    "PD as printed": ("pd_backstepping", "paper_printed"),
    "PD as read": ("pd_backstepping", "paper_read"),
    "product": ("pd_backstepping", "product"),
}
PERIODS_S = (2.0, 1.5, 1.0)
TRANSIENT_S = 10.0
M_KG, C_RR, MU_Y = 7.823, 0.025, 0.3  # platform.yaml defaults the wrong models scale
WRONG_MODELS: dict[str, tuple[str, ...]] = {
    "mass +50 %": (f"plant.overrides.m_kg={1.5 * M_KG}", "controller.nominal_model=true"),
    "c_rr x2": (f"plant.overrides.c_rr={2 * C_RR}", "controller.nominal_model=true"),
    "mu_y -30 %": (f"plant.overrides.mu_y={0.7 * MU_Y}", "controller.nominal_model=true"),
    "mu_y +30 %": (f"plant.overrides.mu_y={1.3 * MU_Y}", "controller.nominal_model=true"),
    "ICR_x +5 cm (model)": ("controller.icr_x_m=0.05",),
}
# plant constants that set the slip and the creep (plant only: the controller keeps the model)
SENSITIVITY: dict[str, tuple[float, float]] = {
    "v_slip_reg_mps": (0.1, 0.3), "v_sy_mps": (0.0025, 0.0075), "mu_y": (0.15, 0.45),
    "C_s": (2.5, 7.5),
}
# plant mu_y the product runs with a model that KNOWS it (lateral friction capacity table)
MU_KNOWN = (0.25, 0.23, 0.21)
G_MPS2 = 9.81
GOALS = {"rms_40": 4.0, "rms_20": 3.0, "bias": 1.0, "rms_x": 1.0, "settle": 8.0, "sat": 1.0,
         "wrong": 6.0, "bend": 6.0}


@dataclass(frozen=True)
class Case:
    """One run: law label, arm period, brush force, what is varied and whether it is a twin."""

    law: str
    period_s: float
    F_p_n: float
    # nominal | twin | a WRONG_MODELS key | duct_bend | duct_bend_exact | sens:KEY=V | mu:V
    variant: str = "nominal"
    base: str = "default"


def _overrides(case: Case, duration_s: float) -> list[str]:
    ctype, gain_set = LAWS[case.law]
    out = [f"controller.type={ctype}", f"controller.gain_set={gain_set}",
           f"brush.F_p_n={case.F_p_n}", f"brush.arm_period_s={case.period_s}",
           "feedback=truth"]  # issue 9's goals are for the true pose fed back
    # duct_bend's path takes 80 s at 0.05 m/s: its runs last 4/3 of the others
    out.append(f"duration_s={duration_s * (4.0 / 3.0 if case.base == 'duct_bend' else 1.0)}")
    if case.variant in WRONG_MODELS:
        out += WRONG_MODELS[case.variant]
    if case.variant == "duct_bend_exact":  # the duct's exact arc, its curvature steps unsmoothed
        out.append("reference.transition_m=0")
    if case.variant.startswith("mu:"):  # the plant's mu_y, known to the controller's model
        out.append(f"plant.overrides.mu_y={case.variant[3:]}")
    if case.variant.startswith("sens:"):
        key, value = case.variant[5:].split("=")
        out += [f"plant.overrides.{key}={value}", "controller.nominal_model=true"]
    return out


def scenario_for(case: Case, duration_s: float) -> Scenario:
    """The case's scenario; a twin starts on the reference pose at t = 0 (same seed)."""
    s = load_scenario(case.base, _overrides(case, duration_s))
    if case.variant == "twin":
        r0 = s.build_reference().sample(0.0)
        s = s.with_overrides([f"initial_pose.x_m={float(r0.x_m)}",
                              f"initial_pose.y_m={float(r0.y_m)}",
                              f"initial_pose.yaw_rad={float(r0.yaw_rad)}"])
    return s


def cases(periods: Sequence[float] = PERIODS_S) -> list[Case]:
    """Every run of the study, without duplicates."""
    out = []
    for law in LAWS:
        for T in periods:
            out += [Case(law, T, 40.0), Case(law, T, 40.0, "twin"), Case(law, T, 20.0),
                    Case(law, T, 40.0, "duct_bend", base="duct_bend"),
                    Case(law, T, 40.0, "duct_bend_exact", base="duct_bend")]
            out += [Case(law, T, 40.0, w) for w in WRONG_MODELS]
        for key, values in SENSITIVITY.items():
            out += [Case(law, 2.0, 40.0, f"sens:{key}={v}") for v in values]
    out += [Case("product", 2.0, 40.0, f"mu:{mu:g}") for mu in MU_KNOWN]
    return out


def run_study(duration_s: float, periods: Sequence[float] = PERIODS_S,
              progress: Progress | None = None) -> dict[Case, tuple[RunResult, dict[str, Any]]]:
    """Run every case in one ``run_batch`` call; metrics with the twin's e_ss for settling."""
    all_cases = cases(periods)
    results = run_batch([scenario_for(c, duration_s) for c in all_cases], progress=progress)
    by_case = dict(zip(all_cases, results, strict=True))
    transient = min(TRANSIENT_S, 0.5 * duration_s)
    out = {}
    for c, r in by_case.items():
        twin = by_case.get(Case(c.law, c.period_s, c.F_p_n, "twin")) if c.variant == "nominal" \
            else None
        out[c] = (r, compute_metrics(r.series, transient_s=transient,
                                     steady_state=None if twin is None else twin.series))
    return out


def steady_saturation(result: RunResult, transient_s: float) -> float:
    """Fraction of the samples after the transient with either motor saturated."""
    s = result.series
    steady = s["t_s"] >= s["t_s"][0] + transient_s
    sat = (s["sat_L"] > 0.5) | (s["sat_R"] > 0.5)
    return float(np.mean(sat[steady])) if np.any(steady) else float("nan")


def _mm(value: Any) -> str:
    if value is None or not np.isfinite(value):
        return "–"
    return "> 1000" if abs(value) > 1.0 else f"{1e3 * value:.1f}"  # > 1 m: it left the duct


def _mark(value: float, goal: float) -> str:
    return "" if not np.isfinite(value) else (" ✓" if value <= goal else " ✗")


def goal_table(outcomes: Mapping[Case, tuple[RunResult, dict[str, Any]]], period_s: float,
               transient_s: float) -> str:
    """The issue's goal table, one column per law, at one arm period."""
    def m(law: str, variant: str = "nominal", F: float = 40.0) -> dict[str, Any]:
        return outcomes[Case(law, period_s, F, variant,
                             "duct_bend" if variant.startswith("duct_bend") else "default")][1]

    def res(law: str) -> RunResult:
        return outcomes[Case(law, period_s, 40.0)][0]

    rows: list[tuple[str, list[str]]] = []
    for label, fn in (
        (f"rms e_y at 40 / 20 N [mm] (goal ≤ {GOALS['rms_40']:g} / ≤ {GOALS['rms_20']:g})",
         lambda L: f"{_mm(m(L)['rms_e_y_m'])}{_mark(1e3 * m(L)['rms_e_y_m'], GOALS['rms_40'])}"
                   f" / {_mm(m(L, F=20.0)['rms_e_y_m'])}"
                   f"{_mark(1e3 * m(L, F=20.0)['rms_e_y_m'], GOALS['rms_20'])}"),
        (f"mean e_y (bias) at 40 N [mm] (goal \\|·\\| ≤ {GOALS['bias']:g})",
         lambda L: f"{_mm(m(L)['mean_e_y_m'])}{_mark(abs(1e3 * m(L)['mean_e_y_m']), 1.0)}"),
        (f"rms e_x at 40 N [mm] (goal ≤ {GOALS['rms_x']:g})",
         lambda L: f"{_mm(m(L)['rms_e_x_m'])}{_mark(1e3 * m(L)['rms_e_x_m'], 1.0)}"),
        (f"settling to the periodic steady state [s] (goal ≤ {GOALS['settle']:g})",
         lambda L: ("never" if not m(L)["settled"] else f"{m(L)['settling_time_s']:.1f}"
                    + _mark(m(L)["settling_time_s"], GOALS["settle"]))),
        (f"saturated samples after the transient at 40 N [%] (goal ≤ {GOALS['sat']:g})",
         lambda L: f"{100 * steady_saturation(res(L), transient_s):.2f}"
                   f"{_mark(100 * steady_saturation(res(L), transient_s), GOALS['sat'])}"),
        ("unstable (growth or divergence) at 40 N", lambda L: "yes" if m(L)["unstable"] else "no"),
    ):
        rows.append((label, [fn(law) for law in LAWS]))
    for w in WRONG_MODELS:
        rows.append((f"{w}: rms e_y [mm], wall contact (goal ≤ {GOALS['wrong']:g}, none)",
                     [_wrong_cell(m(law, w)) for law in LAWS]))
    for variant, what in (("duct_bend", "clothoid-eased reference (the scenario's)"),
                          ("duct_bend_exact", "exact arc (`reference.transition_m=0`)")):
        rows.append((f"duct_bend at 40 N, {what}: rms / peak e_y [mm], wall contact (goal ≤ "
                     f"{GOALS['bend']:g}, none); rms while the reference moves",
                     [_bend_cell(m(L, variant), outcomes[Case(L, period_s, 40.0, variant,
                                                               'duct_bend')][0], transient_s)
                      for L in LAWS]))
    head = "| figure | " + " | ".join(LAWS) + " |"
    sep = "| --- |" + " --- |" * len(LAWS)
    return "\n".join([head, sep, *(f"| {lab} | " + " | ".join(c) + " |" for lab, c in rows)])


def _bend_cell(metrics: Mapping[str, Any], result: RunResult, transient_s: float) -> str:
    """Whole-run rms / peak, wall contact, goal mark, and the rms while v_r > 0 (after the
    path's end the reference stands still and the brush pushes a platform that cannot steer)."""
    s = result.series
    moving = (s["t_s"] >= s["t_s"][0] + transient_s) & (s["v_r_mps"] > 0.0)
    rms_moving = float(np.sqrt(np.mean(s["e_y_m"][moving] ** 2))) if np.any(moving) \
        else float("nan")
    contact = bool(metrics["wall_contact_any"])
    ok = 1e3 * metrics["rms_e_y_m"] <= GOALS["bend"] and not contact
    return (f"{_mm(metrics['rms_e_y_m'])} / {_mm(metrics['peak_abs_e_y_m'])}, "
            f"{'contact' if contact else 'none'}{' ✓' if ok else ' ✗'}; {_mm(rms_moving)}")


def _wrong_cell(metrics: Mapping[str, Any]) -> str:
    contact = "contact" if metrics["wall_contact_any"] else "none"
    value = 1e3 * metrics["rms_e_y_m"]
    ok = value <= GOALS["wrong"] and not metrics["wall_contact_any"]
    return f"{_mm(metrics['rms_e_y_m'])}, {contact}{' ✓' if ok else ' ✗'}"


def sensitivity_table(outcomes: Mapping[Case, tuple[RunResult, dict[str, Any]]]) -> str:
    """rms e_y and mean |slip| at 40 N, T = 2 s, as each plant constant moves ±50 %."""
    laws = ("PD as read", "product")
    head = ("| plant constant (default) | value | " + " | ".join(
        f"{law}: rms e_y [mm] / mean \\|slip\\|" for law in laws) + " |")
    lines = [head, "| --- | --- |" + " --- |" * len(laws)]
    defaults = {"v_slip_reg_mps": 0.2, "v_sy_mps": 0.005, "mu_y": 0.3, "C_s": 5.0}
    base = {law: outcomes[Case(law, 2.0, 40.0)][1] for law in laws}
    lines.append("| (all at default) | – | " + " | ".join(
        f"{_mm(base[law]['rms_e_y_m'])} / {base[law]['mean_abs_slip']:.3f}" for law in laws)
        + " |")
    for key, values in SENSITIVITY.items():
        for v in values:
            cells = []
            for law in laws:
                mm = outcomes[Case(law, 2.0, 40.0, f"sens:{key}={v}")][1]
                cells.append(f"{_mm(mm['rms_e_y_m'])} / {mm['mean_abs_slip']:.3f}")
            lines.append(f"| `{key}` ({defaults[key]:g}) | {v:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def friction_table(outcomes: Mapping[Case, tuple[RunResult, dict[str, Any]]],
                   transient_s: float) -> str:
    """Push-to-capacity ratio (control_physics) and the product's result at 40 N, T = 2 s,
    for the plant's mu_y; the controller's model knows mu_y except in the wrong-model row."""
    m_kg = load_scenario("default").build_platform_params().m_kg
    rows = [("0.3 (default)", Case("product", 2.0, 40.0), MU_Y)]
    rows += [(f"{mu:g}", Case("product", 2.0, 40.0, f"mu:{mu:g}"), mu) for mu in MU_KNOWN]
    rows.append((f"{0.7 * MU_Y:g}, model keeps 0.3 (mu_y -30 %)",
                 Case("product", 2.0, 40.0, "mu_y -30 %"), 0.7 * MU_Y))
    lines = ["| plant mu_y | max push / capacity | samples with push > capacity [%] | "
             "product: rms e_y [mm] | wall contact |", "| --- | --- | --- | --- | --- |"]
    for label, case, mu in rows:
        result, metrics = outcomes[case]
        rho_max, over = push_to_capacity(result.series, mu, m_kg, G_MPS2, transient_s)
        lines.append(f"| {label} | {rho_max:.2f} | {100 * over:.0f} | "
                     f"{_mm(metrics['rms_e_y_m'])} | "
                     f"{'yes' if metrics['wall_contact_any'] else 'no'} |")
    return "\n".join(lines)


def crab_table(outcomes: Mapping[Case, tuple[RunResult, dict[str, Any]]],
               periods: Sequence[float], transient_s: float) -> str:
    """The slide a constant crab angle would have to carry at mu_y -30 % (``stroke_slide`` at
    Eq. 13's mean and largest draw) next to what the product does there (docs/control.md,
    "Sliding crab")."""
    scenario = load_scenario("default")
    platform = scenario.build_platform_params()
    platform = dataclasses.replace(platform, mu_y=0.7 * platform.mu_y)
    v_r = float(scenario.reference.get("v_r_mps", 0.05))
    lines = ["| arm period [s] | mean slide v̄_y [mm/s] (r_n 0.5 / 1) | crab angle [°] | "
             "rms e_y, crab held [mm] | product: rms e_y [mm] | product: mean v_y, mean \\|ω\\| "
             "[mm/s, rad/s] |", "| --- | --- | --- | --- | --- | --- |"]
    for T in periods:
        brush = dataclasses.replace(scenario.brush, F_p_n=40.0, arm_period_s=T)
        mean, worst = (stroke_slide(brush, platform, v_r, r_n) for r_n in (0.5, 1.0))
        result, metrics = outcomes[Case("product", T, 40.0, "mu_y -30 %")]
        s = result.series
        steady = s["t_s"] >= s["t_s"][0] + transient_s
        lines.append(
            f"| {T:g} | {1e3 * mean.mean_v_y_mps:.1f} / {1e3 * worst.mean_v_y_mps:.1f} | "
            f"{np.degrees(mean.crab_angle_rad):.0f} / {np.degrees(worst.crab_angle_rad):.0f} | "
            f"{_mm(mean.crab_rms_e_y_m)} / {_mm(worst.crab_rms_e_y_m)} | "
            f"{_mm(metrics['rms_e_y_m'])} | {1e3 * np.mean(s['v_y_mps'][steady]):.0f}, "
            f"{np.mean(np.abs(s['omega_radps'][steady])):.2f} |")
    return "\n".join(lines)


def creep_lines(outcomes: Mapping[Case, tuple[RunResult, dict[str, Any]]],
                transient_s: float) -> list[str]:
    """The creep slope of each law's 40 N, T = 2 s run and its k3/k2 (docs/control.md)."""
    lines = []
    for law in ("PD as read", "product"):
        result = outcomes[Case(law, 2.0, 40.0)][0]
        v0, slope, r = creep_slope(result.series, 2.0, transient_s)
        kp = result.scenario.build_controller_gains()["pd_backstepping"]["kp"]
        lines.append(f"- {law}: v_y = {1e3 * v0:.1f} mm/s {slope:+.3f} m · |ω| (per arm period, "
                     f"r = {r:.2f}); k3/k2 = {kp[2] / kp[1]:.3f} m")
    return lines


COLORS = {"BS (Eq. 16, read)": "tab:red", "PD as printed": "tab:gray", "PD as read": "tab:blue",
          "product": "tab:green"}


def write_figures(outcomes: Mapping[Case, tuple[RunResult, dict[str, Any]]],
                  fig_dir: Path) -> list[Path]:
    """e_y and e_x over time per law (40 N, each period) and the duct bend at 40 N."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    periods = sorted({c.period_s for c in outcomes}, reverse=True)
    for variant, name in (("nominal", "control_errors_40n"), ("duct_bend", "control_duct_bend")):
        fig, axes = plt.subplots(len(periods), 2, figsize=(11, 2.6 * len(periods)),
                                 squeeze=False, sharex=True)
        for i, T in enumerate(periods):
            for law in LAWS:
                base = "duct_bend" if variant == "duct_bend" else "default"
                s = outcomes[Case(law, T, 40.0, variant, base)][0].series
                for j, col in enumerate(("e_y_m", "e_x_m")):
                    y = np.clip(1e3 * s[col], -60.0, 60.0)  # a diverging law leaves the axes
                    axes[i][j].plot(s["t_s"], y, color=COLORS[law], lw=0.8, label=law)
            for j, col in enumerate(("e_y [mm]", "e_x [mm]")):
                axes[i][j].set_ylabel(f"{col}, T = {T:g} s")
                axes[i][j].axhline(0.0, color="k", lw=0.5)
                axes[i][j].set_ylim(-60.0, 60.0)
        axes[0][0].legend(fontsize=7, loc="upper right")
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        fig.suptitle(f"{'duct_bend' if variant == 'duct_bend' else 'default'} scenario, 40 N, "
                     "slip plant, true pose (clipped at ±60 mm)")
        fig.tight_layout()
        path = fig_dir / f"{name}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def write_report(outcomes: Mapping[Case, tuple[RunResult, dict[str, Any]]], out_dir: Path,
                 duration_s: float, wall_s: float, figures: Sequence[Path]) -> Path:
    """``<out>/control-study.md``."""
    transient = min(TRANSIENT_S, 0.5 * duration_s)
    periods = sorted({c.period_s for c in outcomes}, reverse=True)
    parts = [
        "# Control study: holding the duct path while brushing (issue 9)", "",
        "Regenerate with `./ductbot study control` (this file and `figures/control_*.png`). "
        f"{len(outcomes)} runs of {duration_s:g} s (`duct_bend`: {4 * duration_s / 3:g} s), one "
        f"`run_batch` call, {wall_s:.0f} s wall time.", "",
        "Setup: slip plant, true pose fed back, the `default` scenario (paper sine, paper start "
        "offset (−0.02 m, 0.05 m), 100 Hz control) with the brush force and arm period of "
        f"each row; metrics after the {transient:g} s transient (docs/metrics.md). Settling: "
        "|e − e_ss| within 5 mm for good, e_ss from a twin run that starts on the reference "
        "(same seed). Wrong models: the plant gets the change, the controller keeps the "
        "nominal model (`controller.nominal_model`); ICR_x: the controller's model assumes "
        "ICR_x = +5 cm, the plant is unchanged. `duct_bend`: its reference eased by clothoids "
        "(the scenario's `reference.transition_m`), and the exact arc with curvature steps "
        "(`transition_m = 0`; docs/control.md \"References\"). Laws: `BS` = Eq. (16) (gain "
        "set `paper_read`), `PD as printed` = Eq. (18) with one k_p and the 5 and 1/4 factors "
        "(`paper_printed`), `PD as read` = Eq. (18') (`paper_read`), `product` = Eq. (18') "
        "with the lateral loop tuned for the creep coupling + integral action (`product`, "
        "docs/control.md \"Product default\"), here with its true-pose gains "
        "(`feedback_overrides.truth`: kp_y, kp_φ, kd_y, kd_φ, ki_y; docs/control.md \"Gains "
        "per feedback mode\", \"Round 3\"). ✓/✗: the issue's goal met or not.", "",
    ]
    for T in periods:
        parts += [f"## Arm period {T:g} s", "", goal_table(outcomes, T, transient), ""]
    parts += ["## Figures", "", *(f"![{p.stem}](figures/{p.name})" for p in figures), "",
              "## Sensitivity to the plant's regularisation constants (40 N, T = 2 s)", "",
              "Each constant moved ±50 % in the plant only (the controller keeps the nominal "
              "model); mean |slip| over the four wheels after the transient.", "",
              sensitivity_table(outcomes), "",
              "## Creep coupling (40 N, T = 2 s)", "",
              "The lateral creep grows with the yaw rate; in left turns the lateral loop's "
              "damping term is v_r (k3 − |s| k2), so it needs k3/k2 > |s| (docs/control.md, "
              "\"Creep coupling\"):", "", *creep_lines(outcomes, transient), "",
              "## Lateral friction capacity (product, 40 N, T = 2 s)", "",
              "The brush's lateral push F_s cos θ against the most the wheels can resist, "
              "μ_y (m g + F_s sin θ); above 1 the platform slides sideways whatever its "
              "torques do (docs/control.md).", "", friction_table(outcomes, transient), "",
              "## Sliding crab: what a heading into the push could hold (μ_y −30 %, 40 N)", "",
              "No torque acts on the body's lateral motion; a heading turned into the push by "
              "the crab angle asin(−v̄_y / v_r) lets the path's motion carry the mean slide "
              "v̄_y. With that angle held (ω = 0) the slide's fluctuation within the stroke "
              "stays in e_y: the bound below (`control_physics.stroke_slide`), against the "
              "product's run (docs/control.md, \"Sliding crab\").", "",
              crab_table(outcomes, periods, transient), ""]
    path = out_dir / "control-study.md"
    out_dir.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts) + "\n")
    return path


def add_study(kinds: Any) -> None:
    """Register ``control`` under ``ductbot study``."""
    from ductbot_bringup.studies import study_parser

    q = study_parser(kinds, "control", "disturbance rejection and the paper's laws (issue 9)",
                     __doc__, "control-study.md")
    q.add_argument("--periods", type=str, default="2,1.5,1",
                   help="arm periods [s], comma-separated (default 2,1.5,1)")
    q.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not args.duration > 0.0:
        raise ValueError(f"--duration must be > 0, got {args.duration}")
    try:
        periods = tuple(float(p) for p in str(args.periods).split(","))
    except ValueError:
        raise ValueError(f"--periods must be comma-separated numbers, got {args.periods!r}") \
            from None
    if 2.0 not in periods or not all(np.isfinite(p) and p > 0.0 for p in periods):
        raise ValueError(f"--periods must be > 0 and include 2 (the sensitivity runs), "
                         f"got {args.periods!r}")
    start = time.perf_counter()
    outcomes = run_study(args.duration, periods, Progress("study control"))
    wall = time.perf_counter() - start
    figures = write_figures(outcomes, args.out / "figures")
    report = write_report(outcomes, args.out, args.duration, wall, figures)
    print(f"wrote {report} and {len(figures)} figures ({len(outcomes)} runs, {wall:.0f} s)")
    return 0
