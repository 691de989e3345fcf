"""The contract's frame ids: exact matches counted when wrong, and frame-id parameters."""

from __future__ import annotations

import pytest

from ductbot_control.core.frames import RANGER_FRAME, FrameCheck, checked_frame, ranger_frame


def test_a_wrong_frame_id_is_counted_and_a_right_one_is_not() -> None:
    check = FrameCheck()
    expected = ("odom", "base_link")
    assert check.admit(("odom", "base_link"), expected)
    for got in (("map", "base_link"), ("odom", ""), ("/odom", "base_link"), ("odom ", "base_link"),
                ("base_link", "odom")):
        assert not check.admit(got, expected), got
    assert check.rejected == 5


def test_ranger_frames_follow_the_robot_file_names() -> None:
    assert ranger_frame(RANGER_FRAME, "front_left") == "ultrasonic_front_left_link"
    assert ranger_frame("sonar_{name}", "left") == "sonar_left"


@pytest.mark.parametrize("value", ["", "/odom", "my frame", None, 3])
def test_a_frame_id_parameter_must_be_a_frame_id(value: object) -> None:
    with pytest.raises(ValueError, match="frame_ids.imu must be a frame id"):
        checked_frame("frame_ids.imu", value)
    assert checked_frame("frame_ids.imu", "imu_link") == "imu_link"
