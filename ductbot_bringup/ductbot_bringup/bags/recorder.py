"""Recorder node: raw subscriptions to the graph topics, written to a rosbag2 MCAP bag.

usage: recorder --out BAG_DIR [--topics T ...] [--flush-period-s S]
                [--split-duration-s S] [--split-size-mb MB]

SIGINT and SIGTERM finalise the bag (footer + metadata.yaml) after taking what is still in
flight (until no message came for ``DRAIN_QUIET_S``; SIGTERM, the prompt stop, for
``PROMPT_DRAIN_QUIET_S``: sent once the publishers have exited); a SIGKILL loses at most
``--flush-period-s`` (then ``ductbot recover`` rebuilds the rest). With splitting, BAG_DIR holds
``part_0000``, ``part_0001``, ... each a complete bag. The loss report (messages per topic, messages
lost by publisher sequence number, messages published before the first one recorded) goes into
each bag's metadata custom_data
(``ductbot.recorder``) and beside the bag as ``BAG_DIR.recorder.json``.

Hostile input: every message that arrives is recorded (a stamp it cannot use as log time, e.g.
negative or from another clock, is replaced by the run's clock and counted,
``log_time_replaced``: see ductbot_bringup.bags.writer); a message that cannot be written for
another reason is counted (``unwritable``) and skipped, never ending the recording. Every
subscribed topic is in the metadata, with a count of 0 if nothing arrived (a run stopped during
start-up). Exit codes: 0 finalised; 1 the bag could not be written (disk full, I/O error: the
message names the recorder and the bag and suggests ``ductbot recover``); 2 bad arguments.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from ductbot_bringup.bags.heap import release_free_heap
from ductbot_bringup.bags.writer import BagWriter, TopicStats
from ductbot_bringup.errors import RUNTIME_FAILURE
from ductbot_bringup.errors import report as report_error
from ductbot_control.ros.qos import NO_SUBSCRIPTION_EVENTS, message_class, qos_for
from ductbot_control.ros.supervisor import exit_promptly, supervisor_gone, watch_supervisor
from ductbot_control.ros.topics import BY_NAME, GRAPH_TOPICS, Topic

POLL_PERIOD_S = 0.005  # the recorder takes waiting messages at least this often
DRAIN_QUIET_S = 0.3  # after SIGINT: the graph's last messages may still be on their way
PROMPT_DRAIN_QUIET_S = 0.05  # after SIGTERM: what arrived is taken, nothing more is coming
ORPHAN_DRAIN_QUIET_S = 0.1  # the same when the supervisor died (the peers are stopping too)
ORPHAN_GRACE_S = 1.5  # an orphaned recorder still finalising after this long exits hard
INFINITE = QosTime(2147483647, 4294967295)  # rosbag2's spelling of an infinite duration


def to_bag_qos(profile: QoSProfile) -> Qos:
    def duration(d: Any) -> QosTime:
        ns = int(d.nanoseconds)
        return INFINITE if ns <= 0 or ns >= 2**62 else QosTime(ns // 10**9, ns % 10**9)

    return Qos(QosHistory(int(profile.history)), int(profile.depth),
               QosReliability(int(profile.reliability)), QosDurability(int(profile.durability)),
               duration(profile.deadline), duration(profile.lifespan),
               QosLiveliness(int(profile.liveliness)),
               duration(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def report_path(out: Path) -> Path:
    """Where the loss report goes: beside the bag directory, named after it."""
    return out.parent / f"{out.name}.recorder.json"


class Recorder(Node):
    """Subscribes raw to ``topics`` and writes every message it takes."""

    def __init__(self, out: Path, topics: Sequence[Topic], split_duration_s: float | None,
                 split_size_mb: float | None) -> None:
        super().__init__("recorder")
        self.out = out
        self.split = split_duration_s is not None or split_size_mb is not None
        self.split_duration_ns = None if split_duration_s is None else int(split_duration_s * 1e9)
        self.split_size_bytes = None if split_size_mb is None else int(split_size_mb * 2**20)
        self.parts: list[dict[str, object]] = []
        self._part_started_ns = time.monotonic_ns()
        self.writer = self._new_writer({})
        self.topics = list(topics)
        self.unwritable: dict[str, int] = {}
        self._takers: list[tuple[Topic, Any, Any]] = []
        for topic in self.topics:
            self._subscribe(topic)

    def _new_writer(self, carried: dict[str, TopicStats]) -> BagWriter:
        """The bag (or next split part); ``carried``: the previous part's stats, continued."""
        path = self.out / f"part_{len(self.parts):04d}" if self.split else self.out
        self._part_started_ns = time.monotonic_ns()
        return BagWriter(path, carried)

    def _subscribe(self, topic: Topic) -> None:
        cls = message_class(topic.type_name)
        qos = qos_for(topic)
        if not topic.latched:
            # Keep all: a reliable reader that falls behind then holds back acknowledgements
            # instead of overwriting samples it has not taken yet.
            qos.history = HistoryPolicy.KEEP_ALL
        # Never executed: poll() takes the messages itself (see there).
        sub = self.create_subscription(cls, topic.name, lambda _: None, qos, raw=True,
                                       event_callbacks=NO_SUBSCRIPTION_EVENTS)
        self._takers.append((topic, sub, cls))

    def poll(self) -> int:
        """Takes and writes every message waiting on any subscription; returns how many.

        Polled from the main loop instead of an executor: in a lockstep run a dozen messages
        trickle in per step, and an executor wake-up per message (wait-set rebuild) cost far
        more than the message itself.
        """
        taken_total = 0
        for topic, sub, cls in self._takers:
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(cls, True)
                if taken is None:
                    break
                self._record(topic, taken[0], taken[1])
                taken_total += 1
        return taken_total

    def _register(self, topic: Topic) -> None:
        if not self.writer.has_topic(topic.name):
            infos = self.get_publishers_info_by_topic(topic.name)
            self.writer.add_topic(topic.name, topic.type_name,
                                  [to_bag_qos(i.qos_profile) for i in infos])
            self.writer.note_publishers({topic.name: len(infos)})

    def _record(self, topic: Topic, data: bytes, info: dict[str, Any]) -> None:
        """Writes one message; an I/O error (OSError) ends the recording, anything else the
        message brings (a malformed payload) is counted and the message skipped."""
        try:
            self._register(topic)
            self.writer.write(topic.name, data, time.time_ns(),
                              info.get("publication_sequence_number"))
        except OSError:
            raise
        except Exception as exc:
            count = self.unwritable.get(topic.name, 0) + 1
            self.unwritable[topic.name] = count
            if count == 1:
                self.get_logger().error(f"{topic.name}: message not recorded ({exc!r}); "
                                        "counted as unwritable")

    def flush(self, flush_period_s: float) -> None:
        """Makes the bag durable so far, notes the publisher counts (loss accounting) and hands
        the C heap's free pages back to the system (bags.heap: the resident memory stays at
        what is in use, not at the high-water mark of the recording's transient peaks)."""
        self.writer.note_publishers({t.name: self.count_publishers(t.name) for t in self.topics})
        self.writer.flush(flush_period_s)
        release_free_heap()

    def maybe_split(self) -> None:
        if not self.split:
            return
        too_long = (self.split_duration_ns is not None
                    and time.monotonic_ns() - self._part_started_ns >= self.split_duration_ns)
        too_big = (self.split_size_bytes is not None
                   and self.writer.size_bytes() >= self.split_size_bytes)
        if too_long or too_big:
            self.parts.append({"path": str(self.writer.path), **self.writer.close()})
            self.writer = self._new_writer(
                {t: stats.continued() for t, stats in self.writer.stats.items()})

    def finish(self) -> dict[str, object]:
        for topic in self.topics:  # in the metadata even if nothing arrived
            self._register(topic)
        self.writer.note_publishers({t.name: self.count_publishers(t.name) for t in self.topics})
        last = self.writer.close({"unwritable": dict(self.unwritable)})
        if not self.split:
            return last
        self.parts.append({"path": str(self.writer.path), **last})
        return {"parts": self.parts,
                "lost_total": sum(int(str(p["lost_total"])) for p in self.parts)}


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="recorder", description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="new bag directory")
    parser.add_argument("--topics", nargs="+", default=[t.name for t in GRAPH_TOPICS],
                        help="topics to record (default: every graph topic)")
    parser.add_argument("--flush-period-s", type=float, default=1.0,
                        help="close the open chunk and fsync this often [s] (bounds SIGKILL loss)")
    parser.add_argument("--split-duration-s", type=float, default=None)
    parser.add_argument("--split-size-mb", type=float, default=None)
    args = parser.parse_args(argv)
    unknown = [t for t in args.topics if t not in BY_NAME]
    if unknown:
        parser.error(f"unknown topic(s) {unknown}; known: {sorted(BY_NAME)}")
    if args.flush_period_s <= 0:
        parser.error("--flush-period-s must be > 0")
    if args.out.exists():
        parser.error(f"{args.out} exists already; the recorder never overwrites a bag")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    raw_argv = list(sys.argv if argv is None else ["recorder", *argv])
    args = parse_args(remove_ros_args(raw_argv)[1:])
    stop = {"requested": False, "prompt": False}

    def request_stop(signum: int, frame: FrameType | None) -> None:
        stop["requested"] = True
        stop["prompt"] = stop["prompt"] or signum == signal.SIGTERM

    # Our own handlers (a background process may start with SIGINT ignored; and rclpy's default
    # handler would shut the context down before the bag is finalised).
    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
    rclpy.init(args=raw_argv, signal_handler_options=SignalHandlerOptions.NO)
    # a hard exit leaves the bag as a SIGKILL would: recoverable to within the flush period
    watch_supervisor("recorder", lambda: stop.update(requested=True), grace_s=ORPHAN_GRACE_S)
    try:
        recorder = Recorder(args.out, [BY_NAME[t] for t in args.topics],
                            args.split_duration_s, args.split_size_mb)
    except OSError as exc:  # the bag cannot be created there
        rclpy.try_shutdown()
        return report_error("recorder", exc)
    recorder.get_logger().info(f"recording {len(args.topics)} topics to {args.out}")
    code = 0
    try:
        record(recorder, stop, args.flush_period_s)
        report = recorder.finish()
        report_path(args.out).write_text(json.dumps(report, indent=2, sort_keys=True))
        recorder.get_logger().info(
            f"bag finalised: {args.out} ({report.get('lost_total', 0)} message(s) lost)")
    except OSError as exc:  # disk full, I/O error: what was flushed is on disk
        print(f"recorder: error: cannot write the bag {args.out}: {exc}; the part flushed so "
              f"far can be rescued with `ductbot recover {args.out}`", file=sys.stderr)
        code = RUNTIME_FAILURE
    finally:
        # stopped last (SIGTERM) or orphaned: the peers are gone, no DDS goodbye (0.1-0.5 s)
        if not (stop["prompt"] or supervisor_gone()):
            recorder.destroy_node()
            rclpy.try_shutdown()
    return code


