"""Crash-tolerant rosbag2 MCAP writing of raw CDR messages (rosbags), with loss accounting.

ROS-free: the recorder node feeds it serialized messages. Bags are rosbag2 directories
(metadata.yaml version 9 + one .mcap file) with full ``ros2msg`` schemas and the publishers'
offered QoS.

Log time: for a message whose first field is a ``std_msgs/Header`` or a
``builtin_interfaces/Time`` (every graph topic but ``/duct/markers``), the bag's log time is that
stamp, so sim-time runs are laid out in sim time; other messages get their receive time.

Crash bound: ``flush()`` closes the pending MCAP chunk and fsyncs the file; the recorder calls it
every ``flush_period_s``, so a SIGKILL loses at most that interval (plus the unfinished footer,
which ``ductbot recover`` rebuilds).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, cast

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter

from ductbot_bringup.bags.typestore import ductbot_typestore, starts_with_stamp


def header_stamp_ns(data: bytes | memoryview) -> int:
    """Stamp of a CDR message that starts with a Header/Time (4-byte encapsulation first)."""
    order: Literal["little", "big"] = "little" if data[1] == 1 else "big"
    sec = int.from_bytes(data[4:8], order, signed=True)
    nanosec = int.from_bytes(data[8:12], order, signed=False)
    return sec * 1_000_000_000 + nanosec


@dataclass
class TopicStats:
    """What arrived on one topic and what the publisher sequence numbers say was lost.

    DDS numbers each publisher's messages from 1, so with one publisher a gap in the numbers
    is loss, and the first number - 1 is what it sent before the first message recorded (it
    started before the recorder matched it). Messages carry no publisher id: with several
    publishers on a topic their numbers interleave and neither figure is measured. The
    recorder notes the publisher count (:meth:`note_publishers`) at each flush.
    """

    received: int = 0
    lost: int = 0
    before_first: int | None = None
    last_sequence: int | None = None
    publishers_seen: int = 0  # most publishers noted at once

    def account(self, sequence: int | None) -> None:
        self.received += 1
        if sequence is None:
            return
        last = self.last_sequence
        if last is None:
            self.before_first = sequence - 1
        elif sequence > last + 1:
            self.lost += sequence - last - 1
        self.last_sequence = sequence

    def note_publishers(self, count: int) -> None:
        self.publishers_seen = max(self.publishers_seen, count)

    @property
    def measured(self) -> bool:
        """Loss is measured (a single publisher was ever seen, and numbers came with the data)."""
        return self.publishers_seen <= 1 and self.last_sequence is not None

    def continued(self) -> TopicStats:
        """Stats for the next split part: counts from zero, the sequence carried on."""
        return TopicStats(before_first=self.before_first, last_sequence=self.last_sequence,
                          publishers_seen=self.publishers_seen)


@dataclass
class BagWriter:
    """Writes raw messages to ``path`` (a new rosbag2 directory)."""

    path: Path
    stats: dict[str, TopicStats] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        self._store = ductbot_typestore()
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Connection] = {}
        self._stamped: dict[str, bool] = {}
        self._closed = False

    def add_topic(self, topic: str, type_name: str, offered_qos: Sequence[Qos] = ()) -> None:
        """Registers a topic (schema + channel) before its first message."""
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, type_name, typestore=self._store, offered_qos_profiles=list(offered_qos))
        self._stamped[topic] = starts_with_stamp(self._store, type_name)
        self.stats.setdefault(topic, TopicStats())

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def note_publishers(self, counts: Mapping[str, int]) -> None:
        """Publisher counts of the recorded topics now (see :class:`TopicStats`)."""
        for topic, count in counts.items():
            if topic in self.stats:
                self.stats[topic].note_publishers(count)

    def write(self, topic: str, data: bytes, receive_time_ns: int,
              sequence: int | None = None) -> None:
        """Writes one serialized message of a registered topic."""
        log_time_ns = header_stamp_ns(data) if self._stamped[topic] else receive_time_ns
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.stats[topic].account(sequence)

    def flush(self) -> None:
        """Makes everything written so far durable (closes the open MCAP chunk, fsyncs)."""
        storage = self._mcap()
        # rosbags' McapWriter keeps the open chunk in memory; closing it early is what bounds
        # the loss on SIGKILL. A chunk that holds no message yet is left open.
        if storage is None or not storage.chunk.msgs:
            return
        storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def _mcap(self) -> McapWriter | None:
        return None if self._closed else cast(McapWriter, self._writer.storage)

    def size_bytes(self) -> int:
        storage = self._mcap()
        return storage.bio.tell() if storage is not None else 0

    def close(self, extra: dict[str, object] | None = None) -> dict[str, object]:
        """Finalises the bag (footer + metadata.yaml); returns and stores the loss report."""
        report: dict[str, object] = {
            "messages": {t: s.received for t, s in self.stats.items()},
            # None: not measured (several publishers, or no sequence numbers)
            "lost": {t: s.lost if s.measured else None for t, s in self.stats.items()},
            "lost_total": sum(s.lost for s in self.stats.values() if s.measured),
            "before_first": {t: s.before_first if s.measured else None
                             for t, s in self.stats.items()},
            **(extra or {}),
        }
        if self._closed:
            return report
        self._writer.set_custom_data("ductbot.recorder", json.dumps(report, sort_keys=True))
        self._writer.close()
        self._closed = True
        return report
