"""Crash-tolerant rosbag2 MCAP writing of raw CDR messages (rosbags), with loss accounting.

ROS-free: the recorder node feeds it serialized messages. Bags are rosbag2 directories
(metadata.yaml version 9 + one .mcap file) with full ``ros2msg`` schemas and the publishers'
offered QoS.

Log time, one clock per bag (the run's clock: sim time with the simulator, wall time next to a
driver): a message whose first field is a ``std_msgs/Header`` or a ``builtin_interfaces/Time``
(every graph topic but ``/duct/markers``) is logged at its stamp if the stamp is usable: not
negative, and at most ``FUTURE_TOLERANCE_NS`` after the run's clock now (the latest recorded
``/clock``, else the receive time on the wall clock). Any other message (an unstamped one, or
one with an unusable stamp: counted per topic as ``log_time_replaced``) is logged at the run's
clock now: the latest recorded ``/clock``, else the latest log time written. A message that
arrives before anything fixed the timeline (a latched marker published before the first step)
waits, at most ``MAX_PENDING`` of them, and is logged at the first usable stamp (at its
receive time if none ever comes). So metadata's ``starting_time`` and ``duration`` are those
of the recording, and ``ros_distro`` is ``jazzy``.

Crash bound: ``flush()`` closes the pending MCAP chunk, appends a flush note (bags.flush_note:
what is durable, when) and fsyncs the file; the recorder calls it every ``flush_period_s``, so a
SIGKILL loses at most that interval (plus the unfinished footer, which ``ductbot recover``
rebuilds; it reads the last note to bound the loss).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, cast

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter

from ductbot_bringup.bags.flush_note import FlushNote, write_note
from ductbot_bringup.bags.typestore import ductbot_typestore, starts_with_stamp

CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
ROS_DISTRO = "jazzy"
# A stamp this far after the run's clock (the latest /clock recorded) is unusable. It catches
# stamps on another clock (wall time next to sim time: decades) and absurd ones (an hour ahead);
# it must exceed how far /clock can lag the other topics at the recorder: one reliable writer's
# retransmission waits for a heartbeat (Fast DDS: 3 s) while the lockstep graph runs on at
# several times real time. With 1 s, a CI run logged 162 messages per topic at the run's clock,
# out of order, while /clock alone was delayed.
FUTURE_TOLERANCE_NS = 60_000_000_000
MAX_PENDING = 10_000  # messages held until the timeline is known
MAX_LOG_TIME_NS = 2**63 - 1  # rosbag2 log times are int64


def header_stamp_ns(data: bytes | memoryview) -> int | None:
    """Stamp of a CDR message that starts with a Header/Time (4-byte encapsulation first);
    None if the message is too short to hold one."""
    if len(data) < 12:
        return None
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
    log_time_replaced: int = 0  # stamped messages logged at the run's clock instead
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
        self._clock_topics: set[str] = set()
        self.clock_ns: int | None = None  # latest /clock recorded
        self.latest_log_ns: int | None = None
        self.messages_written = 0
        self._pending: list[tuple[str, bytes, int]] = []  # (topic, data, receive time)
        self._closed = False
        storage = self._mcap()
        if storage is not None:  # the header on disk at once: a SIGKILL leaves an MCAP prefix
            storage.bio.flush()

    def add_topic(self, topic: str, type_name: str, offered_qos: Sequence[Qos] = ()) -> None:
        """Registers a topic (schema + channel) before its first message."""
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, type_name, typestore=self._store, offered_qos_profiles=list(offered_qos))
        self._stamped[topic] = starts_with_stamp(self._store, type_name)
        if type_name == CLOCK_TYPE:
            self._clock_topics.add(topic)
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
        """Writes one serialized message of a registered topic (log time: module docstring);
        ``receive_time_ns`` is on the wall clock."""
        self.stats[topic].account(sequence)
        stamp_ns = header_stamp_ns(data) if self._stamped[topic] else None
        if self._stamped[topic] and (stamp_ns is None
                                     or not self._usable(stamp_ns, receive_time_ns)):
            self.stats[topic].log_time_replaced += 1
            stamp_ns = None
        if stamp_ns is not None:
            if topic in self._clock_topics:
                self.clock_ns = stamp_ns if self.clock_ns is None else max(self.clock_ns,
                                                                            stamp_ns)
            self._write(topic, stamp_ns, data)
            self._write_pending(self.run_clock_ns())
            return
        now_ns = self.run_clock_ns()
        if now_ns is not None:
            self._write(topic, now_ns, data)
        elif len(self._pending) < MAX_PENDING:
            self._pending.append((topic, bytes(data), receive_time_ns))
        else:
            self._write(topic, receive_time_ns, data)

    def _usable(self, stamp_ns: int, receive_time_ns: int) -> bool:
        reference = self.clock_ns if self.clock_ns is not None else receive_time_ns
        return 0 <= stamp_ns <= min(reference + FUTURE_TOLERANCE_NS, MAX_LOG_TIME_NS)

    def run_clock_ns(self) -> int | None:
        """The run's clock now: the latest /clock recorded, else the latest log time."""
        return self.clock_ns if self.clock_ns is not None else self.latest_log_ns

    def _write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.messages_written += 1
        self.latest_log_ns = log_time_ns if self.latest_log_ns is None else max(
            self.latest_log_ns, log_time_ns)

    def _write_pending(self, log_time_ns: int | None) -> None:
        """Writes the held messages at ``log_time_ns`` (None: each at its receive time)."""
        pending, self._pending = self._pending, []
        for topic, data, receive_time_ns in pending:
            self._write(topic, receive_time_ns if log_time_ns is None else log_time_ns, data)

    def flush(self, flush_period_s: float) -> None:
        """Makes everything written so far durable (closes the open MCAP chunk, notes the flush
        and its period, fsyncs)."""
        storage = self._mcap()
        if storage is None:
            return
        # rosbags' McapWriter keeps the open chunk in memory; closing it early is what bounds
        # the loss on SIGKILL. A chunk that holds no message yet is left open.
        if storage.chunk.msgs:
            storage.close_chunk()
        write_note(storage.bio, FlushNote(time.time_ns(), flush_period_s, self.messages_written,
                                          self.latest_log_ns))
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def _mcap(self) -> McapWriter | None:
        return None if self._closed else cast(McapWriter, self._writer.storage)

    def size_bytes(self) -> int:
        storage = self._mcap()
        return storage.bio.tell() if storage is not None else 0

    def close(self, extra: dict[str, object] | None = None) -> dict[str, object]:
        """Finalises the bag (footer + metadata.yaml); returns and stores the loss report.

        Every registered topic is in the metadata, with a count of 0 if nothing arrived.
        """
        if not self._closed:
            self._write_pending(self.run_clock_ns())
        report: dict[str, object] = {
            "messages": {t: s.received for t, s in self.stats.items()},
            # None: not measured (several publishers, or no sequence numbers)
            "lost": {t: s.lost if s.measured else None for t, s in self.stats.items()},
            "lost_total": sum(s.lost for s in self.stats.values() if s.measured),
            "before_first": {t: s.before_first if s.measured else None
                             for t, s in self.stats.items()},
            "log_time_replaced": {t: s.log_time_replaced for t, s in self.stats.items()
                                  if s.log_time_replaced},
            **(extra or {}),
        }
        if self._closed:
            return report
        self._writer.set_custom_data("ductbot.recorder", json.dumps(report, sort_keys=True))
        self._writer.close()
        self._closed = True
        _set_ros_distro(self.path / "metadata.yaml")
        return report


def _set_ros_distro(metadata: Path) -> None:
    """rosbags writes ``ros_distro: rosbags``; the recording was made on Jazzy."""
    import yaml

    data = yaml.safe_load(metadata.read_text(encoding="utf-8"))
    data["rosbag2_bagfile_information"]["ros_distro"] = ROS_DISTRO
    tmp = metadata.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    tmp.replace(metadata)
