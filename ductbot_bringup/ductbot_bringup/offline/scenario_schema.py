"""Scenario schema: the sections of a scenario file, their checks, and plain data -> dataclasses.

The sections ``initial_pose``, ``plant``, ``duct``, ``sensors`` and ``controller`` are frozen
dataclasses whose ``__post_init__`` checks ranges and choices (``brush`` is
``ductbot_sim.core.brush.BrushParams`` itself); :func:`from_data` builds any of them, or the
top-level ``scenario.Scenario``, from plain YAML data, checking each key against the
dataclass's annotations. Every error is a ValueError naming the scenario key
(``scenario key 'brush.F_p_n': ...``). Keys, units and defaults: docs/scenarios.md.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, get_type_hints

from ductbot_control.core.controller import CONTROLLER_NAMES, gain_set_names
from ductbot_sim.core.duct import UltrasonicSensor
from ductbot_sim.core.plant import FIDELITIES
from ductbot_sim.core.sensors import RangerParams

ICR_X_MODES = ("fixed", "estimated")
FEEDBACKS = ("truth", "wheel_odometry", "localizer")


def freeze(value: Any) -> Any:
    """Deep-freeze YAML data: mappings -> MappingProxyType, lists -> tuples."""
    if isinstance(value, Mapping):
        return MappingProxyType({str(k): freeze(v) for k, v in value.items()})
    if isinstance(value, list | tuple):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value: Any) -> Any:
    """Inverse of :func:`freeze`: plain dicts and lists (for YAML output)."""
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [thaw(v) for v in value]
    return value


def _empty() -> Mapping[str, Any]:
    return MappingProxyType({})


def require(ok: bool, key: str, value: Any, what: str) -> None:
    """Raise ``ValueError("scenario key 'KEY': WHAT, got VALUE")`` unless ``ok``."""
    if not ok:
        raise ValueError(f"scenario key {key!r}: {what}, got {value!r}")


def choice(key: str, value: str, choices: Sequence[str]) -> None:
    """:func:`require` that ``value`` is one of ``choices``."""
    require(value in choices, key, value, f"must be one of {list(choices)}")


@dataclass(frozen=True)
class InitialPose:
    """Initial CM pose in odom; default Table 1 (X0, Y0) = (-0.02 m, 0.05 m)."""

    x_m: float = -0.02
    y_m: float = 0.05
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class PlantSection:
    """Plant fidelity, platform parameter set (+ overrides) and the rigid plant's ICR_x."""

    fidelity: str = "slip"
    parameter_set: str = "default"
    overrides: Mapping[str, Any] = field(default_factory=_empty)
    icr_x_m: float = 0.0

    def __post_init__(self) -> None:
        choice("plant.fidelity", self.fidelity, FIDELITIES)
        # parameter_set: checked against platform.yaml by load_platform_params


@dataclass(frozen=True)
class DuctSection:
    """Duct walls: a corridor of ``width_m`` around the reference path (if enabled)."""

    enabled: bool = True
    width_m: float = 0.8

    def __post_init__(self) -> None:
        require(self.width_m > 0.0, "duct.width_m", self.width_m, "must be > 0")


