"""The controller's odometry-link figures (rate, odometry age, command age), without ROS."""

from __future__ import annotations

import pytest

from ductbot_control.core.odometry_link import OdometryLink

WALL_S = 1.8e9  # a wall-clock epoch time [s]


def feed(link: OdometryLink, rate_hz: float, age_s: float, answer_s: float,
         seconds: float = 2.0, stamp0_s: float = WALL_S) -> float:
    """Odometry at ``rate_hz`` stamped ``age_s`` before arrival, answered ``answer_s`` later;
    returns the monotonic time of the last arrival."""
    n = round(seconds * rate_hz)
    for k in range(n):
        stamp = stamp0_s + k / rate_hz
        link.odometry(arrival_s=100.0 + k / rate_hz, stamp_s=stamp, wall_s=stamp + age_s)
        link.command(stamp, stamp + age_s + answer_s)
    return 100.0 + (n - 1) / rate_hz


def test_a_driver_at_the_declared_rate_with_fresh_stamps_gets_no_warning() -> None:
    link = OdometryLink(control_rate_hz=100.0)
    now = feed(link, 100.0, age_s=0.002, answer_s=0.001)
    values, warning = link.report(now)
    assert warning is None
    assert values["odom_rate_hz"] == "100.0" and values["control_rate_hz"] == "100"
    assert float(values["odom_age_p99_ms"]) == pytest.approx(2.0, abs=0.01)
    assert float(values["command_age_p99_ms"]) == pytest.approx(3.0, abs=0.01)


def test_half_rate_odometry_is_warned_about() -> None:
    link = OdometryLink(control_rate_hz=100.0)
    values, warning = link.report(feed(link, 50.0, age_s=0.002, answer_s=0.001))
    assert values["odom_rate_hz"] == "50.0"
    assert warning is not None and "odometry at 50 Hz, control_rate_hz 100" in warning


def test_old_stamps_eating_the_command_timeout_are_warned_about() -> None:
    link = OdometryLink(control_rate_hz=100.0, command_timeout_s=0.2)
    values, warning = link.report(feed(link, 100.0, age_s=0.09, answer_s=0.02))
    assert float(values["command_age_p99_ms"]) == pytest.approx(110.0, abs=0.01)
    assert warning is not None and "command age p99 110.0 ms" in warning


def test_sim_time_stamps_give_no_ages_and_no_rate_warning() -> None:
    link = OdometryLink(control_rate_hz=100.0)
    values, warning = link.report(feed(link, 300.0, age_s=WALL_S, answer_s=0.0, stamp0_s=0.0))
    assert warning is None  # lockstep runs as fast as the graph answers
    assert "odom_age_p99_ms" not in values and "command_age_p99_ms" not in values
    assert values["odom_rate_hz"] == "300.0"
