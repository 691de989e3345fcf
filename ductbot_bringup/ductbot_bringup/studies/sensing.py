"""``ductbot study sensing [--out docs] [--duration S]``: the controller on real sensors.

Runs the three feedback modes (truth, wheel_odometry, localizer) x F_p in {20, 40} N x the
``default`` (straight duct, paper sine) and ``duct_bend`` scenarios, then the localizer under
four ranger faults (default, 40 N: one ranger dead (+inf), one stuck at 0.25 m, all rangers
out for 2 s, NaN readings for 2 s; the scenario keys ``sensors.ranger_fault*``), all in one
batch of the compiled closed loop (``offline.runner.run_batch``, as ``ductbot simulate``).
A second batch runs both scenarios at 40 N on the true pose and on the localizer over the
seeds ``SEEDS`` (the sensor and brush noise), and the encoder-scale calibration run (``default``
on the true pose, seed ``CALIBRATION_SEED``, not an evaluated one: true / encoder distance
after the start, what ``LocalizerParams.encoder_scale_0`` is set to).
Every tracking figure is of the truth. Writes ``<out>/sensing_study.md`` (tables) and
``<out>/figures/sensing_*.png`` (true and estimated paths with the walls, the estimate errors
and the ranges).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ductbot_bringup.offline.runner import run_batch
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.offline.scenario_schema import FEEDBACKS
from ductbot_control.core.localizer import LocalizerParams

SCENARIOS = ("default", "duct_bend")
FORCES_N = (20.0, 40.0)
TRANSIENT_S = 10.0
FAULT_START_S, FAULT_DURATION_S = 20.0, 2.0
SEEDS = (1, 2, 3, 4)
SEED_FEEDBACKS = ("truth", "localizer")
CALIBRATION_SEED = 0
CALIBRATION_START_S = 2.0  # the start's acceleration slip is not the cruise's
_WINDOW = [f"sensors.ranger_fault_start_s={FAULT_START_S}",
           f"sensors.ranger_fault_duration_s={FAULT_DURATION_S}"]
FAULTS: dict[str, list[str]] = {
    "front_left dead (+inf)": ["sensors.ranger_fault=dead",
                               "sensors.ranger_fault_ranger=front_left"],
    "rear_left stuck at 0.25 m": ["sensors.ranger_fault=stuck",
                                  "sensors.ranger_fault_ranger=rear_left",
                                  "sensors.ranger_fault_value_m=0.25"],
    "all rangers out 20-22 s": ["sensors.ranger_fault=dead", *_WINDOW],
    "NaN readings 20-22 s": ["sensors.ranger_fault=nan", *_WINDOW],
}


def _rms(a: np.ndarray | None) -> float:
    return float(np.sqrt(np.nanmean(np.square(a)))) if a is not None and a.size else math.nan


def summarise(o: Mapping[str, np.ndarray]) -> dict[str, float]:
    """True tracking and estimate figures of one run (errors after ``TRANSIENT_S``; the
    localizer's figures are NaN where it did not run: truth feedback)."""
    late = o["t_s"] > TRANSIENT_S
    dt = float(o["t_s"][1] - o["t_s"][0])

    def late_of(name: str) -> np.ndarray | None:
        return o[name][late] if name in o else None

    est_xy = (np.hypot(o["x_est_m"] - o["x_m"], o["y_est_m"] - o["y_m"]) if "x_est_m" in o
              else np.zeros_like(o["x_m"]))
    status = o.get("localizer_status")
    return {"rms_e_y_mm": 1e3 * _rms(o["e_y_m"][late]),
            "peak_e_y_mm": 1e3 * float(np.max(np.abs(o["e_y_m"][late]))),
            "est_position_rms_mm": 1e3 * _rms(est_xy[late]),
            "loc_lateral_rms_mm": 1e3 * _rms(late_of("lateral_est_error_m")),
            "loc_yaw_rms_rad": _rms(late_of("yaw_est_error_rad")),
            "wall_contact_steps": int(np.sum(o["wall_contact"])),
            "warn_s": math.nan if status is None else float(np.sum(status >= 1) * dt),
            "max_std_y_d_mm": (math.nan if "std_y_d_m" not in o
                               else 1e3 * float(np.nanmax(o["std_y_d_m"])))}


def run_study(duration_s: float) -> tuple[dict[tuple[str, float, str], Any], dict[str, Any]]:
    """Every (scenario, F_p, feedback) run and every fault run, one batch:
    ``(summary, series)`` each."""
    keys: list[Any] = []
    scenarios = []
    for name in SCENARIOS:
        for force in FORCES_N:
            for feedback in FEEDBACKS:
                keys.append((name, force, feedback))
                scenarios.append(load_scenario(name, [
                    f"brush.F_p_n={force}", f"duration_s={duration_s}", f"feedback={feedback}",
                    f"name={name}-{force:g}-{feedback}"]))
    for i, (label, overrides) in enumerate(FAULTS.items()):
        keys.append(label)
        scenarios.append(load_scenario("default", [
            "brush.F_p_n=40", f"duration_s={duration_s}", "feedback=localizer",
            f"name=fault-{i}", *overrides]))
    results = run_batch(scenarios)
    runs: dict[tuple[str, float, str], Any] = {}
    faults: dict[str, Any] = {}
    for key, result in zip(keys, results, strict=True):
        entry = (summarise(result.series), result.series)
        if isinstance(key, str):
            faults[key] = entry
        else:
            runs[key] = entry
    return runs, faults


def encoder_scale(o: Mapping[str, np.ndarray], wheel_radius_m: float,
                  start_s: float = CALIBRATION_START_S) -> float:
    """True / encoder distance after ``start_s`` [s]: the body's v_x over r (w_L + w_R) / 2
    (the driver's encoder speed), summed over the run [-]."""
    after = o["t_s"] >= start_s
    encoder = wheel_radius_m * 0.5 * (o["omega_L_radps"] + o["omega_R_radps"])
    return float(np.sum(o["v_x_mps"][after]) / np.sum(encoder[after]))


def run_seeds(duration_s: float) -> tuple[dict[tuple[str, int, str], dict[str, float]], float]:
    """Both scenarios at 40 N on the true pose and the localizer over ``SEEDS``, and the
    calibration run, one batch: ``(summary per (scenario, seed, feedback), encoder scale)``."""
    keys = [(name, seed, feedback) for name in SCENARIOS for seed in SEEDS
            for feedback in SEED_FEEDBACKS]
    scenarios = [load_scenario(name, ["brush.F_p_n=40", f"duration_s={duration_s}",
                                      f"feedback={feedback}", f"seed={seed}",
                                      f"name={name}-seed{seed}-{feedback}"])
                 for name, seed, feedback in keys]
    calibration = load_scenario("default", ["brush.F_p_n=40", f"duration_s={duration_s}",
                                            "feedback=truth", f"seed={CALIBRATION_SEED}",
                                            "name=calibration"])
    *results, cal = run_batch([*scenarios, calibration])
    scale = encoder_scale(cal.series, calibration.build_platform_params().r_m)
    return ({key: summarise(r.series) for key, r in zip(keys, results, strict=True)}, scale)


def write_figures(runs: Mapping[tuple[str, float, str], Any], fig_dir: Path) -> list[Path]:
    """Paths (true, estimated, walls) and estimate errors of the 40 N runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ductbot_bringup.offline.scenario import load_scenario as load

    fig_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in SCENARIOS:
        duct_map = load(name).build_duct_map()
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
        if duct_map is not None:
            for wall in duct_map.walls_xy():
                ax.plot(wall[:, 0], wall[:, 1], color="0.5", lw=1)
        for feedback, colour in zip(FEEDBACKS, ("k", "tab:red", "tab:blue"), strict=True):
            _, o = runs[(name, 40.0, feedback)]
            ax.plot(o["x_m"], o["y_m"], color=colour, lw=1, label=f"true, on {feedback}")
            if feedback != "truth":
                ax.plot(o["x_est_m"], o["y_est_m"], color=colour, lw=0.8, ls="--",
                        label=f"estimate ({feedback})")
            ax2.plot(o["t_s"], 1e3 * o["e_y_m"], color=colour, lw=0.8, label=feedback)
        ax.plot(o["x_r_m"], o["y_r_m"], color="tab:green", lw=0.8, ls=":", label="reference")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.legend(fontsize=7)
        ax2.set_xlabel("t [s]")
        ax2.set_ylabel("true e_y [mm]")
        ax2.legend(fontsize=7)
        fig.suptitle(f"{name}, F_p = 40 N")
        fig.tight_layout()
        path = fig_dir / f"sensing_{name}_40n.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    _, o = runs[("default", 40.0, "localizer")]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    for name in ("front_left", "rear_left", "front_right", "rear_right"):
        r = o[f"range_{name}_m"]
        ok = np.isfinite(r)
        ax.plot(o["t_s"][ok], r[ok], ".", ms=1, label=name)
    ax.set_ylabel("range [m]")
    ax.legend(fontsize=7, markerscale=8)
    ax2.plot(o["t_s"], 1e3 * o["lateral_est_error_m"], lw=0.8, label="lateral estimate error")
    ax2.plot(o["t_s"], 3e3 * o["std_y_d_m"], lw=0.8, label="3 sigma (filter)")
    ax2.plot(o["t_s"], -3e3 * o["std_y_d_m"], lw=0.8, color="tab:orange")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("[mm]")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    path = fig_dir / "sensing_default_40n_ranges.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [*paths, path]


def seed_lines(seeds: Mapping[tuple[str, int, str], Mapping[str, float]],
               scale: float) -> list[str]:
    """The seeds table and the calibration line of the report."""
    lines = ["", "## Seeds (40 N, the localizer against the true pose of the same seed)", "",
             "| scenario | seed | rms e_y mm: truth | localizer | localizer / truth | "
             "loc lateral rms mm | loc yaw rms rad | wall contact steps |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name in SCENARIOS:
        for seed in SEEDS:
            t, m = seeds[(name, seed, "truth")], seeds[(name, seed, "localizer")]
            lines.append(f"| {name} | {seed} | {t['rms_e_y_mm']:.2f} | {m['rms_e_y_mm']:.2f} | "
                         f"{m['rms_e_y_mm'] / t['rms_e_y_mm']:.2f} | "
                         f"{m['loc_lateral_rms_mm']:.2f} | {m['loc_yaw_rms_rad']:.4f} | "
                         f"{m['wall_contact_steps']} |")
    lines += ["", f"Encoder-scale calibration (`default`, 40 N, true pose, seed "
              f"{CALIBRATION_SEED}, after {CALIBRATION_START_S:g} s): true / encoder distance "
              f"{scale:.4f}; the localizer starts from `encoder_scale_0` = "
              f"{LocalizerParams().encoder_scale_0:g}."]
    return lines


def write_report(runs: Mapping[tuple[str, float, str], Any], faults: Mapping[str, Any],
                 seeds: Mapping[tuple[str, int, str], Mapping[str, float]], scale: float,
                 out: Path, duration_s: float, wall_s: float, figures: list[Path]) -> Path:
    lines = ["# Sensing study (generated by `ductbot study sensing`; do not edit)", "",
             f"{duration_s:g} s per run, slip plant, PD-backstepping, errors after "
             f"{TRANSIENT_S:g} s, all from the simulator's truth; {wall_s:.0f} s wall time. "
             "`estimate` is the pose the controller ran on vs the true pose; `loc lateral / "
             "yaw` are the localizer's errors across the duct and in heading (it runs alongside "
             "the wheel odometry too; with the truth no sensor runs: nan). One batch of the "
             "compiled closed loop (`ductbot simulate`'s). Explanations: docs/sensing.md.", "",
             "| scenario | F_p N | feedback | rms e_y mm | peak e_y mm | estimate rms mm | "
             "loc lateral rms mm | loc yaw rms rad | wall contact steps |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (name, force, feedback), (m, _) in runs.items():
        lines.append(f"| {name} | {force:g} | {feedback} | {m['rms_e_y_mm']:.1f} | "
                     f"{m['peak_e_y_mm']:.1f} | {m['est_position_rms_mm']:.1f} | "
                     f"{m['loc_lateral_rms_mm']:.2f} | {m['loc_yaw_rms_rad']:.4f} | "
                     f"{m['wall_contact_steps']} |")
    lines += ["", "## Faults (default, 40 N, controller on the localizer)", "",
              "| fault | rms e_y mm | loc lateral rms mm | loc yaw rms rad | max std y_d mm | "
              "WARN/ERROR s | wall contact steps |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for label, (m, _) in faults.items():
        lines.append(f"| {label} | {m['rms_e_y_mm']:.1f} | {m['loc_lateral_rms_mm']:.2f} | "
                     f"{m['loc_yaw_rms_rad']:.4f} | {m['max_std_y_d_mm']:.1f} | "
                     f"{m['warn_s']:.1f} | {m['wall_contact_steps']} |")
    lines += seed_lines(seeds, scale)
    lines += ["", *[f"![{p.stem}](figures/{p.name})" for p in figures], ""]
    path = out / "sensing_study.md"
    out.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))
    return path


def add_study(kinds: Any) -> None:
    """Register ``sensing`` under ``ductbot study``."""
    from ductbot_bringup.studies import study_parser

    q = study_parser(kinds, "sensing", "feedback modes and ranger faults", __doc__,
                     "sensing_study.md")
    q.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not args.duration > TRANSIENT_S:
        raise ValueError(f"--duration must be > {TRANSIENT_S:g} s, got {args.duration}")
    start = time.perf_counter()
    runs, faults = run_study(args.duration)
    seeds, scale = run_seeds(args.duration)
    wall = time.perf_counter() - start
    figures = write_figures(runs, args.out / "figures")
    report = write_report(runs, faults, seeds, scale, args.out, args.duration, wall, figures)
    print(f"wrote {report} and {len(figures)} figures "
          f"({len(runs) + len(faults) + len(seeds) + 1} runs, {wall:.0f} s)")
    return 0
