"""A sweep's files: the streamed results table, its schema, ``summary.json`` and the plots.

``results.csv`` gets one row per finished run, appended (flushed and fsynced) as each chunk
comes back, so a client killed at any moment leaves every finished chunk on disk. Reopening it
(resume) drops a torn last line, checks the header against the sweep's columns and skips every
run id already present; rows are deduplicated by ``run_id`` on every append, so a chunk that
Dask ran twice (a worker died after finishing it) is written once. When the sweep completes the
table is rewritten in design order (atomically), so an interrupted-and-resumed sweep ends with
the same table as an uninterrupted one. ``results.schema.json`` names every column's type;
``summary.json`` says whether the table is ``complete``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

RESULTS = "results.csv"
SCHEMA = "results.schema.json"
SUMMARY = "summary.json"
# metric keys that echo a setting, not a result
SETTINGS = ("duration_s", "transient_s", "settle_band_m")
PLOTTED = ("rms_e_y_m", "peak_abs_e_y_m", "rms_e_x_m", "saturation_fraction")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest exact round trip, 'inf' / 'nan' as pandas reads them
    return str(value)


def parse_cell(text: str) -> Any:
    """A CSV cell back to None / bool / int / float / str."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


class ResultsWriter:
    """Append-only, deduplicating writer of ``results.csv`` (module docstring)."""

    def __init__(self, directory: Path, columns: Sequence[str]) -> None:
        self.path = directory / RESULTS
        self.columns = list(columns)
        self.rows: dict[str, dict[str, Any]] = {}
        if self.path.exists():
            self._load()
            self._file = self.path.open("a", newline="", encoding="utf-8")
        else:
            self._file = self.path.open("w", newline="", encoding="utf-8")
            csv.writer(self._file).writerow(self.columns)
            self._sync()
        self._writer = csv.writer(self._file)

    def _load(self) -> None:
        raw = self.path.read_bytes()
        if raw and not raw.endswith(b"\n"):  # a line torn by a killed client
            raw = raw[: raw.rfind(b"\n") + 1]
            with self.path.open("r+b") as handle:
                handle.truncate(len(raw))
        lines = raw.decode("utf-8").splitlines()
        reader = csv.reader(lines)
        header = next(reader, None)
        if header != self.columns:
            raise ValueError(f"{self.path} holds another sweep (its columns differ from this "
                             "one's): use another --out")
        for cells in reader:
            row = {c: parse_cell(v) for c, v in zip(self.columns, cells, strict=True)}
            self.rows.setdefault(str(row["run_id"]), row)

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, rows: Iterable[Mapping[str, Any]]) -> int:
        """Write the rows whose run id is new; return how many were written."""
        written = 0
        for row in rows:
            rid = str(row["run_id"])
            if rid in self.rows:
                continue
            self.rows[rid] = {c: row.get(c) for c in self.columns}
            self._writer.writerow([_cell(row.get(c)) for c in self.columns])
            written += 1
        self._sync()
        return written

    def close(self) -> None:
        self._file.close()

    def finalize(self, order: Sequence[str]) -> None:
        """Rewrite the table in ``order`` (the design's run ids), atomically."""
        self.close()
        tmp = self.path.with_suffix(".tmp")
        with tmp.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            for rid in order:
                if rid in self.rows:
                    writer.writerow([_cell(self.rows[rid].get(c)) for c in self.columns])
        os.replace(tmp, self.path)


def column_type(values: Iterable[Any]) -> str:
    """``bool``, ``int``, ``float`` or ``string`` from the non-empty values of a column."""
    kinds = {type(v) for v in values if v is not None}
    if not kinds:
        return "float"
    if kinds == {bool}:
        return "bool"
    if kinds == {int}:
        return "int"
    if kinds <= {int, float}:
        return "float"
    return "string"


