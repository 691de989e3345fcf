"""The simulator's driver-like outputs (parameter ``outputs: driver``): what a real robot has.

``outputs: truth`` (the paper's assumption): /odom is the true CM pose and body twist.
``outputs: driver``: /odom is the motor driver's wheel odometry (frame ``odom``, v_y = 0,
ductbot_sim.core.sensor_kernels), /imu the gyro, /ultrasonic/<name> each side ranger of
the ``rangers`` layout at its own rate, and the true pose moves to /sim/truth/odom (frame
``map``); /sim/truth keeps the true velocities, slip and contact. The gyro of a step is
published before its /odom (the localizer processes a step on /odom); in lockstep the rangers
follow /odom (they are fused at the next step), in realtime they precede it.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node

from ductbot_control.core.params import PlatformParams
from ductbot_control.ros import topics
from ductbot_control.ros.qos import NO_PUBLISHER_EVENTS, message_class, qos_for
from ductbot_sim import sim_messages as sm
from ductbot_sim.core.duct import Duct
from ductbot_sim.core.plant import PlantState
from ductbot_sim.core.sensors import (
    RangerParams,
    SensorSample,
    SensorSuite,
    driver_noise,
    ranger_layout,
)
from ductbot_sim.driver_config import DriverConfig


def ranger_topics(rangers: RangerParams, platform: PlatformParams) -> list[topics.Topic]:
    """The /ultrasonic/<name> topic of each ranger of the layout."""
    return [topics.ultrasonic(s.name) for s in ranger_layout(rangers, platform)]


class DriverOutputs:
    """Samples the sensor suite once per step and publishes its topics."""

    def __init__(self, node: Node, cfg: DriverConfig, platform: PlatformParams,
                 duct: Duct | None, dt_s: float, initial_pose: tuple[float, float, float],
                 seed: int, pubs: dict[str, Any]) -> None:
        self.cfg = cfg
        # the run's own sensor noise stream, the one the offline closed loop draws
        self.suite = SensorSuite(cfg.encoder, cfg.gyro, cfg.rangers, platform, duct, dt_s,
                                 initial_pose, driver_noise(seed))
        self.ranger_topics = ranger_topics(cfg.rangers, platform)
        for t in (topics.IMU, topics.SIM_TRUTH_ODOM, *self.ranger_topics):
            pubs[t.name] = node.create_publisher(message_class(t.type_name), t.name, qos_for(t),
                                                 event_callbacks=NO_PUBLISHER_EVENTS)
        self.pubs = pubs
        self.smp: SensorSample  # the step's readings (sample())

    def sample(self, state: PlantState) -> None:
        """Samples the suite at ``state`` (gyro, rangers due now, encoders: /odom)."""
        self.smp = self.suite.sample(float(state.x_m), float(state.y_m), float(state.yaw_rad),
                                     float(state.omega_radps), float(state.theta_L_rad),
                                     float(state.theta_R_rad))

    def publish_gyro(self, out: sm.StepMessages, stamp_ns: int) -> None:
        """The sampled gyro rate of step ``stamp_ns`` (before /odom), serialised by ``out``
        (built with this suite's rangers and gyro)."""
        self.pubs[topics.IMU.name].publish(out.imu(self.smp.gyro_radps, stamp_ns))

    def publish_rangers_and_truth(self, out: sm.StepMessages, state: PlantState,
                                  stamp_ns: int) -> None:
        """The sampled rangers due now and the true pose of step ``stamp_ns`` (the localizer
        fuses a step's readings at the next step: lockstep publishes them after /odom)."""
        for i, reading in self.smp.ranges:
            self.pubs[self.ranger_topics[i].name].publish(
                out.range_message(i, reading, stamp_ns))
        self.pubs[topics.SIM_TRUTH_ODOM.name].publish(out.odometry(state, stamp_ns, truth=True))

    def odometry(self, out: sm.StepMessages, stamp_ns: int) -> bytes:
        """The driver's /odom of the step just sampled, serialised."""
        return out.wheel_odometry(self.suite.odometry, stamp_ns)
