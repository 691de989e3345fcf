"""The run's command key (docs/security.md, "Authenticated commands"). ROS-free.

With the simulator, ``ductbot run`` writes a fresh key per run to ``RUN/secrets/command_key``
(0600) and removes it when the run ends (worthless afterwards). With ``--command-key FILE`` and
the simulator, that run key is derived from the file's key and a random nonce
(``command_auth.derive_run_key``): every run still has its own key, so a recorded run's
commands or statuses replayed into a later run are forged there, not authentic with an old
counter (each run's controller numbers its commands from 1). Next to a real driver
(``--plant external``) the file itself goes to the controller: the driver holds the same key
(nothing is written or removed; replays are then refused by the driver's counter and stamp
checks only). ``--plant external`` without it: no key, the controller does not sign (the
driver's rule by graph state applies). Only the path is handed to the nodes.
"""

from __future__ import annotations

import secrets
from pathlib import Path

from ductbot_control.core.command_auth import (
    NONCE_BYTES,
    derive_run_key,
    new_key,
    read_key,
    write_key,
)

GENERATED = Path("secrets") / "command_key"


def checked(path: Path | None) -> Path | None:
    """``--command-key``, checked before anything starts (ValueError naming the file)."""
    if path is None:
        return None
    read_key(path)
    return path.resolve()


def prepare(directory: Path, given: Path | None, external_plant: bool) -> Path | None:
    """The key file the controller (and the simulator) get for this run, or None."""
    if external_plant:
        return given
    key = new_key() if given is None else derive_run_key(read_key(given),
                                                         secrets.token_bytes(NONCE_BYTES))
    return write_key(directory / GENERATED, key)


def discard(directory: Path) -> None:
    """Removes the key this run wrote (a given one stays)."""
    (directory / GENERATED).unlink(missing_ok=True)
