"""Bag player: republish a bag's messages on their topics with their recorded QoS and timing.

Run as ``ductbot replay BAG [--rate R] [--loop] [--topics T ...] [--clock]``. Lets Foxglove,
RViz or a controller node consume a recorded run on a machine without ros2cli / rosbag2.

- Bytes: each message's stored CDR bytes are published as they are (``publisher.publish(bytes)``),
  so a re-recording of the replay holds the same bytes.
- QoS: from the bag's ``offered_qos_profiles``, combined as ``ros2 bag play`` does: reliable
  (transient local) only if every recorded publisher offered it, else best effort (volatile);
  history depth = the largest recorded depth. A topic recorded without profiles gets the ductbot
  topic contract (``ductbot_control.ros.qos``) if it is one of ours, else reliable, volatile, depth
  100. Deadline, lifespan and liveliness (with its lease) are offered as recorded when every
  publisher offered the same value (as ``ros2 bag play`` keeps a uniform profile), else left
  at their defaults; rosbag2's "infinite" and unspecified durations stay default.
- Timing: message k is published at wall time ``start + (log_k - log_0) / rate``.
- ``--clock``: publishes ``/clock`` (rosgraph_msgs/Clock) with each message's log time before
  the first message of that time, and leaves out a recorded ``/clock``.
- ``--wait-for-subscribers S [--min-subscribers N]``: before playing, wait up to S seconds of
  wall time until every publisher is matched with N (default 1) subscribers (so a recorder
  started first misses nothing).
- At the end, waits (at most 5 s in all) until reliable subscribers acknowledged every
  message, unless interrupted.
"""

from __future__ import annotations

import argparse
import signal
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions

from ductbot_bringup.bags.bag_files import BagError, bag_messages, open_reader, resolve_bag
from ductbot_bringup.errors import guarded
from ductbot_control.ros.qos import message_class, qos_for
from ductbot_control.ros.topics import BY_NAME

CLOCK_TOPIC = "/clock"
_ACK_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class ReplayOptions:
    """Player settings: speed factor, repeat, topic filter (empty: all), /clock publishing."""

    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    clock: bool = False
    wait_for_subscribers_s: float = 0.0
    min_subscribers: int = 1

    def __post_init__(self) -> None:
        if not self.rate > 0.0 or self.rate == float("inf"):
            raise ValueError(f"rate must be finite and > 0, got {self.rate!r}")
        if self.wait_for_subscribers_s < 0.0:
            raise ValueError(
                f"wait_for_subscribers_s must be >= 0, got {self.wait_for_subscribers_s!r}")
        if self.min_subscribers < 1:
            raise ValueError(f"min_subscribers must be >= 1, got {self.min_subscribers!r}")


# rosbag2's unspecified (0) and infinite spellings of a duration: the rclpy default stands
_DEFAULT_DURATIONS = {(0, 0), (2147483647, 4294967295), (9223372036, 854775807)}
_OFFERABLE_LIVELINESS = {int(LivelinessPolicy.AUTOMATIC), int(LivelinessPolicy.MANUAL_BY_TOPIC)}


def qos_from_bag(topic: str, profiles: Sequence[Any]) -> QoSProfile:
    """rclpy QoS for republishing ``topic`` from its recorded rosbags ``Qos`` profiles."""
    from rosbags.interfaces import QosDurability, QosReliability

    if not profiles:
        if topic in BY_NAME:
            return qos_for(BY_NAME[topic])
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    reliable = all(p.reliability == QosReliability.RELIABLE for p in profiles)
    latched = all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)
    depth = max(max(int(p.depth) for p in profiles), 1)
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
    for policy in ("deadline", "lifespan", "liveliness_lease_duration"):
        values = {(getattr(p, policy).sec, getattr(p, policy).nsec) for p in profiles}
        if len(values) == 1 and (value := values.pop()) not in _DEFAULT_DURATIONS:
            setattr(qos, policy, Duration(seconds=value[0], nanoseconds=value[1]))
    livelinesses = {p.liveliness.value for p in profiles}
    if len(livelinesses) == 1 and (liveliness := livelinesses.pop()) in _OFFERABLE_LIVELINESS:
        qos.liveliness = LivelinessPolicy(liveliness)
    return qos


def publisher_class(msgtype: str) -> Any:
    """'pkg/msg/Type' -> the rclpy message class (ValueError if the package is not built)."""
    try:
        return message_class(msgtype)
    except (ImportError, AttributeError, ValueError) as exc:
        raise ValueError(f"message type {msgtype!r} is not available; source the workspace "
                         "that builds it") from exc


