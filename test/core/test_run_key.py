"""The run's command key (ductbot_bringup.graph.run_key), without ROS."""

from __future__ import annotations

from pathlib import Path

from ductbot_bringup.graph import run_key
from ductbot_control.core.command_auth import new_key, read_key, write_key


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


def test_a_given_key_is_used_as_is_and_kept(tmp_path: Path) -> None:
    given = run_key.checked(write_key(tmp_path / "robot_key", new_key()))
    assert given is not None and given.is_absolute()
    for external in (True, False):
        assert run_key.prepare(tmp_path / "run", given, external) == given
    run_key.discard(tmp_path / "run")
    assert given.exists() and not (tmp_path / "run" / run_key.GENERATED).exists()