@dataclass(frozen=True)
class SensorsSection:
    """Ultrasonic side rangers: Gaussian noise, dropout probability, maximum range; an
    injected fault of the driver-like rangers (``feedback`` other than truth; docs/sensing.md):
    ``none``, ``dead`` (+inf), ``stuck`` (reads ``ranger_fault_value_m``) or ``nan``, of one
    ranger (its name) or ``all``, from ``ranger_fault_start_s`` for
    ``ranger_fault_duration_s`` (0: to the end)."""

    ultrasonic_noise_std_m: float = 0.003
    ultrasonic_dropout_prob: float = 0.0
    ultrasonic_max_range_m: float = UltrasonicSensor.max_range_m
    ranger_fault: str = "none"
    ranger_fault_ranger: str = "all"
    ranger_fault_value_m: float = 0.25
    ranger_fault_start_s: float = 0.0
    ranger_fault_duration_s: float = 0.0

    def __post_init__(self) -> None:
        try:
            RangerParams(fault=self.ranger_fault, fault_ranger=self.ranger_fault_ranger,
                         fault_value_m=self.ranger_fault_value_m,
                         fault_start_s=self.ranger_fault_start_s,
                         fault_duration_s=self.ranger_fault_duration_s)
        except ValueError as exc:
            key = "sensors.ranger_" + str(exc).split(" ", 1)[0]
            raise ValueError(f"scenario key {key!r}: {exc}") from None
        require(
            self.ultrasonic_noise_std_m >= 0.0,
            "sensors.ultrasonic_noise_std_m",
            self.ultrasonic_noise_std_m,
            "must be >= 0",
        )
        require(
            0.0 <= self.ultrasonic_dropout_prob <= 1.0,
            "sensors.ultrasonic_dropout_prob",
            self.ultrasonic_dropout_prob,
            "must be in [0, 1]",
        )
        require(
            self.ultrasonic_max_range_m > 0.0,
            "sensors.ultrasonic_max_range_m",
            self.ultrasonic_max_range_m,
            "must be > 0",
        )


@dataclass(frozen=True)
class ControllerSection:
    """Controller type, gain set and gain overrides (over controller.yaml) and the ICR_x it
    assumes."""

    type: str = "pd_backstepping"
    gain_set: str = "product"
    gains: Mapping[str, Any] = field(default_factory=_empty)
    # True: the controller's model is the parameter set WITHOUT plant.overrides (a plant that
    # differs from the nominal model); the runner and the graph's controller (docs/scenarios.md)
    nominal_model: bool = False
    icr_x_mode: str = "fixed"
    icr_x_m: float = 0.0

    def __post_init__(self) -> None:
        choice("controller.type", self.type, CONTROLLER_NAMES)
        choice("controller.gain_set", self.gain_set, gain_set_names())
        choice("controller.icr_x_mode", self.icr_x_mode, ICR_X_MODES)


def fields_of(value: Any) -> Any:
    """A dataclass instance's fields as a dict (one level); any other value as it is."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    return value


def _checked(key: str, value: Any, hint: Any) -> Any:
    """Check ``value`` against the annotation ``hint``; return the (frozen) value."""
    if hint is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        require(ok and math.isfinite(value), key, value, "must be a finite number")
        return float(value)
    if hint is int:
        require(isinstance(value, int) and not isinstance(value, bool), key, value, "must be int")
        return value
    if hint is bool:
        require(isinstance(value, bool), key, value, "must be true or false")
        return value
    if hint is str:
        require(isinstance(value, str), key, value, "must be a string")
        return value
    if dataclasses.is_dataclass(hint):
        require(isinstance(value, Mapping), key, value, "must be a mapping")
        return from_data(hint, value, key + ".")
    # Mapping[str, Any]: free-form parameters, checked by the module that consumes them.
    require(isinstance(value, Mapping), key, value, "must be a mapping")
    return freeze(value)


def from_data(cls: Any, data: Mapping[str, Any], prefix: str = "") -> Any:
    """An instance of the dataclass ``cls`` from plain data, every key checked against its
    annotations (sections recursively); ``prefix``: the section's key path, e.g. ``"brush."``.
    """
    hints = get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            raise ValueError(
                f"scenario key {prefix + str(key)!r}: unknown key (known: {sorted(names)})"
            )
    kwargs = {k: _checked(prefix + k, v, hints[k]) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except TypeError as exc:  # a required key is missing
        raise ValueError(f"scenario section {prefix.rstrip('.') or '<top>'!r}: {exc}") from None
    except ValueError as exc:
        if not prefix:  # Scenario's own checks name their keys already
            raise
        # a core dataclass's own validation (e.g. BrushParams): its messages start with the field
        name = str(exc).split(" ", 1)[0]
        key = prefix + name if name in names else prefix.rstrip(".")
        raise ValueError(f"scenario key {key!r}: {exc}") from None
