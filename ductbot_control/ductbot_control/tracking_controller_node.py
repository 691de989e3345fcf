"""tracking_controller: backstepping / PD-backstepping (ductbot_control.core.controller) as a node.

Subscribes /reference/trajectory (rebuilds the exact reference from its spec) and /odom;
answers every odometry sample with /wheel_torques and /controller/tracking_error stamped
with the odometry's stamp; publishes /diagnostics at 1 Hz (stamped with the latest odometry
stamp: the controller runs on its plant's clock and needs no /clock). Setting ``controller``
switches law at runtime (bumpless where the laws allow); a change of a parameter the law does
not use (``odom_timeout_s``, ``required_subscribers.*``) keeps the law and its PD state.
Which odometry the law computes on is decided by ductbot_control.core.odometry_gate (non-finite,
stale, future or before the reference: rejected and counted); no accepted odometry for
``odom_timeout_s`` -> zero torque and an ERROR status.
With the gain set's arm-state feed-forward on, the measurable fields of ``arm_state_topic``
(ductbot_msgs/BrushState: arm_angle_rad, arm_rate_radps, normal_force_n; nothing else) feed it;
which arm sample answers which odometry: ductbot_control.core.arm_state_link (without one the
feed-forward is off for that sample, counted ``arm_missing``).
Both inputs are subscribed raw and only their used fields are read from the bytes
(ductbot_control.ros.cdr_read: rclpy's message objects were most of a lockstep step's Python);
bytes that do not decode as the topic's type are counted ``rejected_undecodable``.

A reference with ``start: at_robot`` (next to a driver) is anchored at the first odometry the
node answers: that stamp becomes t = 0 and the reference is moved to the robot's pose there
(core/reference_anchor.py); the anchor goes out on /reference/anchor (latched) for the
reference publisher, which re-publishes the anchored trajectory. Odometry past the reference
horizon (the trajectory's last sample) is answered with zero torque and counted
(``beyond_horizon``): the robot is not driven past the end of the path.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from ductbot_control import control_messages as cm
from ductbot_control.core.arm_feedforward import ArmMeasurement
from ductbot_control.core.arm_state_link import ArmStateLink, Waiting
from ductbot_control.core.command_auth import CommandKey, CommandSigner, read_key
from ductbot_control.core.controller import (
    CONTROLLER_NAMES,
    ControllerInput,
    TrackingController,
    load_controller_config,
    make_controller,
)
from ductbot_control.core.frames import FrameCheck, checked_frame
from ductbot_control.core.odometry_gate import (
    ANSWER,
    ANSWERED_WITH_ZERO,
    OdometryGate,
    in_range,
)
from ductbot_control.core.odometry_link import OdometryLink
from ductbot_control.core.params import PlatformParams, load_platform_params
from ductbot_control.core.reference_anchor import anchor_spec
from ductbot_control.core.references import Reference, make_reference
from ductbot_control.core.sequence_gaps import SequenceGaps
from ductbot_control.ros import cdr_read, topics
from ductbot_control.ros.diagnostics import ERROR, OK, WARN, diagnostic_array
from ductbot_control.ros.hot_input import take
from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.parameters import (
    DeclaredParameters,
    build_section,
    dataclass_docs,
    flatten,
    node_defaults,
)
from ductbot_control.ros.qos import NO_SUBSCRIPTION_EVENTS, qos_for
from ductbot_control.ros.readiness import matched
from ductbot_msgs.msg import BrushState, ReferenceTrajectory, TrackingError, WheelTorques

ARM_DISCOVERY_GRACE_S = 2.0  # wait this long for an arm-state publisher before /odom

HORIZON_TOLERANCE_S = 1e-6  # stamps in ns against a horizon of (n - 1) sample periods

DOCS = {
    "command_key_file": "file holding the run's command key (0600, 64 hex digits): every "
                        "/wheel_torques is numbered and tagged with it; empty: not signed "
                        "(docs/security.md); read-only",
    "controller": f"tracking law, one of {CONTROLLER_NAMES}",
    "feedback_topic": "nav_msgs/Odometry the law runs on: /odom (truth or wheel odometry) or "
                      "/localizer/odom (the duct localizer); read-only",
    "arm_state_topic": "ductbot_msgs/BrushState with the measured arm angle, rate and normal "
                       "force (the arm-state feed-forward's input; other fields unused); "
                       "read-only",
    "arm_state_wait_s": "longest wait of an odometry sample for the arm sample of its stamp "
                        "while an arm-state publisher is matched [s] (then answered without "
                        "the feed-forward)",
    "icr_x_mode": "fixed (icr_x_m) or estimated online from odometry (Eq. 8)",
    "icr_x_m": "ICR_x of the nominal model in fixed mode",
    "frame_ids.feedback": "frame id the feedback odometry must carry (odom; /localizer/odom: "
                          "map), else rejected_frame, not answered; read-only",
    "frame_ids.feedback_child": "child frame id the feedback odometry must carry; read-only",
    "frame_ids.arm_state": "frame id the arm state must carry, else rejected_frame; read-only",
    "control_rate_hz": "expected odometry rate (dt of the first sample)",
    "odom_timeout_s": "no accepted odometry for this long -> zero torque and ERROR status; "
                      "also the largest stamp step accepted (a larger one: rejected_future)",
    "required_subscribers.torques": "subscribe /odom only once /wheel_torques has this many "
                                    "matched subscribers (the plant, a recorder)",
    "required_subscribers.errors": "... and /controller/tracking_error this many",
    "gains.backstepping.k1": "e_x -> v_c gain, Eq. (16) [1/s]",
    "gains.backstepping.k2": "e_y -> omega_c gain (times v_r), Eq. (16) [1/m^2]",
    "gains.backstepping.k3": "sin(e_yaw) -> omega_c gain (times v_r), Eq. (16) [1/m]",
    "gains.backstepping.k4": "velocity-loop gain K4 = k4 I, Eq. (17) [1/s]",
    "gains.pd_backstepping.kp": "P gains on [e_x, e_y, sin e_yaw], Eq. (18) [1/s, 1/m^2, 1/m]",
    "gains.pd_backstepping.kd": "D gains on the low-passed error rates, Eq. (18) [-, s/m^2, s/m]",
    "gains.pd_backstepping.k4": "velocity-loop gain K4 = k4 I, Eq. (17) [1/s]",
    "gains.pd_backstepping.derivative_cutoff_hz": "cut-off of the derivative low-pass [Hz]",
    "gains.arm_feedforward.mode": "arm-state feed-forward: none, loads (brush loads into "
                                  "Eq. 7) or sliding (stick-slip aware); docs/control.md",
    "gains.icr_estimator.omega_threshold_radps": "ICR_x updates only above this abs(omega)",
    "gains.icr_estimator.time_constant_s": "low-pass time constant of the ICR_x estimate",
    **dataclass_docs("platform", PlatformParams),
}


@dataclasses.dataclass(frozen=True)
class ControlConfig:
    name: str
    platform: PlatformParams
    gains: dict[str, Any]
    icr_x_mode: str
    icr_x_m: float
    first_dt_s: float
    odom_timeout_s: float
    required_torque_subscribers: int
    required_error_subscribers: int
    feedback_topic: str
    arm_state_topic: str
    arm_state_wait_s: float
    command_key: CommandKey | None  # from command_key_file; its repr hides the bytes
    feedback_frames: tuple[str, str]  # (header, child) of the feedback odometry
    arm_frame: str

    def law_key(self) -> tuple[object, ...]:
        """What the control law is built from: a change of anything else keeps the law."""
        return (self.name, self.platform, repr(self.gains), self.icr_x_mode, self.icr_x_m)


def build_config(c: dict[str, Any]) -> ControlConfig:
    platform = build_section("platform", PlatformParams, c["platform"])
    if not (c["control_rate_hz"] > 0.0 and c["odom_timeout_s"] > 0.0
            and c["arm_state_wait_s"] > 0.0):
        raise ValueError("control_rate_hz, odom_timeout_s and arm_state_wait_s must be > 0")
    f = c["frame_ids"]
    cfg = ControlConfig(c["controller"], platform, c["gains"], c["icr_x_mode"],
                        float(c["icr_x_m"]), 1.0 / float(c["control_rate_hz"]),
                        float(c["odom_timeout_s"]), int(c["required_subscribers"]["torques"]),
                        int(c["required_subscribers"]["errors"]), str(c["feedback_topic"]),
                        str(c["arm_state_topic"]), float(c["arm_state_wait_s"]),
                        read_key(c["command_key_file"]) if c["command_key_file"] else None,
                        (checked_frame("frame_ids.feedback", f["feedback"]),
                         checked_frame("frame_ids.feedback_child", f["feedback_child"])),
                        checked_frame("frame_ids.arm_state", f["arm_state"]))
    make_controller(cfg.name, platform, cfg.gains, cfg.icr_x_mode, cfg.icr_x_m)  # validates
    return cfg


def default_parameters() -> dict[str, Any]:
    defaults = node_defaults("ductbot_control", "tracking_controller.yaml", "tracking_controller")
    defaults.update(flatten({"platform": dataclasses.asdict(load_platform_params()),
                             "gains": load_controller_config()}))
    return defaults


class TrackingControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("tracking_controller")
        self.params = DeclaredParameters(self, default_parameters(), DOCS, build_config,
                                         on_change=self._on_params,
                                         read_only=("feedback_topic", "command_key_file",
                                                    "arm_state_topic", "frame_ids.feedback",
                                                    "frame_ids.feedback_child",
                                                    "frame_ids.arm_state"))
        self.cfg: ControlConfig = self.params.built
        self.law: TrackingController = self._make_law(None)
        self.reference: Reference | None = None
        self.reference_start_ns = 0  # plant-clock time of the reference's t = 0
        self.unanchored_spec: dict[str, Any] | None = None  # start: at_robot, not yet placed
        self.horizon_s: float | None = None  # reference time of the trajectory's last sample
        self.beyond_horizon = 0
        self.rejected_trajectories = 0
        self.trajectory_gaps = SequenceGaps()  # trajectories overwritten before they were taken
        self.frames = FrameCheck()  # odometry and arm samples in another frame
        self.gate = OdometryGate(self.cfg.first_dt_s, self.cfg.odom_timeout_s,
                                 self.cfg.odom_timeout_s)
        self.saturated = 0
        self.undecodable = 0  # odometry or arm samples whose bytes are not of the topic's type
        self.link = OdometryLink(1.0 / self.cfg.first_dt_s)
        self.signer = (CommandSigner(self.cfg.command_key)
                       if self.cfg.command_key is not None else None)
        # the per-step messages, serialised from templates; signed and counted by self.signer
        self.out = cm.StepMessages(self.signer)
        self.torque_pub = self.create_publisher(
            WheelTorques, topics.WHEEL_TORQUES.name, qos_for(topics.WHEEL_TORQUES))
        self.error_pub = self.create_publisher(
            TrackingError, topics.TRACKING_ERROR.name, qos_for(topics.TRACKING_ERROR))
        self.diag_pub = self.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS.name, qos_for(topics.DIAGNOSTICS))
        self.anchor_pub = self.create_publisher(
            PoseStamped, topics.REFERENCE_ANCHOR.name, qos_for(topics.REFERENCE_ANCHOR))
        # Taken with their DDS info (sequence numbers: a newer one replaces an unread one in
        # the depth-1 queue) by the watchdog timer, from a node no executor spins: the
        # EventsExecutor cannot hand a callback the info (ros/hot_input.py).
        self.trajectory_node = rclpy.create_node("tracking_controller_reference",
                                                 context=self.context)
        self.trajectory_sub = self.trajectory_node.create_subscription(
            ReferenceTrajectory, topics.REFERENCE_TRAJECTORY.name, lambda _: None,
            qos_for(topics.REFERENCE_TRAJECTORY), event_callbacks=NO_SUBSCRIPTION_EVENTS)
        self.odom_sub: Any = None
        self.arm = ArmStateLink(self.cfg.arm_state_wait_s, self.cfg.odom_timeout_s)
        # subscribed at once: discovered long before /odom is subscribed (a lockstep plant's
        # first arm sample must not go into the void)
        self.arm_sub = self.create_subscription(BrushState, self.cfg.arm_state_topic,
                                                self._on_arm, qos_for(topics.BRUSH_STATE),
                                                raw=True)
        self.outputs_ready_since: float | None = None
        # Wall-clock (steady) timers: under use_sim_time a stopped /clock must not stop them.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._on_watchdog, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)

    def _make_law(self, previous: TrackingController | None) -> TrackingController:
        c = self.cfg
        return make_controller(c.name, c.platform, c.gains, c.icr_x_mode, c.icr_x_m, previous)

    def _on_params(self, old: ControlConfig, cfg: ControlConfig) -> None:
        """Post-set: rebuild the law only when what it is built from changed."""
        self.cfg = cfg
        self.gate.first_dt_s = cfg.first_dt_s
        self.link.control_rate_hz = 1.0 / cfg.first_dt_s
        self.gate.timeout_s = self.gate.future_tolerance_s = cfg.odom_timeout_s
        self.arm.wait_s, self.arm.future_tolerance_s = cfg.arm_state_wait_s, cfg.odom_timeout_s
        if cfg.law_key() != old.law_key():
            self.law = self._make_law(self.law)
        if cfg.name != old.name:
            self.get_logger().info(f"switched to {cfg.name}")

    def destroy_node(self) -> None:
        self.trajectory_node.destroy_node()
        super().destroy_node()

    def _take_trajectories(self) -> None:
        """Handles the waiting trajectory (depth 1: at most one), counting the ones a newer
        one replaced unread from the publication sequence numbers."""
        taken = take(self.trajectory_sub)
        if taken is not None:
            self.trajectory_gaps.seen(taken[1].get("publication_sequence_number"),
                                      self.trajectory_sub.get_publisher_count())
            self._on_trajectory(taken[0])

    def _on_trajectory(self, msg: ReferenceTrajectory) -> None:
        try:
            spec = yaml.safe_load(msg.spec_yaml)
            if not isinstance(spec, dict):
                raise ValueError("spec_yaml is not a mapping")
            reference = make_reference(spec)
            horizon = (len(msg.samples) - 1) * float(msg.sample_period_s)
            if not (math.isfinite(horizon) and horizon > 0.0) \
                    or cm.stamp_ns(msg.header.stamp) < 0:
                raise ValueError("no samples, a period that is not finite and > 0, or a "
                                 "negative stamp")
        except (ValueError, TypeError, AttributeError, yaml.YAMLError) as exc:
            self.rejected_trajectories += 1
            self.get_logger().error(f"unusable reference trajectory: {exc}")
            return
        if self.unanchored_spec is None and self.gate.last_stamp_ns is not None \
                and spec.get("start") == "at_robot":
            return  # anchored already; the publisher's re-publication is on its way
        self.reference, self.reference_start_ns = reference, cm.stamp_ns(msg.header.stamp)
        self.horizon_s = horizon
        self.unanchored_spec = spec if spec.get("start") == "at_robot" else None
        self.get_logger().info(f"reference {msg.kind!r} received")

    def _anchor(self, t_ns: int, state: ControllerInput) -> None:
        """``start: at_robot``: t = 0 and the reference's pose at this odometry sample."""
        assert self.unanchored_spec is not None
        anchor = cm.anchor_pose(t_ns, state.x_m, state.y_m, state.yaw_rad)
        stamp_ns, x_m, y_m, yaw_rad = cm.anchor_of(anchor) or (t_ns, 0.0, 0.0, 0.0)
        self.reference = make_reference(anchor_spec(self.unanchored_spec, x_m, y_m, yaw_rad))
        self.reference_start_ns, self.unanchored_spec = stamp_ns, None
        self.anchor_pub.publish(anchor)
        self.get_logger().info(f"reference anchored at the robot: x {x_m:.3f} m, y {y_m:.3f} "
                               f"m, yaw {yaw_rad:.3f} rad, t = 0 at stamp {stamp_ns} ns")

    def _on_watchdog(self) -> None:
        self._take_trajectories()
        outputs_ready = (
            matched(self, self.torque_pub, self.cfg.required_torque_subscribers)
            and matched(self, self.error_pub, self.cfg.required_error_subscribers))
        if self.odom_sub is None and self.reference is not None and outputs_ready \
                and self._arm_ready():
            self._warm_up(self.reference)
            # Subscribing only now makes "/odom has a subscriber" mean "controller ready".
            self.odom_sub = self.create_subscription(Odometry, self.cfg.feedback_topic,
                                                     self._on_odom, qos_for(topics.ODOM),
                                                     raw=True)
        if self.arm.waiting is not None:  # arm samples already in the queue count first
            self._drain_arm()
            overdue = self.arm.overdue(time.monotonic())
            if overdue is not None:
                self._answer_waiting(overdue)
        if self.gate.poll(time.monotonic()):
            self.get_logger().error("odometry stale: commanding zero torque")
            # Just after the last odometry stamp: never equal to an answered one.
            self.torque_pub.publish(self.out.wheel_torques(self._time_ns() + 1, None))
            self._publish_diagnostics()

    def _warm_up(self, reference: Reference) -> None:
        """One computation on a throwaway law: the compiled kernels load (or compile) now,
        not on the first odometry, whose answer a lockstep plant waits for with a timeout."""
        c = self.cfg
        law = make_controller(c.name, c.platform, c.gains, c.icr_x_mode, c.icr_x_m)
        law.compute(ControllerInput(x_m=0.0, y_m=0.0, yaw_rad=0.0, v_x_mps=0.0, v_y_mps=0.0,
                                    omega_radps=0.0), reference.sample(0.0), c.first_dt_s)

    def _time_ns(self) -> int:
        """The controller's time: the stamp of the latest odometry it answered (the plant's
        clock, sim or wall), so the node needs no /clock subscription: under use_sim_time that
        subscription would wake it once more at every lockstep step, on the critical path."""
        return self.gate.last_stamp_ns or 0

    def _on_odom(self, data: bytes) -> None:
        odom = cdr_read.odometry(data)
        if odom is None:
            self.undecodable += 1
            return
        if not self.frames.admit((odom.frame_id, odom.child_frame_id),
                                 self.cfg.feedback_frames):
            return
        t_ns = odom.stamp_ns
        self.link.odometry(time.monotonic(), t_ns * 1e-9, time.time())
        state = cm.controller_input(odom)
        plausible = state is None or in_range(state.v_x_mps, state.v_y_mps, state.omega_radps)
        verdict, dt_s = self.gate.offer(t_ns, state is not None, self.reference is not None,
                                        time.monotonic(), plausible)
        if verdict in ANSWERED_WITH_ZERO:
            self.torque_pub.publish(self.out.wheel_torques(t_ns, None))
        if verdict != ANSWER or state is None or self.reference is None:
            return
        if self.law.arm_ff.mode == "none":
            self._answer(t_ns, state, dt_s, None)
        elif self.arm.has(t_ns) or self.arm_sub.get_publisher_count() == 0:
            self._answer(t_ns, state, dt_s, self.arm.take(t_ns))
        else:  # its arm sample follows (the simulator publishes it after /odom)
            earlier = self.arm.wait(t_ns, (state, dt_s), time.monotonic())
            if earlier is not None:
                self._answer_waiting(earlier)

    def _arm_ready(self) -> bool:
        """The arm-state publishers in the graph are matched (or the feed-forward is off, or
        none appeared within ARM_DISCOVERY_GRACE_S of the rest being ready: a robot without
        one runs without the feed-forward)."""
        now = time.monotonic()
        if self.outputs_ready_since is None:
            self.outputs_ready_since = now
        in_graph = self.count_publishers(self.cfg.arm_state_topic)
        if self.law.arm_ff.mode == "none" or (in_graph == 0 and now - self.outputs_ready_since
                                               >= ARM_DISCOVERY_GRACE_S):
            return True
        return in_graph >= 1 and self.arm_sub.get_publisher_count() >= in_graph

    def _on_arm(self, data: bytes) -> None:
        arm = cdr_read.arm_state(data)
        if arm is None:
            self.undecodable += 1
            return
        if not self.frames.admit((arm.frame_id,), (self.cfg.arm_frame,)):
            return
        resolved = self.arm.offer(arm.stamp_ns, arm.arm_angle_rad, arm.arm_rate_radps,
                                  arm.normal_force_n, self.gate.last_stamp_ns)
        if resolved is not None:
            self._answer_waiting(resolved)

    def _drain_arm(self) -> None:
        """Take the arm samples already received (before a timeout decides without them)."""
        while self.arm.waiting is not None:
            taken = take(self.arm_sub)
            if taken is None:
                return
            self._on_arm(taken[0])

    def _answer_waiting(self, waiting: Waiting) -> None:
        state, dt_s = waiting.payload
        self._answer(waiting.stamp_ns, state, dt_s, self.arm.take(waiting.stamp_ns))

    def _answer(self, t_ns: int, state: ControllerInput, dt_s: float,
                arm: ArmMeasurement | None) -> None:
        """Compute and publish the torque answering the odometry stamped ``t_ns``."""
        if self.reference is None:
            return
        if self.unanchored_spec is not None:
            self._anchor(t_ns, state)
        t_s = cm.reference_time_s(t_ns, self.reference_start_ns)
        if self.horizon_s is not None and t_s > self.horizon_s + HORIZON_TOLERANCE_S:
            self.beyond_horizon += 1  # the path has ended: hold zero torque
            self.torque_pub.publish(self.out.wheel_torques(t_ns, None))
            return
        _, diag = self.law.compute(state, self.reference.sample(t_s), dt_s, arm)
        self.torque_pub.publish(self.out.wheel_torques(t_ns, diag))
        self.link.command(t_ns * 1e-9, time.time())
        self.error_pub.publish(self.out.tracking_error(t_ns, diag))
        self.saturated += bool(diag.saturated.any())

    def publish_final_status(self) -> None:
        """The last /diagnostics status, after the spin loop stopped (ros/lifecycle.py)."""
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        link_values, link_warning = self.link.report(time.monotonic())
        if self.gate.stale:
            level, message = ERROR, "odometry stale: zero torque"
        elif self.odom_sub is None:
            level, message = WARN, "waiting for the reference trajectory and subscribers"
        elif self.gate.rejected or self.frames.rejected:
            level, message = WARN, "odometry samples were rejected (see values)"
        elif link_warning is not None:
            level, message = WARN, link_warning
        else:
            level, message = OK, "tracking"
        gaps = self.trajectory_gaps
        values = {"controller": self.cfg.name, "icr_x_mode": self.cfg.icr_x_mode,
                  **self.gate.counts, "rejected_frame": self.frames.rejected,
                  "rejected_undecodable": self.undecodable,
                  "saturated": self.saturated,
                  "beyond_horizon": self.beyond_horizon,
                  "rejected_trajectories": self.rejected_trajectories,
                  "trajectories_lost": gaps.lost if gaps.measured else "unmeasured",
                  "trajectories_before_first": (gaps.before_first or 0) if gaps.measured
                  else "unmeasured",
                  "anchored": self.unanchored_spec is None, **link_values,
                  "arm_feedforward": self.law.arm_ff.mode, **self.arm.counts}
        self.diag_pub.publish(diagnostic_array(cm.time_msg(self._time_ns()),
                                               "tracking_controller", "ductbot_control", level,
                                               message, values))


def main(args: list[str] | None = None) -> None:
    run_node(TrackingControllerNode, "tracking_controller", args)


if __name__ == "__main__":
    main()
