"""Sweeps on dask.distributed: chunks of runs through the batched offline runner, streamed.

The client (``execute``) cuts the design's runs that are not yet in ``results.csv`` into chunks
of ``batch_size`` (runs that can share one batched runner call side by side), submits one Dask task
per chunk (:func:`run_chunk`) and appends each chunk's rows to the table as it finishes
(``sweep_output.ResultsWriter``), with a progress line. The engine is an embedded
``LocalCluster`` (one single-threaded worker process per core, no dashboard) or a running
cluster at ``--scheduler``. A worker that dies mid-task has its task rerun by the scheduler on
another worker; the writer drops a run id it already holds, so nothing is lost or duplicated.

A run fails, and its row says why in ``reason``, when its scenario data does not validate
(``invalid: ...``), the runner raises (``error: ...``), the tracking error is non-finite or
diverges (``diverged``, the metrics' ``diverged`` flag) or the footprint touches a wall
(``wall_contact``). Workers spawn and import this module again: it does no work at import.

Throughput: a task runs its chunk on one numba thread (the Dask worker threads are the
parallelism; a worker's default of one numba thread per core oversubscribes the cores once there
is a worker per core), without the ultrasonic ranges no metric reads (``run_batch(...,
with_ranges=False)``), and the chunks are cut so that their number is a multiple of the workers
and their sizes differ by at most one run (equal chunks end together: no worker idles at the
tail). docs/sweeps.md "Where the time goes" has the measured budget.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import sys
import time
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ductbot_bringup.errors import RunFailed
from ductbot_bringup.offline.metrics import compute_metrics
from ductbot_bringup.offline.runner import RunResult, run_batch
from ductbot_bringup.offline.scenario import Scenario, scenario_from_dict
from ductbot_bringup.studies import sweep_output as output
from ductbot_bringup.studies.design import Design, RunSpec

DESIGN = "design.json"
ISE = "ise_xy_m2s"
RUN_COLUMNS = ("run_id", "scenario", "draw")
STATUS_COLUMNS = ("status", "reason", "run_wall_s")
DESCRIPTIONS = {
    "run_id": "hash of the resolved scenario (name excluded): the table's key",
    "scenario": "base scenario name", "draw": "Monte-Carlo draw index i",
    "status": "ok or failed", "reason": "why a run failed: invalid / error / diverged / "
    "wall_contact", "run_wall_s": "wall time of the run's chunk divided by its runs [s]",
    ISE: "integral of e_x^2 + e_y^2 over t >= transient_s [m^2 s]",
}


class EngineError(RunFailed):
    """The Dask engine cannot be reached or started (a runtime failure: exit code 1)."""


def metric_names() -> list[str]:
    """Every metric column: the keys of ``compute_metrics`` plus :data:`ISE`."""
    return [*compute_metrics({"t_s": np.zeros(1)}), ISE]


def columns(design: Design) -> list[str]:
    """The table's columns: run, varied keys, status, every metric."""
    return [*RUN_COLUMNS, *design.keys, *STATUS_COLUMNS, *metric_names()]


def ise_xy(series: Mapping[str, np.ndarray], transient_s: float) -> float:
    """Integral of the squared position error after the transient.

    Parameters
    ----------
    series : mapping of str to ndarray, shape (n,)
        ``t_s`` [s] (uniform step), ``e_x_m`` and ``e_y_m`` [m], the body-frame position
        errors of Eq. (16).
    transient_s : float
        Samples with ``t_s < t_s[0] + transient_s`` [s] are left out.

    Returns
    -------
    float
        ISE [m^2 s], a rectangle-rule sum with the sample period ``dt``:

        .. math:: \\mathrm{ISE} = \\sum_{t_k \\ge t_0 + T_t} (e_x(t_k)^2 + e_y(t_k)^2)\\,\\Delta t

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper), Eq. (16) for e_x, e_y.
    """
    t = np.asarray(series["t_s"], dtype=float)
    dt_s = float(t[1] - t[0]) if t.size > 1 else 0.0
    steady = t >= t[0] + transient_s
    e_x, e_y = np.asarray(series["e_x_m"])[steady], np.asarray(series["e_y_m"])[steady]
    return float(np.sum(e_x**2 + e_y**2) * dt_s)


def _row(spec: RunSpec, status: str, reason: str, wall_s: float,
         metrics: Mapping[str, Any] | None = None) -> dict[str, Any]:
    row: dict[str, Any] = {"run_id": spec.run_id, "scenario": spec.scenario, "draw": spec.draw,
                           **spec.params, "status": status, "reason": reason,
                           "run_wall_s": wall_s}
    row.update(metrics or {})
    return row


