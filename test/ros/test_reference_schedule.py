"""Which /reference/state samples the reference publisher owes at each wake-up."""

from __future__ import annotations

from ductbot_control.reference_publisher_node import MAX_CATCH_UP_PERIODS, periods_to_publish


def test_first_wake_up_publishes_the_current_period_only() -> None:
    assert list(periods_to_publish(None, 0)) == [0]
    assert list(periods_to_publish(None, 57)) == [57]


def test_every_period_crossed_since_the_last_is_published_once() -> None:
    assert list(periods_to_publish(4, 5)) == [5]
    assert list(periods_to_publish(4, 8)) == [5, 6, 7, 8]  # /clock jumped 4 periods
    assert list(periods_to_publish(8, 8)) == []  # same period: nothing new


def test_time_going_back_or_jumping_far_restarts_at_the_current_period() -> None:
    assert list(periods_to_publish(100, 3)) == [3]  # a replay looped
    far = 10 + MAX_CATCH_UP_PERIODS + 1
    assert list(periods_to_publish(10, far)) == [far]
    assert len(periods_to_publish(10, 10 + MAX_CATCH_UP_PERIODS)) == MAX_CATCH_UP_PERIODS
