"""The duct localizer's input checks: stamps against its odometry clock in both directions,
values in range, a new start after a silence."""

from __future__ import annotations

import math

from ductbot_control.core.localizer_inputs import LocalizerInputs

S = 10**9  # ns per s


def test_stamps_off_the_odometry_clock_are_rejected_both_ways() -> None:
    inputs = LocalizerInputs(first_dt_s=0.01, future_tolerance_s=1.0)
    assert inputs.imu(-1, 0.0) is False and inputs.range_stamp(-1) is False
    assert inputs.odometry(10 * S, (0.0,), 0.1, 0.0, now_s=0.0)
    assert inputs.imu(10 * S + S // 2, 0.0) and inputs.range_stamp(10 * S - S // 2)
    for stamp_ns in (12 * S, 8 * S):  # 2 s ahead, 2 s behind
        assert not inputs.imu(stamp_ns, 0.0) and not inputs.range_stamp(stamp_ns)
    assert inputs.counts == {"rejected_out_of_range": 0, "rejected_imu": 3,
                             "rejected_range_stamps": 3}
    assert not inputs.odometry(12 * S, (0.0,), 0.1, 0.0, now_s=0.1)
    assert not inputs.odometry(10 * S, (0.0,), 0.1, 0.0, now_s=0.1)
    assert (inputs.gate.counts["rejected_future"], inputs.gate.counts["rejected_stale"]) == (1, 1)


def test_values_no_sensor_gives_are_rejected() -> None:
    inputs = LocalizerInputs(first_dt_s=0.01)
    assert not inputs.odometry(S, (math.nan,), 0.1, 0.0, now_s=0.0)
    assert not inputs.odometry(S, (1e308,), 1e308, 0.0, now_s=0.0)
    assert not inputs.odometry(S, (0.0,), 0.1, -50.0, now_s=0.0)
    assert not inputs.imu(S, math.inf) and not inputs.imu(S, 50.0)
    assert inputs.gate.counts["rejected_nonfinite"] == 1
    assert inputs.counts["rejected_out_of_range"] == 2 and inputs.counts["rejected_imu"] == 2


def test_after_a_silence_the_next_odometry_is_a_new_start() -> None:
    inputs = LocalizerInputs(first_dt_s=0.01, future_tolerance_s=1.0)
    assert inputs.odometry(100 * S, (0.0,), 0.0, 0.0, now_s=0.0)
    inputs.poll(now_s=1.5)  # a driver restarted on a new clock
    assert inputs.imu(S, 0.0) and inputs.odometry(S, (0.0,), 0.0, 0.0, now_s=1.6)
    assert inputs.gate.counts["stale_odom_events"] == 1
