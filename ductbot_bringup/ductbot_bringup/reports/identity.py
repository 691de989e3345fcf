"""What a run was: scenario, controller and gains, feedback, plant, brush, seed, duration, bag.

ROS-free. ``identify(source, run)`` reads the run directory around ``source`` (the path given to
``ductbot analyze``: a bag directory, an ``.mcap`` / ``.db3`` inside one, a ``ductbot run``
directory or a ``ductbot simulate`` run directory): its ``scenario.yaml`` (written by both verbs)
and, for a graph run, ``params/tracking_controller.yaml`` (the gains the controller node was
actually given). Without a scenario file (a bag recorded on the robot) the fields say
"not recorded". ``software_version()`` names the software that made the report (the run
directory records no version): the package version and, in a git checkout, the commit.
"""

from __future__ import annotations

import subprocess
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ductbot_bringup.bags.reader import BagRun
from ductbot_bringup.offline.scenario import scenario_from_dict

NOT_RECORDED = "not recorded"
CONTROLLER_PARAMS = Path("params") / "tracking_controller.yaml"
FIELDS: tuple[tuple[str, str], ...] = (
    ("scenario", "scenario"), ("controller", "controller"), ("gains", "gains"),
    ("feedback", "feedback"), ("plant", "plant"), ("brush", "brush"),
    ("reference", "reference"), ("seed", "seed"), ("duration", "duration"),
    ("source", "bag / run"),
)


@dataclass(frozen=True)
class RunIdentity:
    """Display strings (units included) describing one run; see :data:`FIELDS`."""

    scenario: str = NOT_RECORDED
    controller: str = NOT_RECORDED
    gains: str = NOT_RECORDED
    feedback: str = NOT_RECORDED
    plant: str = NOT_RECORDED
    brush: str = NOT_RECORDED
    reference: str = NOT_RECORDED
    seed: str = NOT_RECORDED
    duration: str = NOT_RECORDED
    source: str = NOT_RECORDED


def _number(value: Any) -> str:
    """A number for the report's first screen: floats to 3 significant digits, as its metrics
    (the exact values are in the run directory's ``params/`` and ``scenario.yaml``)."""
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_number(v) for v in value) + "]"
    return str(value)


