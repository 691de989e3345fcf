"""The live part of ``ductbot check-driver``: commands a driver node through the conformance
windows and records its /odom, /joint_states, /diagnostics (and /clock, if it has one).

Sequence (each window's commands at :data:`COMMAND_RATE_HZ`, stamped like the controller's:
the stamp of the newest odometry, shifted for the stale and future windows):

1. ``silent``: no command for command_timeout_s + 0.2 s (the driver must hold zero torque),
   then zero-torque commands for :data:`REST_MIN_S`;
2. ``baseline``: a valid command, both sides at +``fraction`` * tau_max;
3. ``over_limit`` (1.5 * tau_max), ``stale`` (stamp 3 * command_timeout_s old), ``future``
   (stamp 3 * command_timeout_s ahead): each the baseline's torque but invalid;
4. ``drive`` (valid, as the baseline) then ``gap``: no command for
   max(3 * command_timeout_s, command_timeout_s + 0.5 s): the watchdog must zero the torque;
5. ``recovery``: valid again, as the baseline;
6. ``foreign``: the baseline's torque from a second node (``ductbot_check_foreign``, untagged)
   while the checker, the commander, sends nothing: the one-commander rule must refuse it;
   the foreign node leaves the graph after the window;
7. ``nonfinite``: NaN / inf on one side or both, last (a driver that applies NaN may be
   broken for good after it);
8. zero torque until the driver's next /diagnostics (or 1.5 s): the robot is left commanded
   to zero torque.

Before each window the robot is brought to rest with valid zero-torque commands (until
|v_x| < :data:`REST_MPS` or ``rest_max_s``); a window in which too little odometry arrived is
played again (:meth:`Session._judged`).

The checker's node is named like the driver's commander (``Plan.commander``, the contract's
/tracking_controller), so a driver that applies the one-commander rule takes its commands;
with a command key it tags them (ductbot_control.core.command_auth).
"""

from __future__ import annotations

import bisect
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ductbot_bringup.driver_check.checks import (
    SETTLE_S,
    DiagSample,
    OdomSample,
    Recording,
    WheelSample,
    Window,
)
from ductbot_control.core.command_auth import CommandKey, CommandSigner
from ductbot_sim.core.commander import CommanderGuard

COMMAND_RATE_HZ = 100.0
CLOCK_TOPIC = "/clock"
REST_MPS = 0.005
REST_MIN_S = 0.25            # > checks.SETTLE_S: nothing else is sent in a window's settle
OVER_LIMIT_FACTOR = 1.5
WINDOW_ATTEMPTS = 3
MIN_WINDOW_SAMPLES = 5       # odometry samples a window must see to be judged [1]
STARVED_GAP_S = 0.1          # ... and no longer pause between two of them [s]
STAMP_SHIFT_TIMEOUTS = 3.0   # stale / future stamps are this many command timeouts off


