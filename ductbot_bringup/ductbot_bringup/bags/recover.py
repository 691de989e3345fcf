"""Recover a rosbag2 recording whose writer was killed (no metadata.yaml; MCAP: no footer).

ROS-free. ``mcap``'s ``StreamReader`` reads the file front to back and yields every record of
the completed chunks; the chunk that was open when the writer died never reached the disk (or
only partly) and is lost. Each Schema / Channel / Message record read before the first damaged
record is copied into a new bag written by rosbags' ``Writer`` (rosbag2 version 9, MCAP), which
finalises the file (summary, footer) and writes ``metadata.yaml``. Offered QoS profiles come from
the channel metadata (``offered_qos_profiles``, as rosbag2 and rosbags store them); the RIHS01
type hash is recomputed from the stored ``ros2msg`` schema.

What was lost cannot be read back. The loss is bounded from the bag's own content only (never
from file times: a copied or touched file has other ones): the bytes discarded after the last
intact record, and the recorder's last flush note (ductbot_bringup.bags.flush_note): every
message written before it is durable, and what was lost arrived after it, within one flush
period of wall time; with two notes, the recording's pace before the kill (log seconds per
wall second) turns that into a bound on the log-time span lost. A bag without notes (another
writer) gets "unknown".

A sqlite3 bag (``ros2 bag record -s sqlite3``) killed mid-run keeps every committed
transaction; what was lost is the open one (sqlite rolls it back). The database is read from a
temporary copy (with its ``-journal`` / ``-wal`` files, so the source is never modified): the
``topics`` rows give the connections and QoS, the ``message_definitions`` rows (rosbag2 schema
4, Jazzy) the schemas; without them the types must be known to the ductbot type store (ROS 2
Jazzy + ductbot_msgs). Rows that can no longer be read end the copy (counted as damage).

A bag whose writer is still alive (a process has one of its files open for writing, as
``/proc/<pid>/fdinfo`` shows) is refused: its open chunk is not lost, only not written yet.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ductbot_bringup.bags.bag_files import MCAP_MAGIC, SQLITE_MAGIC, BagError
from ductbot_bringup.bags.flush_note import FLUSH_NOTE, FlushNote, log_pace


@dataclass(frozen=True)
class RecoverResult:
    """What :func:`recover` saved: counts, saved log-time span [ns], bytes discarded."""

    source: Path
    output: Path
    messages_saved: int
    per_topic: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    discarded_bytes: int = 0
    damage: str = ""  # why reading stopped ("" if the source was intact)
    last_flush: FlushNote | None = None  # the recorder's last flush note, if any
    pace: float | None = None  # log s per wall s between the last two notes

    @property
    def lost_log_bound_s(self) -> float | None:
        """At most this much log time was lost (pace x flush period; None if unknown)."""
        if not self.damage or self.last_flush is None or self.pace is None:
            return None
        return self.pace * self.last_flush.flush_period_s

    @property
    def saved_span_s(self) -> float:
        """Log-time span of the saved messages [s] (0 if none)."""
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) * 1e-9

    def summary(self) -> str:
        """One human-readable paragraph for the CLI."""
        lines = [f"recovered {self.messages_saved} messages into {self.output}"]
        if self.start_ns is not None and self.end_ns is not None:
            lines.append(f"saved log time {self.start_ns * 1e-9:.3f} s .. "
                         f"{self.end_ns * 1e-9:.3f} s ({self.saved_span_s:.3f} s)")
        for topic, count in sorted(self.per_topic.items()):
            lines.append(f"  {topic}: {count}")
        if self.damage:
            lines.append(f"discarded {self.discarded_bytes} bytes after the last intact record "
                         f"({self.damage})")
            lines.append(self._loss_line())
        else:
            lines.append("the source was intact: nothing lost")
        return "\n".join(lines)


    def _loss_line(self) -> str:
        note = self.last_flush
        if note is None:
            return ("lost after the last saved message: unknown (the bag holds no flush notes "
                    "of the ductbot recorder)")
        at = ("" if note.last_log_time_ns is None
              else f" up to log time {note.last_log_time_ns * 1e-9:.3f} s")
        line = (f"the recorder's last flush had made {note.messages_written} messages "
                f"durable{at}; lost: what arrived after it, at most its flush period "
                f"({note.flush_period_s:g} s of wall time)")
        bound = self.lost_log_bound_s
        if bound is not None:
            line += (f", at most ~{bound:.3f} s of log time at the recording's pace "
                     f"({self.pace:.3g} log s per wall s)")
        return line


def _source_files(source: Path) -> list[Path]:
    if source.is_file():
        return [source]
    if source.is_dir():
        files = sorted(source.glob("*.mcap")) or sorted(source.glob("*.db3"))
        if files:
            return files
        raise BagError(f"{source}: no .mcap or .db3 file to recover")
    raise BagError(f"{source}: no such file or directory")


def _copier(path: Path) -> Callable[[Path, Any, dict[tuple[str, str], Any], _Copied], None]:
    """The copy function for ``path`` by its magic bytes (BagError if neither format)."""
    with path.open("rb") as fh:
        head = fh.read(max(len(MCAP_MAGIC), len(SQLITE_MAGIC)))
    if MCAP_MAGIC.startswith(head):  # empty, or cut inside the magic
        raise BagError(f"{path}: empty ({len(head)} bytes): its writer died before writing "
                       "anything; nothing to recover")
    if head.startswith(MCAP_MAGIC):
        return _copy_file
    if head.startswith(SQLITE_MAGIC):
        return _copy_db3
    raise BagError(f"{path}: not an MCAP or sqlite3 file")


def default_output(source: Path) -> Path:
    """``<bag>_recovered`` next to the source (the file's stem for a single ``.mcap``)."""
    return source.parent / f"{source.stem if source.is_file() else source.name}_recovered"


def _rihs01(msgdef: str, msgtype: str) -> str:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(msgdef, msgtype))
    return str(store.hash_rihs01(msgtype))


