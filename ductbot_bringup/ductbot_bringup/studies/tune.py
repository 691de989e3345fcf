"""Gain tuning with Optuna over a Monte-Carlo training set, trials evaluated on Dask.

The search space is ``ductbot_control/config/tuning.yaml``'s ``gains.<controller>`` (ranges
next to the gains of controller.yaml; a vector gain ``kp`` becomes ``kp[0]``, ``kp[1]``, ...).
One trial = one Dask task (``sweep.run_chunk``) that runs the whole training set with the
trial's gains. The cost of a trial is the mean over the training runs of

.. math:: J = \\mathrm{ISE}_{xy} + w_{sat}\\, f_{sat} + P_{wall}\\,[\\text{wall contact}]

with ISE_xy the integral of e_x^2 + e_y^2 after ``transient_s`` (``sweep.ise_xy``), f_sat the
fraction of periods with a saturated wheel torque, and J = ``failure_m2s`` for a run that
diverged, raised or did not validate. The training set is the sweep design of the scenarios
with ``training.random`` and ``training.runs`` draws; the held-out set is the next
``validation_runs`` draws of the same generators (never seen by the study).

Parallelism: ask/tell. Twice as many trials as the cluster has worker threads are in flight
(the queued ones start while the client tells and asks, so no worker waits on the storage),
told as each finishes (only one while no trial is complete: CMA-ES learns the search space
from a complete trial and would sample the others at random). The study lives in Optuna storage
(SQLite file by default, any Optuna storage URL otherwise) under its name: the same command
continues it until ``budget`` trials are complete. Trials left RUNNING by a killed client are
marked FAIL and their parameters queued again (so only one client may drive a study at a time).
The starting gains are queued as the first trial of a new study, so the best trial is never
worse than them on the training set. CMA-ES starts at the starting gains. A SQLite file is opened
in WAL mode with ``synchronous=NORMAL`` (:func:`open_storage`): a commit survives a killed
client (not a power cut), at half the per-trial storage time of SQLite's default.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.studies.design import Design, RunSpec, build_design, run_id
from ductbot_bringup.studies.sweep import ISE, run_chunk
from ductbot_bringup.studies.sweep_output import metric_stats
from ductbot_bringup.yaml_files import read_yaml_mapping
from ductbot_control.core.config_files import config_path

SAMPLERS = ("cmaes", "tpe")
REPORTED = ("rms_e_x_m", "rms_e_y_m", "peak_abs_e_y_m", ISE, "saturation_fraction",
            "settling_time_s")
OBJECTIVE_KEYS = ("transient_s", "saturation_weight_m2s", "wall_contact_m2s", "failure_m2s")
IN_FLIGHT_PER_THREAD = 2  # trials in flight per worker thread (module docstring)


def open_storage(url: str) -> Any:
    """An Optuna storage for ``url``; a ``sqlite:///`` file in WAL mode with
    ``synchronous=NORMAL`` (module docstring), any other URL as Optuna opens it."""
    if not url.startswith("sqlite:///"):
        return url
    import optuna
    import sqlalchemy

    storage = optuna.storages.RDBStorage(url)

    def pragmas(connection: Any, _record: Any) -> None:
        cursor = connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=NORMAL")
        cursor.close()

    sqlalchemy.event.listen(storage.engine, "connect", pragmas)
    storage.engine.dispose()  # the connections opened before the listener
    return storage


@dataclasses.dataclass(frozen=True)
class GainRange:
    """Search range of one scalar gain (or one component of a vector gain)."""

    name: str  # gain key in controller.yaml
    index: int | None  # component of a vector gain
    low: float
    high: float
    log: bool

    @property
    def label(self) -> str:
        return self.name if self.index is None else f"{self.name}[{self.index}]"


def load_tuning_config(path: Path | None = None) -> dict[str, Any]:
    """Read tuning.yaml (default ``ductbot_control/config/tuning.yaml``)."""
    path = path or config_path("ductbot_control", "tuning.yaml")
    where = f"tuning file {path}"
    data = read_yaml_mapping(path, where)
    for key in ("gains", "objective", "training"):
        if not isinstance(data.get(key), dict):
            raise ValueError(f"{where}: section {key!r} missing or not a mapping")
    missing = [k for k in OBJECTIVE_KEYS if k not in data["objective"]]
    if missing:
        raise ValueError(f"{where}: objective lacks {missing}")
    return data


def _range(path: str, name: str, index: int | None, spec: Any) -> GainRange:
    if not isinstance(spec, Mapping) or not {"low", "high"} <= set(spec):
        raise ValueError(f"tuning {path}: expected {{low, high, log}}, got {spec!r}")
    g = GainRange(name, index, float(spec["low"]), float(spec["high"]), bool(spec.get("log")))
    if not (math.isfinite(g.low) and math.isfinite(g.high) and g.low < g.high):
        raise ValueError(f"tuning {path}: need finite low < high, got {spec!r}")
    if g.log and g.low <= 0.0:
        raise ValueError(f"tuning {path}: a log range needs low > 0, got {spec!r}")
    return g


def search_space(config: Mapping[str, Any], controller: str) -> list[GainRange]:
    """The gain ranges of ``controller`` in ``config['gains']``."""
    section = config["gains"].get(controller)
    if not isinstance(section, Mapping) or not section:
        raise ValueError(f"tuning.yaml has no gain ranges for controller {controller!r} "
                         f"(has: {sorted(config['gains'])})")
    out: list[GainRange] = []
    for name, spec in section.items():
        if isinstance(spec, list):
            out.extend(_range(f"{controller}.{name}[{i}]", name, i, s)
                       for i, s in enumerate(spec))
        else:
            out.append(_range(f"{controller}.{name}", name, None, spec))
    return out


def gains_from_params(space: Sequence[GainRange], params: Mapping[str, float]) -> dict[str, Any]:
    """Optuna parameters -> the ``controller.gains`` mapping (vector gains as lists)."""
    gains: dict[str, Any] = {}
    for g in space:
        value = float(params[g.label])
        if g.index is None:
            gains[g.name] = value
        else:
            vec = gains.setdefault(g.name, [])
            vec.extend([0.0] * (g.index + 1 - len(vec)))
            vec[g.index] = value
    return gains


def starting_params(space: Sequence[GainRange],
                    merged_gains: Mapping[str, Any]) -> dict[str, float]:
    """The tuned gains' starting values (controller.yaml merged with the scenario), clipped
    into their ranges."""
    out = {}
    for g in space:
        value = merged_gains[g.name] if g.index is None else merged_gains[g.name][g.index]
        out[g.label] = min(max(float(value), g.low), g.high)
    return out


def with_gains(specs: Sequence[RunSpec], controller: str,
               gains: Mapping[str, Any]) -> list[RunSpec]:
    """The runs with ``controller.type`` and ``controller.gains`` set (new run ids)."""
    out = []
    for spec in specs:
        data = dict(spec.data)
        section = dict(data.get("controller") or {})
        base = dict(section.get("gains") or {}) if section.get("type") == controller else {}
        section.update(type=controller, gains={**base, **gains})
        data["controller"] = section
        out.append(dataclasses.replace(spec, run_id=run_id(data), data=data))
    return out


def run_cost(row: Mapping[str, Any], objective: Mapping[str, Any]) -> float:
    """J of one run (module docstring) [m^2 s]."""
    if row.get("status") != "ok" and row.get("reason") != "wall_contact":
        return float(objective["failure_m2s"])
    ise, sat = row.get(ISE), row.get("saturation_fraction")
    if not (isinstance(ise, float) and math.isfinite(ise)):
        return float(objective["failure_m2s"])
    cost = ise + float(objective["saturation_weight_m2s"]) * float(sat or 0.0)
    if row.get("wall_contact_any"):
        cost += float(objective["wall_contact_m2s"])
    return cost


def trial_cost(rows: Sequence[Mapping[str, Any]], objective: Mapping[str, Any]) -> float:
    """Mean of :func:`run_cost` over the training runs."""
    return float(np.mean([run_cost(r, objective) for r in rows]))


@dataclasses.dataclass(frozen=True)
class TrainingSets:
    """Training and held-out runs (the draws after the training ones)."""

    train: tuple[RunSpec, ...]
    held_out: tuple[RunSpec, ...]


def training_sets(scenarios: Sequence[str], overrides: Sequence[str], config: Mapping[str, Any],
                  seed: int, runs: int | None = None,
                  validation_runs: int | None = None) -> TrainingSets:
    """Build the training design (module docstring)."""
    training = config["training"]
    n_train = int(runs if runs is not None else training["runs"])
    n_val = int(validation_runs if validation_runs is not None else training["validation_runs"])
    if n_train < 1 or n_val < 1:
        raise ValueError(f"training and validation runs must be >= 1, got {n_train}, {n_val}")
    random = [f"{k}={v}" for k, v in (training.get("random") or {}).items()]
    design: Design = build_design(scenarios, overrides, (), random, n_train + n_val, seed)
    return TrainingSets(tuple(s for s in design.runs if s.draw < n_train),
                        tuple(s for s in design.runs if s.draw >= n_train))


def merged_start_gains(scenario: str, overrides: Sequence[str], controller: str) -> dict[str, Any]:
    """controller.yaml's gains of ``controller`` with the (first) scenario's overrides."""
    base = load_scenario(scenario, [*overrides, f"controller.type={controller}"])
    return base.build_controller_gains()[controller]


def optimize(study: Any, space: Sequence[GainRange], controller: str,
             train: Sequence[RunSpec], objective: Mapping[str, Any], client: Any, budget: int,
             stream: TextIO | None = None) -> None:
    """Ask/tell until ``budget`` trials of ``study`` are complete (module docstring)."""
    import optuna
    from distributed import wait

    stream = stream if stream is not None else sys.stderr
    dists = {g.label: optuna.distributions.FloatDistribution(g.low, g.high, log=g.log)
             for g in space}
    state = optuna.trial.TrialState
    for stale in study.get_trials(deepcopy=False, states=(state.RUNNING,)):
        study.tell(stale.number, state=state.FAIL)
        if set(stale.params) == set(dists):
            study.enqueue_trial(stale.params)
    parallel = IN_FLIGHT_PER_THREAD * max(1, sum(client.nthreads().values()))
    transient_s = float(objective["transient_s"])
    pending: dict[Any, Any] = {}

    def complete() -> int:
        return len(study.get_trials(deepcopy=False, states=(state.COMPLETE,)))

    while complete() + len(pending) < budget or pending:
        # until one trial is complete CMA-ES knows no search space and would sample the others
        # independently at random: the first trial (the starting gains) runs alone
        limit = parallel if complete() else 1
        while len(pending) < limit and complete() + len(pending) < budget:
            trial = study.ask(dists)
            runs = with_gains(train, controller, gains_from_params(space, trial.params))
            pending[client.submit(run_chunk, runs, transient_s, pure=False)] = trial
        done, _ = wait(list(pending), return_when="FIRST_COMPLETED")
        for future in done:
            trial = pending.pop(future)
            rows = future.result()
            cost = trial_cost(rows, objective)
            trial.set_user_attr("failed_runs", sum(1 for r in rows if r["status"] != "ok"))
            study.tell(trial, cost)
            print(f"tune: trial {trial.number} cost {cost:.4g} m^2 s; best {study.best_value:.4g}"
                  f" (#{study.best_trial.number}); {complete()}/{budget} complete",
                  file=stream, flush=True)


def validation_report(rows_by_set: Mapping[str, Sequence[Mapping[str, Any]]],
                      objective: Mapping[str, Any]) -> dict[str, Any]:
    """Per gain set: mean cost, failed runs, median and P90 of the reported metrics."""
    out: dict[str, Any] = {}
    for name, rows in rows_by_set.items():
        stats = {m: metric_stats(rows, m) for m in REPORTED}
        out[name] = {"cost_m2s": trial_cost(rows, objective), "runs": len(rows),
                     "failed": sum(1 for r in rows if r["status"] != "ok"),
                     "metrics": {m: {"median": s.get("median"), "p90": s.get("p90")}
                                 for m, s in stats.items()}}
    return out


def report_markdown(report: Mapping[str, Any], controller: str) -> str:
    """The validation report as a Markdown table (metric: median / P90 per gain set)."""
    sets = list(report)
    rows = [["metric", *[f"{s} {q}" for s in sets for q in ("median", "P90")]],
            ["---"] * (1 + 2 * len(sets))]
    for m in REPORTED:
        rows.append([m, *[_fmt(report[s]["metrics"][m][q]) for s in sets
                          for q in ("median", "p90")]])
    rows.append(["cost J (mean) [m^2 s]",
                 *[c for s in sets for c in (_fmt(report[s]["cost_m2s"]), "")]])
    rows.append(["failed runs",
                 *[c for s in sets for c in (f"{report[s]['failed']} of {report[s]['runs']}",
                                             "")]])
    table = ["| " + " | ".join(r) + " |" for r in rows]
    return f"# Tuned {controller}: held-out validation\n\n" + "\n".join(table) + "\n"


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.4g}"
