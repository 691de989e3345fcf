"""The /clock watch: negative, backwards and absurdly far stamps are refused and counted; a
silence of the clock lets a restarted one in."""

from __future__ import annotations

from ductbot_control.core.clock_watch import ClockWatch

S = 10**9
HOUR_NS = 3_600 * S


def test_a_monotonic_clock_is_taken_step_by_step() -> None:
    watch = ClockWatch(max_step_s=10.0)
    assert all(watch.offer(k * 10_000_000, now_s=k * 0.001) for k in range(100))
    assert watch.offer(99 * 10_000_000, now_s=0.2)  # the same stamp again: no step back
    assert watch.rejected == 0


def test_bad_stamps_are_refused_and_counted_by_kind() -> None:
    watch = ClockWatch(max_step_s=10.0)
    assert watch.offer(5 * S, now_s=0.0)
    for stamp_ns in (-1, -HOUR_NS):
        assert not watch.offer(stamp_ns, now_s=0.1)
    for stamp_ns in (5 * S - 1, 0):
        assert not watch.offer(stamp_ns, now_s=0.1)
    for stamp_ns in (5 * S + HOUR_NS, 1_797_398_580_881_000_000, 15 * S + 1):
        assert not watch.offer(stamp_ns, now_s=0.1)
    assert watch.counts == {"clock_negative": 2, "clock_backwards": 2, "clock_jumps": 3,
                            "clock_restarts": 0}
    assert watch.last_ns == 5 * S and watch.offer(15 * S, now_s=0.2)  # at the bound: taken
    assert watch.rejected == 7


def test_a_restarted_clock_is_taken_after_a_silence_only() -> None:
    watch = ClockWatch(max_step_s=10.0, restart_after_s=10.0)
    assert watch.offer(100 * S, now_s=0.0)
    assert not watch.offer(S, now_s=9.0)  # a lockstep pause is no restart
    assert watch.offer(S, now_s=10.5)
    assert watch.counts["clock_restarts"] == 1 and watch.counts["clock_backwards"] == 1
    assert not watch.offer(-S, now_s=30.0)  # never a negative one