def _pairs(mapping: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={_number(v)}" for k, v in sorted(mapping.items())) or "-"


def _section(data: Any, key: str) -> Mapping[str, Any]:
    """``data[key]`` if both are mappings, else ``{}`` (a hand-edited file may hold anything)."""
    value = data.get(key) if isinstance(data, Mapping) else None
    return value if isinstance(value, Mapping) else {}


def run_directory(source: Path) -> Path | None:
    """The directory holding ``scenario.yaml`` for ``source`` (itself, or one / two levels up:
    bag directory, bag file), else None."""
    for candidate in (source, source.parent, source.parent.parent):
        if candidate.is_dir() and (candidate / "scenario.yaml").is_file():
            return candidate
    return None


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return None


def _node_gains(directory: Path, controller: str) -> dict[str, Any] | None:
    """Gains of ``controller`` from the controller node's params file (flat dotted names)."""
    data = _read_yaml(directory / CONTROLLER_PARAMS)
    flat = _section(_section(data, "tracking_controller"), "ros__parameters")
    prefix = f"gains.{controller}."
    gains = {str(k)[len(prefix):]: v for k, v in flat.items() if str(k).startswith(prefix)}
    return gains or None


def _scenario_gains(raw: Mapping[str, Any], controller: str) -> tuple[dict[str, Any], str]:
    """Merged gains (controller.yaml + the scenario's overrides), else the overrides alone."""
    try:
        return dict(scenario_from_dict(raw).build_controller_gains().get(controller, {})), ""
    except (ValueError, TypeError, AttributeError, KeyError):  # a hand-edited scenario
        overrides = _section(_section(raw, "controller"), "gains")
        return dict(overrides), " (overrides of controller.yaml only)"


def _duration(raw: Mapping[str, Any], run: BagRun) -> str:
    t = np.asarray(run.series.get("t_s", np.zeros(0)), dtype=float)
    recorded = f"{float(t[-1] - t[0]):.1f} s recorded" if t.size else "nothing recorded"
    planned = raw.get("duration_s")
    if isinstance(planned, (int, float)) and not isinstance(planned, bool):
        return f"{float(planned):.1f} s ({recorded})"
    return recorded


def _brush(raw: Mapping[str, Any]) -> str:
    brush = _section(raw, "brush")
    if not brush:
        return NOT_RECORDED
    if not brush.get("enabled", True):
        return "off (no wall contact)"
    return (f"F_p = {_number(brush.get('F_p_n', '?'))} N, arm period "
            f"{_number(brush.get('arm_period_s', '?'))} s")


def _feedback(raw: Mapping[str, Any]) -> str:
    feedback = raw.get("feedback")
    if feedback is None:
        return "not set"
    return _pairs(feedback) if isinstance(feedback, Mapping) else str(feedback)


def read_scenario(source: str | Path | None) -> tuple[Path | None, Mapping[str, Any] | None]:
    """(run directory, its ``scenario.yaml`` as written) around ``source``; None where absent
    or unreadable."""
    directory = run_directory(Path(source)) if source is not None else None
    raw = _read_yaml(directory / "scenario.yaml") if directory is not None else None
    return directory, raw if isinstance(raw, Mapping) else None


def _reference(reference: Any) -> str:
    if not isinstance(reference, Mapping):
        return str(reference)
    rest = {k: v for k, v in reference.items() if k != "type"}
    return f"{reference.get('type', '?')}: {_pairs(rest)}" if rest else str(reference.get("type"))


def identify(source: str | Path | None, run: BagRun) -> RunIdentity:
    """The :class:`RunIdentity` of ``run``, read from the run directory around ``source``."""
    where = str(source) if source is not None else NOT_RECORDED
    directory, raw = read_scenario(source)
    if raw is None:
        return RunIdentity(duration=_duration({}, run), source=where)
    controller = _section(raw, "controller")
    kind = str(controller.get("type", NOT_RECORDED))
    node = _node_gains(directory, kind) if directory is not None else None
    gains, note = (node, "") if node else _scenario_gains(raw, kind)
    icr = controller.get("icr_x_mode", "fixed")
    icr_text = f"ICR_x {icr}" + (f" {_number(controller.get('icr_x_m', 0.0))} m"
                                 if icr == "fixed" else "")
    plant = _section(raw, "plant")
    reference = raw.get("reference")
    description = raw.get("description")
    return RunIdentity(
        scenario=str(raw.get("name", NOT_RECORDED)) + (f": {description}" if description else ""),
        controller=f"{kind}, {icr_text}",
        gains=_pairs(gains) + note,
        feedback=_feedback(raw),
        plant=(f"{plant.get('fidelity', NOT_RECORDED)} (parameter set "
               f"{plant.get('parameter_set', 'default')})"),
        brush=_brush(raw),
        reference=_reference(reference),
        seed=str(raw.get("seed", NOT_RECORDED)),
        duration=_duration(raw, run),
        source=where,
    )


def software_version() -> str:
    """``ductbot_bringup <version>``, plus ``git <commit>`` (``+ local changes`` if the
    checkout is dirty) when the package runs from a git checkout."""
    try:
        text = f"ductbot_bringup {metadata.version('ductbot_bringup')}"
    except metadata.PackageNotFoundError:
        text = "ductbot_bringup (version unknown)"
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "-C", str(here), "rev-parse", "--short=10", "HEAD"],
                                capture_output=True, text=True, timeout=10, check=True)
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=20, check=True)
    except (OSError, subprocess.SubprocessError):
        return text
    return f"{text}, git {commit.stdout.strip()}" + (" + local changes" if dirty.stdout.strip()
                                                     else "")
