"""The duct localizer's input checks, ROS-free: which odometry, gyro and range samples it uses.

The localizer runs on its wheel odometry's clock: its time is the stamp of the latest accepted
odometry sample. Every input is untrusted and checked against that time in both directions
(docs/interfaces.md, "duct_localizer"):

- odometry: :class:`ductbot_control.core.odometry_gate.OdometryGate` (``rejected_nonfinite``,
  ``rejected_stale``: a negative stamp or one not after the latest, ``rejected_future``: more
  than ``future_tolerance_s`` after it; no accepted sample for ``timeout_s`` of wall time and
  the next one that continues a clock is a new start, e.g. a driver restarted on a new clock,
  others ``rejected_unconfirmed``; its
  ``rejected_out_of_range``: a speed or yaw rate beyond its bounds, a value no duct robot
  reaches; one such sample fed to the filter would leave its estimate non-finite for good);
- gyro: ``rejected_imu`` for a non-finite or out-of-range rate or a stamp off the clock:
  negative, or more than ``future_tolerance_s`` ahead of or behind the latest odometry (ahead,
  it would wait in the buffer for an odometry sample that never comes; behind, no step is
  left that could use it);
- ranges: ``rejected_range_stamps`` for a stamp off the clock (the same reasons; one behind by
  less is fused late, counted ``late_readings`` by the node); the reading itself (NaN, +-inf
  "no echo / too close", a value the gate refuses) is judged and counted by the filter when
  it is fused;
- every input first: ``rejected_frame`` for a frame id other than the contract's
  (:class:`LocalizerFrames`, ductbot_control.core.frames): odometry in ``odom`` with child
  ``base_link``, the gyro in ``imu_link``, ranger ``<name>`` in ``ultrasonic_<name>_link``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ductbot_control.core.frames import (
    BASE_FRAME,
    IMU_FRAME,
    ODOM_FRAME,
    RANGER_FRAME,
    REJECTED_FRAME,
    ranger_frame,
)
from ductbot_control.core.odometry_gate import ANSWER, MAX_RATE_RADPS, OdometryGate, in_range

FUTURE_TOLERANCE_S = 1.0  # largest stamp step ahead of the latest odometry [s]

COUNTERS = (REJECTED_FRAME, "rejected_imu", "rejected_range_stamps")


@dataclass(frozen=True)
class LocalizerFrames:
    """The frame ids the localizer's inputs must carry (node parameters ``frame_ids.*``)."""

    odom: str = ODOM_FRAME  # /odom header (the wheel odometry's frame)
    base: str = BASE_FRAME  # /odom child (its twist's frame)
    imu: str = IMU_FRAME
    ranger: str = RANGER_FRAME  # ``{name}``: the ranger's name

    def ranger_frames(self, names: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(ranger_frame(self.ranger, n) for n in names)


@dataclass
class LocalizerInputs:
    """The checks of every localizer input; ``counts`` and ``gate.counts`` are reported.

    Parameters
    ----------
    first_dt_s : float
        Nominal odometry period [s].
    ranger_names : tuple of str
        The rangers, in the index order of :meth:`range_stamp`.
    frames : LocalizerFrames
        Expected frame ids.
    future_tolerance_s : float
        Largest accepted stamp step ahead of the latest odometry stamp [s] (for gyro and
        range samples also behind it); also the wall time without accepted odometry after
        which the next sample is a new start.
    """

    first_dt_s: float
    ranger_names: tuple[str, ...] = ()
    frames: LocalizerFrames = LocalizerFrames()
    future_tolerance_s: float = FUTURE_TOLERANCE_S
    gate: OdometryGate = field(init=False)
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTERS, 0))

    def __post_init__(self) -> None:
        self.gate = OdometryGate(self.first_dt_s, self.future_tolerance_s,
                                 self.future_tolerance_s)
        self._ranger_frames = self.frames.ranger_frames(self.ranger_names)

    def _in_frame(self, got: str, expected: str) -> bool:
        if got != expected:
            self.counts[REJECTED_FRAME] += 1
            return False
        return True

    def _off_clock(self, stamp_ns: int) -> bool:
        last = self.gate.last_stamp_ns
        return stamp_ns < 0 or (last is not None and not self.gate.stale
                                and abs(stamp_ns - last) > self.future_tolerance_s * 1e9)

    def odometry(self, stamp_ns: int, frames: tuple[str, str], values: tuple[float, ...],
                 v_mps: float, omega_radps: float, now_s: float) -> bool:
        """Whether the odometry sample stamped ``stamp_ns`` in ``frames`` (header, child) with
        the used fields ``values`` (finite?) and speed / yaw rate is used; ``now_s``:
        monotonic arrival time [s]."""
        if not self._in_frame(frames[0], self.frames.odom) or \
                not self._in_frame(frames[1], self.frames.base):
            return False
        finite = all(math.isfinite(v) for v in values)
        return self.gate.offer(stamp_ns, finite, True, now_s,
                               in_range(v_mps, 0.0, omega_radps))[0] == ANSWER

    def imu(self, stamp_ns: int, frame_id: str, rate_radps: float) -> bool:
        """Whether the gyro sample is kept."""
        if not self._in_frame(frame_id, self.frames.imu):
            return False
        if not (math.isfinite(rate_radps) and abs(rate_radps) <= MAX_RATE_RADPS) \
                or self._off_clock(stamp_ns):
            self.counts["rejected_imu"] += 1
            return False
        return True

    def range_stamp(self, ranger: int, stamp_ns: int, frame_id: str) -> bool:
        """Whether a reading of ranger index ``ranger`` stamped ``stamp_ns`` in ``frame_id`` is
        kept for fusion."""
        if not self._in_frame(frame_id, self._ranger_frames[ranger]):
            return False
        if self._off_clock(stamp_ns):
            self.counts["rejected_range_stamps"] += 1
            return False
        return True

    def poll(self, now_s: float) -> None:
        """After ``future_tolerance_s`` of wall time without accepted odometry the next
        sample is a new start (monotonic ``now_s`` [s])."""
        self.gate.poll(now_s)