# SI unit of a name by its suffix (docs/architecture.md vocabulary), longest suffix first
UNITS = (("_radps", "rad/s"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_m2s", "m^2 s"),
         ("_kgm2", "kg m^2"), ("_rad", "rad"), ("_nm", "N m"), ("_kg", "kg"), ("_hz", "Hz"),
         ("_n", "N"), ("_m", "m"), ("_s", "s"))
# paper symbols whose last letter is not a unit (docs/model.md): dimensionless
SYMBOLS = {"C_s", "k_s", "mu_x", "mu_y", "c_rr"}


def unit(name: str, kind: str) -> str | None:
    """The column's SI unit from the suffix of its name's last part; ``"1"`` for flags,
    strings, ids, counts, the dimensionless metrics and the paper's dimensionless symbols
    (``C_s``, ``mu_y``, ...); None for a varied key whose name carries no unit (a gain such as
    ``controller.gains.k4``: its unit is in controller.yaml)."""
    last = name.rsplit(".", 1)[-1]
    if last in SYMBOLS or kind in ("bool", "string"):
        return "1"
    for suffix, text in UNITS:
        if last.endswith(suffix):
            return text
    return "1" if "." not in name else None


def write_schema(directory: Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]],
                 descriptions: Mapping[str, str]) -> None:
    """``results.schema.json``: format, key, and each column's name, type, unit, meaning."""
    kinds = {c: column_type(r.get(c) for r in rows) for c in columns}
    schema = {
        "format": "csv", "file": RESULTS, "key": "run_id",
        "null": "empty cell", "read_with": "pandas.read_csv(path, keep_default_na=True), or "
        "ductbot_bringup.studies.sweep_output.read_results(directory)",
        "columns": [{"name": c, "type": kinds[c], "unit": unit(c, kinds[c]),
                     "description": descriptions.get(c, "")} for c in columns],
    }
    (directory / SCHEMA).write_text(json.dumps(schema, indent=2) + "\n")


_READERS: dict[str, Callable[[str], Any]] = {"bool": lambda t: t == "True", "int": int,
                                             "float": float, "string": str}