@dataclass(frozen=True)
class Plan:
    """What the conformance run sends and for how long."""

    command_timeout_s: float = 0.2
    tau_max_nm: float = 0.95
    fraction: float = 0.2            # valid commands: this fraction of tau_max_nm [1]
    window_s: float = 0.3            # length of each command window [s]
    rest_max_s: float = 1.5          # longest wait for the robot to come to rest [s]
    discovery_timeout_s: float = 15.0
    odom_topic: str = "/odom"
    commander: str = "/tracking_controller"  # the checker's node: the driver's commander

    def __post_init__(self) -> None:
        if not self.commander:
            raise ValueError("the commander must be a node name like /tracking_controller")
        CommanderGuard(self.commander)  # a fully qualified node name, else ValueError
        for name in ("command_timeout_s", "tau_max_nm", "window_s", "rest_max_s",
                     "discovery_timeout_s"):
            value = getattr(self, name)
            if not (isinstance(value, float | int) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not 0.0 < self.fraction <= 0.5:
            raise ValueError(f"fraction must be in (0, 0.5], got {self.fraction!r}")
        if not self.odom_topic.startswith("/") or " " in self.odom_topic:
            raise ValueError(f"odom topic must be an absolute topic name, got {self.odom_topic!r}")

    @property
    def valid_nm(self) -> float:
        return self.fraction * self.tau_max_nm

    @property
    def gap_s(self) -> float:
        return max(3.0 * self.command_timeout_s, self.command_timeout_s + 0.5)


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _received_ns(info: dict[str, Any]) -> int:
    """System-clock time [ns] at which the middleware received the message (0: not known)."""
    return int(info.get("received_timestamp") or 0)


def _sent_ns(info: dict[str, Any]) -> int:
    """System-clock time [ns] at which the publisher wrote the message (its DDS source
    timestamp), else the middleware's reception (0: neither known)."""
    return int(info.get("source_timestamp") or 0) or _received_ns(info)


def _receipt_s(info: dict[str, Any]) -> float:
    """This checker's monotonic time at the middleware's reception of a message [s]: the time
    the callback runs, minus how long the message waited for it (this checker's own delays on
    a loaded machine are not the driver's)."""
    received_ns = _received_ns(info)
    waited_s = (time.time_ns() - received_ns) * 1e-9 if received_ns else 0.0
    return time.monotonic() - min(max(waited_s, 0.0), 1.0)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class Session:
    """One rclpy context on ``domain_id``: the checker's subscriptions and its command
    publisher. Call :meth:`wait_for_driver`, then :meth:`run`, then :meth:`close`."""

    def __init__(self, domain_id: int, plan: Plan, key: CommandKey | None = None) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from ductbot_control.ros import topics
        from ductbot_control.ros.qos import message_class, qos_for

        WheelTorques = message_class(topics.WHEEL_TORQUES.type_name)
        self.rclpy, self.plan, self.msg_type = rclpy, plan, WheelTorques
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        namespace, name = plan.commander.rsplit("/", 1)
        self.node = rclpy.create_node(name, namespace=namespace or "/", context=self.context)
        self.signer = CommandSigner(key) if key is not None else None
        import ductbot_control.control_messages as control_messages

        self.sign = control_messages.sign
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.rec = Recording(command_timeout_s=plan.command_timeout_s)
        self.clock_stamps_s: list[float] = []
        self.clock_received_ns: list[int] = []  # each /clock's DDS reception (0: not known)
        self.latest_stamp_ns: int | None = None
        self.repeated = 0  # windows played again (starved of odometry)
        self.torque_qos = qos_for(topics.WHEEL_TORQUES)
        self.pub = self.node.create_publisher(WheelTorques, topics.WHEEL_TORQUES.name,
                                              self.torque_qos)
        node = self.node
        # rclpy passes the message info (reception time) to a two-argument callback; its type
        # hint names only the one-argument form
        with_info: Any = node.create_subscription
        with_info(Clock, CLOCK_TOPIC, self._on_clock, qos_for(topics.CLOCK))
        with_info(Odometry, plan.odom_topic, self._on_odom, qos_for(topics.ODOM))
        with_info(JointState, topics.JOINT_STATES.name, self._on_joints,
                  qos_for(topics.JOINT_STATES))
        with_info(DiagnosticArray, topics.DIAGNOSTICS.name, self._on_diagnostics,
                  qos_for(topics.DIAGNOSTICS))

    def declared_limits(self, timeout_s: float = 3.0) -> tuple[str | None, dict[str, float]]:
        """The driver's name and the limits it declares (driver_check/declared.py)."""
        from ductbot_bringup.driver_check.declared import declared_limits, driver_node_name

        deadline = time.monotonic() + timeout_s
        driver = driver_node_name(self.node, self.plan.odom_topic)
        while driver is None and time.monotonic() < deadline:  # its node name comes later
            self.executor.spin_once(timeout_sec=0.05)
            driver = driver_node_name(self.node, self.plan.odom_topic)
        if driver is None:
            return None, {}
        return driver, declared_limits(self.node, self.executor, driver,
                                       max(0.5, deadline - time.monotonic()))

    def use_plan(self, plan: Plan) -> None:
        """Runs with ``plan`` (the driver's declared limits) from now on."""
        self.plan = plan
        self.rec.command_timeout_s = plan.command_timeout_s

    # --- recording ----------------------------------------------------------------------------
    def _on_clock(self, msg: Any, info: dict[str, Any]) -> None:
        self.clock_stamps_s.append(_stamp_ns(msg.clock) * 1e-9)
        self.clock_received_ns.append(_received_ns(info))

    def _clock_at(self, received_ns: int) -> float:
        """The driver's /clock [s] when a message was received: the latest /clock the
        middleware had received by then (a stall of this checker, after which it takes the
        waiting /clock messages before the waiting odometry, is not the driver's delay; one CI
        run gave p99 330 ms that way); the latest taken when reception times are not known."""
        if received_ns and self.clock_received_ns[-1]:
            i = bisect.bisect_right(self.clock_received_ns, received_ns)
            return self.clock_stamps_s[max(i - 1, 0)]
        return self.clock_stamps_s[-1]

    def _on_odom(self, msg: Any, info: dict[str, Any]) -> None:
        recv = _receipt_s(info)
        if self.clock_stamps_s:
            now_s = self._clock_at(_received_ns(info))
        else:  # the system clock when the driver wrote it (a late delivery is not its own)
            now_s = (_sent_ns(info) or self.node.get_clock().now().nanoseconds) * 1e-9
        self.latest_stamp_ns = _stamp_ns(msg.header.stamp)
        p, tw = msg.pose.pose, msg.twist.twist
        fields = (p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                  p.orientation.z, p.orientation.w, tw.linear.x, tw.linear.y, tw.linear.z,
                  tw.angular.x, tw.angular.y, tw.angular.z)
        self.rec.odom.append(OdomSample(
            recv_s=recv, stamp_s=self.latest_stamp_ns * 1e-9, now_s=now_s,
            v_x_mps=float(tw.linear.x), finite=_finite(*fields),
            pose_cov=tuple(float(c) for c in msg.pose.covariance),
            twist_cov=tuple(float(c) for c in msg.twist.covariance)))

    def _on_joints(self, msg: Any, info: dict[str, Any]) -> None:
        speeds = [float(v) for v in msg.velocity]
        finite = _finite(*speeds, *(float(q) for q in msg.position))
        mean = sum(speeds) / len(speeds) if speeds and finite else math.nan
        self.rec.wheels.append(WheelSample(_receipt_s(info), mean, finite and bool(speeds)))

    def _on_diagnostics(self, msg: Any, info: dict[str, Any]) -> None:
        recv = _receipt_s(info)
        for status in msg.status:
            self.rec.diagnostics.append(
                DiagSample(recv, {kv.key: kv.value for kv in status.values}))

    # --- commanding ---------------------------------------------------------------------------
    def _send(self, left_nm: float, right_nm: float, shift_s: float = 0.0) -> None:
        msg = self.msg_type()
        stamp_ns = (self.latest_stamp_ns or 0) + round(shift_s * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(max(stamp_ns, 0), 1_000_000_000)
        msg.header.frame_id = "base_link"
        msg.left_nm = msg.left_requested_nm = float(left_nm)
        msg.right_nm = msg.right_requested_nm = float(right_nm)
        self.pub.publish(self.sign(msg, self.signer))

    def _spin_for(self, duration_s: float, command: Callable[[int], tuple[float, float]] | None,
                  shift_s: float = 0.0, until: Callable[[], bool] | None = None) -> Window:
        """Spins for ``duration_s`` (or until ``until()``), sending ``command(k)`` at the
        command rate (none if ``command`` is None)."""
        start = time.monotonic()
        next_due, sent = start, 0
        while time.monotonic() - start < duration_s and not (until is not None and until()):
            now = time.monotonic()
            if command is not None and now >= next_due:
                self._send(*command(sent), shift_s=shift_s)
                sent += 1
                next_due += 1.0 / COMMAND_RATE_HZ
            self.executor.spin_once(timeout_sec=max(0.0, min(0.005, next_due - now)))
        return Window(start, time.monotonic(), sent)

    def _rest(self) -> None:
        """Zero torque for at least :data:`REST_MIN_S` (the previous window's settle span),
        then until the last 10 odometry samples are at rest, at most ``rest_max_s``."""
        self._spin_for(REST_MIN_S, lambda k: (0.0, 0.0))

        def at_rest() -> bool:
            last = self.rec.odom[-10:]
            return len(last) == 10 and all(abs(s.v_x_mps) < REST_MPS for s in last)

        self._spin_for(self.plan.rest_max_s, lambda k: (0.0, 0.0), until=at_rest)

    def _hold(self, left_nm: float, right_nm: float, shift_s: float = 0.0) -> Window:
        """Rest, then one window of a constant command."""
        self._rest()
        return self._spin_for(self.plan.window_s, lambda k: (left_nm, right_nm), shift_s)

    def _judged(self, play: Callable[[], Window]) -> Window:
        """Plays a window; one in which fewer than :data:`MIN_WINDOW_SAMPLES` odometry samples
        arrived, or none for :data:`STARVED_GAP_S` (this process or the driver starved of CPU:
        its commands may have gone out late and stale), is played again, up to
        :data:`WINDOW_ATTEMPTS` times. The result counts the commands of every attempt and
        starts at the first."""
        first_start, sent = math.inf, 0
        for _ in range(WINDOW_ATTEMPTS):
            seen = len(self.rec.odom)
            window = play()
            first_start, sent = min(first_start, window.start_s), sent + window.sent
            self._spin_for(SETTLE_S, lambda k: (0.0, 0.0))  # the span its response is read in
            times = [s.recv_s for s in self.rec.odom[seen:]]
            arrived = sum(t <= window.end_s for t in times)
            longest = max((b - a for a, b in zip(times, times[1:], strict=False)), default=0.0)
            if arrived >= MIN_WINDOW_SAMPLES and longest <= STARVED_GAP_S:
                break
            self.repeated += 1
        return Window(window.start_s, window.end_s, sent, first_start)

    def wait_for_driver(self) -> bool:
        """True once /odom has a publisher that sent a message and /wheel_torques a matched
        subscriber (and /clock a message, if it has a publisher: the driver's time base);
        False after ``discovery_timeout_s``. What came before is not part of the recording."""

        def found() -> bool:
            clock = self.node.count_publishers(CLOCK_TOPIC) == 0 or bool(self.clock_stamps_s)
            return (self.node.count_publishers(self.plan.odom_topic) >= 1 and clock
                    and self.pub.get_subscription_count() >= 1 and bool(self.rec.odom))

        self._spin_for(self.plan.discovery_timeout_s, None, until=found)
        ok = found()
        for samples in (self.rec.odom, self.rec.wheels, self.rec.diagnostics):
            samples.clear()
        return ok

    def run(self) -> Recording:
        plan, w = self.plan, self.rec.windows
        valid, over = plan.valid_nm, OVER_LIMIT_FACTOR * plan.tau_max_nm
        shift = STAMP_SHIFT_TIMEOUTS * plan.command_timeout_s
        nan, inf = math.nan, math.inf
        nonfinite = ((nan, valid), (valid, nan), (inf, valid), (valid, -inf), (nan, nan))
        w["silent"] = self._judged(lambda: self._spin_for(plan.command_timeout_s + 0.2, None))
        self._spin_for(REST_MIN_S, lambda k: (0.0, 0.0))
        w["baseline"] = self._judged(lambda: self._hold(valid, valid))
        w["over_limit"] = self._judged(lambda: self._hold(over, over))
        w["stale"] = self._judged(lambda: self._hold(valid, valid, -shift))
        w["future"] = self._judged(lambda: self._hold(valid, valid, shift))

        def drive_and_gap() -> Window:
            w["drive"] = self._hold(valid, valid)
            return self._spin_for(plan.gap_s, None)

        def nonfinite_window() -> Window:
            self._rest()
            return self._spin_for(plan.window_s, lambda k: nonfinite[k % len(nonfinite)])

        w["gap"] = self._judged(drive_and_gap)
        w["recovery"] = self._judged(lambda: self._hold(valid, valid))
        w["foreign"] = self._judged(lambda: self._foreign(valid))
        w["nonfinite"] = self._judged(nonfinite_window)
        self.finish()
        steps = [b - a for a, b in zip(self.clock_stamps_s, self.clock_stamps_s[1:],
                                       strict=False) if b > a]
        self.rec.clock_step_s = sorted(steps)[len(steps) // 2] if steps else 0.0
        return self.rec

    def _foreign(self, torque_nm: float) -> Window:
        """Rest, then one window of ``torque_nm`` from a foreign node (untagged) while the
        checker sends nothing; the foreign node is gone afterwards."""
        self._rest()
        node = self.rclpy.create_node("ductbot_check_foreign", context=self.context)
        try:
            pub = node.create_publisher(self.msg_type, self.pub.topic_name, self.torque_qos)
            self._spin_for(self.plan.discovery_timeout_s, None,
                           until=lambda: pub.get_subscription_count() >= 1)
            start, sent = time.monotonic(), 0
            while time.monotonic() - start < self.plan.window_s:
                msg = self.msg_type(left_nm=torque_nm, right_nm=torque_nm)
                stamp_ns = self.latest_stamp_ns or 0
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
                msg.header.frame_id = "base_link"
                pub.publish(msg)
                sent += 1
                self._spin_for(1.0 / COMMAND_RATE_HZ, None)
            return Window(start, time.monotonic(), sent)
        finally:
            node.destroy_node()

    def finish(self) -> None:
        """Zero torque until the driver's next /diagnostics (its counters after the last
        window), at most 1.5 s; the last command sent is zero torque."""
        self._spin_for(0.3, lambda k: (0.0, 0.0))
        seen = len(self.rec.diagnostics)
        self._spin_for(1.5, lambda k: (0.0, 0.0),
                       until=lambda: len(self.rec.diagnostics) > seen)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
