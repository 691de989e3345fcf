"""``ductbot study robustness [--out docs] [--duration S] [--runs N] [--seed S] [--no-truth]``:
how robust the product default is, on the sweep engine.

The ``default`` scenario as shipped (PD-backstepping, ``product`` gain set, ``feedback:
localizer``) over two Monte-Carlo parts, each with ``--runs`` draws per feedback mode
(localizer, and the true pose unless ``--no-truth``):

- ``training``: the tuning study's training distribution (``tuning.yaml`` ``training.random``:
  brush force, arm period, the plant's μ_y, c_rr, C_s, initial offsets, both fidelities) with
  the scenario seeds; the controller's model follows the plant (``nominal_model: false``).
- ``wrong_model``: the same draws with the controller's model left at the nominal parameter set
  (``controller.nominal_model: true``), so the plant's μ_y, c_rr and C_s are model errors, plus
  the plant mass and the ICR_x the controller assumes (:data:`WRONG_MODEL`, ranges relative to
  the nominal parameter set; c_rr widened to x0.5-x2).

Both parts run as one design through the sweep engine (``sweep.execute``: the code path of
``ductbot sweep``, embedded ``LocalCluster`` or ``--scheduler``), into ``runs/robustness-<hash>``
(resumable like a sweep; the hash covers the runs and the code that computes them, so a changed
core or config never reads back rows of another version: :func:`default_sweep_out`).
A run is classed (:func:`outcome`) as a failure of the sweep
(wall contact, divergence, error, invalid) or, when it finished, as above the goal if rms e_y >
:data:`GOAL_RMS_E_Y_M`; and by what the platform can do (:func:`capacity_class`): a slip-plant
draw whose brush push exceeds the lateral friction capacity cannot be held by any torque law
(docs/control.md "Lateral friction capacity"), the rigid fidelity cannot slide sideways at
all. ``studies.robustness_report`` writes ``<out>/robustness.md`` and
``<out>/figures/robustness_*.png`` from the table.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import hashlib
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ductbot_bringup.studies.design import Design, RunSpec, build_design

if TYPE_CHECKING:
    from ductbot_control.core.params import PlatformParams
    from ductbot_sim.core.brush import BrushParams

SCENARIO = "default"
FEEDBACKS = ("localizer", "truth")
PARTS = ("training", "wrong_model")
TRANSIENT_S = 10.0
# Goal on rms e_y [m]: 6 mm, the sensing issue's goal for the localizer at 40 N and the control
# issue's for the wrong models and the bend; one figure for every draw (F_p 20-40 N), since the
# 3 / 4 mm goals of the control study are for the true pose at two fixed forces.
GOAL_RMS_E_Y_M = 0.006
# wrong-model axes: key -> (low, high, parameter): factors of the nominal parameter, or an
# offset [m] when the parameter is None. The control study's single cases (mass +50 %, c_rr x2,
# ICR_x +5 cm; docs/control.md "Wrong models") spread into ranges on both sides of the nominal;
# mu_y keeps the training range 0.2-0.4 (-33 / +33 %, the study's -/+30 % inside).
WRONG_MODEL: dict[str, tuple[float, float, str | None]] = {
    "plant.overrides.m_kg": (0.7, 1.5, "m_kg"),
    "plant.overrides.c_rr": (0.5, 2.0, "c_rr"),
    "controller.icr_x_m": (-0.05, 0.05, None),
}
# a draw's class by the platform's limits (capacity_class), in report order
CAPACITY_CLASSES = ("within_capacity", "beyond_capacity", "rigid")
DEFAULT_RUNS = 250
DEFAULT_BATCH = 25


def training_random() -> dict[str, str]:
    """The tuning study's training distribution, ``key -> DIST`` (``tuning.yaml``)."""
    from ductbot_bringup.studies.tune import load_tuning_config

    random = load_tuning_config()["training"].get("random") or {}
    return {str(k): str(v) for k, v in random.items()}