def read_results(directory: Path) -> list[dict[str, Any]]:
    """``results.csv`` typed by ``results.schema.json`` (empty cell = None); ValueError if the
    header differs from the schema or a cell is not of its column's type."""
    schema = json.loads((directory / SCHEMA).read_text())
    kinds = {c["name"]: c["type"] for c in schema["columns"]}
    with (directory / RESULTS).open(newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        header = next(reader, [])
        if header != list(kinds):
            raise ValueError(f"{directory / RESULTS}: header differs from {SCHEMA}")
        rows = []
        for cells in reader:
            row = {}
            for name, text in zip(header, cells, strict=True):
                if kinds[name] == "bool" and text not in ("True", "False", ""):
                    raise ValueError(f"column {name!r}: {text!r} is not a bool")
                row[name] = None if text == "" else _READERS[kinds[name]](text)
            rows.append(row)
    return rows


def _finite(values: Iterable[Any]) -> np.ndarray:
    return np.array([float(v) for v in values
                     if isinstance(v, int | float) and not isinstance(v, bool)
                     and math.isfinite(v)], dtype=float)


def metric_stats(rows: Sequence[Mapping[str, Any]], metric: str) -> dict[str, Any]:
    """Median, P10, P90 and worst (largest magnitude) of a metric over the runs where it is
    finite; for a yes/no metric the fraction of runs where it is true."""
    values = [r.get(metric) for r in rows]
    if column_type(values) == "bool":
        flags = [bool(v) for v in values if v is not None]
        return {"n": len(flags), "fraction_true": float(np.mean(flags)) if flags else None}
    finite = _finite(values)
    non_finite = sum(1 for v in values if isinstance(v, float) and not math.isfinite(v))
    if finite.size == 0:
        return {"n": 0, "non_finite": non_finite}
    p10, median, p90 = np.percentile(finite, [10, 50, 90])
    worst = float(finite[np.argmax(np.abs(finite))])
    return {"n": int(finite.size), "non_finite": non_finite, "median": float(median),
            "p10": float(p10), "p90": float(p90), "worst": worst}


def summarize(rows: Sequence[Mapping[str, Any]], metrics: Sequence[str], planned: int,
              wall_s: float, extra: Mapping[str, Any]) -> dict[str, Any]:
    """The content of ``summary.json``."""
    failed = [r for r in rows if r.get("status") != "ok"]
    reasons: dict[str, int] = {}
    for r in failed:
        reason = str(r.get("reason") or "").split(":", 1)[0]
        reasons[reason] = reasons.get(reason, 0) + 1
    return {
        "runs": len(rows), "failed": len(failed), "planned": planned,
        "complete": len(rows) == planned, "wall_s": wall_s, "failures": reasons, **extra,
        "metrics": {m: metric_stats(rows, m) for m in metrics if m not in SETTINGS},
    }


def write_summary(directory: Path, summary: Mapping[str, Any]) -> None:
    (directory / SUMMARY).write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")


def _axis(values: Sequence[Any]) -> tuple[np.ndarray, list[str] | None]:
    """Numeric positions of parameter values; categories (strings) get 0, 1, ... and labels."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=float), None
    labels = sorted({str(v) for v in values})
    return np.array([labels.index(str(v)) for v in values], dtype=float), labels


def write_plots(directory: Path, rows: Sequence[Mapping[str, Any]],
                keys: Sequence[str]) -> list[Path]:
    """``plots/<metric>_vs_<key>.png`` (one figure per varied key, the main metrics as panels,
    failed runs as red crosses) and ``plots/failure_map.png`` (the first two varied keys, or the
    first one against the draw, coloured by status)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = directory / "plots"
    out_dir.mkdir(exist_ok=True)
    written: list[Path] = []
    failed = np.array([r.get("status") != "ok" for r in rows])
    for key in keys:
        x, labels = _axis([r[key] for r in rows])
        fig, axes = plt.subplots(len(PLOTTED), 1, figsize=(6, 2.2 * len(PLOTTED)), sharex=True)
        for ax, metric in zip(axes, PLOTTED, strict=True):
            y = np.array([v if isinstance(v, int | float) else np.nan
                          for v in (r.get(metric) for r in rows)], dtype=float)
            ax.plot(x[~failed], y[~failed], ".", label="ok")
            ax.plot(x[failed], y[failed], "rx", label="failed")
            ax.set_ylabel(metric, fontsize=8)
        axes[0].legend(fontsize=7)
        axes[-1].set_xlabel(key)
        if labels is not None:
            axes[-1].set_xticks(range(len(labels)), labels)
        fig.tight_layout()
        path = out_dir / f"metrics_vs_{key}.png"
        fig.savefig(path, dpi=80)
        plt.close(fig)
        written.append(path)
    fig, ax = plt.subplots(figsize=(6, 4))
    first = [r[keys[0]] for r in rows]
    x, xl = _axis(first)
    if len(keys) > 1:
        y, yl = _axis([r[keys[1]] for r in rows])
        ax.set_ylabel(keys[1])
    else:
        y, yl = np.array([float(r["draw"]) for r in rows]), None
        ax.set_ylabel("draw")
    ax.plot(x[~failed], y[~failed], "g.", label="ok")
    ax.plot(x[failed], y[failed], "rx", label="failed")
    ax.set_xlabel(keys[0])
    if xl is not None:
        ax.set_xticks(range(len(xl)), xl)
    if yl is not None:
        ax.set_yticks(range(len(yl)), yl)
    ax.legend(fontsize=7)
    ax.set_title(f"failure map: {int(failed.sum())} of {len(rows)} failed")
    fig.tight_layout()
    path = out_dir / "failure_map.png"
    fig.savefig(path, dpi=80)
    plt.close(fig)
    written.append(path)
    return written
