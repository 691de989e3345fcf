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
# reference.start: at_robot next to a driver: the robot's pose at the first answered odometry
REFERENCE_ANCHOR = Topic("/reference/anchor", "geometry_msgs/msg/PoseStamped", latched=True)
DUCT_MARKERS = Topic("/duct/markers", "visualization_msgs/msg/MarkerArray", latched=True)
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
# driver-like sensing and the duct localizer (docs/sensing.md)
IMU = Topic("/imu", "sensor_msgs/msg/Imu")
SIM_TRUTH_ODOM = Topic("/sim/truth/odom", "nav_msgs/msg/Odometry")
LOCALIZER_ODOM = Topic("/localizer/odom", "nav_msgs/msg/Odometry")
# the map -> odom correction (REP 105); tf2_msgs is vendored (vendor/README.md). Depth 1000 like
# every stream (tf2's broadcasters use 100; the depth is the writer's own, matching ignores it):
# at 100 a recorder stalled 2 s lost /tf samples first (docs/interfaces.md, "Memory")
TF = Topic("/tf", "tf2_msgs/msg/TFMessage")
RANGER_NAMES = ("front_left", "rear_left", "front_right", "rear_right")
# every name a ranger layout uses (two per side: RANGER_NAMES; one per side: left, right)
RANGER_LAYOUT_NAMES = (*RANGER_NAMES, "left", "right")


def ultrasonic(name: str) -> Topic:
    """The sensor_msgs/Range topic of the ranger ``name``: /ultrasonic/<name>."""
    return Topic(f"/ultrasonic/{name}", "sensor_msgs/msg/Range")


GRAPH_TOPICS: tuple[Topic, ...] = (
    CLOCK, ODOM, JOINT_STATES, ULTRASONIC_LEFT, ULTRASONIC_RIGHT, BRUSH_STATE, SIM_TRUTH,
    WHEEL_TORQUES, TRACKING_ERROR, REFERENCE_STATE, REFERENCE_TRAJECTORY, REFERENCE_PATH,
    DUCT_MARKERS, DIAGNOSTICS,
)
# the simulator's driver-like outputs (they replace the left/right pair) and the localizer's
SENSING_TOPICS: tuple[Topic, ...] = (IMU, SIM_TRUTH_ODOM,
                                     *(ultrasonic(name) for name in RANGER_NAMES))
LOCALIZER_TOPICS: tuple[Topic, ...] = (LOCALIZER_ODOM, TF)
BY_NAME = {t.name: t for t in GRAPH_TOPICS + SENSING_TOPICS + LOCALIZER_TOPICS}


def graph_topics(feedback: str = "truth") -> tuple[Topic, ...]:
    """The topics of a simulated graph whose controller runs on ``feedback`` (truth,
    wheel_odometry or localizer): what the recorder records."""
    if feedback == "truth":
        return GRAPH_TOPICS
    base = tuple(t for t in GRAPH_TOPICS if t not in (ULTRASONIC_LEFT, ULTRASONIC_RIGHT))
    return base + SENSING_TOPICS + (LOCALIZER_TOPICS if feedback == "localizer" else ())
