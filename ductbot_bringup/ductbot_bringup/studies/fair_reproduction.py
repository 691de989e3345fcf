"""The fair comparison of ``ductbot study reproduction``: each law tuned with the same budget.

The paper compares backstepping (Eqs. 16-17) and PD-backstepping (Eq. 18) with hand-set gains;
with equal P gains the laws differ only by the D terms. Here three contestants are each tuned
by ``tune`` (CMA-ES from their starting gains, the same cost J of docs/sweeps.md, the same
``budget`` of trials) on the same Monte-Carlo training set (``tuning.yaml``'s training
distribution on the paper's sine ``default``: F_p 20-40 N, arm period 1-2 s, μ_y, c_rr, C_s,
initial offsets, both fidelities, seeds) and compared on the same held-out draws:

- ``backstepping`` and ``pd_backstepping`` with the gain set ``paper_read`` (the paper's laws);
- ``product``: ``pd_backstepping`` with the product gain set (the integral disturbance
  rejection of docs/control.md), its P and D gains tuned over the same ranges, the integral
  gains as shipped.

Every trial is one Dask task (``sweep.run_chunk`` over the training set). The three studies run
side by side with one trial each in flight, so each study is sequential and deterministic
(its seed, its own order of trials) while the engine stays busy. The tuned backstepping and
PD-backstepping gains then rerun the Sec. 4.1 case grid, and the claims are judged on both the
gains as read and the tuned gains (``reproduction_claims.evaluate_claims``).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ductbot_bringup.studies import tune
from ductbot_bringup.studies.design import RunSpec
from ductbot_bringup.studies.sweep import run_chunk

BASE = "default"  # the paper's sine


@dataclass(frozen=True)
class Contestant:
    """A law as tuned here: label, ``controller.type`` and the scenario overrides of its set."""

    label: str
    controller: str
    overrides: tuple[str, ...]


CONTESTANTS = (
    Contestant("backstepping", "backstepping", ("controller.gain_set=paper_read",)),
    Contestant("PD-backstepping", "pd_backstepping", ("controller.gain_set=paper_read",)),
    Contestant("product default", "pd_backstepping", ("controller.gain_set=product",)),
)
DEFAULT_BUDGET = 40
DEFAULT_TRAIN_RUNS = 8
DEFAULT_HELD_OUT_RUNS = 16


@dataclass(frozen=True)
class Tuned:
    """One contestant after tuning: gains, training costs and held-out reports."""

    contestant: Contestant
    start_gains: dict[str, Any]
    best_gains: dict[str, Any]
    start_train_cost_m2s: float
    best_train_cost_m2s: float
    held_out: dict[str, Any]  # tune.validation_report: "as read" / "tuned"


def add_arguments(q: argparse.ArgumentParser) -> None:
    """The fair comparison's options of ``ductbot study reproduction``."""
    q.add_argument("--tune-budget", type=int, default=DEFAULT_BUDGET,
                   help="trials per law in the fair comparison (default %(default)s; 0: skip)")
    q.add_argument("--tune-train-runs", type=int, default=DEFAULT_TRAIN_RUNS,
                   help="training draws (default %(default)s)")
    q.add_argument("--tune-held-out-runs", type=int, default=DEFAULT_HELD_OUT_RUNS,
                   help="held-out draws (default %(default)s)")
    q.add_argument("--workers", type=int, default=None,
                   help="embedded Dask workers of the tuning (default: cores)")


