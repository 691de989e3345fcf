"""reference_publisher: the reference trajectory (ductbot_control.references) on ROS.

Publishes /reference/trajectory (ReferenceTrajectory with the spec that rebuilds it exactly;
reliable, transient local) and /reference/path (nav_msgs/Path, transient local), both again
whenever the parameters change, and /reference/state at ``publish_rate_hz`` on the node clock.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import yaml
from rclpy.node import Node

from ductbot_control import control_messages as cm
from ductbot_control import topics
from ductbot_control.node_lifecycle import run_node
from ductbot_control.qos import message_class, qos_for
from ductbot_control.references import Reference, make_reference
from ductbot_control.ros_params import DeclaredParameters, node_defaults

DOCS = {
    "spec_yaml": "reference as a YAML mapping for references.make_reference [-]",
    "duration_s": "horizon of /reference/trajectory and /reference/path",
    "sample_period_s": "spacing of the trajectory samples",
    "publish_rate_hz": "rate of /reference/state (node clock)",
}


@dataclasses.dataclass(frozen=True)
class ReferenceConfig:
    spec: dict[str, Any]
    spec_yaml: str
    reference: Reference
    duration_s: float
    sample_period_s: float
    publish_rate_hz: float


def build_config(c: dict[str, Any]) -> ReferenceConfig:
    spec = yaml.safe_load(c["spec_yaml"])
    if not isinstance(spec, dict):
        raise ValueError(f"spec_yaml must be a YAML mapping, got {c['spec_yaml']!r}")
    for key in ("duration_s", "sample_period_s", "publish_rate_hz"):
        if not c[key] > 0.0:
            raise ValueError(f"{key} must be > 0, got {c[key]!r}")
    return ReferenceConfig(spec, c["spec_yaml"], make_reference(spec), float(c["duration_s"]),
                           float(c["sample_period_s"]), float(c["publish_rate_hz"]))


class ReferencePublisher(Node):
    def __init__(self) -> None:
        super().__init__("reference_publisher")
        self.params = DeclaredParameters(
            self, node_defaults("ductbot_control", "reference_publisher.yaml",
                                "reference_publisher"), DOCS, build_config,
            on_change=self._publish_trajectory, read_only=("publish_rate_hz",))
        self.pubs = {t.name: self.create_publisher(message_class(t.type_name), t.name, qos_for(t))
                     for t in (topics.REFERENCE_TRAJECTORY, topics.REFERENCE_PATH,
                               topics.REFERENCE_STATE)}
        cfg: ReferenceConfig = self.params.built
        self._publish_trajectory(cfg)
        self.create_timer(1.0 / cfg.publish_rate_hz, self._publish_state)

    def _publish_trajectory(self, cfg: ReferenceConfig) -> None:
        n = int(round(cfg.duration_s / cfg.sample_period_s)) + 1
        sample = cfg.reference.sample(np.arange(n) * cfg.sample_period_s)
        now = self.get_clock().now().to_msg()
        self.pubs[topics.REFERENCE_TRAJECTORY.name].publish(
            cm.trajectory(str(cfg.spec.get("type", "")), cfg.spec_yaml, sample,
                          cfg.sample_period_s, now))
        self.pubs[topics.REFERENCE_PATH.name].publish(cm.path(sample, now))

    def _publish_state(self) -> None:
        t_s = self.get_clock().now().nanoseconds * 1e-9
        cfg: ReferenceConfig = self.params.built
        self.pubs[topics.REFERENCE_STATE.name].publish(
            cm.reference_state(cfg.reference.sample(t_s)))


def main(args: list[str] | None = None) -> None:
    run_node(ReferencePublisher, "reference_publisher", args)


if __name__ == "__main__":
    main()
