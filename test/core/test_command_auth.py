"""Authenticated torque commands (ductbot_control.core.command_auth), without ROS."""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import os
import struct
from pathlib import Path

import pytest

from ductbot_control.core.command_auth import (
    AUTHENTIC,
    CONTEXT,
    FORGED,
    REPLAYED,
    STATUS_TAG_KEY,
    TAG_BYTES,
    CommandFields,
    CommandKey,
    CommandSigner,
    CommandVerifier,
    new_key,
    read_key,
    status_authentic,
    status_payload,
    tag_status,
    write_key,
)

FIELDS = CommandFields(12, 340_000_000, "base_link", 0.25, -0.5, 0.3, -0.5, True, False)


def test_a_signed_command_verifies_and_its_counter_rises_by_one() -> None:
    key = new_key()
    signer, verifier = CommandSigner(key), CommandVerifier(key)
    tags = [signer.sign(FIELDS) for _ in range(3)]
    assert [c for c, _ in tags] == [1, 2, 3]
    assert all(len(t) == TAG_BYTES for _, t in tags)
    assert [verifier.verify(FIELDS, c, t) for c, t in tags] == [AUTHENTIC] * 3


def test_the_tag_is_truncated_hmac_sha256_over_the_documented_layout() -> None:
    raw = bytes(range(32))
    counter, tag = CommandSigner(CommandKey(raw)).sign(FIELDS)
    payload = (b"\x0c" + b"\0" * 7 + (340_000_000).to_bytes(8, "little")
               + (9).to_bytes(4, "little") + b"base_link"
               + struct.pack("<4d", 0.25, -0.5, 0.3, -0.5)
               + b"\x01\x00" + (1).to_bytes(8, "little"))
    assert counter == 1
    assert tag == hmac.new(raw, CONTEXT + payload, hashlib.sha256).digest()[:16]


@pytest.mark.parametrize("change", [
    {"left_nm": 0.2500000000000001}, {"right_nm": 0.5}, {"stamp_sec": 13},
    {"stamp_nanosec": 340_000_001}, {"frame_id": "odom"}, {"left_saturated": False},
    {"left_requested_nm": 0.31}, {"right_requested_nm": -0.4}, {"right_saturated": True}])
def test_any_changed_field_makes_the_tag_invalid(change: dict[str, object]) -> None:
    key = new_key()
    counter, tag = CommandSigner(key).sign(FIELDS)
    assert CommandVerifier(key).verify(dataclasses.replace(FIELDS, **change), counter,
                                       tag) == FORGED


def test_untagged_wrong_key_bad_length_and_changed_counter_are_forged() -> None:
    key = new_key()
    counter, tag = CommandSigner(key).sign(FIELDS)
    verifier = CommandVerifier(key)
    assert verifier.verify(FIELDS, 0, b"") == FORGED
    assert verifier.verify(FIELDS, counter, tag[:-1]) == FORGED
    assert verifier.verify(FIELDS, counter, tag + b"\0") == FORGED
    assert verifier.verify(FIELDS, counter + 1, tag) == FORGED
    other_counter, other_tag = CommandSigner(new_key()).sign(FIELDS)
    assert verifier.verify(FIELDS, other_counter, other_tag) == FORGED
    assert verifier.last_counter == 0
    assert verifier.verify(FIELDS, counter, tag) == AUTHENTIC


def test_a_replayed_or_reordered_command_is_refused() -> None:
    key = new_key()
    signer, verifier = CommandSigner(key), CommandVerifier(key)
    first, second = signer.sign(FIELDS), signer.sign(FIELDS)
    assert verifier.verify(FIELDS, *second) == AUTHENTIC
    assert verifier.verify(FIELDS, *first) == REPLAYED  # older than the last accepted
    assert verifier.verify(FIELDS, *second) == REPLAYED  # the same one again


def test_the_key_never_shows_in_its_repr() -> None:
    key = CommandKey(b"\xab" * 32)
    assert "ab" not in repr(key) and "secret" in repr(key)


def test_a_key_round_trips_through_a_0600_file(tmp_path: Path) -> None:
    key = new_key()
    path = write_key(tmp_path / "secrets" / "command_key", key)
    assert os.stat(path).st_mode & 0o777 == 0o600
    assert os.stat(path.parent).st_mode & 0o777 == 0o700
    assert read_key(path) == key
    with pytest.raises(FileExistsError):  # never overwrites
        write_key(path, new_key())


def test_bad_key_files_are_refused_naming_the_file_not_the_content(tmp_path: Path) -> None:
    good = write_key(tmp_path / "k", new_key())
    secret_text = good.read_text().strip()
    cases = {"missing": tmp_path / "none"}
    loose = tmp_path / "loose"
    loose.write_text(secret_text)
    loose.chmod(0o644)
    short = tmp_path / "short"
    short.write_text("abcd")
    short.chmod(0o600)
    garbage = tmp_path / "garbage"
    garbage.write_bytes(b"\xff" * 64)
    garbage.chmod(0o600)
    link = tmp_path / "link"
    link.symlink_to(good)
    cases.update(loose=loose, short=short, garbage=garbage, link=link, directory=tmp_path)
    for name, path in cases.items():
        with pytest.raises(ValueError, match="command key file") as exc:
            read_key(path)
        assert secret_text not in str(exc.value), name
        assert str(path) in str(exc.value), name


STATUS = ("platform_sim: command", 0, "finished", [("sim_time_s", "60.000"), ("finished", "True")])


def test_a_status_tagged_with_the_key_is_authentic_and_any_change_is_not() -> None:
    key = new_key()
    name, level, message, values = STATUS
    signed = [*values, (STATUS_TAG_KEY, tag_status(key, name, level, message, values))]
    assert status_authentic(key, name, level, message, signed)
    assert not status_authentic(new_key(), name, level, message, signed)  # another run's key
    assert not status_authentic(key, name, level, message, values)  # untagged
    assert not status_authentic(key, name, 2, message, signed)
    assert not status_authentic(key, name + "x", level, message, signed)
    assert not status_authentic(key, name, level, "running", signed)
    tampered = [("sim_time_s", "30.000"), *signed[1:]]
    assert not status_authentic(key, name, level, message, tampered)
    for bad in ("", "zz", "00" * 15, "00" * 16):
        assert not status_authentic(key, name, level, message, [*values, (STATUS_TAG_KEY, bad)])


def test_the_status_tag_is_not_a_command_tag() -> None:
    """Each message kind has its own HMAC context: a tag never verifies as the other kind."""
    key = new_key()
    name, level, message, values = STATUS
    payload = status_payload(name, level, message, values)
    assert key.tag(payload).hex() != tag_status(key, name, level, message, values)
