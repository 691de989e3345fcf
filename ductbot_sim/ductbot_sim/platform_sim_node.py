"""platform_sim: the ductbot plant (ductbot_sim.core.plant) as a ROS 2 node.

Subscribes /wheel_torques; publishes /clock, /odom, /joint_states, /ultrasonic/{left,right},
/brush/state, /sim/truth, /diagnostics and /duct/markers (docs/interfaces.md); with
``outputs: driver`` /odom is the wheel odometry, plus /imu, /ultrasonic/<name> per ranger and
/sim/truth/odom (ductbot_sim.driver_outputs, docs/sensing.md).

time_mode ``lockstep``: the node owns /clock and advances one control period only when the
torque command answering its latest odometry (same stamp) has arrived, or after
``lockstep_timeout_s`` of wall time (then zero torque, counted as a miss).
time_mode ``realtime``: a wall-clock timer steps at the control rate with the newest valid
command; none for ``command_timeout_s`` -> zero torque (watchdog).
Every command is checked (ductbot_sim.core.command_gate, where the state machines live):
non-finite, beyond the torque limit, stale or from the future (against the node's own clock,
tolerance ``command_future_tolerance_s``) -> rejected, counted, never applied. This module
only converts messages and wires them to those classes.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
import rclpy
from rclpy.node import Node

from ductbot_control.core.sequence_gaps import SequenceGaps
from ductbot_control.ros import topics
from ductbot_control.ros.diagnostics import ERROR, OK, WARN, diagnostic_array
from ductbot_control.ros.hot_input import HotInput, take_waiting
from ductbot_control.ros.lifecycle import run_node, wait_for_acks
from ductbot_control.ros.parameters import (
    DeclaredParameters,
)
from ductbot_control.ros.qos import (
    NO_PUBLISHER_EVENTS,
    NO_SUBSCRIPTION_EVENTS,
    message_class,
    qos_for,
)
from ductbot_control.ros.readiness import matched
from ductbot_msgs.msg import WheelTorques
from ductbot_sim import driver_outputs as drv
from ductbot_sim import sim_messages as sm
from ductbot_sim.commander_watch import CommanderWatch
from ductbot_sim.core.command_gate import (
    ACCEPTED,
    ADVANCE,
    FINAL_ANSWER,
    CommandChecker,
    DeadlineCounter,
    LockstepGate,
    Watchdog,
)
from ductbot_sim.core.duct import default_sensors, footprint_contact, ranges
from ductbot_sim.core.plant import (
    PlantInputs,
    PlantOutputs,
    PlantState,
    initial_state,
    observe,
    step,
)
from ductbot_sim.latency_window import LatencyWindow
from ductbot_sim.sim_config import DOCS, READ_ONLY, SimConfig, build_config, default_parameters

MAX_COMMANDS_PER_STEP = 100  # realtime: commands handled per step at most (bounded work)
LATENCY_WINDOW_SAMPLES = 100_000  # the latency percentiles are over the last this many


class PlatformSim(Node):
    def __init__(self) -> None:
        super().__init__("platform_sim")
        self.params = DeclaredParameters(self, default_parameters(), DOCS, build_config,
                                         on_change=self._on_params, read_only=READ_ONLY)
        cfg: SimConfig = self.params.built
        self.cfg = cfg
        brush_seq, sensor_seq = np.random.SeedSequence(cfg.seed).spawn(2)
        self.brush_rng = np.random.default_rng(brush_seq)
        self.sensor_rng = np.random.default_rng(sensor_seq)
        self.sensors = self._sensors(cfg)
        self.state: PlantState = initial_state(*cfg.initial_pose, params=cfg.plant)
        # Warm-up on a throwaway result (given r_n: the seeded generators are untouched): the
        # compiled kernels load now, not during the first step a controller times.
        observe(step(self.state, PlantInputs(tau_cmd_nm=np.zeros(2), r_n=0.5), cfg.dt_s,
                     cfg.plant, np.random.default_rng(0)), PlantInputs(np.zeros(2)), cfg.plant)
        self.k = 0
        self.applied_nm = (0.0, 0.0)
        self.checker = CommandChecker(cfg.plant.platform.tau_max_nm,
                                      round(cfg.command_timeout_s * 1e9),
                                      round(cfg.future_tolerance_s * 1e9),
                                      cfg.command_frame_id)
        self.gate = LockstepGate(cfg.lockstep_timeout_s)
        self.watchdog = Watchdog(cfg.command_timeout_s)
        self.deadlines = DeadlineCounter(cfg.dt_s)
        self.last_tau: tuple[float, float] | None = None  # newest valid command (realtime)
        self.started = self.finished = False
        # odometry stamp -> system time it was published [ns]; odom-to-command latencies [s]
        self.odom_published_ns: dict[int, int] = {}
        self.latencies_s = LatencyWindow(LATENCY_WINDOW_SAMPLES)
        # No QoS event handlers on these hot entities: each one is re-added to the executor's
        # wait set on every wake-up (incompatible QoS still shows in the peers' logs).
        self.pubs = {t.name: self.create_publisher(message_class(t.type_name), t.name, qos_for(t),
                                                   event_callbacks=NO_PUBLISHER_EVENTS)
                     for t in (topics.CLOCK, topics.ODOM, topics.JOINT_STATES,
                               topics.ULTRASONIC_LEFT, topics.ULTRASONIC_RIGHT,
                               topics.BRUSH_STATE, topics.SIM_TRUTH, topics.DIAGNOSTICS,
                               topics.DUCT_MARKERS)}
        self.gaps = SequenceGaps()
        self.command_publishers = 0  # matched /wheel_torques publishers, updated by the timer
        # The commands come from a subscription on a node the executor never wakes for, taken
        # with their DDS info (sequence gaps, reception time). Lockstep: the spin loop waits on
        # it (hot_input) and each command steps the plant at once. Realtime: the step timer
        # takes the waiting ones, at most MAX_COMMANDS_PER_STEP per step, so a burst costs
        # bounded work per step instead of one wake-up per message (the plant keeps up).
        self.cmd_node = rclpy.create_node("platform_sim_commands", context=self.context)
        self.cmd_sub = self.cmd_node.create_subscription(
            WheelTorques, topics.WHEEL_TORQUES.name, lambda _: None,
            qos_for(topics.WHEEL_TORQUES), event_callbacks=NO_SUBSCRIPTION_EVENTS)
        self.hot_input = (HotInput(self.cmd_sub, self._on_command_info, self.context,
                                   MAX_COMMANDS_PER_STEP)
                          if cfg.time_mode == "lockstep" else None)
        self.commander = CommanderWatch(self, self.cmd_sub, cfg.commander_node,
                                        cfg.command_key, self._publish_diagnostics)
        self.driver: drv.DriverOutputs | None = None
        if cfg.driver is not None:  # the rangers of the layout replace the left/right pair
            for legacy in (topics.ULTRASONIC_LEFT, topics.ULTRASONIC_RIGHT):
                self.destroy_publisher(self.pubs.pop(legacy.name))
            self.driver = drv.DriverOutputs(self, cfg.driver, cfg.plant.platform, cfg.duct,
                                            cfg.dt_s, cfg.initial_pose, cfg.seed, self.pubs)
        self.out = self._step_messages(cfg)
        if cfg.duct is not None:
            self.pubs[topics.DUCT_MARKERS.name].publish(sm.duct_markers(cfg.duct, 0))
        # lockstep: a slow tick only for readiness and the command timeout (each executor wake-up
        # costs ~0.5 ms of wait-set rebuilding, so it must not run at kHz)
        period = cfg.dt_s if cfg.time_mode == "realtime" else 0.02
        self.timer = self.create_timer(period, self._on_timer)

    @staticmethod
    def _sensors(cfg: SimConfig) -> tuple[Any, ...]:
        noise, dropout, max_range = cfg.sensor_noise
        return tuple(dataclasses.replace(s, noise_std_m=noise, dropout_prob=dropout,
                                         max_range_m=max_range)
                     for s in default_sensors(cfg.plant.platform))

    def _step_messages(self, cfg: SimConfig) -> sm.StepMessages:
        """The per-step message templates (rebuilt when a parameter changes a constant)."""
        if self.driver is None:
            return sm.StepMessages(cfg.plant.brush, cfg.plant.platform.static_wheel_loads_n,
                                   self.sensors, None)
        return sm.StepMessages(cfg.plant.brush, cfg.plant.platform.static_wheel_loads_n,
                               self.driver.suite.sensors, self.driver.cfg.gyro)

    def _on_params(self, old: SimConfig, cfg: SimConfig) -> None:
        """Post-set: rebuild only what the change touches (the plant state is kept)."""
        self.cfg = cfg
        if cfg.sensor_noise != old.sensor_noise or cfg.plant.platform != old.plant.platform:
            self.sensors = self._sensors(cfg)
        self.checker.tau_max_nm = cfg.plant.platform.tau_max_nm
        self.checker.stale_after_ns = round(cfg.command_timeout_s * 1e9)
        self.checker.future_tolerance_ns = round(cfg.future_tolerance_s * 1e9)
        self.gate.timeout_s = cfg.lockstep_timeout_s
        self.watchdog.timeout_s = cfg.command_timeout_s
        if cfg.commander_node != old.commander_node:
            self.commander.set_commander(cfg.commander_node)
        self.out = self._step_messages(cfg)

    # --- readiness and stepping ---------------------------------------------------------------
    def _matched(self, name: str, required: int) -> bool:
        return matched(self, self.pubs[name], required)

    def _ready(self) -> bool:
        """Stepping starts once the required subscribers are matched (both modes: nothing is
        published into the void); lockstep also needs a /wheel_torques publisher to wait for.
        """
        if self.cfg.time_mode == "lockstep" and self.cmd_sub.get_publisher_count() < 1:
            return False
        return (self._matched(topics.ODOM.name, self.cfg.required_odom)
                and self._matched(topics.CLOCK.name, self.cfg.required_clock)
                and self._matched(topics.DIAGNOSTICS.name, self.cfg.required_diagnostics)
                and all(self._matched(name, self.cfg.required_outputs) for name in self.pubs
                        if name not in (topics.ODOM.name, topics.CLOCK.name,
                                        topics.DIAGNOSTICS.name)))

    def destroy_node(self) -> None:
        self.cmd_node.destroy_node()
        super().destroy_node()

    def _take_commands(self) -> None:
        """Realtime: handles up to MAX_COMMANDS_PER_STEP waiting commands, oldest first (the
        rest wait for the next step; an overflowing queue shows as ``commands_lost``)."""
        take_waiting(self.cmd_sub, self._on_command_info, MAX_COMMANDS_PER_STEP)

    def _on_timer(self) -> None:
        self.command_publishers = self.cmd_sub.get_publisher_count()
        self.commander.refresh()
        if self.finished:
            return
        now = time.monotonic()
        if not self.started:
            if self._ready():
                self.started = True
                self.watchdog.start(now)
                self.get_logger().info(f"starting ({self.cfg.time_mode})")
                self._publish_outputs()
            return
        if self.cfg.time_mode == "realtime":
            self.deadlines.step(self.k, now)
            self._take_commands()
            self._advance(self._realtime_command(time.monotonic()))
        elif self.gate.timed_out(now):
            self._watchdog_changed(self.watchdog.trip(now))
            self._advance((0.0, 0.0))

    def _realtime_command(self, now: float) -> tuple[float, float]:
        """The newest valid command; zero torque before the first one, and zero with the
        watchdog active once none came for ``command_timeout_s`` (counted from the start
        until the first command arrives)."""
        self._watchdog_changed(self.watchdog.poll(now))
        if self.last_tau is None or self.watchdog.active or self.commander.blocked:
            return (0.0, 0.0)
        return self.last_tau

    def _watchdog_changed(self, changed: bool) -> None:
        if not changed:
            return
        if self.watchdog.active:
            self.get_logger().warn("no valid command: applying zero torque")
        else:
            self.get_logger().info("commands resumed")
        self._publish_diagnostics()

    def _stamp_ns(self) -> int:
        return self.k * self.cfg.period_ns

    def _on_command_info(self, msg: WheelTorques, info: dict[str, Any]) -> None:
        self.gaps.seen(info.get("publication_sequence_number"), self.command_publishers)
        self._on_command(msg, info.get("received_timestamp") or time.time_ns())

    def _on_command(self, msg: WheelTorques, received_ns: int) -> None:
        """A command that reached this process at system time ``received_ns`` (its DDS
        reception: in realtime the step timer takes it up to a period later)."""
        tau = (float(msg.left_nm), float(msg.right_nm))
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if not self.commander.admit(msg) or self.checker.check(
                tau, stamp_ns, self._stamp_ns(), msg.header.frame_id) != ACCEPTED:
            return
        now = time.monotonic()
        published_ns = self.odom_published_ns.pop(stamp_ns, None)
        if published_ns is not None:
            self.latencies_s.append((received_ns - published_ns) * 1e-9)
        if self.cfg.time_mode == "realtime":
            self.last_tau = tau
            self._watchdog_changed(self.watchdog.feed(now))
            return
        verdict = self.gate.offer(stamp_ns)
        if verdict == ADVANCE:
            self._watchdog_changed(self.watchdog.feed(now))
            self._advance(tau)
        elif verdict != FINAL_ANSWER:
            self.checker.reject(verdict)

    def _advance(self, tau: tuple[float, float]) -> None:
        """Hold ``tau`` over one control period, then publish the new state."""
        r_n = self.brush_rng.uniform()
        inputs = PlantInputs(tau_cmd_nm=np.asarray(tau, float), r_n=r_n)
        self.state = step(self.state, inputs, self.cfg.dt_s, self.cfg.plant, self.brush_rng)
        self.applied_nm = tau
        self.k += 1
        if self.cfg.duration_s > 0.0 and self._stamp_ns() >= round(self.cfg.duration_s * 1e9):
            self.finished = True
            self._publish_outputs()
            # Everything delivered first; then the final status says so (bringup waits for it).
            wait_for_acks(self.pubs.values(), timeout_s=5.0)
            self.get_logger().info(f"duration reached after {self.k} steps: {self._counts()}")
            self._publish_diagnostics()
            return
        self._publish_outputs()

    # --- outputs ------------------------------------------------------------------------------
    def _publish_outputs(self) -> None:
        """Publishes step k. Lockstep: what the answer to it waits for first (the gyro and
        /odom for the localizer or controller, the arm state for the controller's feed-forward),
        then /clock and the rest while the answer is computed (throughput). Realtime: /odom
        last, so this node is idle when the answer arrives (latency)."""
        stamp_ns = self._stamp_ns()
        if self.driver is not None:
            self.driver.sample(self.state)
        if self.cfg.time_mode == "lockstep":
            if self.driver is not None:
                self.driver.publish_gyro(self.out, stamp_ns)
            self._publish_odometry(stamp_ns)
            truth = self._publish_brush_state(stamp_ns)
            self._publish_clock(stamp_ns)
            if self.driver is not None:
                self.driver.publish_rangers_and_truth(self.out, self.state, stamp_ns)
            self._publish_other_outputs(truth, stamp_ns)
        else:
            self._publish_clock(stamp_ns)
            if self.driver is not None:  # the step's gyro and rangers before its /odom
                self.driver.publish_gyro(self.out, stamp_ns)
                self.driver.publish_rangers_and_truth(self.out, self.state, stamp_ns)
            self._publish_other_outputs(self._publish_brush_state(stamp_ns), stamp_ns)
            self._publish_odometry(stamp_ns)

    def _publish_clock(self, stamp_ns: int) -> None:
        self.pubs[topics.CLOCK.name].publish(self.out.clock(stamp_ns))

    def _publish_brush_state(self, stamp_ns: int) -> PlantOutputs:
        """The arm state of step k; returns the step's truth (the other outputs use it)."""
        cfg = self.cfg
        truth = observe(self.state, PlantInputs(tau_cmd_nm=np.asarray(self.applied_nm)),
                        cfg.plant)
        self.pubs[topics.BRUSH_STATE.name].publish(self.out.brush_state(truth, stamp_ns))
        return truth

    def _publish_odometry(self, stamp_ns: int) -> None:
        self.pubs[topics.ODOM.name].publish(self.out.odometry(self.state, stamp_ns)
                                            if self.driver is None
                                            else self.driver.odometry(self.out, stamp_ns))
        now = time.monotonic()
        if len(self.odom_published_ns) > 1000:  # unanswered stamps: forget the oldest
            self.odom_published_ns.pop(next(iter(self.odom_published_ns)))
        self.odom_published_ns[stamp_ns] = time.time_ns()
        if self.cfg.time_mode == "lockstep":
            if self.finished:
                self.gate.finished(stamp_ns)
            else:
                self.gate.published(stamp_ns, now)

    def _publish_other_outputs(self, truth: PlantOutputs, stamp_ns: int) -> None:
        cfg, state = self.cfg, self.state
        contact = False
        if cfg.duct is not None:
            pose = state.pose
            contact = bool(footprint_contact(cfg.duct, pose, cfg.plant.platform))
            if self.driver is None:  # outputs: driver publishes its own rangers
                readings = ranges(cfg.duct, pose, self.sensors, self.sensor_rng)
                for i, (topic, reading) in enumerate(zip((
                        topics.ULTRASONIC_LEFT, topics.ULTRASONIC_RIGHT), readings, strict=True)):
                    self.pubs[topic.name].publish(self.out.range_message(i, reading, stamp_ns))
        self.pubs[topics.JOINT_STATES.name].publish(self.out.joint_states(state, stamp_ns))
        self.pubs[topics.SIM_TRUTH.name].publish(
            self.out.plant_truth(state, truth, self.applied_nm, contact, stamp_ns))
        steps_per_s = max(1, round(1e9 / cfg.period_ns))
        if self.k % steps_per_s == 0 and not self.finished:
            self._publish_diagnostics()

    def _latency_values(self) -> dict[str, str]:
        """Odometry-publish to command-arrival (DDS reception) latency over the run so far
        [ms], both on the system clock."""
        if not self.latencies_s:
            return {"latency_samples": "0"}
        p50, p99 = self.latencies_s.percentiles([50.0, 99.0]) * 1e3
        return {"latency_samples": str(len(self.latencies_s)), "latency_p50_ms": f"{p50:.3f}",
                "latency_p99_ms": f"{p99:.3f}"}

    def _counts(self) -> dict[str, object]:
        """The counters of /diagnostics (docs/interfaces.md lists each one)."""
        now = time.monotonic()
        return {"steps": self.k, "lockstep_misses": self.gate.misses, **self.checker.counts,
                **self.commander.counts(),
                "commands_lost": self.gaps.lost if self.gaps.measured else "unmeasured",
                "commands_before_first": (self.gaps.before_first or 0) if self.gaps.measured
                else "unmeasured",
                "watchdog_trips": self.watchdog.trips,
                "watchdog_time_s": f"{self.watchdog.active_time_s(now):.3f}",
                "deadline_misses": self.deadlines.misses,
                "worst_lateness_s": f"{self.deadlines.worst_lateness_s:.3f}"}

    def _publish_diagnostics(self) -> None:
        commander_level, commander_message = self.commander.guard.status()
        if commander_level != "OK":
            level, message = (ERROR if commander_level == "ERROR" else WARN), commander_message
        elif self.watchdog.active:
            level, message = ERROR, "no valid command: zero torque applied"
        elif self.checker.rejected or self.gate.misses or self.deadlines.misses:
            level, message = WARN, "commands were rejected or missed (see values)"
        else:
            level, message = OK, "finished" if self.finished else "running"
        values = {"sim_time_s": f"{self._stamp_ns() * 1e-9:.3f}", "time_mode": self.cfg.time_mode,
                  "watchdog_active": self.watchdog.active, "finished": self.finished,
                  **self._counts(), **self._latency_values()}
        self.pubs[topics.DIAGNOSTICS.name].publish(diagnostic_array(
            sm.stamp(self._stamp_ns()), "platform_sim: command", "ductbot_sim", level, message,
            values, key=self.cfg.command_key))  # tagged: only it can end a run (finished)


def main(args: list[str] | None = None) -> None:
    run_node(PlatformSim, "platform_sim", args)


if __name__ == "__main__":
    main()
