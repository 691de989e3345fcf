"""Designs of experiments over scenario keys: grid x Monte-Carlo draws, seeded, with run ids.

A design is built from base scenarios (files or shipped names, with ``--set`` overrides), grid
axes ``key=v1,v2,...`` and random keys ``key=DIST``::

    DIST = uniform:LO:HI      float, LO < HI
         | normal:MU:SIGMA    float, SIGMA > 0
         | int:LO:HI          integer, LO <= HI, both ends included
         | choice:A,B,...     one of the values (parsed as YAML scalars), uniformly

Every run is one (base, grid point, draw i) for ``i < runs``. Draw i takes the i-th value of
each random key from that key's own generator ``default_rng([seed, crc32(key)])``: the draws are
common to every base and grid point (common random numbers: a comparison between grid points
is not blurred by different samples), and prefix-stable (draw i does not change when ``runs``
grows or another key is added). Unless ``seed`` is itself a grid or random key, draw i runs
with scenario ``seed = base seed + i`` (its own brush r_n and sensor noise).

Validation up front, before anything is written: unknown keys, empty ranges, non-finite
distribution parameters, keys given twice and every grid value / distribution end applied to
each base (``Scenario.with_overrides`` validates) raise ValueError naming the spec. A draw that
is invalid only in combination (say a normal tail below a bound) is left to the worker, which
records it as a failed run. A run's id is the hash of its resolved scenario data (name and
description excluded), so equal physics is one run and a resumed sweep recognises its rows.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from ductbot_bringup.offline.scenario import (
    Scenario,
    load_scenario,
    parse_override,
    scenario_from_dict,
)

DISTRIBUTIONS = ("uniform", "normal", "int", "choice")


@dataclass(frozen=True)
class Distribution:
    """One random key's distribution (see module docstring for the syntax)."""

    kind: str
    args: tuple[Any, ...]

    def sample(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` draws as plain Python values (float, int or the choice's scalars)."""
        if self.kind == "uniform":
            return [float(v) for v in rng.uniform(self.args[0], self.args[1], size=n)]
        if self.kind == "normal":
            return [float(v) for v in rng.normal(self.args[0], self.args[1], size=n)]
        if self.kind == "int":
            return [int(v) for v in rng.integers(self.args[0], self.args[1], size=n,
                                                 endpoint=True)]
        return [self.args[int(i)] for i in rng.integers(0, len(self.args), size=n)]

    def probes(self) -> tuple[Any, ...]:
        """Values checked against each base up front: the ends, the mean, every choice."""
        if self.kind == "normal":
            return (self.args[0],)
        return tuple(self.args)


def _number(spec: str, text: str, integer: bool = False) -> float:
    try:
        value = int(text) if integer else float(text)
    except ValueError:
        what = "an integer" if integer else "a number"
        raise ValueError(f"random {spec!r}: {text!r} is not {what}") from None
    if not math.isfinite(value):
        raise ValueError(f"random {spec!r}: {text!r} is not finite (the draws would be NaN)")
    return value


def parse_distribution(spec: str, text: str) -> Distribution:
    """Parse ``uniform:LO:HI``, ``normal:MU:SIGMA``, ``int:LO:HI`` or ``choice:A,B,...``."""
    kind, _, rest = text.partition(":")
    kind = kind.strip()
    if kind == "choice":
        values = [v.strip() for v in rest.split(",")] if rest.strip() else []
        if not values or not all(values):
            raise ValueError(f"random {spec!r}: choice needs values, e.g. choice:slip,rigid")
        parsed = tuple(yaml.safe_load(v) for v in values)
        if any(isinstance(v, float) and not math.isfinite(v) for v in parsed):
            raise ValueError(f"random {spec!r}: a choice is not finite")
        return Distribution("choice", parsed)
    if kind not in DISTRIBUTIONS:
        raise ValueError(f"random {spec!r}: unknown distribution {kind!r} "
                         f"(known: {list(DISTRIBUTIONS)})")
    parts = rest.split(":")
    if len(parts) != 2:
        raise ValueError(f"random {spec!r}: expected {kind}:A:B")
    a, b = (_number(spec, p.strip(), integer=kind == "int") for p in parts)
    if kind == "uniform" and not a < b:
        raise ValueError(f"random {spec!r}: empty range, need LO < HI")
    if kind == "int" and not a <= b:
        raise ValueError(f"random {spec!r}: empty range, need LO <= HI")
    if kind == "normal" and not b > 0.0:
        raise ValueError(f"random {spec!r}: SIGMA must be > 0")
    return Distribution(kind, (a, b))


def _split(spec: str, what: str) -> tuple[str, str]:
    key, sep, value = spec.partition("=")
    key = key.strip()
    if not sep or not key or not value.strip():
        form = "v1,v2,..." if what == "grid" else "DIST"
        raise ValueError(f"{what} {spec!r}: expected key.path={form}")
    parse_override(f"{key}=0")  # checks the key path syntax
    return key, value.strip()


def parse_grid(specs: Sequence[str]) -> dict[str, list[Any]]:
    """``key=v1,v2,...`` -> {key: [values parsed as YAML scalars]}."""
    axes: dict[str, list[Any]] = {}
    for spec in specs:
        key, values = _split(spec, "grid")
        items = [v.strip() for v in values.split(",")]
        if not all(items):
            raise ValueError(f"grid {spec!r}: empty value")
        if key in axes:
            raise ValueError(f"grid {spec!r}: key {key!r} given twice")
        axes[key] = [yaml.safe_load(v) for v in items]
    return axes


def parse_random(specs: Sequence[str]) -> dict[str, Distribution]:
    """``key=DIST`` -> {key: Distribution}."""
    out: dict[str, Distribution] = {}
    for spec in specs:
        key, text = _split(spec, "random")
        if key in out:
            raise ValueError(f"random {spec!r}: key {key!r} given twice")
        out[key] = parse_distribution(spec, text)
    return out


@dataclass(frozen=True)
class RunSpec:
    """One planned run: its id, what it varies and the scenario data the worker validates."""

    run_id: str
    name: str
    scenario: str  # base scenario name
    draw: int
    params: Mapping[str, Any]  # varied key -> value (always includes ``seed``)
    data: Mapping[str, Any]  # the scenario as plain data (Scenario.to_dict + the run's values)


def set_key(data: dict[str, Any], key: str, value: Any) -> None:
    """Set the dotted ``key`` in nested ``data`` (sections created as needed)."""
    path, _ = parse_override(f"{key}=0")
    node = data
    for part in path[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ValueError(f"key {key!r}: {part!r} is not a section")
        node = child
    node[path[-1]] = value


def _canonical(value: Any) -> Any:
    """Numbers as floats (``30`` and ``30.0`` are one value, as the scenario reads them)."""
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_canonical(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def run_id(data: Mapping[str, Any]) -> str:
    """Hash of the scenario data without ``name`` and ``description`` (16 hex digits); the
    data is hashed as the scenario resolves it (numbers as floats), without building it."""
    physics = {k: v for k, v in data.items() if k not in ("name", "description")}
    text = json.dumps(_canonical(physics), sort_keys=True, separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Design:
    """A resolved design: the runs in order and the varied keys (the parameter columns)."""

    runs: tuple[RunSpec, ...]
    keys: tuple[str, ...]
    merged: int  # runs of the plan that were equal to an earlier one (same id)


def _check_values(base: Scenario, key: str, values: Sequence[Any], what: str) -> None:
    data = base.to_dict()
    for value in values:
        probe = copy.deepcopy(data)
        try:
            set_key(probe, key, value)
            scenario_from_dict(probe)
        except ValueError as exc:
            raise ValueError(f"{what} {key}={value!r} on scenario {base.name!r}: {exc}") from None


def build_design(
    scenarios: Sequence[str],
    overrides: Sequence[str] = (),
    grid: Sequence[str] = (),
    random: Sequence[str] = (),
    runs: int = 1,
    seed: int = 0,
) -> Design:
    """Validate the specs and list the runs (module docstring)."""
    if runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    if seed < 0:
        raise ValueError(f"--seed must be >= 0, got {seed}")
    if not scenarios:
        raise ValueError("no scenario given")
    axes = parse_grid(grid)
    dists = parse_random(random)
    both = sorted(set(axes) & set(dists))
    if both:
        raise ValueError(f"keys both in --grid and --random: {both}")
    bases = [load_scenario(name, overrides) for name in scenarios]
    for base in bases:
        for key, values in axes.items():
            _check_values(base, key, values, "grid")
        for key, dist in dists.items():
            _check_values(base, key, dist.probes(), "random")
    draws = {key: dist.sample(np.random.default_rng([seed, zlib.crc32(key.encode())]), runs)
             for key, dist in dists.items()}
    seeded = "seed" in axes or "seed" in dists
    keys = tuple(["seed", *[k for k in (*axes, *dists) if k != "seed"]])
    out: list[RunSpec] = []
    seen: set[str] = set()
    merged = 0
    for base in bases:
        base_data = base.to_dict()
        for g, point in enumerate(itertools.product(*axes.values())):
            for i in range(runs):
                data = copy.deepcopy(base_data)
                chosen = dict(zip(axes, point, strict=True))
                chosen.update({k: v[i] for k, v in draws.items()})
                if not seeded:
                    chosen["seed"] = base.seed + i
                for key, value in chosen.items():
                    set_key(data, key, value)
                data["name"] = f"{base.name}-g{g}-r{i}"
                rid = run_id(data)
                if rid in seen:
                    merged += 1
                    continue
                seen.add(rid)
                out.append(RunSpec(rid, data["name"], base.name, i,
                                   {k: chosen[k] for k in keys}, data))
    return Design(tuple(out), keys, merged)
