"""The duct localizer's input checks: frame ids, stamps against its odometry clock in both
directions, values in range, a new start after a silence."""

from __future__ import annotations

import math

from ductbot_control.core.localizer_inputs import LocalizerFrames, LocalizerInputs

S = 10**9  # ns per s
OK = ("odom", "base_link")  # the contract's odometry frames (header, child)
IMU, LEFT = "imu_link", "ultrasonic_left_link"


def test_stamps_off_the_odometry_clock_are_rejected_both_ways() -> None:
    inputs = LocalizerInputs(first_dt_s=0.01, ranger_names=("left",), future_tolerance_s=1.0)
    assert inputs.imu(-1, IMU, 0.0) is False and inputs.range_stamp(0, -1, LEFT) is False
    assert inputs.odometry(10 * S, OK, (0.0,), 0.1, 0.0, now_s=0.0)
    assert inputs.imu(10 * S + S // 2, IMU, 0.0) and inputs.range_stamp(0, 10 * S - S // 2, LEFT)
    for stamp_ns in (12 * S, 8 * S):  # 2 s ahead, 2 s behind
        assert not inputs.imu(stamp_ns, IMU, 0.0) and not inputs.range_stamp(0, stamp_ns, LEFT)
    assert inputs.counts == {"rejected_frame": 0, "rejected_imu": 3, "rejected_range_stamps": 3}
    assert not inputs.odometry(12 * S, OK, (0.0,), 0.1, 0.0, now_s=0.1)
    assert not inputs.odometry(10 * S, OK, (0.0,), 0.1, 0.0, now_s=0.1)
    assert (inputs.gate.counts["rejected_future"], inputs.gate.counts["rejected_stale"]) == (1, 1)


def test_values_no_sensor_gives_are_rejected() -> None:
    inputs = LocalizerInputs(first_dt_s=0.01)
    assert not inputs.odometry(S, OK, (math.nan,), 0.1, 0.0, now_s=0.0)
    assert not inputs.odometry(S, OK, (1e308,), 1e308, 0.0, now_s=0.0)
    assert not inputs.odometry(S, OK, (0.0,), 0.1, -50.0, now_s=0.0)
    assert not inputs.imu(S, IMU, math.inf) and not inputs.imu(S, IMU, 50.0)
    assert inputs.gate.counts["rejected_nonfinite"] == 1
    assert inputs.gate.counts["rejected_out_of_range"] == 2 and inputs.counts["rejected_imu"] == 2


def test_a_wrong_frame_id_is_its_own_rejection_before_any_other_check() -> None:
    inputs = LocalizerInputs(first_dt_s=0.01, ranger_names=("left", "right"))
    for frames in (("map", "base_link"), ("odom", ""), ("/odom", "base_link"),
                   ("base_link", "odom")):
        assert not inputs.odometry(S, frames, (0.0,), 0.1, 0.0, now_s=0.0)
    assert not inputs.imu(S, "base_link", math.nan)  # the frame is checked first
    assert not inputs.range_stamp(1, S, LEFT)  # the left ranger's frame on the right's topic
    assert inputs.counts["rejected_frame"] == 6
    assert inputs.counts["rejected_imu"] == 0 and inputs.gate.counts["rejected_nonfinite"] == 0
    assert inputs.odometry(S, OK, (0.0,), 0.1, 0.0, now_s=0.0)  # the gate saw none of them
    assert inputs.range_stamp(1, S, "ultrasonic_right_link")


def test_a_driver_with_other_frame_names_is_configured_not_rejected() -> None:
    frames = LocalizerFrames(odom="wheel_odom", base="chassis", imu="gyro", ranger="sonar_{name}")
    inputs = LocalizerInputs(first_dt_s=0.01, ranger_names=("left",), frames=frames)
    assert inputs.odometry(S, ("wheel_odom", "chassis"), (0.0,), 0.1, 0.0, now_s=0.0)
    assert inputs.imu(S, "gyro", 0.0) and inputs.range_stamp(0, S, "sonar_left")
    assert not inputs.odometry(2 * S, OK, (0.0,), 0.1, 0.0, now_s=0.0)
    assert inputs.counts["rejected_frame"] == 1


def test_after_a_silence_the_next_odometry_is_a_new_start() -> None:
    inputs = LocalizerInputs(first_dt_s=0.01, future_tolerance_s=1.0)
    assert inputs.odometry(100 * S, OK, (0.0,), 0.0, 0.0, now_s=0.0)
    inputs.poll(now_s=1.5)  # a driver restarted on a new clock: taken from its second sample
    assert inputs.imu(S, IMU, 0.0) and not inputs.odometry(S, OK, (0.0,), 0.0, 0.0, now_s=1.6)
    assert inputs.odometry(2 * S, OK, (0.0,), 0.0, 0.0, now_s=1.61)
    assert inputs.gate.counts["rejected_unconfirmed"] == 1
    assert inputs.gate.counts["stale_odom_events"] == 1