@dataclass
class _Copied:
    per_topic: dict[str, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    discarded_bytes: int = 0
    damage: str = ""
    notes: list[FlushNote] = field(default_factory=list)  # the last two flush notes


def _note(done: _Copied, record: Any) -> None:
    note = FlushNote.from_map(record.metadata) if record.name == FLUSH_NOTE else None
    if note is not None:
        done.notes = [*done.notes[-1:], note]


def _count(done: _Copied, topic: str, t: int) -> None:
    done.per_topic[topic] = done.per_topic.get(topic, 0) + 1
    done.start_ns = t if done.start_ns is None else min(done.start_ns, t)
    done.end_ns = t if done.end_ns is None else max(done.end_ns, t)


def _copy_file(path: Path, writer: Any, conns: dict[tuple[str, str], Any], done: _Copied) -> None:
    """Copy the intact records of one MCAP file into ``writer`` (updates ``done``)."""
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2.metadata import parse_qos

    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    good, finished = 0, False
    with path.open("rb") as fh:
        try:
            for record in StreamReader(fh).records:
                good = fh.tell()  # end of the last record read whole
                if isinstance(record, Footer):
                    finished = True
                elif isinstance(record, Metadata):
                    _note(done, record)
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel) and record.id not in channels:
                    schema = schemas.get(record.schema_id)
                    if schema is None or schema.encoding != "ros2msg":
                        raise BagError(f"{path}: channel {record.topic} has no ros2msg schema; "
                                       "cannot recover it")
                    key = (record.topic, schema.name)
                    if key not in conns:
                        msgdef = schema.data.decode()
                        qos = record.metadata.get("offered_qos_profiles", "")
                        conns[key] = writer.add_connection(
                            record.topic, schema.name, msgdef=msgdef,
                            rihs01=_rihs01(msgdef, schema.name),
                            serialization_format=record.message_encoding,
                            offered_qos_profiles=parse_qos(qos) if qos else [])
                    channels[record.id] = conns[key]
                elif isinstance(record, Message) and record.channel_id in channels:
                    conn = channels[record.channel_id]
                    writer.write(conn, record.log_time, record.data)
                    _count(done, conn.topic, record.log_time)
        except BagError:
            raise
        except Exception as exc:  # the mcap reader's errors at the cut: keep what came before
            done.damage = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        # the size of the file as read (the reader may have buffered past ``good``)
        size = os.fstat(fh.fileno()).st_size
    if not finished:
        done.damage = done.damage or "no MCAP footer"
        done.discarded_bytes += max(0, size - good)


