"""template_driver: a motor-driver node that meets the ductbot contract; copy it for your robot.

``ros2 run ductbot_sim template_driver [--ros-args -p tau_max_nm:=0.95 -p command_timeout_s:=0.2]``

It subscribes /wheel_torques and publishes /odom, /joint_states and /diagnostics
(docs/interfaces.md, "The motor-driver contract"), and passes ``ductbot check-driver``. Every
period (``rate_hz``, wall clock) it:

1. reads the wheels (:meth:`TemplateDriver.read_wheels`),
2. stamps the measurement with the current ROS time (the clock the reference runs on),
3. publishes /odom and /joint_states,
4. applies (:meth:`TemplateDriver.write_torques`) the newest valid command, zero before the
   first one and while the watchdog is active.

Commands come only from the commander (``commander_node``, default /tracking_controller) and,
with ``command_key_file``, only tagged with the run's key (the one-commander rule and the
authenticated commands of docs/security.md, through the simulator's own
:class:`~ductbot_sim.commander_watch.CommanderWatch`).

Port it: replace ``read_wheels`` and ``write_torques`` with your motor controller's API and the
odometry covariances with your encoders' (``odom_variance``); keep the command checks and the
watchdog (:class:`~ductbot_sim.core.command_gate.CommandChecker` and
:class:`~ductbot_sim.core.command_gate.Watchdog`, the simulator's own) as they are. Here a
:class:`~ductbot_sim.core.motor_driver.MotorModel` stands in for the motors.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ductbot_control.core.command_auth import CommandKey, read_key
from ductbot_control.core.frames import BASE_FRAME, checked_frame
from ductbot_control.ros import topics
from ductbot_control.ros.diagnostics import ERROR, OK, WARN, diagnostic_array
from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.parameters import DeclaredParameters, flatten
from ductbot_control.ros.qos import qos_for
from ductbot_msgs.msg import WheelTorques
from ductbot_sim.commander_watch import CommanderWatch
from ductbot_sim.core.command_gate import ACCEPTED, CommandChecker, Watchdog
from ductbot_sim.core.commander import CommanderGuard
from ductbot_sim.core.motor_driver import MotorModel, MotorParams
from ductbot_sim.sim_messages import WHEEL_JOINTS, header, yaw_quaternion

DOCS = {
    "tau_max_nm": "torque limit per side; commands beyond it are rejected [N*m]",
    "command_timeout_s": "watchdog: zero torque after no valid command for; a command "
                         "stamped longer ago than this is stale [s]",
    "command_future_tolerance_s": "a command stamped more than this after now is rejected [s]",
    "rate_hz": "odometry and control rate [Hz] (read-only)",
    "odom_variance": "variance declared on the diagonal of the /odom covariances "
                     "[m^2, rad^2, (m/s)^2, (rad/s)^2]",
    "commander_node": "the one node whose /wheel_torques are applied (fully qualified); "
                      "empty: any publisher (docs/security.md) (read-only)",
    "command_key_file": "file holding the command key (0600, 64 hex digits): only commands "
                        "tagged with it are applied; empty: no tags checked (read-only)",
    "command_frame_id": "frame id a /wheel_torques must carry, else rejected_frame "
                        "(read-only)",
}


@dataclasses.dataclass(frozen=True)
class DriverConfig:
    tau_max_nm: float
    command_timeout_s: float
    command_future_tolerance_s: float
    rate_hz: float
    odom_variance: float
    motor: MotorParams
    commander_node: str
    command_key: CommandKey | None  # from command_key_file; its repr hides the bytes
    command_frame_id: str


def build_config(c: dict[str, Any]) -> DriverConfig:
    for key in ("tau_max_nm", "command_timeout_s", "rate_hz", "odom_variance"):
        if not c[key] > 0.0:
            raise ValueError(f"{key} must be > 0, got {c[key]!r}")
    if not c["command_future_tolerance_s"] >= 0.0:
        raise ValueError(f"command_future_tolerance_s must be >= 0, "
                         f"got {c['command_future_tolerance_s']!r}")
    motor = MotorParams(**{k: float(v) for k, v in c["motor"].items()})
    CommanderGuard(str(c["commander_node"]))  # validates the name
    key = read_key(c["command_key_file"]) if c["command_key_file"] else None
    return DriverConfig(*(float(c[k]) for k in ("tau_max_nm", "command_timeout_s",
                                                "command_future_tolerance_s", "rate_hz",
                                                "odom_variance")), motor=motor,
                        commander_node=str(c["commander_node"]), command_key=key,
                        command_frame_id=checked_frame("command_frame_id",
                                                       c["command_frame_id"]))


def default_parameters() -> dict[str, Any]:
    return {"tau_max_nm": 0.95, "command_timeout_s": 0.2, "command_future_tolerance_s": 0.05,
            "rate_hz": 100.0, "odom_variance": 1e-4, "commander_node": "/tracking_controller",
            "command_key_file": "", "command_frame_id": BASE_FRAME,
            **flatten({"motor": dataclasses.asdict(MotorParams())})}


class TemplateDriver(Node):
    def __init__(self, name: str = "template_driver") -> None:
        super().__init__(name)
        self.params = DeclaredParameters(self, default_parameters(), DOCS, build_config,
                                         on_change=self._on_params,
                                         read_only=("rate_hz", "commander_node",
                                                    "command_key_file", "command_frame_id"))
        self.cfg: DriverConfig = self.params.built
        self.model = MotorModel(self.cfg.motor)
        self.checker = CommandChecker(0.0, 0, 0, self.cfg.command_frame_id)  # limits: below
        self.watchdog = Watchdog(self.cfg.command_timeout_s)
        self._configure(self.cfg)
        self.watchdog.start(self.now_s())
        self.last_tau: tuple[float, float] | None = None  # the newest valid command [N*m]
        self.accepted = 0
        self.odom_pub = self.create_publisher(Odometry, topics.ODOM.name, qos_for(topics.ODOM))
        self.joint_pub = self.create_publisher(JointState, topics.JOINT_STATES.name,
                                               qos_for(topics.JOINT_STATES))
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                              qos_for(topics.DIAGNOSTICS))
        sub = self.create_subscription(WheelTorques, topics.WHEEL_TORQUES.name,
                                       self._on_command, qos_for(topics.WHEEL_TORQUES))
        self.commander = CommanderWatch(self, sub, self.cfg.commander_node, self.cfg.command_key,
                                        lambda: self.publish_status(
                                            self.get_clock().now().nanoseconds))
        self.period_s = 1.0 / self.cfg.rate_hz
        self.ticks = 0
        self.create_timer(self.period_s, self._on_timer)

    def _on_params(self, old: DriverConfig, cfg: DriverConfig) -> None:
        self._configure(cfg)

    def _configure(self, cfg: DriverConfig) -> None:
        self.cfg = cfg
        self.checker.tau_max_nm = cfg.tau_max_nm
        self.checker.stale_after_ns = round(cfg.command_timeout_s * 1e9)
        self.checker.future_tolerance_ns = round(cfg.command_future_tolerance_s * 1e9)
        self.watchdog.timeout_s = cfg.command_timeout_s
        self.model.params = cfg.motor

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- the hardware: replace these two ------------------------------------------------------
    def read_wheels(self) -> tuple[list[float], list[float]]:
        """(angles [rad], speeds [rad/s]) of the left and right motors."""
        return list(self.model.theta_rad), list(self.model.omega_radps)

    def write_torques(self, torque_nm: tuple[float, float]) -> None:
        """Applies (left, right) [N*m] until the next period (here: steps the model)."""
        self.model.step(torque_nm, self.period_s)

    # --- the contract -------------------------------------------------------------------------
    def _on_command(self, msg: WheelTorques) -> None:
        tau = (float(msg.left_nm), float(msg.right_nm))
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        now_ns = self.get_clock().now().nanoseconds
        if not self.commander.admit(msg):
            self.get_logger().warn("command not from the commander: rejected",
                                   throttle_duration_sec=1.0)
            return
        verdict = self.checker.check(tau, stamp_ns, now_ns, msg.header.frame_id)
        if verdict != ACCEPTED:
            self.get_logger().warn(f"command {verdict}", throttle_duration_sec=1.0)
            return
        self.accepted += 1
        self.last_tau = tau
        if self.watchdog.feed(now_ns * 1e-9):
            self.publish_status(now_ns)

    def torque_to_apply(self) -> tuple[float, float]:
        """The newest valid command; zero before the first and while the watchdog is active
        (no valid command for command_timeout_s, counted from the start until the first)."""
        if self.watchdog.poll(self.now_s()):
            self.publish_status(self.get_clock().now().nanoseconds)
        self.commander.refresh()
        if self.last_tau is None or self.watchdog.active or self.commander.blocked:
            return (0.0, 0.0)
        return self.last_tau

    def measurement_stamp_ns(self) -> int:
        """When the wheels were read: now (use your encoders' time stamp if they have one)."""
        return self.get_clock().now().nanoseconds

    def _on_timer(self) -> None:
        stamp_ns = self.measurement_stamp_ns()
        angles, speeds = self.read_wheels()
        self.publish_measurement(stamp_ns, angles, speeds)
        self.write_torques(self.torque_to_apply())
        self.ticks += 1
        if self.ticks % round(self.cfg.rate_hz) == 0:
            self.publish_status(stamp_ns)

    def odometry(self, stamp_ns: int) -> Odometry:
        """Pose in odom, twist in base_link (REP 105), covariances filled."""
        m = self.model
        msg = Odometry(header=header(stamp_ns, "odom"), child_frame_id="base_link")
        msg.pose.pose.position.x, msg.pose.pose.position.y = m.x_m, m.y_m
        msg.pose.pose.orientation = yaw_quaternion(m.yaw_rad)
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = m.body_velocity()
        diagonal = tuple(self.cfg.odom_variance if i % 7 == 0 else 0.0 for i in range(36))
        msg.pose.covariance = msg.twist.covariance = diagonal
        return msg

    def publish_measurement(self, stamp_ns: int, angles: list[float],
                            speeds: list[float]) -> None:
        self.odom_pub.publish(self.odometry(stamp_ns))
        sides = (0, 1, 1, 0)  # WHEEL_JOINTS: front-left, front-right, rear-right, rear-left
        self.joint_pub.publish(JointState(
            header=header(stamp_ns, "base_link"), name=list(WHEEL_JOINTS),
            position=[angles[s] for s in sides], velocity=[speeds[s] for s in sides]))

    def publish_status(self, stamp_ns: int) -> None:
        commander_level, commander_message = self.commander.guard.status()
        if commander_level != "OK":
            level, message = (ERROR if commander_level == "ERROR" else WARN), commander_message
        elif self.watchdog.active:
            level, message = ERROR, "no valid command: zero torque applied"
        elif self.checker.rejected:
            level, message = WARN, "commands were rejected (see values)"
        else:
            level, message = OK, "running"
        values = {"watchdog_active": self.watchdog.active, "watchdog_trips": self.watchdog.trips,
                  "tau_max_nm": self.cfg.tau_max_nm,
                  "command_timeout_s": self.cfg.command_timeout_s, "rate_hz": self.cfg.rate_hz,
                  "accepted": self.accepted, **self.checker.counts, **self.commander.counts()}
        self.diag_pub.publish(diagnostic_array(header(stamp_ns, "").stamp,
                                               f"{self.get_name()}: command", "ductbot_driver",
                                               level, message, values))


def main(args: list[str] | None = None) -> None:
    run_node(TemplateDriver, "template_driver", args)


if __name__ == "__main__":
    main()
