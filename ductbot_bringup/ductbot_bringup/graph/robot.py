"""``ductbot run --robot FILE``: the robot's own description. ROS-free.

A YAML mapping (every field documented, with units and how to measure it, in docs/robot.md)::

    name: my-robot                # free text, printed and kept in RUN/robot.yaml
    platform:                     # PlatformParams fields (docs/model.md); omitted: the default
      m_kg: 16.0                  #   set's value
      I_kgm2: 0.39
      r_m: 0.05
      w_m: 0.23
      tau_max_nm: 0.95
    driver:
      command_timeout_s: 0.2      # the driver's watchdog and stale bound [s]

``platform`` becomes ``plant.overrides`` of the scenario (before the ``--set`` overrides, which
win): the controller's nominal model and, with the simulator, the simulated plant, through the
same path as every other platform value (graph/node_params.py). ``platform.tau_max_nm`` and
``driver.command_timeout_s`` are the limits the driver side gets: platform_sim's parameters
with the simulator; next to a driver, ``RUN/params/driver.yaml`` with the template driver's
parameter names (``tau_max_nm``, ``command_timeout_s``) to start it with. Refused
(ValueError, exit 2, one line): unknown keys, values that are not finite numbers or outside
PlatformParams' ranges, a timeout <= 0, and ``controller.nominal_model: true`` (it would drop
the robot from the controller's model).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ductbot_bringup.yaml_files import read_yaml_mapping
from ductbot_control.core.params import PlatformParams

DEFAULT_COMMAND_TIMEOUT_S = 0.2  # the contract's (docs/interfaces.md)
PLATFORM_FIELDS = tuple(f.name for f in dataclasses.fields(PlatformParams))


@dataclass(frozen=True)
class Robot:
    """A validated robot description (see the module doc)."""

    name: str
    platform: dict[str, float]
    command_timeout_s: float

    def overrides(self) -> list[str]:
        """The ``--set`` overrides that give the scenario this robot's platform."""
        return [f"plant.overrides.{key}={value!r}" for key, value in self.platform.items()]

    def driver_parameters(self, tau_max_nm: float) -> dict[str, float]:
        """The limits a driver is offered (the template driver's parameter names)."""
        return {"tau_max_nm": float(tau_max_nm), "command_timeout_s": self.command_timeout_s}


def _known(where: str, mapping: Mapping[str, Any], known: tuple[str, ...]) -> None:
    unknown = sorted(set(map(str, mapping)) - set(known))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown} (known: {', '.join(known)})")


def _number(where: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or (positive and not value > 0.0):
        raise ValueError(f"{where} must be a finite number{' > 0' if positive else ''}, "
                         f"got {value!r}")
    return float(value)


def parse_robot(raw: Any, source: str = "robot file") -> Robot:
    """A :class:`Robot` from the loaded YAML ``raw``; ValueError naming the bad key."""
    if not isinstance(raw, Mapping):
        raise ValueError(f"{source}: must be a YAML mapping, got {type(raw).__name__}")
    _known(source, raw, ("name", "platform", "driver"))
    platform_raw = raw.get("platform") or {}
    driver_raw = raw.get("driver") or {}
    for section, value in (("platform", platform_raw), ("driver", driver_raw)):
        if not isinstance(value, Mapping):
            raise ValueError(f"{source}: {section} must be a mapping, got {value!r}")
    _known(f"{source}: platform", platform_raw, PLATFORM_FIELDS)
    _known(f"{source}: driver", driver_raw, ("command_timeout_s",))
    platform = {str(k): _number(f"{source}: platform.{k}", v) for k, v in platform_raw.items()}
    try:  # the platform's own range and consistency checks
        PlatformParams(**{**dataclasses.asdict(PlatformParams()), **platform})
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: platform: {exc}") from None
    timeout = _number(f"{source}: driver.command_timeout_s",
                      driver_raw.get("command_timeout_s", DEFAULT_COMMAND_TIMEOUT_S), positive=True)
    return Robot(str(raw.get("name", "")), platform, timeout)


def load_robot(path: Path) -> Robot:
    """The robot description in ``path``; ValueError (exit 2) if it is unreadable or invalid."""
    source = f"robot file {path}"
    return parse_robot(read_yaml_mapping(path, source), source)


def offer_driver_limits(robot: Robot, tau_max_nm: float, params_dir: Path) -> str:
    """Next to a driver: ``params_dir/driver.yaml`` (the template driver's parameter names, for
    any node: ``/**``) and the line that says how to start a driver with it."""
    limits = robot.driver_parameters(tau_max_nm)
    path = params_dir / "driver.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": limits}}, sort_keys=True))
    return (f"driver limits of the robot: tau_max_nm {limits['tau_max_nm']:g} N*m, "
            f"command_timeout_s {limits['command_timeout_s']:g} s; start the driver with "
            f"--ros-args --params-file {path}")
