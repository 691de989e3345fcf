"""The one-commander rule (ductbot_sim.core.commander), without ROS."""

from __future__ import annotations

import pytest

from ductbot_control.core.command_auth import AUTHENTIC, FORGED, REPLAYED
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


def test_with_a_key_only_authentic_commands_pass_and_a_foreign_node_is_only_named() -> None:
    guard = CommanderGuard("/tracking_controller", authenticated=True)
    guard.update(["/tracking_controller", "/rogue"])
    assert guard.state == FOREIGN and not guard.blocked
    assert guard.admit(AUTHENTIC)
    assert [guard.admit(FORGED) for _ in range(1000)] == [False] * 1000
    assert not guard.admit(REPLAYED)
    assert (guard.rejected_foreign, guard.rejected_replayed) == (1000, 1)
    level, message = guard.status()
    assert level == "WARN" and "/rogue" in message and "commander's applied" in message


def test_with_a_key_a_duplicate_commander_still_blocks_everything() -> None:
    guard = CommanderGuard("/tracking_controller", authenticated=True)
    guard.update(["/tracking_controller", "/tracking_controller"])
    assert guard.blocked and not guard.admit(AUTHENTIC) and guard.status()[0] == "ERROR"
    guard.update(["/tracking_controller"])
    assert not guard.blocked and guard.admit(AUTHENTIC)


def test_an_authenticated_guard_refuses_to_decide_without_a_verdict() -> None:
    with pytest.raises(ValueError, match="verdict"):
        CommanderGuard("/tracking_controller", authenticated=True).admit()


def test_without_a_key_a_foreign_publisher_blocks() -> None:
    guard = CommanderGuard("/tracking_controller")
    guard.update(["/tracking_controller", "/rogue"])
    assert guard.blocked