def wrong_model_random() -> dict[str, str]:
    """The training distribution plus :data:`WRONG_MODEL`, ends from the nominal parameter set
    of :data:`SCENARIO` (an axis with a parameter name scales it, else it is an offset)."""
    from ductbot_bringup.offline.scenario import load_scenario

    nominal = load_scenario(SCENARIO).build_platform_params()
    out = training_random()
    for key, (low, high, name) in WRONG_MODEL.items():
        scale = 1.0 if name is None else float(getattr(nominal, name))
        out[key] = f"uniform:{low * scale!r}:{high * scale!r}"
    return out


def _fixed_wrong_model_keys() -> list[str]:
    """The training part's values of the wrong-model keys it does not draw (the nominal ones),
    as grid axes of one value, so both parts share their columns."""
    from ductbot_bringup.offline.scenario import load_scenario

    base = load_scenario(SCENARIO)
    nominal = base.build_platform_params()
    drawn = training_random()
    out = []
    for key, (_, _, name) in WRONG_MODEL.items():
        if key in drawn:
            continue
        value = base.controller.icr_x_m if name is None else getattr(nominal, name)
        out.append(f"{key}={float(value)!r}")
    return out


def build_robustness_design(runs: int, seed: int = 0, duration_s: float = 60.0,
                            truth: bool = True) -> Design:
    """Both parts (module docstring) as one design; ``runs`` draws per part and feedback mode.

    Draw i has the same values of the shared keys in both parts (the design's common random
    numbers), so the parts differ only by the model error."""
    if not duration_s > TRANSIENT_S:
        raise ValueError(f"--duration must be > {TRANSIENT_S:g} s, got {duration_s}")
    feedback = f"feedback={','.join(FEEDBACKS if truth else FEEDBACKS[:1])}"
    overrides = [f"duration_s={duration_s!r}"]
    parts = {
        "training": ([feedback, "controller.nominal_model=false", *_fixed_wrong_model_keys()],
                     training_random()),
        "wrong_model": ([feedback, "controller.nominal_model=true"], wrong_model_random()),
    }
    runs_all: list[RunSpec] = []
    keys: list[str] = []
    merged = 0
    for grid, random in parts.values():
        design = build_design([SCENARIO], overrides, grid,
                              [f"{k}={v}" for k, v in random.items()], runs, seed)
        runs_all.extend(design.runs)
        keys.extend(k for k in design.keys if k not in keys)
        merged += design.merged
    return Design(tuple(runs_all), tuple(keys), merged)


def part_of(row: Mapping[str, Any]) -> str:
    """``wrong_model`` when the controller kept the nominal model, else ``training``."""
    return "wrong_model" if row.get("controller.nominal_model") else "training"


def outcome(row: Mapping[str, Any], goal_m: float = GOAL_RMS_E_Y_M) -> str:
    """``ok``, ``above_goal`` (finished, rms e_y > ``goal_m`` [m]) or the failure's reason
    (``wall_contact``, ``diverged``, ``error``, ``invalid``: the sweep's ``reason`` before any
    ``:``)."""
    if row.get("status") != "ok":
        return str(row.get("reason") or "error").split(":", 1)[0]
    rms = row.get("rms_e_y_m")
    if not isinstance(rms, float) or not rms <= goal_m:
        return "above_goal"
    return "ok"


@functools.lru_cache(maxsize=1)
def _nominal_parts() -> tuple[PlatformParams, BrushParams]:
    from ductbot_bringup.offline.scenario import load_scenario

    base = load_scenario(SCENARIO)
    return base.build_platform_params(), base.brush


def push_ratio(row: Mapping[str, Any]) -> float:
    """Largest push-to-capacity ratio ρ of the row's draw over an arm stroke
    (``control_physics.stroke_push_to_capacity``): :data:`SCENARIO`'s platform and brush with
    the row's brush force and arm period, plant μ_y and mass (the nominal ones where the row
    has none)."""
    from ductbot_bringup.studies.control_physics import stroke_push_to_capacity

    platform, brush = _nominal_parts()

    def value(key: str, nominal: float) -> float:
        drawn = row.get(key)
        return nominal if drawn is None else float(drawn)

    brush = dataclasses.replace(brush, F_p_n=value("brush.F_p_n", brush.F_p_n),
                                arm_period_s=value("brush.arm_period_s", brush.arm_period_s))
    platform = dataclasses.replace(platform, mu_y=value("plant.overrides.mu_y", platform.mu_y),
                                   m_kg=value("plant.overrides.m_kg", platform.m_kg))
    return stroke_push_to_capacity(brush, platform)


