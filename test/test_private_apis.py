"""The private APIs the recorder relies on, pinned: a dependency upgrade that changes them fails
here, by name, before it can silently lose data.

- ``bags/writer.py`` bounds the loss on SIGKILL by closing rosbags' open MCAP chunk early
  (``Writer.storage`` is a ``McapWriter`` with ``chunk.msgs``, ``close_chunk()`` and ``bio``).
- ``bags/recorder.py`` polls its subscriptions with ``Subscription.handle.take_message(cls, raw)``
  (no executor wake-up per message).
"""

from __future__ import annotations

import importlib.metadata as md
import re
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter

ROOT = Path(__file__).resolve().parents[1]


def _pinned(distribution: str) -> str:
    text = (ROOT / "requirements.txt").read_text()
    match = re.search(rf"^{re.escape(distribution)}==(\S+)$", text, flags=re.M)
    assert match, f"{distribution} is not pinned in requirements.txt"
    return match.group(1)


def test_the_versions_these_internals_were_checked_with_are_the_pinned_ones() -> None:
    for dist in ("rosbags", "ros-jazzy-rclpy"):
        assert md.version(dist) == _pinned(dist), dist


def test_rosbags_mcap_writer_exposes_the_open_chunk(tmp_path: Path) -> None:
    writer = Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    try:
        storage = writer.storage
        assert isinstance(storage, McapWriter)
        assert not storage.chunk.msgs  # what flush() tests before closing a chunk
        assert callable(storage.close_chunk)
        assert storage.bio.tell() > 0  # the header is written
    finally:
        writer.close()


def test_rclpy_subscription_handle_can_take_raw_messages() -> None:
    from rclpy.impl.implementation_singleton import rclpy_implementation

    assert callable(rclpy_implementation.Subscription.take_message)
