"""The run's command key (docs/security.md, "Authenticated commands"). ROS-free.

With the simulator, ``ductbot run`` writes a fresh key per run to ``RUN/secrets/command_key``
(0600) and removes it when the run ends (worthless afterwards); with ``--command-key FILE`` it
uses that file instead, for the controller and the simulator, or for the controller next to a
real driver that holds the same key (nothing is written or removed). ``--plant external``
without it: no key, the controller does not sign (the driver's rule by graph state applies).
Only the path is handed to the nodes.
"""

from __future__ import annotations

from pathlib import Path

from ductbot_control.core.command_auth import new_key, read_key, write_key

GENERATED = Path("secrets") / "command_key"


def checked(path: Path | None) -> Path | None:
    """``--command-key``, checked before anything starts (ValueError naming the file)."""
    if path is None:
        return None
    read_key(path)
    return path.resolve()


def prepare(directory: Path, given: Path | None, external_plant: bool) -> Path | None:
    """The key file the controller (and the simulator) get for this run, or None."""
    if given is not None:
        return given
    return None if external_plant else write_key(directory / GENERATED, new_key())


def discard(directory: Path) -> None:
    """Removes the key this run generated (a given one stays)."""
    (directory / GENERATED).unlink(missing_ok=True)
