"""Who publishes and who subscribes each topic: the node side of the topic contract. ROS-free.

docs/interfaces.md's topic tables name each topic's publisher; this is the same contract as
data, one entry per node of the graph (and the tools that join it), from which
``ductbot security permissions`` writes the SROS2 policies (docs/security.md).
``test/core/test_permissions.py`` checks it against the tables.
"""

from __future__ import annotations

from dataclasses import dataclass

from ductbot_control.ros import topics as t

# every ranger topic a layout may use (/ultrasonic/left and /right among them)
RANGERS = tuple(t.ultrasonic(name).name for name in t.RANGER_LAYOUT_NAMES)


def enclave_of(process: str) -> str:
    """The SROS2 enclave of a graph process: one per process (docs/security.md)."""
    return f"/ductbot/{process}"


@dataclass(frozen=True)
class NodeContract:
    """One node (namespace ``/``): the topics it may publish and subscribe."""

    name: str
    publishes: tuple[str, ...]
    subscribes: tuple[str, ...]
    process: str = ""  # the enclave (process) it runs in, when not its own name

    @property
    def enclave(self) -> str:
        return enclave_of(self.process or self.name)


_ALL = tuple(sorted(t.BY_NAME))
GRAPH_NODES: tuple[NodeContract, ...] = (
    NodeContract("platform_sim", publishes=(
        t.CLOCK.name, t.ODOM.name, t.JOINT_STATES.name, t.BRUSH_STATE.name, t.SIM_TRUTH.name,
        t.DIAGNOSTICS.name, t.DUCT_MARKERS.name, t.IMU.name, t.SIM_TRUTH_ODOM.name, *RANGERS),
        subscribes=(t.WHEEL_TORQUES.name,)),
    # the simulator takes its commands through a second node of its process (hot_input.py)
    NodeContract("platform_sim_commands", publishes=(), subscribes=(t.WHEEL_TORQUES.name,),
                 process="platform_sim"),
    NodeContract("tracking_controller",
                 publishes=(t.WHEEL_TORQUES.name, t.TRACKING_ERROR.name, t.DIAGNOSTICS.name,
                            t.REFERENCE_ANCHOR.name),  # reference.start: at_robot
                 subscribes=(t.ODOM.name, t.LOCALIZER_ODOM.name,
                             t.BRUSH_STATE.name)),  # the arm state (feed-forward)
    # the controller takes its trajectory with the DDS info through a second node
    NodeContract("tracking_controller_reference", publishes=(),
                 subscribes=(t.REFERENCE_TRAJECTORY.name,), process="tracking_controller"),
    NodeContract("reference_publisher", publishes=(
        t.REFERENCE_TRAJECTORY.name, t.REFERENCE_PATH.name, t.REFERENCE_STATE.name,
        t.DIAGNOSTICS.name),  # reference.start: at_robot (its anchor)
        subscribes=(t.CLOCK.name, t.REFERENCE_ANCHOR.name)),
    NodeContract("duct_localizer", publishes=(
        t.LOCALIZER_ODOM.name, t.TF.name, t.DIAGNOSTICS.name,
        t.DUCT_MARKERS.name), subscribes=(t.ODOM.name, t.IMU.name, *RANGERS)),
)
TOOL_NODES: tuple[NodeContract, ...] = (
    NodeContract("recorder", publishes=(), subscribes=_ALL),
    NodeContract("ductbot_bringup", publishes=(),
                 subscribes=(t.DIAGNOSTICS.name, t.ODOM.name, t.REFERENCE_ANCHOR.name)),
)
# a motor driver in place of platform_sim (the template driver's name)
DRIVER_NODES: tuple[NodeContract, ...] = (
    NodeContract("template_driver",
                 publishes=(t.ODOM.name, t.JOINT_STATES.name, t.DIAGNOSTICS.name),
                 subscribes=(t.WHEEL_TORQUES.name,)),
)
NODES: tuple[NodeContract, ...] = GRAPH_NODES + TOOL_NODES + DRIVER_NODES
