"""Which measured arm state the tracking controller's feed-forward uses for an odometry sample.

ROS-free (the node converts messages and calls these). The arm state (θ, θ̇, F_s:
:class:`ductbot_control.core.arm_feedforward.ArmMeasurement`) arrives on its own topic; the
feed-forward of the odometry sample stamped t uses the arm sample stamped exactly t (the
simulator, and a driver that samples the arm encoder and motor current with the wheels, stamp
both alike). Rules (docs/interfaces.md, "Arm state"):

* an arm sample with a non-finite field, a field out of :data:`LIMITS` (a negative force, a
  value no arm reaches) or a stamp that is negative or more than ``future_tolerance_s`` after
  the latest odometry the controller answered is rejected and counted (``arm_rejected``);
* odometry whose arm sample is already there is answered at once (``arm_used``);
* while an arm-state publisher is matched, odometry without its arm sample waits for it
  (:meth:`ArmStateLink.wait`); it is answered without the feed-forward (``arm_missing``) when a
  newer arm sample or a newer odometry sample arrives first, or after ``wait_s``;
* without a publisher it is answered at once without the feed-forward (``arm_missing``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ductbot_control.core.arm_feedforward import ArmMeasurement

__all__ = ["ArmStateLink", "Waiting"]

_KEPT = 100  # arm samples kept (by stamp)
# accepted ranges of (angle [rad], rate [rad/s], normal force [N]): generous physical bounds
LIMITS = ((-2.0 * math.pi, 2.0 * math.pi), (-100.0, 100.0), (0.0, 1e4))


@dataclass
class Waiting:
    """An accepted odometry sample waiting for its arm sample: stamp, what the node needs to
    answer it later (``payload``) and when it started waiting (monotonic [s])."""

    stamp_ns: int
    payload: Any
    since_s: float


@dataclass
class ArmStateLink:
    """Arm samples by stamp, the odometry sample waiting for one, and the counts."""

    wait_s: float
    future_tolerance_s: float = math.inf
    samples: dict[int, ArmMeasurement] = field(default_factory=dict)
    waiting: Waiting | None = None
    counts: dict[str, int] = field(default_factory=lambda: {
        "arm_used": 0, "arm_missing": 0, "arm_rejected": 0})

    def offer(self, stamp_ns: int, angle_rad: float, rate_radps: float, force_n: float,
              latest_ns: int | None = None) -> Waiting | None:
        """Store an arm sample; returns the waiting odometry it resolves (its own or a newer
        stamp: answer it now, :meth:`take`), else None. ``latest_ns``: the stamp of the latest
        answered odometry (the controller's time), None before the first."""
        values = (angle_rad, rate_radps, force_n)
        in_range = all(lo <= v <= hi for v, (lo, hi) in zip(values, LIMITS, strict=True))
        future = latest_ns is not None and stamp_ns - latest_ns > self.future_tolerance_s * 1e9
        if not in_range or stamp_ns < 0 or future:  # NaN fails every comparison
            self.counts["arm_rejected"] += 1
            return None
        self.samples[stamp_ns] = ArmMeasurement(*values)
        while len(self.samples) > _KEPT:
            self.samples.pop(next(iter(self.samples)))
        if self.waiting is not None and stamp_ns >= self.waiting.stamp_ns:
            return self.waiting
        return None

    def take(self, stamp_ns: int) -> ArmMeasurement | None:
        """The arm sample for the odometry stamped ``stamp_ns`` (counted used / missing); clears
        a waiting sample of that stamp."""
        if self.waiting is not None and self.waiting.stamp_ns == stamp_ns:
            self.waiting = None
        arm = self.samples.get(stamp_ns)
        self.counts["arm_used" if arm is not None else "arm_missing"] += 1
        return arm

    def has(self, stamp_ns: int) -> bool:
        """Whether the arm sample stamped ``stamp_ns`` is there."""
        return stamp_ns in self.samples

    def wait(self, stamp_ns: int, payload: Any, now_s: float) -> Waiting | None:
        """Let the odometry stamped ``stamp_ns`` wait; returns the one that waited before it
        (its arm sample never came: answer it now without, :meth:`take`), else None."""
        previous = self.waiting
        self.waiting = Waiting(stamp_ns, payload, now_s)
        return previous

    def overdue(self, now_s: float) -> Waiting | None:
        """The waiting odometry once it has waited ``wait_s`` (answer it without), else None."""
        if self.waiting is not None and now_s - self.waiting.since_s >= self.wait_s:
            return self.waiting
        return None
