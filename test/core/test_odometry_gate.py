"""The tracking controller's pure odometry gating."""

from __future__ import annotations

import pytest

from ductbot_control.core.odometry_gate import (
    ANSWER,
    REJECTED_FUTURE,
    REJECTED_NO_REFERENCE,
    REJECTED_NONFINITE,
    REJECTED_OUT_OF_RANGE,
    REJECTED_STALE,
    REJECTED_UNCONFIRMED,
    OdometryGate,
    in_range,
)

PERIOD_NS = 10_000_000


def gate() -> OdometryGate:
    return OdometryGate(first_dt_s=0.01, timeout_s=0.5, future_tolerance_s=0.5)


def test_first_sample_uses_the_nominal_period_then_stamp_differences() -> None:
    g = gate()
    assert g.offer(PERIOD_NS, True, True, now_s=0.0) == (ANSWER, 0.01)
    verdict, dt_s = g.offer(3 * PERIOD_NS, True, True, now_s=0.01)
    assert verdict == ANSWER and dt_s == pytest.approx(0.02)
    assert g.counts[ANSWER] == 2 and g.rejected == 0


@pytest.mark.parametrize("stamp_ns, finite, reference, verdict", [
    (5 * PERIOD_NS, True, True, REJECTED_STALE),            # same stamp as the last answer
    (4 * PERIOD_NS, True, True, REJECTED_STALE),            # older
    (5 * PERIOD_NS + 500_000_001, True, True, REJECTED_FUTURE),
    (1_797_398_580_881_000_000, True, True, REJECTED_FUTURE),  # wall clock on sim time
    (6 * PERIOD_NS, False, True, REJECTED_NONFINITE),
    (6 * PERIOD_NS, True, False, REJECTED_NO_REFERENCE),
])
def test_rejections_are_counted_and_keep_the_clock(stamp_ns: int, finite: bool,
                                                    reference: bool, verdict: str) -> None:
    g = gate()
    g.offer(5 * PERIOD_NS, True, True, now_s=0.0)
    assert g.offer(stamp_ns, finite, reference, now_s=0.01) == (verdict, 0.0)
    assert g.counts[verdict] == 1 and g.rejected == 1
    assert g.last_stamp_ns == 5 * PERIOD_NS
    assert g.offer(6 * PERIOD_NS, True, True, now_s=0.02)[0] == ANSWER  # the true next sample


@pytest.mark.parametrize("twist, plausible", [
    ((0.05, 0.0, 0.1), True), ((10.0, -10.0, 35.0), True),  # at the bounds
    ((50.0, 0.0, 0.0), False), ((0.0, -1e308, 0.0), False), ((0.0, 0.0, -50.0), False),
])
def test_an_impossible_twist_is_rejected_and_keeps_the_clock(
        twist: tuple[float, float, float], plausible: bool) -> None:
    """A finite speed or yaw rate no duct robot reaches (a rogue's or a broken driver's
    odometry) is not steered by: counted, answered with zero torque, the clock kept."""
    assert in_range(*twist) is plausible
    g = gate()
    g.offer(5 * PERIOD_NS, True, True, now_s=0.0)
    verdict, _ = g.offer(6 * PERIOD_NS, True, True, 0.01, in_range(*twist))
    assert verdict == (ANSWER if plausible else REJECTED_OUT_OF_RANGE)
    assert g.last_stamp_ns == (6 if plausible else 5) * PERIOD_NS


def test_stale_odometry_is_one_event_and_the_gate_restarts() -> None:
    g = gate()
    assert not g.poll(now_s=10.0)  # nothing accepted yet: nothing to time out
    g.offer(5 * PERIOD_NS, True, True, now_s=0.0)
    assert not g.poll(now_s=0.5)
    assert g.poll(now_s=0.51) and g.stale
    assert not g.poll(now_s=2.0)
    assert g.counts["stale_odom_events"] == 1
    # a plant restarted on a new clock: its first sample is answered with zero torque, its
    # second, continuing the first, is taken as a new start with the nominal period
    assert g.offer(PERIOD_NS, True, True, now_s=3.0) == (REJECTED_UNCONFIRMED, 0.0)
    assert g.stale
    assert g.offer(2 * PERIOD_NS, True, True, now_s=3.01) == (ANSWER, 0.01)
    assert not g.stale and g.last_stamp_ns == 2 * PERIOD_NS


def test_after_a_timeout_the_clock_before_it_continues_at_once() -> None:
    """A starved graph (no sample for longer than the timeout, then the same clock goes on)
    restarts on its first sample."""
    g = gate()
    g.offer(5 * PERIOD_NS, True, True, now_s=0.0)
    assert g.poll(now_s=0.6)
    assert g.offer(6 * PERIOD_NS, True, True, now_s=0.61) == (ANSWER, 0.01)


def test_after_a_timeout_one_sample_far_ahead_does_not_take_the_clock() -> None:
    """A rogue's sample an hour ahead, right after a timeout, is refused, and the true
    clock's samples are taken from the second one on (before the fix the rogue's became the
    clock and every true sample was refused as stale until the next timeout)."""
    g = gate()
    g.offer(5 * PERIOD_NS, True, True, now_s=0.0)
    assert g.poll(now_s=0.6)
    hour_ns = 3_600_000_000_000
    assert g.offer(5 * PERIOD_NS + hour_ns, True, True, now_s=0.61)[0] == REJECTED_UNCONFIRMED
    true_ns = 5 * PERIOD_NS + 700_000_000  # the true clock went on 0.7 s, beyond the tolerance
    assert g.offer(true_ns, True, True, now_s=0.62)[0] == REJECTED_UNCONFIRMED
    assert g.offer(true_ns + PERIOD_NS, True, True, now_s=0.63) == (ANSWER, 0.01)
    assert g.offer(true_ns + 2 * PERIOD_NS, True, True, now_s=0.64)[0] == ANSWER
    assert g.counts[REJECTED_UNCONFIRMED] == 2 and g.last_stamp_ns == true_ns + 2 * PERIOD_NS


def test_rejected_samples_do_not_feed_the_timeout() -> None:
    g = gate()
    g.offer(5 * PERIOD_NS, True, True, now_s=0.0)
    g.offer(6 * PERIOD_NS, False, True, now_s=0.4)  # non-finite
    assert g.poll(now_s=0.6)


def test_a_negative_stamp_is_stale_even_as_the_first_sample() -> None:
    g = gate()
    assert g.offer(-1_000_000_000, True, True, now_s=0.0) == (REJECTED_STALE, 0.0)
    assert g.last_stamp_ns is None
    assert g.offer(PERIOD_NS, True, True, now_s=0.01) == (ANSWER, 0.01)