def check_arguments(args: argparse.Namespace) -> None:
    """ValueError for a negative budget or fewer than one training / held-out draw."""
    if args.tune_budget < 0:
        raise ValueError(f"--tune-budget must be >= 0, got {args.tune_budget}")
    for name in ("tune_train_runs", "tune_held_out_runs"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")


@dataclass
class _Job:
    contestant: Contestant
    space: list[tune.GainRange]
    train: tuple[RunSpec, ...]
    held_out: tuple[RunSpec, ...]
    start: dict[str, float]
    study: Any


def _job(contestant: Contestant, config: Mapping[str, Any], duration_s: float,
         train_runs: int, held_out_runs: int, seed: int) -> _Job:
    import optuna

    overrides = [*contestant.overrides, f"duration_s={duration_s}"]
    sets = tune.training_sets([BASE], overrides, config, seed, train_runs, held_out_runs)
    space = tune.search_space(config, contestant.controller)
    start = tune.starting_params(space, tune.merged_start_gains(BASE, overrides,
                                                                contestant.controller))
    with warnings.catch_warnings():  # CMA-ES's x0 is deprecated in favour of a queued trial
        warnings.simplefilter("ignore", FutureWarning)
        sampler = optuna.samplers.CmaEsSampler(x0=start, seed=seed, n_startup_trials=0)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial(start)
    return _Job(contestant, space, sets.train, sets.held_out, start, study)


def tune_all(client: Any, duration_s: float, budget: int, train_runs: int,
             held_out_runs: int, seed: int = 0) -> list[Tuned]:
    """Tune every contestant (module docstring) and report it on the held-out draws."""
    import optuna
    from distributed import wait

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    config = tune.load_tuning_config()
    objective = config["objective"]
    transient_s = float(objective["transient_s"])
    jobs = [_job(c, config, duration_s, train_runs, held_out_runs, seed) for c in CONTESTANTS]
    pending: dict[Any, tuple[_Job, Any]] = {}

    def submit(job: _Job) -> None:
        trial = job.study.ask({g.label: optuna.distributions.FloatDistribution(
            g.low, g.high, log=g.log) for g in job.space})
        runs = tune.with_gains(job.train, job.contestant.controller,
                               tune.gains_from_params(job.space, trial.params))
        pending[client.submit(run_chunk, runs, transient_s, pure=False)] = (job, trial)

    for job in jobs:
        submit(job)
    while pending:
        done, _ = wait(list(pending), return_when="FIRST_COMPLETED")
        for future in done:
            job, trial = pending.pop(future)
            job.study.tell(trial, tune.trial_cost(future.result(), objective))
            if len(job.study.trials) < budget:
                submit(job)
    out = []
    for job in jobs:
        gains = {label: tune.gains_from_params(job.space, params) for label, params in
                 (("as read", job.start), ("tuned", job.study.best_trial.params))}
        futures = {label: client.submit(run_chunk, tune.with_gains(
            job.held_out, job.contestant.controller, g), transient_s, pure=False)
            for label, g in gains.items()}
        report = tune.validation_report({k: f.result() for k, f in futures.items()}, objective)
        out.append(Tuned(job.contestant, gains["as read"], gains["tuned"],
                         float(job.study.trials[0].value), float(job.study.best_value), report))
    return out


# ----------------------------------------------------------------------------- report
def _mm(report: Mapping[str, Any], metric: str, q: str) -> str:
    value = report["metrics"][metric][q]
    return "–" if value is None else f"{1e3 * value:.1f}"


def held_out_table(tuned: Sequence[Tuned]) -> str:
    """Held-out comparison: one row per contestant and gain set."""
    head = ["law", "gains", "cost J [m² s]", "failed", "rms e_y median / P90 [mm]",
            "peak \\|e_y\\| median / P90 [mm]", "ISE median [m² s]", "saturation median [%]"]
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for t in tuned:
        for label in ("as read", "tuned"):
            r = t.held_out[label]
            m = r["metrics"]
            sat = m["saturation_fraction"]["median"]
            ise = m[tune.ISE]["median"]
            lines.append("| " + " | ".join([
                t.contestant.label, label, f"{r['cost_m2s']:.4g}",
                f"{r['failed']} of {r['runs']}",
                f"{_mm(r, 'rms_e_y_m', 'median')} / {_mm(r, 'rms_e_y_m', 'p90')}",
                f"{_mm(r, 'peak_abs_e_y_m', 'median')} / {_mm(r, 'peak_abs_e_y_m', 'p90')}",
                "–" if ise is None else f"{ise:.4g}",
                "–" if sat is None else f"{100 * sat:.1f}"]) + " |")
    return "\n".join(lines)


def verdict_table(as_read: Mapping[str, Sequence[Any]],
                  tuned: Mapping[str, Sequence[Any]]) -> str:
    """Claims with both verdicts: per fidelity, the paper's gains as read and each tuned."""
    lines = ["| claim (Sec. 4.1) | plant | paper's gains as read | each tuned | tuned: ours |",
             "| --- | --- | --- | --- | --- |"]
    for fid, claims in as_read.items():
        for a, b in zip(claims, tuned[fid], strict=True):
            lines.append(f"| {a.text} | {fid} | **{a.verdict}** | **{b.verdict}** | "
                         f"{b.ours.replace('|', chr(92) + '|')} |")
    return "\n".join(lines)


def _cost(t: Tuned, label: str) -> float:
    return float(t.held_out[label]["cost_m2s"])


def survives(tuned: Sequence[Tuned]) -> list[str]:
    """Plain sentences on the held-out costs: which law wins as read and each tuned."""
    by = {t.contestant.label: t for t in tuned}
    bs, pd = by["backstepping"], by["PD-backstepping"]
    one_draw = float(tune.load_tuning_config()["objective"]["failure_m2s"]) / max(
        1, int(bs.held_out["tuned"]["runs"]))
    gap = _cost(bs, "tuned") - _cost(pd, "tuned")
    verdict = ("survives" if gap > one_draw else "is reversed" if gap < -one_draw
               else "is not settled (the tuned gap is within one failed draw)")
    out = [f"- **The paper's central claim, PD-backstepping better than backstepping, "
           f"{verdict} in the fair comparison** (criterion: the tuned laws' held-out J apart by "
           f"more than one failed run, {one_draw:.3g} m² s; gap {gap:+.3g} m² s)."]
    for label in ("as read", "tuned"):
        a, b = _cost(bs, label), _cost(pd, label)
        better = "PD-backstepping" if b < a else "backstepping"
        out.append(f"- Gains {label}: held-out cost J backstepping {a:.4g}, PD-backstepping "
                   f"{b:.4g} m² s: **{better} is lower by {100 * abs(a - b) / max(a, b):.0f} %**.")
    prod = by["product default"]
    best_paper = min(_cost(bs, "tuned"), _cost(pd, "tuned"))
    out.append("- The product default (PD-backstepping + integral action): "
               f"{_cost(prod, 'as read'):.4g} as shipped, {_cost(prod, 'tuned'):.4g} m² s "
               f"tuned, against {best_paper:.4g} for the better tuned paper law.")
    for t in tuned:
        a, b = (t.held_out[k]["metrics"]["rms_e_y_m"]["median"] for k in ("as read", "tuned"))
        fa, fb = (t.held_out[k]["failed"] for k in ("as read", "tuned"))
        if a is not None and b is not None:
            out.append(f"- {t.contestant.label}: tuning moved the held-out median rms e_y "
                       f"{1e3 * a:.1f} -> {1e3 * b:.1f} mm and the failed runs {fa} -> {fb} of "
                       f"{t.held_out['tuned']['runs']}.")
    n = bs.held_out["tuned"]["runs"]
    objective = tune.load_tuning_config()["objective"]
    out.append(f"- Scale of these differences: with {n} held-out draws one wall contact more or "
               f"less moves J by {float(objective['wall_contact_m2s']) / n:.3g} m² s and one "
               f"failed run by {float(objective['failure_m2s']) / n:.3g} m² s; J is dominated by "
               "these penalties, so a gap smaller than that is one draw, not a law. The tuner "
               "minimises J, i.e. first the failures: where the median error rose, it bought "
               "fewer or cheaper failures with it.")
    return out


def section(tuned: Sequence[Tuned], verdicts: str, budget: int, train: int, held_out: int,
            wall_s: float, workers: int) -> str:
    """The Markdown section appended to reproduction.md."""
    gains = "\n".join(f"  - {t.contestant.label}: as read `{json.dumps(t.start_gains)}`, tuned "
                      f"`{json.dumps({k: _round(v) for k, v in t.best_gains.items()})}` "
                      f"(training J {t.start_train_cost_m2s:.4g} -> {t.best_train_cost_m2s:.4g} "
                      "m² s)" for t in tuned)
    return "\n".join([
        "## Fair comparison: each law tuned with the same budget",
        "",
        f"- Budget: **{budget} trials per law** (CMA-ES from the gains as read, which are the "
        "first trial; `tuning.yaml` ranges), each trial the mean cost J (docs/sweeps.md: ISE of "
        "e_x, e_y after the transient + saturation and wall-contact penalties; failures cost "
        "`failure_m2s`) over "
        f"the same **{train} training draws**; compared on the same **{held_out} held-out "
        "draws** (the next draws of the same generators). Training distribution: "
        "`tuning.yaml` (F_p 20-40 N, arm period 1-2 s, μ_y 0.2-0.4, c_rr 0.015-0.035, C_s 3-7, "
        "initial offsets ±5 cm, slip or rigid plant, own seeds) on the paper's sine.",
        f"- Why this budget: {3 * budget} trials x {train} runs + {3 * 2 * held_out} held-out "
        f"runs took {wall_s:.0f} s on {workers} embedded Dask workers of the 2-core machine "
        "shared with other sessions; 40 trials is ~4 CMA-ES generations for the 7 PD gains, "
        "enough to leave the hand-set gains, not to claim the optimum. `--tune-budget N` "
        "changes it.",
        "- The product default tunes the PD gains over the same ranges with its integral gains "
        "as shipped.",
        gains,
        "",
        "### Held-out results",
        "",
        held_out_table(tuned),
        "",
        "### What survives",
        "",
        *survives(tuned),
        "",
        "### Claims: the paper's gains as read and each tuned",
        "",
        "The Sec. 4.1 case grid rerun with the tuned backstepping and PD-backstepping gains, "
        "judged by the same criteria as above.",
        "",
        verdicts,
        "",
    ])


def _round(value: Any) -> Any:
    if isinstance(value, list):
        return [_round(v) for v in value]
    return float(f"{value:.4g}")


def append_to(report: Path, args: argparse.Namespace, as_read: Mapping[Any, Any]) -> None:
    """Tune every contestant on an embedded cluster, rerun the case grid with the tuned paper
    laws, and append :func:`section` to ``report`` (``as_read``: the study's outcomes)."""
    from ductbot_bringup.studies.reproduction import FIDELITIES, run_study
    from ductbot_bringup.studies.reproduction_claims import evaluate_claims
    from ductbot_bringup.studies.sweep import open_client

    start = time.perf_counter()
    with open_client(None, args.workers) as client:
        workers = len(client.nthreads())
        tuned = tune_all(client, args.duration, args.tune_budget, args.tune_train_runs,
                         args.tune_held_out_runs)
    wall_s = time.perf_counter() - start
    gains = {t.contestant.controller: t.best_gains for t in tuned
             if "controller.gain_set=paper_read" in t.contestant.overrides}
    rerun = run_study(args.duration, gains)
    verdicts = verdict_table({f: evaluate_claims(as_read, f) for f in FIDELITIES},
                             {f: evaluate_claims(rerun, f) for f in FIDELITIES})
    text = section(tuned, verdicts, args.tune_budget, args.tune_train_runs,
                   args.tune_held_out_runs, wall_s, workers)
    with report.open("a", encoding="utf-8") as handle:
        handle.write("\n" + text)