def _metrics_row(spec: RunSpec, result: RunResult, transient_s: float,
                 wall_s: float) -> dict[str, Any]:
    brush = result.scenario.brush  # e_ss folded by the arm period, as ``simulate`` does
    metrics = compute_metrics(result.series, transient_s=transient_s,
                              period_s=brush.arm_period_s if brush.enabled else None)
    metrics[ISE] = ise_xy(result.series, transient_s)
    finite = all(np.all(np.isfinite(result.series[c])) for c in ("e_x_m", "e_y_m"))
    if not finite or metrics["diverged"]:
        return _row(spec, "failed", "diverged", wall_s, metrics)
    if metrics["wall_contact_any"]:
        return _row(spec, "failed", "wall_contact", wall_s, metrics)
    return _row(spec, "ok", "", wall_s, metrics)


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}".replace("\n", " ")[:300]


def run_chunk(specs: Sequence[RunSpec], transient_s: float) -> list[dict[str, Any]]:
    """One Dask task: validate, run (``run_batch``) and measure a chunk; one row per run.

    If the batch raises, each run is retried alone so one bad run fails only its own row. The
    compiled loop runs on one thread (module docstring); the caller's thread count is restored."""
    import numba  # here: ductbot_control.core.jit sets numba's cache folder before its import

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return _run_chunk(specs, transient_s)
    finally:
        numba.set_num_threads(threads)


def _run_chunk(specs: Sequence[RunSpec], transient_s: float) -> list[dict[str, Any]]:
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    valid: list[tuple[RunSpec, Scenario]] = []
    for spec in specs:
        try:
            valid.append((spec, scenario_from_dict(spec.data)))
        except ValueError as exc:
            rows.append(_row(spec, "failed", f"invalid: {_one_line(exc)}", 0.0))
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            scenarios = [s for _, s in valid]
            results: list[RunResult | BaseException] = list(run_batch(scenarios,
                                                                      with_ranges=False))
        except Exception:  # noqa: BLE001 - isolate the run that raised
            results = []
            for _, scenario in valid:
                try:
                    results.extend(run_batch([scenario], with_ranges=False))
                except Exception as exc:  # noqa: BLE001 - a raised error is a failed row
                    results.append(exc)
        wall_s = (time.perf_counter() - start) / max(1, len(specs))
        for (spec, _), result in zip(valid, results, strict=True):
            if isinstance(result, BaseException):
                rows.append(_row(spec, "failed", f"error: {_one_line(result)}", wall_s))
            else:
                rows.append(_metrics_row(spec, result, transient_s, wall_s))
    return rows


def _group(spec: RunSpec) -> tuple[float, float]:
    """Runs that can share one batched runner call: ``runner.batch_key`` (the number of control
    periods and the period) read from the data, without building the scenario in the client."""
    data = spec.data
    return float(data.get("duration_s", 0.0)), float(data.get("control_rate_hz", 0.0))