def capacity_class(row: Mapping[str, Any]) -> str:
    """``rigid`` for the rigid fidelity (v_y = −ICR_x ω: the push cannot slide it sideways, so
    its limit is the motors' torque), else ``beyond_capacity`` if the draw's brush push
    exceeds the lateral friction capacity somewhere in the stroke (:func:`push_ratio` > 1: no
    torque law holds the path), else ``within_capacity`` (the draws the gains should hold)."""
    if row.get("plant.fidelity") == "rigid":
        return "rigid"
    return "beyond_capacity" if push_ratio(row) > 1.0 else "within_capacity"


@dataclass(frozen=True)
class Meta:
    """How the study ran, for the report."""

    runs_per_part: int
    seed: int
    duration_s: float
    wall_s: float
    engine_start_s: float
    command_s: float
    load_before: tuple[float, float, float]
    load_after: tuple[float, float, float]
    workers: int
    resumed: int
    sweep_dir: str


def add_study(kinds: Any) -> None:
    """Register ``robustness`` under ``ductbot study``."""
    from ductbot_bringup.cli.sweep import add_engine_arguments
    from ductbot_bringup.studies import study_parser

    q = study_parser(kinds, "robustness", "Monte-Carlo and wrong-model robustness of the "
                     "product default", __doc__, "robustness.md")
    q.add_argument("--runs", type=int, default=DEFAULT_RUNS,
                   help="draws per part and feedback mode (default %(default)s)")
    q.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    q.add_argument("--truth", action=argparse.BooleanOptionalAction, default=True,
                   help="also run every draw on the true pose (default on)")
    q.add_argument("--batch-size", type=int, default=DEFAULT_BATCH,
                   help="runs per Dask task (default %(default)s)")
    q.add_argument("--sweep-out", type=Path, default=None,
                   help="the sweep's directory (default runs/robustness-<hash of the design "
                        "and the code>; the same command resumes)")
    add_engine_arguments(q)
    q.set_defaults(run=run)


def default_sweep_out(design_ids: str) -> Path:
    """``runs/robustness-<hash>`` of the run ids and the code (``sweep.code_fingerprint``)."""
    from ductbot_bringup.studies.sweep import code_fingerprint

    digest = hashlib.sha256((design_ids + code_fingerprint()).encode()).hexdigest()[:10]
    return Path("runs") / f"robustness-{digest}"


def run(args: argparse.Namespace) -> int:
    from ductbot_bringup.cli.sweep import check_engine_arguments
    from ductbot_bringup.studies import robustness_report
    from ductbot_bringup.studies.sweep import execute, open_client
    from ductbot_bringup.studies.sweep_output import read_results

    if args.batch_size < 1:
        raise ValueError(f"--batch-size must be >= 1, got {args.batch_size}")
    check_engine_arguments(args)
    command_start = time.perf_counter()
    load_before = os.getloadavg()
    design = build_robustness_design(args.runs, args.seed, args.duration, args.truth)
    ids = "".join(s.run_id for s in design.runs)
    sweep_out: Path = args.sweep_out or default_sweep_out(ids)
    start = time.perf_counter()
    with open_client(args.scheduler, args.workers, args.connect_timeout_s) as client:
        summary = execute(design, sweep_out, client, args.batch_size, TRANSIENT_S,
                          engine_start_s=time.perf_counter() - start)
    rows = read_results(sweep_out)
    meta = Meta(args.runs, args.seed, args.duration, summary["wall_s"],
                summary["engine_start_s"], time.perf_counter() - command_start, load_before,
                os.getloadavg(), int(summary["worker_threads"]), int(summary["resumed"]),
                str(sweep_out))
    report, figures = robustness_report.write(rows, meta, args.out)
    print(f"wrote {report} and {len(figures)} figures ({len(rows)} runs, "
          f"{summary['failed']} failed, {meta.wall_s:.0f} s sweep wall; table in {sweep_out})")
    return 0
