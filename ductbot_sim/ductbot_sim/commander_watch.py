"""The one-commander rule wired to a node that subscribes /wheel_torques (docs/security.md).

Shared by platform_sim and the template driver: the publishers the ROS graph reports on
/wheel_torques feed a :class:`~ductbot_sim.core.commander.CommanderGuard`; with a command key
each message's tag is verified too (ductbot_control.core.command_auth). The decisions are the
guard's and the verifier's (pure, unit-tested); this module only reads the graph and logs.
"""

from __future__ import annotations

from collections.abc import Callable

from rclpy.node import Node
from rclpy.subscription import Subscription

from ductbot_control import control_messages as cm
from ductbot_control.core.command_auth import CommandKey, CommandVerifier
from ductbot_msgs.msg import WheelTorques
from ductbot_sim.core.commander import (
    REJECTED_FOREIGN,
    REJECTED_REPLAYED,
    CommanderGuard,
    qualified_name,
)


class CommanderWatch:
    """Who may command ``node``: ``commander`` (fully qualified; ``""``: anyone) and, with
    ``key``, only commands tagged with it. ``on_change`` runs after a change of the graph
    state was logged (the node publishes its status)."""

    def __init__(self, node: Node, subscription: Subscription, commander: str,
                 key: CommandKey | None, on_change: Callable[[], None]) -> None:
        self.node, self.subscription, self.on_change = node, subscription, on_change
        self.verifier = CommandVerifier(key) if key is not None else None
        self.guard = CommanderGuard(commander, authenticated=key is not None)
        self.table_count = -1  # publisher count the publisher table was read at

    def set_commander(self, commander: str) -> None:
        old = self.guard
        self.guard = CommanderGuard(commander, authenticated=old.authenticated,
                                    rejected_foreign=old.rejected_foreign,
                                    rejected_replayed=old.rejected_replayed)
        self.table_count = -1

    def refresh(self) -> None:
        """Re-reads the /wheel_torques publishers from the graph when their number changed
        (or a node name was not known yet)."""
        count = self.subscription.get_publisher_count()
        if count == self.table_count:
            return
        infos = self.node.get_publishers_info_by_topic(self.subscription.topic_name)
        names = [qualified_name(i.node_namespace, i.node_name) for i in infos]
        # an endpoint discovered before its node's name reads _NODE_NAME_UNKNOWN_: treated as
        # foreign (fail-safe) and looked up again at the next call until it has a name
        if not any("_UNKNOWN_" in name for name in names):
            self.table_count = count
        if self.guard.update(names):
            level, message = self.guard.status()
            # one call site per severity (rclpy refuses a severity change at one call site)
            if level == "ERROR":
                self.node.get_logger().error(message)
            elif level == "WARN":
                self.node.get_logger().warn(message)
            else:
                self.node.get_logger().info(message)
            self.on_change()

    def admit(self, msg: WheelTorques) -> bool:
        """May ``msg`` be applied (it still has to pass the command checks)? Counted if not."""
        self.refresh()
        verdict = cm.verify(msg, self.verifier) if self.verifier is not None else None
        return self.guard.admit(verdict)

    @property
    def blocked(self) -> bool:
        """Zero torque whatever arrives (a duplicate commander; without a key, any foreign
        publisher)."""
        return self.guard.blocked

    def counts(self) -> dict[str, int]:
        """The rule's counters for /diagnostics."""
        return {REJECTED_FOREIGN: self.guard.rejected_foreign,
                REJECTED_REPLAYED: self.guard.rejected_replayed}
