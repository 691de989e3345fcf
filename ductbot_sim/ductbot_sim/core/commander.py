"""The one-commander rule for ``/wheel_torques``, ROS-free (docs/security.md).

Only one node, the *commander* (default the tracking controller, ``/tracking_controller``), may
drive the platform. The node feeds :class:`CommanderGuard` the publishers the ROS graph reports
on ``/wheel_torques`` (fully qualified node names) and asks it before applying a command.

rclpy 7.1 (Jazzy) delivers no publisher identity with a message (the message info holds
timestamps and sequence numbers only), so a command cannot be attributed to its publisher.
The guard therefore decides per graph state, and fails safe:

- only the commander publishes: its commands are applied (after the usual checks);
- another node publishes too: no command can be trusted to be the commander's, so none is
  applied (zero torque), each one is counted as ``rejected_foreign`` and the status is a WARN
  naming the foreign nodes;
- the commander's name has two publishers (a second controller started by mistake): ERROR,
  zero torque until one of them is gone.

The plant recovers by itself once the graph is back to one commander.

With a command key (``authenticated``, ductbot_control.core.command_auth) each message proves
itself: a command is applied only if its tag is authentic, whoever else publishes; a forged
or untagged one is counted as ``rejected_foreign``, a replayed one as ``rejected_replayed``.
A foreign publisher then is only a WARN naming it (the run goes on); a duplicate commander is
still an ERROR with zero torque (two controllers holding the key would fight).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from ductbot_control.core.command_auth import AUTHENTIC, REPLAYED

REJECTED_FOREIGN = "rejected_foreign"
REJECTED_REPLAYED = "rejected_replayed"

OK, FOREIGN, DUPLICATE = "ok", "foreign", "duplicate"


def qualified_name(namespace: str, name: str) -> str:
    """``/ns/name`` from a node's namespace and name (``/`` namespace -> ``/name``)."""
    return namespace.rstrip("/") + "/" + name


@dataclass
class CommanderGuard:
    """Who may command the platform, from the publishers on ``/wheel_torques``.

    Parameters
    ----------
    commander : str
        Fully qualified node name of the commander, e.g. ``/tracking_controller``; ``""``
        turns the rule off (any publisher may command: scripted test drivers, replays).
    authenticated : bool
        Commands carry a tag the node verifies; :meth:`admit` takes the verdict.
    """

    commander: str
    authenticated: bool = False
    publishers: tuple[str, ...] = ()
    rejected_foreign: int = 0
    rejected_replayed: int = 0
    changes: int = field(default=0)

    def __post_init__(self) -> None:
        if self.commander and (not self.commander.startswith("/") or self.commander == "/"):
            raise ValueError(f"commander must be a fully qualified node name like "
                             f"/tracking_controller, got {self.commander!r}")

    def update(self, publishers: Iterable[str]) -> bool:
        """Sets the publishing nodes (fully qualified names, one entry per publisher endpoint);
        True if the state changed."""
        new = tuple(sorted(publishers))
        changed = new != self.publishers
        self.publishers = new
        self.changes += changed
        return changed

    @property
    def state(self) -> str:
        """:data:`OK`, :data:`FOREIGN` (another node publishes) or :data:`DUPLICATE`."""
        if not self.commander:
            return OK
        own = sum(p == self.commander for p in self.publishers)
        if own > 1:
            return DUPLICATE
        return FOREIGN if self.foreign else OK

    @property
    def foreign(self) -> tuple[str, ...]:
        """The publishing nodes other than the commander."""
        if not self.commander:
            return ()
        return tuple(sorted({p for p in self.publishers if p != self.commander}))

    @property
    def blocked(self) -> bool:
        """Zero torque whatever arrives: a duplicate commander, or (without a key) a foreign
        publisher."""
        state = self.state
        return state == DUPLICATE or (state == FOREIGN and not self.authenticated)

    def admit(self, verdict: str | None = None) -> bool:
        """May a command that just arrived be applied? ``verdict``: the command verifier's
        (authenticated mode only). Counts a refusal as ``rejected_foreign`` (another node
        publishes, or the tag is not the key's) or ``rejected_replayed``; a duplicate commander
        is refused without counting (the node reports it as an ERROR)."""
        if self.state == DUPLICATE:
            return False
        if not self.authenticated:
            admitted = self.state == OK
        elif verdict is None:
            raise ValueError("an authenticated guard needs the verifier's verdict")
        else:
            admitted = verdict == AUTHENTIC
            if verdict == REPLAYED:
                self.rejected_replayed += 1
                return False
        self.rejected_foreign += not admitted
        return admitted

    def status(self) -> tuple[str, str]:
        """(level, message) for /diagnostics: ``"OK"``, ``"WARN"`` or ``"ERROR"``."""
        state = self.state
        if state == DUPLICATE:
            return "ERROR", (f"two publishers named {self.commander} on /wheel_torques: "
                             "zero torque until one is gone")
        if state == FOREIGN and self.authenticated:
            return "WARN", (f"foreign /wheel_torques publisher(s) {', '.join(self.foreign)}: "
                            "their unauthenticated commands rejected, the commander's applied")
        if state == FOREIGN:
            return "WARN", (f"foreign /wheel_torques publisher(s) {', '.join(self.foreign)}: "
                            "commands not applied (zero torque)")
        return "OK", (f"commander {self.commander or '(any publisher)'}"
                      + (", authenticated commands" if self.authenticated else ""))
