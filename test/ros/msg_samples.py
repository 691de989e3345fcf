"""Deterministic, fully populated instances of any ROS message type (for round-trip tests)."""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

DUCTBOT_TYPES = ("BrushState", "PlantTruth", "ReferenceState", "ReferenceTrajectory",
                 "TrackingError", "WheelTorques")


def message_class(type_name: str) -> Any:
    """'pkg/msg/Type' or 'pkg/Type' -> the Python class."""
    parts = type_name.split("/")
    pkg, name = parts[0], parts[-1]
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _value(type_str: str, seed: float) -> Any:
    """A value of ROS IDL type ``type_str`` that depends on ``seed`` (so fields differ)."""
    if type_str.startswith("sequence<"):
        inner = type_str[len("sequence<"):-1].split(",")[0]
        return [_value(inner, seed + 10.0 * k) for k in range(3)]
    if "[" in type_str:
        inner, count = type_str[:-1].split("[")
        return np.array([_value(inner, seed + k) for k in range(int(count))])
    if type_str in ("double", "float", "float64", "float32"):
        return seed + 0.25
    if type_str == "boolean":
        return int(seed) % 2 == 1
    if type_str in ("int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
                    "octet"):
        return int(seed) % 100
    if type_str == "string":
        return f"s{seed:g}"
    return sample_message(message_class(type_str), seed)


def sample_message(cls: Any, seed: float = 1.0) -> Any:
    """An instance of ``cls`` with every field set to a distinct, reproducible value."""
    msg = cls()
    for k, (name, type_str) in enumerate(cls.get_fields_and_field_types().items()):
        if name == "stamp" or type_str == "builtin_interfaces/Time":
            value = message_class("builtin_interfaces/Time")(sec=int(seed) + k, nanosec=1000 * k)
        else:
            value = _value(type_str, seed + k)
        setattr(msg, name, value)
    return msg


def messages_equal(a: Any, b: Any) -> bool:
    """Field-by-field equality that handles numpy array fields."""
    if type(a) is not type(b):
        return False
    for name in a.get_fields_and_field_types():
        x, y = getattr(a, name), getattr(b, name)
        if hasattr(x, "get_fields_and_field_types"):
            if not messages_equal(x, y):
                return False
        elif isinstance(x, (list, tuple)) and x and hasattr(x[0], "get_fields_and_field_types"):
            if len(x) != len(y) or not all(messages_equal(p, q) for p, q in zip(x, y, strict=True)):
                return False
        elif not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True