def _copy_db3(path: Path, writer: Any, conns: dict[tuple[str, str], Any], done: _Copied) -> None:
    """Copy the committed messages of one rosbag2 sqlite3 file into ``writer``."""
    import sqlite3
    import tempfile

    from rosbags.rosbag2.metadata import parse_qos

    from ductbot_bringup.bags.typestore import ductbot_typestore

    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / path.name
        for suffix in ("", "-journal", "-wal", "-shm"):  # a hot journal rolls back in the copy
            if Path(f"{path}{suffix}").is_file():
                shutil.copyfile(f"{path}{suffix}", f"{copy}{suffix}")
        db = sqlite3.connect(copy)
        try:
            tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master")}
            if "topics" not in tables or "messages" not in tables:
                raise BagError(f"{path}: not a rosbag2 sqlite3 file (no topics/messages table)")
            definitions = {}
            if "message_definitions" in tables:
                definitions = {t: (enc, text) for t, enc, text in db.execute(
                    "SELECT topic_type, encoding, encoded_message_definition "
                    "FROM message_definitions")}
            store = None
            by_id = {}
            for topic_id, topic, msgtype, fmt, qos in db.execute(
                    "SELECT id, name, type, serialization_format, offered_qos_profiles "
                    "FROM topics"):
                key = (topic, msgtype)
                if key not in conns:
                    profiles = parse_qos(qos) if qos else []
                    encoding, msgdef = definitions.get(msgtype, ("", ""))
                    if encoding == "ros2msg" and msgdef:
                        conns[key] = writer.add_connection(
                            topic, msgtype, msgdef=msgdef, rihs01=_rihs01(msgdef, msgtype),
                            serialization_format=fmt, offered_qos_profiles=profiles)
                    else:
                        store = store or ductbot_typestore()
                        if msgtype not in store.fielddefs:
                            raise BagError(f"{path}: no definition of {msgtype} ({topic}) in "
                                           "the bag or the ductbot type store; cannot recover")
                        conns[key] = writer.add_connection(
                            topic, msgtype, typestore=store, serialization_format=fmt,
                            offered_qos_profiles=profiles)
                by_id[topic_id] = conns[key]
            try:
                for topic_id, t, data in db.execute(
                        "SELECT topic_id, timestamp, data FROM messages ORDER BY id"):
                    conn = by_id[topic_id]
                    writer.write(conn, t, data)
                    _count(done, conn.topic, t)
            except sqlite3.DatabaseError as exc:  # a damaged page: keep what came before
                done.damage = f"sqlite3: {exc}"
                return
        finally:
            db.close()
    if not (path.parent / "metadata.yaml").is_file():
        done.damage = done.damage or "no metadata.yaml (the writer did not finish)"


def writer_pids(path: Path) -> list[int]:
    """PIDs of the processes (other than this one) that have ``path`` open for writing."""
    target = os.path.realpath(path)
    found = []
    for fd_dir in Path("/proc").glob("[0-9]*/fd"):
        pid = int(fd_dir.parent.name)
        if pid == os.getpid():
            continue
        try:
            for fd in fd_dir.iterdir():
                if os.readlink(fd) != target:
                    continue
                info = (fd_dir.parent / "fdinfo" / fd.name).read_text()
                flags = int(info.split("flags:", 1)[1].split()[0], 8)
                if flags & (os.O_WRONLY | os.O_RDWR):
                    found.append(pid)
                    break
        except (OSError, ValueError, IndexError):  # gone meanwhile, or not ours to read
            continue
    return sorted(found)


def recover(source: str | Path, output: str | Path | None = None) -> RecoverResult:
    """Copy every intact message of the bag ``source`` (MCAP or sqlite3; dir or file) into a
    new, finalised rosbag2 MCAP bag at ``output`` (default :func:`default_output`)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    source = Path(source)
    files = _source_files(source)
    for path in files:
        writers = writer_pids(path)
        if writers:
            raise BagError(f"{path}: still being written by process {writers[0]} (alive); stop "
                           "the recorder first (SIGINT finalises the bag), then recover only "
                           "if it has no metadata.yaml")
    output = Path(output) if output is not None else default_output(source)
    if output.exists():
        raise BagError(f"{output}: output already exists; remove it or pass --out")
    copiers = [(path, _copier(path)) for path in files]
    done = _Copied()
    try:
        with Writer(output, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            conns: dict[tuple[str, str], Any] = {}
            for path, copy in copiers:
                copy(path, writer, conns, done)
    except BaseException:
        shutil.rmtree(output, ignore_errors=True)  # no half-written output bag
        raise
    last = done.notes[-1] if done.notes else None
    previous = done.notes[-2] if len(done.notes) > 1 else None
    return RecoverResult(source=source, output=output,
                         messages_saved=sum(done.per_topic.values()), per_topic=done.per_topic,
                         start_ns=done.start_ns, end_ns=done.end_ns,
                         discarded_bytes=done.discarded_bytes, damage=done.damage,
                         last_flush=last, pace=log_pace(previous, last))