class Player:
    """Plays one bag on ``node``'s publishers (one per topic), see the module docstring."""

    def __init__(self, node: Node, bag: str | Path, options: ReplayOptions) -> None:
        self.node = node
        self.options = options
        self.stop = threading.Event()
        self.bag = resolve_bag(bag)
        self._reader = open_reader(self.bag)
        present = {c.topic for c in self._reader.connections}
        missing = [t for t in options.topics if t not in present]
        if missing:
            self._reader.close()
            raise BagError(f"{self.bag}: no such topics in the bag: {', '.join(missing)}")
        wanted = set(options.topics) or present
        if options.clock:
            wanted.discard(CLOCK_TOPIC)
        self.connections = [c for c in self._reader.connections if c.topic in wanted]
        self.publishers: dict[str, Any] = {}
        for conn in self.connections:
            if conn.topic not in self.publishers:
                profiles = [p for c in self.connections if c.topic == conn.topic
                            for p in c.ext.offered_qos_profiles]
                self.publishers[conn.topic] = node.create_publisher(
                    publisher_class(conn.msgtype), conn.topic, qos_from_bag(conn.topic, profiles))
        self._clock_pub = None
        if options.clock:
            from rosgraph_msgs.msg import Clock

            self._clock_msg = Clock
            self._clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, qos_for(BY_NAME["/clock"]))

    def close(self) -> None:
        self._reader.close()

    def wait_for_subscribers(self) -> bool:
        """Wait until every publisher (``/clock`` too) is matched with ``min_subscribers``
        subscribers (bounded by ``wait_for_subscribers_s``)."""
        pubs = [*self.publishers.values(), *([self._clock_pub] if self._clock_pub else [])]
        deadline = time.monotonic() + self.options.wait_for_subscribers_s
        while not self.stop.is_set():
            if all(pub.get_subscription_count() >= self.options.min_subscribers for pub in pubs):
                return True
            if time.monotonic() >= deadline:
                return False
            self.stop.wait(0.02)
        return False

    def _publish_clock(self, log_ns: int) -> None:
        from builtin_interfaces.msg import Time

        assert self._clock_pub is not None
        self._clock_pub.publish(self._clock_msg(clock=Time(sec=log_ns // 1_000_000_000,
                                                           nanosec=log_ns % 1_000_000_000)))

    def play_once(self) -> int:
        """Publish the bag once in log-time order; returns the number of messages published."""
        count, t0_ns, start, last_clock = 0, None, time.monotonic(), None
        for conn, log_ns, raw in bag_messages(self._reader, self.bag, self.connections):
            if t0_ns is None:
                t0_ns = log_ns
            delay = start + (log_ns - t0_ns) * 1e-9 / self.options.rate - time.monotonic()
            if delay > 0.0 and self.stop.wait(delay):
                break
            if self.stop.is_set():
                break
            if self._clock_pub is not None and log_ns != last_clock:
                self._publish_clock(log_ns)
                last_clock = log_ns
            self.publishers[conn.topic].publish(bytes(raw))
            count += 1
        return count

    def play(self) -> int:
        """Wait for subscribers if asked, play (repeatedly with ``loop``), wait for acks."""
        if self.options.wait_for_subscribers_s > 0.0 and not self.wait_for_subscribers():
            self.node.get_logger().warning("not every topic has a subscriber; playing anyway")
        total = self.play_once()
        while self.options.loop and not self.stop.is_set():
            total += self.play_once()
        deadline = time.monotonic() + _ACK_TIMEOUT_S  # one bound for all publishers
        for pub in self.publishers.values():
            if self.stop.is_set():  # interrupted: do not hold the exit up
                break
            left = max(0.0, deadline - time.monotonic())
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=left))
        return total


def replay(args: argparse.Namespace) -> int:
    """Run the player for parsed ``args``; 0 on success, 2 (one line on stderr) on bad input
    (a damaged bag too), 130 if interrupted while the bag is being opened."""
    return guarded("ductbot", lambda: _replay(args))


def _replay(args: argparse.Namespace) -> int:
    options = ReplayOptions(rate=args.rate, loop=args.loop, topics=tuple(args.topics),
                            clock=args.clock, wait_for_subscribers_s=args.wait_for_subscribers,
                            min_subscribers=args.min_subscribers)
    resolve_bag(args.bag)
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("ductbot_replay", context=context)
    player = None
    try:
        player = Player(node, args.bag, options)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: player.stop.set() if player else None)
        count = player.play()
        print(f"replayed {count} messages from {player.bag}")
        return 0
    finally:
        if player is not None:
            player.close()
        node.destroy_node()
        rclpy.try_shutdown(context=context)

