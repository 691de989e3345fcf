"""The run's command key (ductbot_bringup.graph.run_key), without ROS."""

from __future__ import annotations

import hashlib
import hmac
from pathlib import Path

import pytest

from ductbot_bringup.graph import run_key
from ductbot_control.core.command_auth import (
    CommandKey,
    derive_run_key,
    new_key,
    read_key,
    write_key,
)


def test_a_simulator_run_gets_a_fresh_key_that_is_discarded_after(tmp_path: Path) -> None:
    first = run_key.prepare(tmp_path / "a", None, external_plant=False)
    second = run_key.prepare(tmp_path / "b", None, external_plant=False)
    assert first is not None and second is not None
    assert read_key(first) != read_key(second)
    run_key.discard(tmp_path / "a")
    assert not first.exists() and second.exists()


def test_next_to_a_driver_without_a_given_key_nothing_is_signed(tmp_path: Path) -> None:
    assert run_key.prepare(tmp_path, None, external_plant=True) is None
    assert not (tmp_path / run_key.GENERATED).exists()


def test_a_given_key_goes_as_is_to_a_driver_and_is_kept(tmp_path: Path) -> None:
    given = run_key.checked(write_key(tmp_path / "robot_key", new_key()))
    assert given is not None and given.is_absolute()
    assert run_key.prepare(tmp_path / "run", given, external_plant=True) == given
    run_key.discard(tmp_path / "run")
    assert given.exists() and not (tmp_path / "run" / run_key.GENERATED).exists()


def test_with_the_simulator_each_run_derives_its_own_key_from_a_given_one(
        tmp_path: Path) -> None:
    given = run_key.checked(write_key(tmp_path / "robot_key", new_key()))
    assert given is not None
    first = run_key.prepare(tmp_path / "a", given, external_plant=False)
    second = run_key.prepare(tmp_path / "b", given, external_plant=False)
    assert first == tmp_path / "a" / run_key.GENERATED and second is not None
    keys = {read_key(given), read_key(first), read_key(second)}
    assert len(keys) == 3  # neither run signs with the given key nor with the other's
    run_key.discard(tmp_path / "a")
    assert given.exists() and not first.exists()


def test_a_run_key_is_the_hmac_of_the_nonce_under_the_root() -> None:
    root, nonce = CommandKey(bytes(range(32))), bytes(16)
    expected = hmac.new(bytes(range(32)), b"ductbot/run-key/v1\0" + nonce,
                        hashlib.sha256).digest()
    assert derive_run_key(root, nonce) == CommandKey(expected)
    assert derive_run_key(root, bytes([1] * 16)) != CommandKey(expected)
    with pytest.raises(ValueError, match="16 bytes"):
        derive_run_key(root, bytes(8))
