"""The frame ids of the topic contract (docs/interfaces.md, "Frame ids"), ROS-free.

A message in another frame than the one its subscriber expects is not used: its numbers mean
something else (a pose in ``map`` read as one in ``odom``, a rate about another axis), so it is
rejected and counted ``rejected_frame``, before any other check. The expected frames are node
parameters with these defaults (REP 105 and REP 145 names, the simulator's and the template
driver's), so a real driver that names its frames otherwise is configured, not patched.
Frame ids compare exactly (tf2 refuses a leading ``/`` too).
"""

from __future__ import annotations

from dataclasses import dataclass

ODOM_FRAME, MAP_FRAME, BASE_FRAME, IMU_FRAME = "odom", "map", "base_link", "imu_link"
RANGER_FRAME = "ultrasonic_{name}_link"  # one per ranger name (docs/robot.md renames them)
REJECTED_FRAME = "rejected_frame"


def ranger_frame(pattern: str, name: str) -> str:
    """The frame id of ranger ``name`` from ``pattern`` (``{name}`` replaced)."""
    return pattern.replace("{name}", name)


def checked_frame(key: str, frame_id: object) -> str:
    """``frame_id`` as a parameter value: a non-empty string without spaces or a leading
    ``/`` (ValueError naming ``key`` otherwise)."""
    if not isinstance(frame_id, str) or not frame_id or frame_id.startswith("/") \
            or any(c.isspace() for c in frame_id):
        raise ValueError(f"{key} must be a frame id (non-empty, no spaces, no leading '/'), "
                         f"got {frame_id!r}")
    return frame_id


@dataclass
class FrameCheck:
    """Counts the messages whose frame ids are not the expected ones (``rejected``)."""

    rejected: int = 0

    def admit(self, got: tuple[str, ...], expected: tuple[str, ...]) -> bool:
        """Whether ``got`` equals ``expected``, id by id (counted if not)."""
        if got != expected:
            self.rejected += 1
            return False
        return True
