"""reference_publisher: the reference trajectory (ductbot_control.core.references) on ROS.

Publishes /reference/trajectory (ReferenceTrajectory with the spec that rebuilds it exactly;
reliable, transient local) and /reference/path (nav_msgs/Path, transient local), both again
whenever the parameters change, and /reference/state: one sample per period of
``publish_rate_hz``, at the reference times t = k / publish_rate_hz.

``state_trigger`` says what advances /reference/state:

- ``timer``: a timer on the node clock (wall time, or sim time under ``use_sim_time``);
- ``clock``: each message of a reliable /clock subscription (lockstep): the node runs on the
  simulator's stamps, as the tracking controller runs on its odometry's.

Time origin: the reference's t = 0 is ``header.stamp`` of /reference/trajectory, fixed for
the node's life: sim time 0 with ``clock``; the node clock at start-up with ``timer`` (wall
time next to a real motor driver, so the reference starts when the graph does). Every
ReferenceState is stamped origin + t; the controller samples the reference at
(odometry stamp - origin).

With ``start: at_robot`` in the spec (next to a driver) the trajectory first goes out as it is
(the controller needs it to get ready) and /reference/state waits: the tracking controller
anchors the reference at the first odometry it answers and publishes /reference/anchor; this
node then takes that stamp as t = 0, moves the reference to the anchor pose
(core/reference_anchor.py, from the same message values, so both hold the same reference) and
re-publishes the trajectory and the path, which the recorder and ``ductbot analyze`` use.
Anchors that are not finite, stamped before 0, or come after the first are ignored, counted
(``rejected_anchors``) and reported on /diagnostics (1 Hz and on each rejection; only with
``start: at_robot``, the one mode that subscribes /reference/anchor).

Either way every period boundary crossed since the previous publication gets its sample
(a sim-time timer fires once per wake-up however far /clock jumped), so a lockstep run records
exactly one /reference/state per control period. The trigger starts only once /reference/state
has ``required_subscribers.state`` matched subscribers (a recorder), so none is published
into the void.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from ductbot_control import control_messages as cm
from ductbot_control.core.clock_watch import ClockWatch
from ductbot_control.core.reference_anchor import anchor_spec
from ductbot_control.core.references import Reference, make_reference
from ductbot_control.core.sequence_gaps import SequenceGaps
from ductbot_control.ros import topics
from ductbot_control.ros.diagnostics import diagnostic_array
from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.parameters import DeclaredParameters, node_defaults
from ductbot_control.ros.qos import message_class, qos_for
from ductbot_control.ros.readiness import matched

STATE_TRIGGERS = ("timer", "clock")
# A jump of more periods than this (a clock reset, a replay starting late) restarts the
# stream at the current period instead of publishing the whole gap.
MAX_CATCH_UP_PERIODS = 1000
CLOCK_COUNT_EVERY = 100  # /clock messages between two counts of its publishers (a graph query)

DOCS = {
    "spec_yaml": "reference as a YAML mapping for references.make_reference [-]",
    "duration_s": "horizon of /reference/trajectory and /reference/path",
    "sample_period_s": "spacing of the trajectory samples",
    "publish_rate_hz": "rate of /reference/state: one sample per period",
    "state_trigger": "what advances /reference/state: timer (node clock) | clock (/clock "
                     "messages, lockstep) [-]",
    "required_subscribers.state": "start /reference/state only once it has this many "
                                  "matched subscribers [-]",
}


@dataclasses.dataclass(frozen=True)
class ReferenceConfig:
    spec: dict[str, Any]
    spec_yaml: str
    reference: Reference
    duration_s: float
    sample_period_s: float
    publish_rate_hz: float
    state_trigger: str
    required_state_subscribers: int


def build_config(c: dict[str, Any]) -> ReferenceConfig:
    spec = yaml.safe_load(c["spec_yaml"])
    if not isinstance(spec, dict):
        raise ValueError(f"spec_yaml must be a YAML mapping, got {c['spec_yaml']!r}")
    for key in ("duration_s", "sample_period_s", "publish_rate_hz"):
        if not c[key] > 0.0:
            raise ValueError(f"{key} must be > 0, got {c[key]!r}")
    if c["state_trigger"] not in STATE_TRIGGERS:
        raise ValueError(f"state_trigger must be one of {STATE_TRIGGERS}, "
                         f"got {c['state_trigger']!r}")
    required = c["required_subscribers"]["state"]
    if not required >= 0:
        raise ValueError(f"required_subscribers.state must be >= 0, got {required!r}")
    return ReferenceConfig(spec, c["spec_yaml"], make_reference(spec), float(c["duration_s"]),
                           float(c["sample_period_s"]), float(c["publish_rate_hz"]),
                           c["state_trigger"], int(required))


def periods_to_publish(last_k: int | None, k_now: int) -> range:
    """Period indices whose /reference/state is due at period ``k_now`` after ``last_k``.

    Every boundary crossed since ``last_k``; only ``k_now`` at the start, after time went
    backwards, or after a jump of more than MAX_CATCH_UP_PERIODS.
    """
    if last_k is None or k_now < last_k or k_now - last_k > MAX_CATCH_UP_PERIODS:
        return range(k_now, k_now + 1)
    return range(last_k + 1, k_now + 1)


class ReferencePublisher(Node):
    def __init__(self) -> None:
        super().__init__("reference_publisher")
        self.params = DeclaredParameters(
            self, node_defaults("ductbot_control", "reference_publisher.yaml",
                                "reference_publisher"), DOCS, build_config,
            on_change=lambda old, new: self._publish_trajectory(new),
            read_only=("publish_rate_hz", "state_trigger", "required_subscribers.state"))
        self.pubs = {t.name: self.create_publisher(message_class(t.type_name), t.name, qos_for(t))
                     for t in (topics.REFERENCE_TRAJECTORY, topics.REFERENCE_PATH,
                               topics.REFERENCE_STATE)}
        cfg: ReferenceConfig = self.params.built
        self.period_ns = round(1e9 / cfg.publish_rate_hz)
        self.on_clock = cfg.state_trigger == "clock"
        self.clock_ns: int | None = None  # latest /clock message taken (on_clock)
        # a bad /clock (negative, backwards, hours ahead) is refused and counted
        self.clock_watch = ClockWatch(MAX_CATCH_UP_PERIODS * self.period_ns * 1e-9)
        # the most /clock publishers seen (each status, and every CLOCK_COUNT_EVERY messages):
        # the final status comes after the simulator may have gone
        self.clock_publishers = 0
        self.clock_messages = 0
        self.last_k: int | None = None
        # run_node handles the /clock messages already received when a stop signal comes
        self.drain_on_stop = self.on_clock
        self.start_ns = self._now_ns()  # the reference's t = 0
        self.anchor: tuple[int, float, float, float] | None = None  # start: at_robot
        self.placement: tuple[ReferenceConfig, dict[str, Any], Reference] | None = None
        self._publish_trajectory(cfg)
        self.rejected_anchors = 0
        self.anchor_gaps = SequenceGaps()  # anchors overwritten before this node took them
        if cfg.spec.get("start") == "at_robot":
            self.message_info_callbacks = True  # _on_anchor takes the info (ros/lifecycle.py)
            self.anchor_sub = self.create_subscription(
                PoseStamped, topics.REFERENCE_ANCHOR.name, self._on_anchor,
                qos_for(topics.REFERENCE_ANCHOR))
        if cfg.spec.get("start") == "at_robot" or self.on_clock:
            self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                                  qos_for(topics.DIAGNOSTICS))
            self.create_timer(1.0, self._publish_diagnostics,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        # A steady timer, so that a stopped /clock cannot stop the start check.
        self.start_check = self.create_timer(
            0.02, self._start_when_subscribed, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _now_ns(self) -> int:
        if self.on_clock:  # before the first /clock message: time 0
            return self.clock_ns or 0
        return self.get_clock().now().nanoseconds

    def _placed(self, cfg: ReferenceConfig) -> tuple[dict[str, Any], Reference]:
        """The spec and reference as they run: moved to the anchor once there is one."""
        if cfg.spec.get("start") != "at_robot" or self.anchor is None:
            return cfg.spec, cfg.reference
        if self.placement is None or self.placement[0] is not cfg:
            spec = anchor_spec(cfg.spec, *self.anchor[1:])
            self.placement = (cfg, spec, make_reference(spec))
        return self.placement[1], self.placement[2]

    def _on_anchor(self, msg: PoseStamped, info: Any) -> None:
        self.anchor_gaps.seen(info.get("publication_sequence_number"),
                              self.anchor_sub.get_publisher_count())
        anchor = cm.anchor_of(msg)
        if anchor is None or self.anchor is not None:
            self.rejected_anchors += 1
            self.get_logger().warning("ignored a /reference/anchor (not finite, stamped before "
                                      "0, or a second one: the reference is placed once)")
            self._publish_diagnostics()
            return
        self.anchor, self.start_ns = anchor, anchor[0]
        self._publish_trajectory(self.params.built)
        self.get_logger().info(f"reference anchored at the robot, t = 0 at {anchor[0]} ns")

    def publish_final_status(self) -> None:
        """The last /diagnostics status, after the spin loop stopped (ros/lifecycle.py)."""
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        values: dict[str, object] = {}
        level, message = 0, "running"
        if self.params.built.spec.get("start") == "at_robot":
            anchored = self.anchor is not None
            gaps = self.anchor_gaps
            values.update(anchored=anchored, rejected_anchors=self.rejected_anchors,
                          anchors_lost=gaps.lost if gaps.measured else "unmeasured",
                          anchors_before_first=(gaps.before_first or 0) if gaps.measured
                          else "unmeasured")
            level, message = (0, "anchored at the robot") if anchored else (
                1, "waiting for /reference/anchor")
        if self.on_clock:
            self._count_clock_publishers()
            values.update(self.clock_watch.counts, clock_publishers=self.clock_publishers)
            if self.clock_watch.rejected or self.clock_publishers > 1:
                level, message = 1, ("/clock messages were refused or /clock has several "
                                     "publishers (see values)")
        self.diag_pub.publish(diagnostic_array(
            cm.time_msg(max(self._now_ns(), 0)), "reference_publisher", "ductbot_control",
            bytes([level]), message, values))

    def _start_when_subscribed(self) -> None:
        cfg: ReferenceConfig = self.params.built
        if not matched(self, self.pubs[topics.REFERENCE_STATE.name],
                       cfg.required_state_subscribers):
            return
        if cfg.spec.get("start") == "at_robot" and self.anchor is None:
            return  # no t = 0 yet
        self.destroy_timer(self.start_check)
        if self.on_clock:
            self.create_subscription(ClockMsg, topics.CLOCK.name, self._on_clock,
                                     qos_for(topics.CLOCK))
        else:
            self.create_timer(1.0 / cfg.publish_rate_hz, self._publish_states)

    def _count_clock_publishers(self) -> None:
        self.clock_publishers = max(self.clock_publishers,
                                    self.count_publishers(topics.CLOCK.name))

    def _on_clock(self, msg: ClockMsg) -> None:
        self.clock_messages += 1
        if self.clock_messages % CLOCK_COUNT_EVERY == 1:
            self._count_clock_publishers()
        stamp_ns = cm.stamp_ns(msg.clock)
        if not self.clock_watch.offer(stamp_ns, time.monotonic()):
            self.get_logger().warning("ignored a /clock message (negative, backwards or too far "
                                      "ahead)", throttle_duration_sec=1.0)
            return
        self.clock_ns = stamp_ns
        self._publish_states()

    def _publish_trajectory(self, cfg: ReferenceConfig) -> None:
        # samples up to the first at or after duration_s: the horizon never falls short of it
        n = math.ceil(cfg.duration_s / cfg.sample_period_s - 1e-9) + 1
        spec, reference = self._placed(cfg)
        sample = reference.sample(np.arange(n) * cfg.sample_period_s)
        spec_yaml = cfg.spec_yaml if spec is cfg.spec else yaml.safe_dump(
            spec, default_flow_style=True).strip()
        self.pubs[topics.REFERENCE_TRAJECTORY.name].publish(
            cm.trajectory(str(cfg.spec.get("type", "")), spec_yaml, sample,
                          cfg.sample_period_s, self.start_ns))
        self.pubs[topics.REFERENCE_PATH.name].publish(cm.path(sample, self.start_ns))

    def _publish_states(self) -> None:
        k_now = (self._now_ns() - self.start_ns) // self.period_ns  # periods since t = 0
        if k_now < 0:
            return
        ks = periods_to_publish(self.last_k, k_now)
        if self.last_k is not None and ks.start != self.last_k + 1:
            self.get_logger().warning(f"time jumped from period {self.last_k} to {k_now}: "
                                      "restarting /reference/state")
        cfg: ReferenceConfig = self.params.built
        sample = self._placed(cfg)[1].sample(np.asarray(ks, dtype=float) * (self.period_ns * 1e-9))
        pub = self.pubs[topics.REFERENCE_STATE.name]
        for i in range(len(ks)):
            pub.publish(cm.reference_state(sample, i, self.start_ns))
        self.last_k = k_now


def main(args: list[str] | None = None) -> None:
    run_node(ReferencePublisher, "reference_publisher", args)


if __name__ == "__main__":
    main()
