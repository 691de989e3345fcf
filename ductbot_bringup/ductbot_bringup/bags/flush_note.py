"""The recorder's flush bookkeeping, kept in the bag itself (ROS-free).

At every flush the writer closes the open MCAP chunk and then appends one MCAP ``Metadata``
record named :data:`FLUSH_NOTE` (allowed in the data section by the MCAP spec; rosbags and the
mcap readers skip it) before fsyncing: the wall time of the flush, the flush period, how many
messages were written so far and the latest log time. After a SIGKILL, ``ductbot recover``
reads the last note back: everything written up to it is durable, and what was lost arrived
after it, within one flush period of wall time (the next flush would have saved it). Two notes
give the recording's pace (log seconds per wall second), which turns that into a log-time
bound whatever the run's clock (sim or wall).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import BinaryIO

FLUSH_NOTE = "ductbot.flush"
METADATA_OPCODE = 0x0C


@dataclass(frozen=True)
class FlushNote:
    """One flush: wall time [ns], period [s], messages written so far, latest log time [ns]."""

    wall_time_ns: int
    flush_period_s: float
    messages_written: int
    last_log_time_ns: int | None

    def to_map(self) -> dict[str, str]:
        return {"wall_time_ns": str(self.wall_time_ns),
                "flush_period_s": repr(self.flush_period_s),
                "messages_written": str(self.messages_written),
                "last_log_time_ns": "" if self.last_log_time_ns is None
                else str(self.last_log_time_ns)}

    @classmethod
    def from_map(cls, values: Mapping[str, str]) -> FlushNote | None:
        """The note of a Metadata record's map (None if it is not a well-formed note)."""
        try:
            last = values.get("last_log_time_ns", "")
            return cls(int(values["wall_time_ns"]), float(values["flush_period_s"]),
                       int(values["messages_written"]), int(last) if last else None)
        except (KeyError, ValueError):
            return None


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def write_note(bio: BinaryIO, note: FlushNote) -> None:
    """Appends ``note`` as an MCAP Metadata record (opcode, uint64 length, name, map)."""
    entries = b"".join(_string(k) + _string(v) for k, v in note.to_map().items())
    body = _string(FLUSH_NOTE) + struct.pack("<I", len(entries)) + entries
    bio.write(struct.pack("<BQ", METADATA_OPCODE, len(body)) + body)


def log_pace(previous: FlushNote | None, last: FlushNote | None) -> float | None:
    """Log seconds per wall second between two notes (None without two usable ones)."""
    if previous is None or last is None:
        return None
    first_log, last_log = previous.last_log_time_ns, last.last_log_time_ns
    wall_ns = last.wall_time_ns - previous.wall_time_ns
    if first_log is None or last_log is None or wall_ns <= 0 or last_log < first_log:
        return None
    return (last_log - first_log) / wall_ns
