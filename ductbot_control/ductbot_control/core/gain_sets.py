"""Controller configuration files: controller.yaml and its named gain sets.

``gain_sets`` maps a name to the sections ``backstepping``, ``pd_backstepping`` and
``disturbance`` (:func:`ductbot_control.core.controller.make_controller` reads them);
``gain_set`` names the default; ``icr_estimator`` is shared by every set. The sets and why
they differ: docs/control.md, "Gain sets".
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ductbot_control.core.config_files import config_path
from ductbot_control.core.params import read_yaml

__all__ = ["default_controller_config_path", "gain_set_names", "load_controller_config"]


def default_controller_config_path() -> Path:
    """The package's config/controller.yaml (source tree, else installed)."""
    return config_path("ductbot_control", "controller.yaml")


def load_controller_config(
    path: str | Path | None = None, gain_set: str | None = None
) -> dict[str, Any]:
    """The controller configuration mapping (sections ``backstepping``, ``pd_backstepping``,
    ``disturbance``, ``icr_estimator``) from YAML.

    A file with ``gain_sets`` (named mappings of those sections) yields the set ``gain_set``
    (None: the file's ``gain_set`` key) plus the shared ``icr_estimator``; a file without
    them is returned as it is."""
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
    chosen = {k: dict(v or {}) for k, v in sets[name].items()}
    if "icr_estimator" in data:
        chosen["icr_estimator"] = dict(data["icr_estimator"] or {})
    return chosen


def gain_set_names(path: str | Path | None = None) -> tuple[str, ...]:
    """The named gain sets of controller.yaml (docs/control.md, "Gain sets")."""
    config = Path(path) if path is not None else default_controller_config_path()
    data = read_yaml(config) or {}
    return tuple(data.get("gain_sets", {})) if isinstance(data, dict) else ()