def record(recorder: Recorder, stop: dict[str, bool], flush_period_s: float) -> None:
    """Records until ``stop["requested"]``, then takes what is still in flight."""
    next_flush = time.monotonic() + flush_period_s
    while not stop["requested"]:
        if not recorder.poll():
            time.sleep(POLL_PERIOD_S)  # nothing waiting: the polling period, not a wait
        if time.monotonic() >= next_flush:
            recorder.flush(flush_period_s)
            recorder.maybe_split()
            next_flush = time.monotonic() + flush_period_s
    # Take what is still in flight: poll until a quiet period passes without one (at most 5 s).
    quiet_s = (PROMPT_DRAIN_QUIET_S if stop["prompt"] else ORPHAN_DRAIN_QUIET_S
               if supervisor_gone() else DRAIN_QUIET_S)
    deadline = time.monotonic() + 5.0
    quiet_since = time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - quiet_since < quiet_s:
        if recorder.poll():
            quiet_since = time.monotonic()
        else:
            time.sleep(POLL_PERIOD_S)


def entry() -> None:
    """The executable: :func:`main`, then exit without the interpreter's teardown (0.4-0.5 s
    under load once the bag is closed: the bulk of the time an orphaned recorder outlived its
    supervisor)."""
    exit_promptly(main())


if __name__ == "__main__":
    entry()
