"""The simulator's pure safety state machines: command checks, lockstep gate, watchdog."""

from __future__ import annotations

import math

import pytest

from ductbot_control.core.frames import REJECTED_FRAME
from ductbot_sim.core.command_gate import (
    ACCEPTED,
    ADVANCE,
    FINAL_ANSWER,
    REJECTED_FUTURE,
    REJECTED_NONFINITE,
    REJECTED_OUT_OF_RANGE,
    REJECTED_STALE,
    CommandChecker,
    DeadlineCounter,
    LockstepGate,
    Watchdog,
)

NOW_NS = 5_000_000_000
WALL_CLOCK_NS = 1_797_398_580_881_000_000  # a wall-clock stamp (2026) on a sim-time plant


def checker() -> CommandChecker:
    return CommandChecker(tau_max_nm=0.95, stale_after_ns=200_000_000,
                          future_tolerance_ns=50_000_000)


@pytest.mark.parametrize("tau, stamp_ns, verdict", [
    ((0.5, -0.5), NOW_NS, ACCEPTED),
    ((0.95, -0.95), NOW_NS, ACCEPTED),                      # exactly at the limit
    ((math.nan, 0.0), NOW_NS, REJECTED_NONFINITE),
    ((0.0, -math.inf), NOW_NS, REJECTED_NONFINITE),
    ((0.9501, 0.0), NOW_NS, REJECTED_OUT_OF_RANGE),
    ((0.0, -1e300), NOW_NS, REJECTED_OUT_OF_RANGE),
    ((0.1, 0.1), NOW_NS + 50_000_000, ACCEPTED),            # at the future tolerance
    ((0.1, 0.1), NOW_NS + 50_000_001, REJECTED_FUTURE),
    ((0.1, 0.1), NOW_NS + 3_600_000_000_000, REJECTED_FUTURE),  # 1 h ahead
    ((0.1, 0.1), WALL_CLOCK_NS, REJECTED_FUTURE),
    ((0.1, 0.1), NOW_NS - 200_000_000, ACCEPTED),           # at the stale bound
    ((0.1, 0.1), NOW_NS - 200_000_001, REJECTED_STALE),
    ((0.1, 0.1), -1_000_000_000, REJECTED_STALE),           # a negative stamp
])
def test_checker_verdicts(tau: tuple[float, float], stamp_ns: int, verdict: str) -> None:
    c = checker()
    assert c.check(tau, stamp_ns, NOW_NS, "base_link") == verdict
    expected = {} if verdict == ACCEPTED else {verdict: 1}
    assert {k: v for k, v in c.counts.items() if v} == expected
    assert c.rejected == (verdict != ACCEPTED)


def test_checker_counts_each_rejection_once_by_its_first_reason() -> None:
    c = checker()
    c.check((math.nan, 5.0), WALL_CLOCK_NS, NOW_NS, "x")  # the frame wins over everything
    c.check((math.nan, 5.0), WALL_CLOCK_NS, NOW_NS, "base_link")  # then non-finite
    c.check((5.0, 0.0), WALL_CLOCK_NS, NOW_NS, "base_link")  # out of range wins over the stamp
    c.reject(REJECTED_STALE)
    assert c.counts == {REJECTED_FRAME: 1, REJECTED_NONFINITE: 1, REJECTED_OUT_OF_RANGE: 1,
                        REJECTED_STALE: 1, REJECTED_FUTURE: 0}


@pytest.mark.parametrize("frame_id", ["", "odom", "/base_link", "base_link ", "x" * 300])
def test_a_command_in_another_frame_is_rejected_as_such(frame_id: str) -> None:
    c = checker()
    assert c.check((0.1, 0.1), NOW_NS, NOW_NS, frame_id) == REJECTED_FRAME
    assert c.rejected == 1 == c.counts[REJECTED_FRAME]


def test_a_driver_expecting_another_frame_is_configured() -> None:
    c = CommandChecker(0.95, 200_000_000, 50_000_000, frame_id="chassis")
    assert c.check((0.1, 0.1), NOW_NS, NOW_NS, "chassis") == ACCEPTED
    assert c.check((0.1, 0.1), NOW_NS, NOW_NS, "base_link") == REJECTED_FRAME


def test_lockstep_gate_advances_only_on_the_awaited_stamp() -> None:
    gate = LockstepGate(timeout_s=1.0)
    gate.published(10, now_s=0.0)
    assert gate.offer(9) == REJECTED_STALE
    assert gate.offer(11) == REJECTED_FUTURE
    assert gate.offer(10) == ADVANCE
    assert gate.offer(10) == REJECTED_STALE  # a duplicate answer: the step is done
    assert gate.awaiting_ns is None


def test_the_answer_to_the_final_odometry_is_no_rejection() -> None:
    gate = LockstepGate(timeout_s=1.0)
    gate.published(10, now_s=0.0)
    assert gate.offer(10) == ADVANCE
    gate.finished(20)
    assert gate.offer(20) == FINAL_ANSWER
    assert gate.offer(19) == REJECTED_STALE
    assert gate.offer(21) == REJECTED_FUTURE
    assert not gate.timed_out(now_s=100.0)  # nothing is awaited after the finish


def test_lockstep_gate_times_out_once_and_counts_a_miss() -> None:
    gate = LockstepGate(timeout_s=1.0)
    gate.published(10, now_s=5.0)
    assert not gate.timed_out(now_s=6.0)
    assert gate.timed_out(now_s=6.01)
    assert not gate.timed_out(now_s=7.5)
    assert gate.misses == 1
    assert gate.offer(10) == REJECTED_STALE  # the late answer no longer advances


def test_watchdog_trips_after_the_timeout_and_recovers_on_a_command() -> None:
    dog = Watchdog(timeout_s=0.2)
    assert not dog.poll(now_s=100.0)  # not started: never trips
    dog.start(now_s=0.0)
    assert not dog.poll(now_s=0.2)
    assert dog.poll(now_s=0.25) and dog.active and dog.trips == 1
    assert not dog.poll(now_s=0.5)  # already active: no second trip
    assert dog.feed(now_s=1.25) and not dog.active
    assert dog.active_time_s(now_s=2.0) == pytest.approx(1.0)
    assert dog.trip(now_s=3.0) and dog.trips == 2
    assert dog.active_time_s(now_s=3.5) == pytest.approx(1.5)
    assert not dog.trip(now_s=3.6)


def test_deadline_counter_counts_steps_more_than_a_period_late() -> None:
    d = DeadlineCounter(period_s=0.01)
    for k, now_s in enumerate([1.0, 1.01, 1.025, 1.031, 1.07]):
        d.step(k, now_s)
    # due times 1.00, 1.01, 1.02, 1.03, 1.04: only the last is more than 10 ms late
    assert d.misses == 1
    assert d.worst_lateness_s == pytest.approx(0.03)


def test_sequence_gaps_count_commands_that_never_arrived() -> None:
    from ductbot_control.core.sequence_gaps import SequenceGaps

    gaps = SequenceGaps()
    for sequence in (3, 4, 7, 8, 12):
        gaps.seen(sequence, publishers=1)
    assert (gaps.before_first, gaps.lost, gaps.measured) == (2, 5, True)
    gaps.seen(3, publishers=2)  # a second publisher: numbers interleave, no longer measured
    gaps.seen(20, publishers=1)
    assert (gaps.lost, gaps.measured) == (5, False)
