"""The one-commander rule (ductbot_sim.core.commander), without ROS."""

from __future__ import annotations

import pytest

from ductbot_sim.core.commander import DUPLICATE, FOREIGN, OK, CommanderGuard, qualified_name


def test_only_the_commander_publishing_admits_its_commands() -> None:
    guard = CommanderGuard("/tracking_controller")
    assert guard.update(["/tracking_controller"])
    assert guard.state == OK and guard.admit() and guard.rejected_foreign == 0
    assert guard.status()[0] == "OK"


def test_a_foreign_publisher_blocks_and_counts_every_command_and_is_named() -> None:
    guard = CommanderGuard("/tracking_controller")
    guard.update(["/tracking_controller", "/rogue"])
    assert guard.state == FOREIGN
    assert [guard.admit() for _ in range(1000)] == [False] * 1000
    assert guard.rejected_foreign == 1000
    level, message = guard.status()
    assert level == "WARN" and "/rogue" in message


def test_two_commanders_are_an_error_until_one_is_gone_then_recovery() -> None:
    guard = CommanderGuard("/tracking_controller")
    guard.update(["/tracking_controller", "/tracking_controller"])
    assert guard.state == DUPLICATE and not guard.admit()
    assert guard.status()[0] == "ERROR" and guard.rejected_foreign == 0
    assert guard.update(["/tracking_controller"])
    assert guard.admit() and guard.status()[0] == "OK"


def test_no_publisher_yet_is_ok_and_an_unchanged_graph_is_not_a_change() -> None:
    guard = CommanderGuard("/tracking_controller")
    assert not guard.update([]) and guard.state == OK
    guard.update(["/b", "/tracking_controller"])
    assert not guard.update(["/tracking_controller", "/b"])  # order does not matter


def test_an_empty_commander_turns_the_rule_off() -> None:
    guard = CommanderGuard("")
    guard.update(["/a", "/b", "/b"])
    assert guard.admit() and guard.foreign == () and guard.status()[0] == "OK"


@pytest.mark.parametrize("bad", ["tracking_controller", "/"])
def test_a_commander_name_must_be_fully_qualified(bad: str) -> None:
    with pytest.raises(ValueError, match="fully qualified"):
        CommanderGuard(bad)


def test_qualified_name() -> None:
    assert qualified_name("/", "tracking_controller") == "/tracking_controller"
    assert qualified_name("/robot1", "tracking_controller") == "/robot1/tracking_controller"
