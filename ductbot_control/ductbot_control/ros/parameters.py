"""ROS parameters as flat, dotted views of nested configuration (shared by the ductbot nodes).

A node's configuration is a nested mapping (``{"platform": {"m_kg": 7.8, ...}, ...}``); each
leaf becomes one declared ROS parameter (``platform.m_kg``) with a descriptor whose
description carries the unit. Descriptions of dataclass fields come from the field's inline
comment in the source (one place to document a parameter), else from the unit of its name
suffix. Values are validated by building the core objects from them: a bad value is refused
at start (the node exits non-zero with the message) and at runtime (the old value is kept).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

import yaml
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from ductbot_control.core.config_files import config_path
from ductbot_control.core.nested import flatten, unflatten

UNIT_SUFFIXES = {
    "_m": "m", "_s": "s", "_rad": "rad", "_radps": "rad/s", "_mps": "m/s", "_mps2": "m/s^2",
    "_n": "N", "_nm": "N*m", "_kg": "kg", "_kgm2": "kg*m^2", "_hz": "Hz", "_prob": "1",
}


class ParameterError(ValueError):
    """A parameter value the node refuses (message names the parameter)."""


def unit_of(name: str) -> str:
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if name.endswith(suffix):
            return UNIT_SUFFIXES[suffix]
    return "1"


@cache
def field_comments(cls: type) -> dict[str, str]:
    """Inline ``# comment`` of each field in a dataclass's source."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    pattern = re.compile(r"^\s+(\w+):[^#\n]*#\s*(.+)$", re.MULTILINE)
    return {m.group(1): m.group(2).strip() for m in pattern.finditer(source)}


def dataclass_docs(prefix: str, cls: type) -> dict[str, str]:
    """``{prefix.field: description}`` for every field of ``cls``."""
    comments = field_comments(cls)
    return {f"{prefix}.{f.name}": comments.get(f.name, f.name.replace("_", " "))
            for f in dataclasses.fields(cls)}


def build_section(prefix: str, cls: Callable[..., Any], values: Mapping[str, Any]) -> Any:
    """``cls(**values)``; a refusal names the ROS parameter (``brush.F_p_n must be ...``).

    The core dataclasses' messages start with the field name; prefixing the section gives
    the full parameter name.
    """
    try:
        return cls(**values)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{prefix}.{exc}") from exc


def _ros_value(value: Any) -> Any:
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        return float(value)
    if isinstance(value, list):
        return [float(v) for v in value]
    raise ParameterError(f"cannot express {value!r} as a ROS parameter")


class DeclaredParameters:
    """Declares ``defaults`` (flat) on ``node`` and keeps a validated configuration.

    ``build(config)`` turns the nested configuration into whatever the node uses and raises
    ValueError for bad values. A runtime change is validated in the on-set callback (which
    only builds and refuses, no side effect) and applied in rclpy's post-set callback, which
    runs once every on-set callback accepted it: there ``built`` is replaced and
    ``on_change(old_built, new_built)`` is called, so the node can rebuild only what changed.
    """

    def __init__(self, node: Node, defaults: Mapping[str, Any], docs: Mapping[str, str],
                 build: Callable[[dict[str, Any]], Any],
                 on_change: Callable[[Any, Any], None] | None = None,
                 ranges: Mapping[str, tuple[float, float]] | None = None,
                 read_only: tuple[str, ...] = ()) -> None:
        self.node = node
        self._build = build
        self._on_change = on_change
        self._read_only = set(read_only)
        ranges = ranges or {}
        for name, default in defaults.items():
            text = docs.get(name, name.split(".")[-1].replace("_", " "))
            numeric = not isinstance(default, bool | str)
            description = text if "[" in text or not numeric else f"{text} [{unit_of(name)}]"
            descriptor = ParameterDescriptor(
                name=name, description=description, read_only=name in self._read_only)
            if name in ranges and isinstance(default, float):
                low, high = ranges[name]
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=low, to_value=high, step=0.0)]
            try:
                node.declare_parameter(name, _ros_value(default), descriptor)
            except Exception as exc:  # rclpy raises several types for a refused override
                raise ParameterError(f"parameter {name}: {exc}") from exc
        self.values: dict[str, Any] = {
            name: node.get_parameter(name).value for name in defaults}
        self._check_finite(self.values)
        try:
            self.built = build(unflatten(self.values))
        except (ValueError, TypeError) as exc:
            raise ParameterError(str(exc)) from exc
        # (candidate values, built) validated by the last on-set call, applied on post-set
        self._pending: tuple[dict[str, Any], Any] | None = None
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._on_post_set)

    @staticmethod
    def _check_finite(values: Mapping[str, Any]) -> None:
        for name, value in values.items():
            items = value if isinstance(value, list | tuple) else [value]
            for v in items:
                if isinstance(v, float) and not math.isfinite(v):
                    raise ParameterError(f"parameter {name} must be finite, got {v!r}")

    def _candidate(self, params: list[Parameter]) -> dict[str, Any]:
        candidate = dict(self.values)
        for p in params:
            if p.name in candidate:
                candidate[p.name] = p.value
        return candidate

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        """Validates only: builds the candidate configuration, refuses it with the reason."""
        candidate = self._candidate(params)
        try:
            self._check_finite(candidate)
            built = self._build(unflatten(candidate))
        except (ValueError, TypeError) as exc:
            self._pending = None
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (candidate, built)
        return SetParametersResult(successful=True)

    def _on_post_set(self, params: list[Parameter]) -> None:
        """Applies an accepted change (the configuration the on-set callback built)."""
        candidate = self._candidate(params)
        if candidate == self.values:
            return
        if self._pending is not None and self._pending[0] == candidate:
            built = self._pending[1]
        else:  # another on-set callback ran in between: build again (validated already)
            built = self._build(unflatten(candidate))
        old, self.values, self.built, self._pending = self.built, candidate, built, None
        if self._on_change is not None:
            self._on_change(old, built)


def package_config(package: str, filename: str) -> Any:
    """A package's config/<filename> (source tree first, then the installed share/ copy)."""
    with config_path(package, filename).open(encoding="utf-8") as handle:
        return yaml.safe_load(handle)


def node_defaults(package: str, filename: str, node_name: str) -> dict[str, Any]:
    """Flat parameter defaults of ``node_name`` from a ROS params file in the package config."""
    data = package_config(package, filename) or {}
    section = data.get(node_name) or data.get("/**") or {}
    return flatten(section.get("ros__parameters", {}))
