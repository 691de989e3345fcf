"""Authenticated torque commands: a per-run key, an HMAC tag and a counter on /wheel_torques.

ROS-free (docs/security.md). rclpy 7.1 gives a subscription no publisher identity per message
and the PyPI wheels' Fast DDS has no DDS-Security, so the commander proves itself inside the
message: the bringup writes a random key (:func:`write_key`, mode 0600) into the run
directory and hands its *path* to the controller and the plant (parameter
``command_key_file``); the key itself is never on a topic, in a log, a bag or a parameter.

- :class:`CommandSigner` (the controller): numbers every command it publishes with a counter
  that increases by one per message and tags the command's fields, stamp and counter with a
  truncated HMAC-SHA256 (:data:`TAG_BYTES`).
- :class:`CommandVerifier` (the plant or a motor driver): a command is :data:`AUTHENTIC` only
  if its tag matches and its counter is above the last authentic one; a missing or wrong tag
  is :data:`FORGED` (someone without the key), a correct tag with an old counter
  :data:`REPLAYED` (a recorded command sent again).
- :func:`tag_status` / :func:`status_authentic` (the plant / the supervisor): the same key and
  HMAC, in their own context (:data:`STATUS_CONTEXT`), over a /diagnostics status, so that the
  supervisor ends a run only on the plant's own ``finished`` status.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
import stat
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

KEY_BYTES = 32
TAG_BYTES = 16  # HMAC-SHA256 truncated to 128 bits (RFC 2104 section 5 allows truncation)
KEY_FILE_MAX_BYTES = 256
CONTEXT = b"ductbot/wheel_torques/v1\0"  # domain separation: one context per tagged message
STATUS_CONTEXT = b"ductbot/diagnostics/v1\0"
RUN_KEY_CONTEXT = b"ductbot/run-key/v1\0"  # a run's key from a given one (derive_run_key)
NONCE_BYTES = 16
STATUS_TAG_KEY = "auth_tag"  # the status value that carries the tag (hex)

AUTHENTIC, FORGED, REPLAYED = "authentic", "forged", "replayed"


class CommandKey:
    """The per-run secret; its repr never shows the bytes (configs are logged on errors)."""

    __slots__ = ("_key",)

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f"a command key has {KEY_BYTES} bytes, got {len(key)}")
        self._key = bytes(key)

    def tag(self, payload: bytes, context: bytes = CONTEXT) -> bytes:
        return hmac.new(self._key, context + payload, hashlib.sha256).digest()[:TAG_BYTES]

    def __repr__(self) -> str:
        return "CommandKey(<secret>)"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, CommandKey) and hmac.compare_digest(self._key, other._key)

    def __hash__(self) -> int:
        return hash(CommandKey)


def new_key() -> CommandKey:
    return CommandKey(secrets.token_bytes(KEY_BYTES))


def derive_run_key(root: CommandKey, nonce: bytes) -> CommandKey:
    """One run's key from a given ``root`` key and that run's random ``nonce``: the full
    HMAC-SHA256(root, :data:`RUN_KEY_CONTEXT` || nonce). Commands and statuses tagged in one
    run are then forged in every other run started from the same root (a replayed bag's)."""
    if len(nonce) != NONCE_BYTES:
        raise ValueError(f"a run nonce has {NONCE_BYTES} bytes, got {len(nonce)}")
    return CommandKey(hmac.new(root._key, RUN_KEY_CONTEXT + nonce, hashlib.sha256).digest())


def write_key(path: Path, key: CommandKey) -> Path:
    """Writes ``key`` as hex to a new file ``path`` (mode 0600, its directory 0700)."""
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(key._key.hex() + "\n")
    return path


def read_key(path: str | Path) -> CommandKey:
    """The key in ``path``; ValueError (naming the file, never its content) unless it is a
    regular file, not a symlink, unreadable by group and others, holding 64 hex digits."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError as exc:
        raise ValueError(f"cannot open command key file {str(path)!r}: "
                         f"{exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ValueError(f"command key file {str(path)!r} is not a regular file")
        if info.st_mode & 0o077:
            raise ValueError(f"command key file {str(path)!r} is accessible by group or "
                             f"others (mode {stat.S_IMODE(info.st_mode):o}; chmod 600 it)")
        text = os.read(fd, KEY_FILE_MAX_BYTES + 1)
    finally:
        os.close(fd)
    try:
        key = bytes.fromhex(text.decode("ascii").strip())
        return CommandKey(key)
    except ValueError:
        raise ValueError(f"command key file {str(path)!r} does not hold {2 * KEY_BYTES} "
                         "hex digits") from None


@dataclass(frozen=True)
class CommandFields:
    """What the tag covers: every field of a ductbot_msgs/WheelTorques but the tag itself."""

    stamp_sec: int
    stamp_nanosec: int
    frame_id: str
    left_nm: float
    right_nm: float
    left_requested_nm: float
    right_requested_nm: float
    left_saturated: bool
    right_saturated: bool

    def payload(self, counter: int) -> bytes:
        """Canonical bytes: little-endian, the floats as IEEE 754 doubles (bit-exact, NaN
        payloads included), the frame id length-prefixed."""
        frame = self.frame_id.encode("utf-8", "surrogatepass")
        return (struct.pack("<qQI", self.stamp_sec, self.stamp_nanosec, len(frame)) + frame
                + struct.pack("<4d2?Q", self.left_nm, self.right_nm, self.left_requested_nm,
                              self.right_requested_nm, self.left_saturated,
                              self.right_saturated, counter))


@dataclass
class CommandSigner:
    """Numbers and tags the commands of one publisher (counter from 1, +1 per command)."""

    key: CommandKey
    counter: int = 0

    def sign(self, fields: CommandFields) -> tuple[int, bytes]:
        """(counter, tag) for the next command."""
        self.counter += 1
        return self.counter, self.key.tag(fields.payload(self.counter))


@dataclass
class CommandVerifier:
    """Accepts a command only with the key's tag and a counter above the last accepted one."""

    key: CommandKey
    last_counter: int = 0

    def verify(self, fields: CommandFields, counter: int, tag: bytes) -> str:
        """:data:`AUTHENTIC`, :data:`FORGED` or :data:`REPLAYED`."""
        verdict = FORGED
        if (len(tag) == TAG_BYTES and 0 <= counter < 2**64
                and hmac.compare_digest(self.key.tag(fields.payload(counter)), bytes(tag))):
            verdict = AUTHENTIC if counter > self.last_counter else REPLAYED
        if verdict == AUTHENTIC:
            self.last_counter = counter
        return verdict


def status_payload(name: str, level: int, message: str,
                   values: Sequence[tuple[str, str]]) -> bytes:
    """Canonical bytes of a DiagnosticStatus: each string UTF-8 and length-prefixed
    (little-endian uint32), the level one byte, the key/values in order (the tag's own left out
    by the caller)."""
    def text(s: str) -> bytes:
        raw = s.encode("utf-8", "surrogatepass")
        return struct.pack("<I", len(raw)) + raw

    return (text(name) + struct.pack("<BI", level & 0xFF, len(values)) + text(message)
            + b"".join(text(k) + text(v) for k, v in values))


def tag_status(key: CommandKey, name: str, level: int, message: str,
               values: Sequence[tuple[str, str]]) -> str:
    """The hex tag a status carries as its last value :data:`STATUS_TAG_KEY`."""
    return key.tag(status_payload(name, level, message, values), STATUS_CONTEXT).hex()


def status_authentic(key: CommandKey, name: str, level: int, message: str,
                     values: Sequence[tuple[str, str]]) -> bool:
    """True only if ``values`` end with :data:`STATUS_TAG_KEY` holding the key's tag over the
    status and the values before it."""
    if not values or values[-1][0] != STATUS_TAG_KEY:
        return False
    try:
        tag = bytes.fromhex(values[-1][1])
    except ValueError:
        return False
    expected = key.tag(status_payload(name, level, message, values[:-1]), STATUS_CONTEXT)
    return len(tag) == TAG_BYTES and hmac.compare_digest(expected, tag)
