"""``ductbot tune SCENARIO... --controller C --budget N [--sampler cmaes|tpe] [--study NAME]
[--storage URL] [--out DIR] [--scheduler ADDR]``.

Optuna over the gains of controller C (ranges: ductbot_control/config/tuning.yaml), each trial
one Dask task running the Monte-Carlo training set; the cost is the mean ISE of e_x, e_y after
the transient plus saturation and wall-contact penalties (docs/sweeps.md). The study is stored in
``--storage`` (default ``sqlite:///DIR/study.db``) under ``--study`` and continues with the same
command. Writes ``DIR/best_gains.yaml`` (a ``controller`` section for scenario files) and
``DIR/validation.{json,md}`` (held-out set: starting vs best gains). Exit codes as ``sweep``.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any

import yaml

from ductbot_bringup.cli.scenario_arguments import add_scenario_arguments
from ductbot_bringup.cli.sweep import add_engine_arguments, check_engine_arguments
from ductbot_bringup.errors import RunFailed
from ductbot_bringup.studies import tune
from ductbot_bringup.studies.sweep import open_client, run_chunk
from ductbot_control.core.controller import CONTROLLER_NAMES


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("tune", help="tune controller gains with Optuna on Dask",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(p, "scenario file or shipped name (the training set's bases)",
                           "override a scenario key for every run (repeatable)")
    p.add_argument("--controller", required=True, choices=CONTROLLER_NAMES)
    p.add_argument("--budget", type=int, required=True, help="complete trials in the study")
    p.add_argument("--sampler", choices=tune.SAMPLERS, default="cmaes")
    p.add_argument("--study", default=None, help="study name (default tune-<controller>)")
    p.add_argument("--storage", default=None,
                   help="Optuna storage URL (default sqlite:///DIR/study.db)")
    p.add_argument("--out", type=Path, default=None, help="output directory "
                   "(default runs/tune-<study>)")
    p.add_argument("--train-runs", type=int, default=None,
                   help="training draws per scenario (default tuning.yaml)")
    p.add_argument("--validation-runs", type=int, default=None,
                   help="held-out draws per scenario (default tuning.yaml)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws and the sampler")
    p.add_argument("--tuning", type=Path, default=None, help="tuning.yaml to use")
    p.add_argument("--transient-s", type=float, default=None,
                   help="ISE skips this initial transient [s] (default tuning.yaml)")
    add_engine_arguments(p)
    p.set_defaults(run=run)


def _sampler(name: str, seed: int, x0: dict[str, float]) -> Any:
    import optuna

    if name == "cmaes":
        with warnings.catch_warnings():  # x0 is deprecated in optuna 4.9 but still the mean
            warnings.filterwarnings("ignore", "`x0` has been deprecated", FutureWarning)
            return optuna.samplers.CmaEsSampler(x0=x0, seed=seed, n_startup_trials=0)
    return optuna.samplers.TPESampler(seed=seed)


def _open_study(name: str, storage: str, sampler: Any) -> Any:
    """The study ``name`` in ``storage``, created if missing; a URL of no known database (or
    whose driver is not installed) is bad input, one that cannot be reached a runtime
    failure."""
    import optuna
    import sqlalchemy.exc

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        return optuna.create_study(study_name=name, storage=tune.open_storage(storage),
                                   direction="minimize", sampler=sampler, load_if_exists=True)
    except (sqlalchemy.exc.ArgumentError, sqlalchemy.exc.NoSuchModuleError, ImportError) as exc:
        raise ValueError(f"--storage {storage!r}: not a usable database URL ({exc})") from exc
    except sqlalchemy.exc.OperationalError as exc:
        raise RunFailed(f"--storage {storage!r}: cannot open the database ({exc})") from exc


def run(args: argparse.Namespace) -> int:
    if args.budget < 1:
        raise ValueError(f"--budget must be >= 1, got {args.budget}")
    check_engine_arguments(args)
    config = tune.load_tuning_config(args.tuning)
    space = tune.search_space(config, args.controller)
    objective = dict(config["objective"])
    if args.transient_s is not None:
        objective["transient_s"] = args.transient_s
    sets = tune.training_sets(args.scenarios, args.overrides, config, args.seed,
                              args.train_runs, args.validation_runs)
    start = tune.starting_params(space, tune.merged_start_gains(
        args.scenarios[0], args.overrides, args.controller))
    name = args.study or f"tune-{args.controller}"
    out: Path = args.out or Path("runs") / name
    if args.storage is None:  # the default study.db lives in out; a given storage is opened
        out.mkdir(parents=True, exist_ok=True)  # (checked) before out is created
    storage = args.storage or f"sqlite:///{out / 'study.db'}"
    study = _open_study(name, storage, _sampler(args.sampler, args.seed, start))
    out.mkdir(parents=True, exist_ok=True)

    import optuna
    if not study.trials:
        study.enqueue_trial(start)
    try:
        with open_client(args.scheduler, args.workers, args.connect_timeout_s) as client:
            tune.optimize(study, space, args.controller, sets.train, objective, client,
                          args.budget)
            best = tune.gains_from_params(space, study.best_trial.params)
            first = tune.gains_from_params(space, start)
            futures = {label: client.submit(
                run_chunk, tune.with_gains(sets.held_out, args.controller, gains),
                float(objective["transient_s"]), pure=False)
                for label, gains in (("start", first), ("best", best))}
            rows = {label: f.result() for label, f in futures.items()}
    except KeyboardInterrupt:
        print(f"tune interrupted: the study {name!r} in {storage} keeps its trials; "
              "the same command continues it", file=sys.stderr)
        return 130
    gain_set = {"controller": {"type": args.controller, "gains": best}}
    (out / "best_gains.yaml").write_text(
        f"# ductbot tune: study {name!r}, best trial #{study.best_trial.number}, "
        f"training cost {study.best_value:.6g} m^2 s\n"
        "# use: copy the controller section into a scenario file\n"
        + yaml.safe_dump(gain_set, sort_keys=False))
    report = tune.validation_report(rows, objective)
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    report_doc = {"study": name, "storage": storage, "controller": args.controller,
                  "trials_complete": len(complete), "best_trial": study.best_trial.number,
                  "training_cost_m2s": study.best_value, "start_gains": first,
                  "best_gains": best, "held_out": report}
    (out / "validation.json").write_text(json.dumps(report_doc, indent=2) + "\n")
    (out / "validation.md").write_text(tune.report_markdown(report, args.controller))
    print(tune.report_markdown(report, args.controller))
    print(f"tune: best trial #{study.best_trial.number} of study {name!r}; wrote {out}")
    return 0
