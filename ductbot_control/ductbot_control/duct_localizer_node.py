"""duct_localizer: the duct EKF (ductbot_control.core.localizer) as a node.

Subscribes the motor driver's wheel odometry (/odom), the gyro (/imu) and one
sensor_msgs/Range topic per ranger (/ultrasonic/<name>); publishes the estimate as
nav_msgs/Odometry on /localizer/odom (frame ``map``, pose and twist covariances), the map ->
odom correction on /tf (tf2_msgs/TFMessage, as robot_localization and AMCL do), the duct map on
/duct/markers (ns ``duct_map``) and /diagnostics at 1 Hz (innovation statistics, rejection
counts, quarantined rangers).

Each wheel-odometry sample is one step: it waits for the gyro sample of the same stamp (the
simulator publishes both every period; a newer odometry sample processes the waiting one with
the newest gyro rate, counted ``imu_missing``), fuses the range readings stamped before it
(at the state of the previous step, so in time: a reading is fused one period after it was
taken, by which time it has arrived even in lockstep; one arriving later still is fused at
the next step, counted ``late_readings``), predicts over the stamp difference and publishes
the estimate with the odometry's stamp. Every input is checked first
(ductbot_control.core.localizer_inputs: non-finite, out-of-range, stale and future samples
are rejected and counted, never fed to the filter). The inputs are subscribed raw and only
their used fields are read from the bytes (ductbot_control.ros.cdr_read: rclpy's message
objects were most of a step's Python); bytes that do not decode as the topic's type are
counted ``rejected_undecodable``.
The inputs are subscribed only once the estimate has its required subscribers (so "/odom has a
subscriber" means "the chain is ready", as for the controller). Parameters are read-only: a
running filter is not rebuilt.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Imu, Range
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from ductbot_control import control_messages as cm
from ductbot_control import localizer_messages as lm
from ductbot_control.core.duct_map import DuctMap, make_duct_map
from ductbot_control.core.frames import checked_frame
from ductbot_control.core.localizer import DuctLocalizer, LocalizerParams, RangerMount
from ductbot_control.core.localizer_inputs import LocalizerFrames, LocalizerInputs
from ductbot_control.ros import cdr_read, topics
from ductbot_control.ros.cdr_read import OdometryFields
from ductbot_control.ros.diagnostics import diagnostic_array
from ductbot_control.ros.lifecycle import run_node
from ductbot_control.ros.parameters import (
    DeclaredParameters,
    build_section,
    dataclass_docs,
    flatten,
    node_defaults,
)
from ductbot_control.ros.qos import qos_for
from ductbot_control.ros.readiness import matched

DOCS = {
    "control_rate_hz": "expected wheel-odometry rate (dt of the first sample)",
    "use_imu": "gyro rate from the IMU topic (false: the wheel odometry's yaw rate)",
    "topics.wheel_odometry": "nav_msgs/Odometry of the motor driver",
    "topics.imu": "sensor_msgs/Imu (angular_velocity.z)",
    "topics.estimate": "nav_msgs/Odometry estimate in map",
    "rangers.names": "comma-separated ranger names; topics /ultrasonic/<name>",
    "rangers.mounts_xyyaw": "x y yaw of each ranger in base_link [m, m, rad]",
    "rangers.fov_rad": "cone width of the rangers", "rangers.n_rays": "rays per cone",
    "rangers.noise_std_m": "range noise std of the rangers",
    "duct_map.centreline_xy": "duct centre-line vertices x0 y0 x1 y1 ... in map [m]",
    "duct_map.width_m": "duct width",
    "frame_ids.odom": "frame id /odom must carry (header; docs/interfaces.md)",
    "frame_ids.base": "child frame id /odom must carry",
    "frame_ids.imu": "frame id /imu must carry",
    "frame_ids.ranger": "frame id each /ultrasonic/<name> must carry ({name}: the ranger)",
    "required_subscribers.estimate": "subscribe the inputs once the estimate has this many "
                                     "matched subscribers",
    **dataclass_docs("localizer", LocalizerParams),
}


@dataclasses.dataclass(frozen=True)
class LocalizerConfig:
    """Everything the node runs with, built (and validated) from its parameters."""

    first_dt_s: float
    use_imu: bool
    odom_topic: str
    imu_topic: str
    estimate_topic: str
    mounts: tuple[RangerMount, ...]
    duct_map: DuctMap
    initial_pose: tuple[float, float, float]
    required_estimate: int
    frames: LocalizerFrames
    params: LocalizerParams


def build_config(c: dict[str, Any]) -> LocalizerConfig:
    if not c["control_rate_hz"] > 0.0:
        raise ValueError(f"control_rate_hz must be > 0, got {c['control_rate_hz']!r}")
    r = c["rangers"]
    names = [n.strip() for n in str(r["names"]).split(",") if n.strip()]
    xyyaw = np.asarray(r["mounts_xyyaw"], float)
    if not names or xyyaw.size != 3 * len(names) or len(set(names)) != len(names):
        raise ValueError(f"rangers.mounts_xyyaw needs x y yaw for each of the {len(names)} "
                         f"distinct rangers.names, got {xyyaw.size} numbers")
    mounts = tuple(RangerMount(n, *map(float, xyyaw[3 * i:3 * i + 3]), float(r["fov_rad"]),
                               int(r["n_rays"]), float(r["noise_std_m"]))
                   for i, n in enumerate(names))
    centre = np.asarray(c["duct_map"]["centreline_xy"], float)
    if centre.size < 4 or centre.size % 2:
        raise ValueError(f"duct_map.centreline_xy needs x y pairs (>= 2), got {centre.size}")
    p = c["initial_pose"]
    t = c["topics"]
    return LocalizerConfig(
        1.0 / float(c["control_rate_hz"]), bool(c["use_imu"]), t["wheel_odometry"], t["imu"],
        t["estimate"], mounts,
        build_section("duct_map", make_duct_map, {"centreline_m": centre.reshape(-1, 2),
                                                   "width_m": float(c["duct_map"]["width_m"])}),
        (float(p["x_m"]), float(p["y_m"]), float(p["yaw_rad"])),
        int(c["required_subscribers"]["estimate"]),
        LocalizerFrames(**{k: checked_frame(f"frame_ids.{k}", v)
                           for k, v in c["frame_ids"].items()}),
        build_section("localizer", LocalizerParams, c["localizer"]))


def default_parameters() -> dict[str, Any]:
    defaults = node_defaults("ductbot_control", "duct_localizer.yaml", "duct_localizer")
    defaults.update(flatten({"localizer": dataclasses.asdict(LocalizerParams())}))
    return defaults


class DuctLocalizerNode(Node):
    def __init__(self) -> None:
        super().__init__("duct_localizer")
        defaults = default_parameters()
        self.params = DeclaredParameters(self, defaults, DOCS, build_config,
                                         read_only=tuple(defaults))
        cfg: LocalizerConfig = self.params.built
        self.cfg = cfg
        self.loc = DuctLocalizer(cfg.duct_map, cfg.mounts, cfg.params, cfg.initial_pose)
        self.counts = {"steps": 0, "imu_missing": 0, "late_readings": 0,
                       "rejected_undecodable": 0}
        self.inputs = LocalizerInputs(cfg.first_dt_s, tuple(m.name for m in cfg.mounts),
                                      cfg.frames)
        self.last_stamp_ns: int | None = None
        self.waiting: tuple[int, OdometryFields] | None = None  # odometry waiting for its gyro
        self.imu: dict[int, float] = {}  # stamp -> gyro z rate
        self.pending: list[tuple[int, int, float]] = []  # (stamp, ranger, reading)
        self.out = lm.StepMessages()  # /localizer/odom and /tf serialised from templates
        self.estimate_pub = self.create_publisher(Odometry, cfg.estimate_topic,
                                                  qos_for(topics.LOCALIZER_ODOM))
        self.tf_pub = self.create_publisher(TFMessage, topics.TF.name, qos_for(topics.TF))
        self.diag_pub = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                              qos_for(topics.DIAGNOSTICS))
        markers = self.create_publisher(MarkerArray, topics.DUCT_MARKERS.name,
                                        qos_for(topics.DUCT_MARKERS))
        markers.publish(lm.duct_map_markers(cfg.duct_map, 0))
        self.subscribed = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._on_readiness, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)

    def _on_readiness(self) -> None:
        self.inputs.poll(time.monotonic())
        if self.subscribed or not matched(self, self.estimate_pub, self.cfg.required_estimate):
            return
        self.subscribed = True
        for i, m in enumerate(self.cfg.mounts):
            topic = topics.ultrasonic(m.name)
            self.create_subscription(Range, topic.name,
                                     lambda data, i=i: self._on_range(i, data), qos_for(topic),
                                     raw=True)
        if self.cfg.use_imu:
            self.create_subscription(Imu, self.cfg.imu_topic, self._on_imu, qos_for(topics.IMU),
                                     raw=True)
        self.create_subscription(Odometry, self.cfg.odom_topic, self._on_odom,
                                 qos_for(topics.ODOM), raw=True)

    # --- inputs (serialised: ductbot_control.ros.cdr_read) ---------------------------------------
    def _on_range(self, i: int, data: bytes) -> None:
        reading = cdr_read.range_reading(data)
        if reading is None:
            self.counts["rejected_undecodable"] += 1
            return
        stamp = reading.stamp_ns
        if not self.inputs.range_stamp(i, stamp, reading.frame_id):
            return
        if self.last_stamp_ns is not None and stamp < self.last_stamp_ns:
            self.counts["late_readings"] += 1  # the step after it was processed already
        self.pending.append((stamp, i, reading.range_m))

    def _on_imu(self, data: bytes) -> None:
        sample = cdr_read.imu(data)
        if sample is None:
            self.counts["rejected_undecodable"] += 1
            return
        stamp = sample.stamp_ns
        if not self.inputs.imu(stamp, sample.frame_id, sample.omega_z_radps):
            return
        self.imu[stamp] = sample.omega_z_radps
        while len(self.imu) > 100:
            self.imu.pop(next(iter(self.imu)))
        if self.waiting is not None and self.waiting[0] == stamp:
            self._step(*self.waiting)

    def _on_odom(self, data: bytes) -> None:
        odo = cdr_read.odometry(data)
        if odo is None:
            self.counts["rejected_undecodable"] += 1
            return
        stamp = odo.stamp_ns
        used = (odo.x_m, odo.y_m, odo.q_x, odo.q_y, odo.q_z, odo.q_w, odo.v_x_mps,
                odo.omega_radps)
        if not self.inputs.odometry(stamp, (odo.frame_id, odo.child_frame_id), used,
                                    odo.v_x_mps, odo.omega_radps, time.monotonic()):
            return
        if self.waiting is not None:  # its gyro sample never came: newest rate instead
            self.counts["imu_missing"] += 1
            self._step(*self.waiting)
        if not self.cfg.use_imu or stamp in self.imu:
            self._step(stamp, odo)
        else:
            self.waiting = (stamp, odo)

    # --- one step -----------------------------------------------------------------------------
    def _step(self, stamp: int, odo: OdometryFields) -> None:
        self.waiting = None
        if self.cfg.use_imu:
            gyro = self.imu.get(stamp, self.imu[max(self.imu)] if self.imu else math.nan)
        else:
            gyro = odo.omega_radps
        due = sorted(r for r in self.pending if r[0] < stamp)
        self.pending = [r for r in self.pending if r[0] >= stamp]
        for _, i, reading in due:
            self.loc.update_range(i, reading)
        # the first sample (or the first on a new clock: LocalizerInputs) only anchors the time
        if self.last_stamp_ns is not None and stamp > self.last_stamp_ns:
            self.loc.predict((stamp - self.last_stamp_ns) * 1e-9, odo.v_x_mps, gyro)
        self.last_stamp_ns = stamp
        self.counts["steps"] += 1
        self.estimate_pub.publish(self.out.estimate(self.loc, stamp))
        odom_pose = (odo.x_m, odo.y_m,  # finite: checked
                     cm.quaternion_yaw(odo.q_x, odo.q_y, odo.q_z, odo.q_w))
        self.tf_pub.publish(self.out.map_to_odom(self.loc.map_pose(), odom_pose, stamp))

    def publish_final_status(self) -> None:
        """The last /diagnostics status, after the spin loop stopped (ros/lifecycle.py)."""
        self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        level, message = self.loc.status()
        if not self.subscribed:
            level, message = 1, "waiting for the estimate's subscribers"
        values = {**self.loc.diagnostics(), **self.counts, **self.inputs.counts,
                  **{k: v for k, v in self.inputs.gate.counts.items()
                     if k.startswith("rejected_") and k != "rejected_no_reference"}}
        self.diag_pub.publish(diagnostic_array(
            cm.time_msg(self.last_stamp_ns or 0), "duct_localizer", "ductbot_control",
            bytes([level]), message, values))


def main(args: list[str] | None = None) -> None:
    run_node(DuctLocalizerNode, "duct_localizer", args)


if __name__ == "__main__":
    main()
