"""Controller configuration files: controller.yaml and its named gain sets.

``gain_sets`` maps a name to the sections ``backstepping``, ``pd_backstepping`` and
``disturbance`` (:func:`ductbot_control.core.controller.make_controller` reads them);
``gain_set`` names the default; ``icr_estimator`` is shared by every set. A set may hold
``feedback_overrides``: per feedback mode (the scenario's ``feedback``), section keys that
replace the set's own when the law runs on that feedback (``product`` tunes its heading loop
for the noise-free true pose). The sets and why they differ: docs/control.md, "Gain sets".
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ductbot_control.core.config_files import config_path
from ductbot_control.core.params import read_yaml

__all__ = ["FEEDBACK_MODES", "default_controller_config_path", "gain_set_names",
           "load_controller_config"]

# what a law can run on: the scenario's ``feedback`` (docs/scenarios.md)
FEEDBACK_MODES = ("truth", "wheel_odometry", "localizer")


def default_controller_config_path() -> Path:
    """The package's config/controller.yaml (source tree, else installed)."""
    return config_path("ductbot_control", "controller.yaml")


def load_controller_config(
    path: str | Path | None = None, gain_set: str | None = None, feedback: str | None = None
) -> dict[str, Any]:
    """The controller configuration mapping (sections ``backstepping``, ``pd_backstepping``,
    ``disturbance``, ``icr_estimator``) from YAML.

    A file with ``gain_sets`` (named mappings of those sections) yields the set ``gain_set``
    (None: the file's ``gain_set`` key) plus the shared ``icr_estimator``; a file without
    them is returned as it is. ``feedback`` (truth, wheel_odometry, localizer; None: not
    known, e.g. the node started on its own) applies the set's ``feedback_overrides`` entry
    for that mode, if any, key by key over the set's sections. The offline runner and the
    graph's node both get their gains here, through ``Scenario.build_controller_gains``."""
    config = Path(path) if path is not None else default_controller_config_path()
    data = read_yaml(config) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{config} must hold a mapping, got {type(data).__name__}")
    if "gain_sets" not in data:
        return data
    sets = data["gain_sets"]
    name = gain_set if gain_set is not None else data.get("gain_set")
    if not isinstance(sets, dict) or name not in sets or not isinstance(sets[name], dict):
        known = sorted(sets) if isinstance(sets, dict) else []
        raise ValueError(f"{config}: unknown gain set {name!r} (known: {known})")
    chosen = {k: dict(v or {}) for k, v in sets[name].items() if k != "feedback_overrides"}
    overrides = sets[name].get("feedback_overrides") or {}
    if not isinstance(overrides, dict) or not set(overrides) <= set(FEEDBACK_MODES):
        raise ValueError(f"{config}: gain set {name!r}: feedback_overrides must map feedback "
                         f"modes {FEEDBACK_MODES} to sections, got {overrides!r}")
    for section, values in (overrides.get(feedback) or {}).items():
        if section not in chosen or not isinstance(values, dict):
            raise ValueError(f"{config}: gain set {name!r}, feedback_overrides.{feedback}: "
                             f"{section!r} must name a section of the set with a mapping")
        chosen[section].update(values)
    if "icr_estimator" in data:
        chosen["icr_estimator"] = dict(data["icr_estimator"] or {})
    return chosen


def gain_set_names(path: str | Path | None = None) -> tuple[str, ...]:
    """The named gain sets of controller.yaml (docs/control.md, "Gain sets")."""
    config = Path(path) if path is not None else default_controller_config_path()
    data = read_yaml(config) or {}
    return tuple(data.get("gain_sets", {})) if isinstance(data, dict) else ()