def chunks(specs: Sequence[RunSpec], batch_size: int, workers: int = 1) -> list[list[RunSpec]]:
    """The fewest chunks of at most ``batch_size`` runs whose number is a multiple of
    ``workers`` (or every run its own chunk), sizes differing by at most one; runs of one
    batchable group side by side (the sort is stable: design order inside a group)."""
    ordered = sorted(specs, key=_group)
    n = len(ordered)
    count = min(n, workers * math.ceil(n / (workers * batch_size)))
    bounds = [i * n // count for i in range(count + 1)] if n else [0]
    return [ordered[a:b] for a, b in zip(bounds, bounds[1:], strict=False)]


@contextlib.contextmanager
def open_client(scheduler: str | None, n_workers: int | None = None,
                timeout_s: float = 10.0) -> Iterator[Any]:
    """A ``distributed.Client`` to ``scheduler``, else to an embedded ``LocalCluster`` of
    ``n_workers`` (default: the machine's cores) single-threaded worker processes."""
    import logging

    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{timeout_s}s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise EngineError(f"scheduler {scheduler!r} does not answer "
                              f"({_one_line(exc)})") from None
        with client:
            yield client
        return
    cluster = LocalCluster(n_workers=n_workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    with cluster, Client(cluster) as client:
        yield client


class Progress:
    """One line on ``stream`` (updated at most every ``interval_s``): runs done, failed, ETA."""

    def __init__(self, total: int, done: int, failed: int, stream: TextIO | None = None,
                 interval_s: float = 1.0) -> None:
        self.total, self.done, self.failed = total, done, failed
        self.resumed = done
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s = interval_s
        self._start = self._last = time.monotonic()

    def update(self, rows: Sequence[Mapping[str, Any]], final: bool = False) -> None:
        self.done += len(rows)
        self.failed += sum(1 for r in rows if r.get("status") != "ok")
        now = time.monotonic()
        if not final and now - self._last < self.interval_s:
            return
        self._last = now
        rate = (self.done - self.resumed) / max(now - self._start, 1e-9)
        left = self.total - self.done
        eta = f"{left / rate:.0f} s" if rate > 0 else "?"
        print(f"sweep: {self.done}/{self.total} runs ({self.failed} failed), "
              f"{rate:.2f} runs/s, ETA {eta}", file=self.stream, flush=True)


def code_fingerprint() -> str:
    """What computes a run besides its scenario: the compiled core's sources (the kernel
    cache's key, core/jit.py) and every config file of the three packages, hashed."""
    from ductbot_control.core import jit
    from ductbot_control.core.config_files import config_path

    h = hashlib.sha256(jit.cache_dir().name.encode())
    for package in ("ductbot_bringup", "ductbot_control", "ductbot_sim"):
        for path in sorted(config_path(package, "").rglob("*.yaml")):
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _check_design_file(out: Path, design: Design) -> None:
    """A resumed sweep reads back rows only of the same design computed by the same code."""
    path = out / DESIGN
    ids = [s.run_id for s in design.runs]
    code = code_fingerprint()
    if path.exists():
        stored = json.loads(path.read_text())
        if stored.get("run_ids") != ids:
            raise ValueError(f"{out} holds another sweep (its design differs): use another --out")
        if stored.get("code") != code:
            raise ValueError(f"{out} holds rows computed by another version of the code (core "
                             "or config changed since): use another --out")
    else:
        path.write_text(json.dumps({"keys": list(design.keys), "run_ids": ids,
                                    "code": code}) + "\n")


def execute(design: Design, out: Path, client: Any, batch_size: int, transient_s: float,
            stream: TextIO | None = None, engine_start_s: float = 0.0) -> dict[str, Any]:
    """Run the design's missing runs on ``client``; write the table, summary and plots.

    Returns the summary (``summary.json``; ``wall_s`` from submission to the last row, the
    engine's start apart in ``engine_start_s``). On KeyboardInterrupt the finished chunks stay
    in the table and the summary says ``complete: false``; the exception is re-raised."""
    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    _check_design_file(out, design)
    cols = columns(design)
    writer = output.ResultsWriter(out, cols)
    todo = [s for s in design.runs if s.run_id not in writer.rows]
    failed = sum(1 for r in writer.rows.values() if r.get("status") != "ok")
    progress = Progress(len(design.runs), len(writer.rows), failed, stream)
    workers = max(1, sum(client.nthreads().values()))
    parts = chunks(todo, batch_size, workers)
    extra = {"engine_start_s": engine_start_s, "batch_size": batch_size, "chunks": len(parts),
             "resumed": len(writer.rows), "merged_duplicates": design.merged,
             "workers": len(client.nthreads()), "worker_threads": workers}
    interrupted = False
    try:
        if parts:
            from distributed import as_completed

            futures = [client.submit(run_chunk, part, transient_s, pure=False)
                       for part in parts]
            for future in as_completed(futures):
                rows = future.result()
                writer.append(rows)
                progress.update(rows)
        progress.update([], final=True)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        ids = [s.run_id for s in design.runs]
        rows = [writer.rows[i] for i in ids if i in writer.rows]
        if interrupted or len(rows) < len(ids):
            writer.close()
        else:
            writer.finalize(ids)
        wall_s = time.perf_counter() - start
        extra["runs_per_s"] = (len(rows) - extra["resumed"]) / wall_s if wall_s > 0 else 0.0
        summary = output.summarize(rows, metric_names(), len(ids), wall_s, extra)
        output.write_summary(out, _json_safe(summary))
        output.write_schema(out, cols, rows, DESCRIPTIONS)
        if rows and not interrupted:
            varied = [k for k in design.keys if k != "seed"] or ["seed"]
            output.write_plots(out, rows, varied)
    return summary


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Mapping):
        return {k: _json_safe(v) for k, v in value.items()}
    return value
