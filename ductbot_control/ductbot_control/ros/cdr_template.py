"""Precomputed serialised messages: a per-step message as a CDR template with numbers patched in.

Building a ROS message in Python (one object per nested field) and converting it to C at
``publish`` costs about 65 us for a nav_msgs/Odometry (measured: build 46 us, conversion 20 us,
quiet machine), most of a lockstep hop's Python work; publishing serialised bytes costs 4 us.
A :class:`CdrTemplate` serialises a message once with everything constant (frame ids,
covariances, names) and finds the byte offset of each varying field by serialising it again
with a sentinel; :meth:`CdrTemplate.fill` writes the step's values at those offsets with
``struct``. The bytes are what a typed ``publish`` puts on the wire for the same values (each
value is packed as the field's own type; tested per message in test/ros/test_cdr_template.py),
so readers and the recorder see exactly the same messages. That is :func:`wire_bytes`, not
``serialize_message`` alone: for a message ending in an empty sequence (sensor_msgs/JointState's
``effort``) rclpy's serialisation is 4 zero bytes longer than the wire's, and a reader that
checks the size (rosbags) refuses it. A field of varying length (a string,
an unbounded sequence) cannot be patched: it stays as the template has it.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Callable, Sequence
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message

# field kind -> (struct format, sentinel whose every byte differs from those of zero)
_KINDS: dict[str, tuple[str, float | int | bool]] = {
    "d": ("<d", struct.unpack("<d", bytes(range(0x11, 0x89, 0x11)))[0]),
    "f": ("<f", struct.unpack("<f", bytes(range(0x11, 0x45, 0x11)))[0]),
    "i": ("<i", 0x11223344),
    "I": ("<I", 0x11223344),
    "Q": ("<Q", 0x1122334455667788),
    "B": ("<B", 0x5A),
    "?": ("<?", True),
}

# a value each kind reads back exactly, unlike a zero or a sentinel (CdrTemplate._reads_back)
PROBE: dict[str, float | int | bool] = {"<d": 0.75, "<f": 0.75, "<i": 7, "<I": 7, "<Q": 7,
                                        "<B": 7, "<?": True}


def wire_bytes(msg: Any) -> bytes:
    """``msg`` serialised as a typed publish sends it: ``serialize_message`` without the
    trailing bytes the message does not need (the shortest prefix that still deserialises to
    the same message)."""
    data = serialize_message(msg)
    length = len(data)
    while length > 4:
        try:
            same = deserialize_message(data[:length - 1], type(msg)) == msg
        except Exception:  # the prefix is too short: rclpy raises from the C deserialiser
            break
        if not same:
            break
        length -= 1
    return data[:length]


def _offset(base: bytes, marked: bytes, fmt: str, sentinel: float | int | bool,
            reads_back: Callable[[int], bool]) -> int | None:
    """Where ``marked`` holds the packed sentinel and ``base`` the packed zero, if that is one
    place at which ``reads_back`` (a value written there deserialises as the field) holds.
    Only the field's bytes are compared: rclpy leaves CDR padding uninitialised, so two
    serialisations of one message may differ there, and a padding byte can hold a one-byte
    sentinel (uint8 0x5A, bool 0x01) by chance (a controller once failed to start on it:
    ``WheelTorques.auth_tag[0]``); writing there does not change the field."""
    want, zero = struct.pack(fmt, sentinel), bytes(struct.calcsize(fmt))
    places = [i for i in range(4, len(marked) - len(want) + 1)
              if marked[i:i + len(want)] == want and base[i:i + len(want)] == zero
              and reads_back(i)]
    return places[0] if len(places) == 1 else None


def _get(msg: Any, path: str) -> Any:
    obj, key = _resolve(msg, path)
    return obj[key] if isinstance(key, int) else getattr(obj, key)


def _part(obj: Any, part: str) -> tuple[Any, str | int]:
    """The object holding ``part`` (``name`` or ``name[i]``) of ``obj`` and its key."""
    if part.endswith("]"):
        name, index = part[:-1].split("[")
        return getattr(obj, name), int(index)
    return obj, part


def _resolve(msg: Any, path: str) -> tuple[Any, str | int]:
    """The object holding the field at ``path`` (``a.b[2].c``) and its key."""
    *parents, last = path.split(".")
    obj = msg
    for part in parents:
        holder, key = _part(obj, part)
        obj = holder[key] if isinstance(key, int) else getattr(holder, key)
    return _part(obj, last)


def _zero(kind: str) -> float | int | bool:
    return False if kind == "?" else (0.0 if kind in "df" else 0)


def _set(msg: Any, path: str, value: object) -> None:
    obj, key = _resolve(msg, path)
    if isinstance(key, int):
        obj[key] = value
    else:
        setattr(obj, key, value)


class CdrTemplate:
    """One message type's serialised template with patchable fields.

    Parameters
    ----------
    msg
        The message with every constant field set (it is modified: the varying fields end
        at zero).
    fields
        ``(path, kind)`` of each varying field, in the order :meth:`fill` takes the values;
        ``kind`` is ``"d"`` (float64), ``"f"`` (float32), ``"i"`` (int32), ``"I"``
        (uint32), ``"Q"`` (uint64), ``"B"`` (uint8) or ``"?"`` (bool).
        ``header.stamp.sec`` / ``header.stamp.nanosec`` are the stamp's (``i``, ``I``).
    """

    def __init__(self, msg: Any, fields: Sequence[tuple[str, str]]) -> None:
        for path, kind in fields:
            _set(msg, path, _zero(kind))
        self.base = wire_bytes(msg)
        self._packs: list[tuple[int, struct.Struct]] = []
        for path, kind in fields:
            fmt, sentinel = _KINDS[kind]
            _set(msg, path, sentinel)
            marked = wire_bytes(msg)
            _set(msg, path, _zero(kind))
            reads_back = functools.partial(self._reads_back, path=path, fmt=fmt,
                                           msg_type=type(msg))
            offset = _offset(self.base, marked, fmt, sentinel, reads_back) \
                if len(marked) == len(self.base) else None
            if offset is None:
                raise ValueError(f"{type(msg).__name__}.{path}: no {kind} field at one offset")
            self._packs.append((offset, struct.Struct(fmt)))

    def _reads_back(self, offset: int, path: str, fmt: str, msg_type: type) -> bool:
        """Whether ``PROBE`` written at ``offset`` of the template deserialises as ``path``."""
        buf = bytearray(self.base)
        struct.pack_into(fmt, buf, offset, PROBE[fmt])
        try:
            return bool(_get(deserialize_message(bytes(buf), msg_type), path) == PROBE[fmt])
        except Exception:  # noqa: BLE001 - bytes that do not deserialise: not the field
            return False

    def fill(self, *values: float | int | bool) -> bytes:
        """The serialised message with ``values`` in the template's fields (their order)."""
        buf = bytearray(self.base)
        for (offset, pack), value in zip(self._packs, values, strict=True):
            pack.pack_into(buf, offset, value)
        return bytes(buf)


def stamp_fields() -> list[tuple[str, str]]:
    """The header stamp's fields (seconds, nanoseconds), first in most templates."""
    return [("header.stamp.sec", "i"), ("header.stamp.nanosec", "I")]


def split_stamp(stamp_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp [ns], as builtin_interfaces/Time holds it."""
    return divmod(int(stamp_ns), 1_000_000_000)
