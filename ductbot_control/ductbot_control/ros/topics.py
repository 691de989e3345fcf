"""The ductbot topic contract: names, types and QoS (see docs/interfaces.md). ROS-free."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Topic:
    name: str
    type_name: str          # 'pkg/msg/Type'
    latched: bool = False   # reliable + transient local, depth 1 (published once / on change)
    depth: int = 1000       # history depth of streams (reliable, volatile): a slow reader
                            # (the recorder) may lag this many samples before any is lost


CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock")
ODOM = Topic("/odom", "nav_msgs/msg/Odometry")
JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState")
ULTRASONIC_LEFT = Topic("/ultrasonic/left", "sensor_msgs/msg/Range")
ULTRASONIC_RIGHT = Topic("/ultrasonic/right", "sensor_msgs/msg/Range")
BRUSH_STATE = Topic("/brush/state", "ductbot_msgs/msg/BrushState")
SIM_TRUTH = Topic("/sim/truth", "ductbot_msgs/msg/PlantTruth")
WHEEL_TORQUES = Topic("/wheel_torques", "ductbot_msgs/msg/WheelTorques")
TRACKING_ERROR = Topic("/controller/tracking_error", "ductbot_msgs/msg/TrackingError")
REFERENCE_STATE = Topic("/reference/state", "ductbot_msgs/msg/ReferenceState")
REFERENCE_TRAJECTORY = Topic("/reference/trajectory", "ductbot_msgs/msg/ReferenceTrajectory",
                             latched=True)
REFERENCE_PATH = Topic("/reference/path", "nav_msgs/msg/Path", latched=True)
DUCT_MARKERS = Topic("/duct/markers", "visualization_msgs/msg/MarkerArray", latched=True)
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")

GRAPH_TOPICS: tuple[Topic, ...] = (
    CLOCK, ODOM, JOINT_STATES, ULTRASONIC_LEFT, ULTRASONIC_RIGHT, BRUSH_STATE, SIM_TRUTH,
    WHEEL_TORQUES, TRACKING_ERROR, REFERENCE_STATE, REFERENCE_TRAJECTORY, REFERENCE_PATH,
    DUCT_MARKERS, DIAGNOSTICS,
)
BY_NAME = {t.name: t for t in GRAPH_TOPICS}
