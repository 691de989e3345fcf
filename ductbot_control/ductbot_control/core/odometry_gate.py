"""The tracking controller's odometry gating, ROS-free: which samples the law may use.

The controller runs on its plant's clock: its time is the stamp of the latest odometry it
answered. Each arriving sample is checked against that time in both directions:

- non-finite pose or twist: ``rejected_nonfinite`` (answered with zero torque);
- a speed or yaw rate no duct robot reaches (:data:`MAX_SPEED_MPS`, :data:`MAX_RATE_RADPS`;
  the localizer's bounds too): ``rejected_out_of_range`` (answered with zero torque: a sample
  the law must not steer by, as a non-finite one);
- a negative stamp, or one not after the latest answered one: ``rejected_stale`` (not
  answered: the plant already has that answer, or the stamp is on no clock);
- a stamp more than ``future_tolerance_s`` after the latest answered one: ``rejected_future``
  (a wrong clock, e.g. wall time on a sim-time graph; accepting it would make every later
  true sample stale). The tolerance defaults to ``odom_timeout_s``: a gap longer than that
  trips the stale-odometry timeout anyway;
- after such a timeout the gate restarts on the first sample that continues a clock: the one
  before the timeout, or the previous sample's (a plant restarted on a new clock); any other
  sample is ``rejected_unconfirmed`` (answered with zero torque) and becomes the clock the next
  one is checked against. One sample, a rogue's stamped an hour ahead, can no longer take
  the clock over and make every true sample stale; a rogue that keeps a consistent clock of
  its own can, which only the sample's origin could tell (docs/faults.md);
- no reference trajectory yet: ``rejected_no_reference`` (answered with zero torque).

Accepted samples are ``answered``; the law's time step is the stamp difference (the first
one after a start or restart: one nominal control period). No accepted sample for
``timeout_s`` of wall time: a ``stale_odom_events`` event (the node commands zero torque).
"""

from __future__ import annotations

from dataclasses import dataclass, field

MAX_SPEED_MPS = 10.0    # |encoder speed| above this: not a measurement [m/s]
MAX_RATE_RADPS = 35.0   # |yaw rate| above this (2000 deg/s, a MEMS gyro's full scale) [rad/s]

ANSWER = "answered"
REJECTED_NONFINITE = "rejected_nonfinite"
REJECTED_OUT_OF_RANGE = "rejected_out_of_range"
REJECTED_STALE = "rejected_stale"
REJECTED_FUTURE = "rejected_future"
REJECTED_NO_REFERENCE = "rejected_no_reference"
REJECTED_UNCONFIRMED = "rejected_unconfirmed"
COUNTERS = (ANSWER, REJECTED_NONFINITE, REJECTED_OUT_OF_RANGE, REJECTED_STALE, REJECTED_FUTURE,
            REJECTED_UNCONFIRMED, REJECTED_NO_REFERENCE, "stale_odom_events")
# Rejections the plant still gets an answer to (zero torque, stamped with the sample's stamp).
ANSWERED_WITH_ZERO = (REJECTED_NONFINITE, REJECTED_OUT_OF_RANGE, REJECTED_UNCONFIRMED,
                      REJECTED_NO_REFERENCE)


def in_range(v_x_mps: float, v_y_mps: float, omega_radps: float) -> bool:
    """A twist a duct robot can have: body speeds [m/s] and yaw rate [rad/s] within bounds."""
    return (abs(v_x_mps) <= MAX_SPEED_MPS and abs(v_y_mps) <= MAX_SPEED_MPS
            and abs(omega_radps) <= MAX_RATE_RADPS)


@dataclass
class OdometryGate:
    """Decides for each odometry sample whether the law computes on it, and with which dt.

    Parameters
    ----------
    first_dt_s : float
        Time step of the first sample after a (re)start: one nominal control period [s].
    timeout_s : float
        Wall time without an accepted sample before the odometry is stale [s].
    future_tolerance_s : float
        Largest accepted stamp step ahead of the latest answered stamp [s].
    """

    first_dt_s: float
    timeout_s: float
    future_tolerance_s: float
    last_stamp_ns: int | None = None
    last_accept_s: float | None = None
    stale: bool = False
    restart_candidate_ns: int | None = None
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTERS, 0))

    def offer(self, stamp_ns: int, finite: bool, have_reference: bool,
              now_s: float, plausible: bool = True) -> tuple[str, float]:
        """Verdict on a sample stamped ``stamp_ns`` arriving at wall time ``now_s``
        (``plausible``: its twist is :func:`in_range`).

        Returns
        -------
        verdict : str
            :data:`ANSWER` or the rejection counter it was counted under.
        dt_s : float
            The law's time step for an accepted sample [s] (0 for a rejection).
        """
        last = None if self.stale else self.last_stamp_ns
        if not finite:
            verdict = REJECTED_NONFINITE
        elif not plausible:
            verdict = REJECTED_OUT_OF_RANGE
        elif stamp_ns < 0 or (last is not None and stamp_ns <= last):
            verdict = REJECTED_STALE
        elif last is not None and stamp_ns - last > self.future_tolerance_s * 1e9:
            verdict = REJECTED_FUTURE
        elif self.stale and not self._continues_a_clock(stamp_ns):
            verdict = REJECTED_UNCONFIRMED
            self.restart_candidate_ns = stamp_ns
        elif not have_reference:
            verdict = REJECTED_NO_REFERENCE
        else:
            verdict = ANSWER
        self.counts[verdict] += 1
        if verdict != ANSWER:
            return verdict, 0.0
        dt_s = self.first_dt_s if last is None else (stamp_ns - last) * 1e-9
        self.last_stamp_ns, self.last_accept_s, self.stale = stamp_ns, now_s, False
        self.restart_candidate_ns = None
        return verdict, dt_s

    def _continues_a_clock(self, stamp_ns: int) -> bool:
        """After a timeout: ``stamp_ns`` lies within the tolerance after the stamp answered
        before it or after the previous restart candidate's."""
        tolerance_ns = self.future_tolerance_s * 1e9
        return any(ref is not None and 0 < stamp_ns - ref <= tolerance_ns
                   for ref in (self.last_stamp_ns, self.restart_candidate_ns))

    def poll(self, now_s: float) -> bool:
        """True once (a ``stale_odom_events`` event) when no sample was accepted for
        ``timeout_s``; the next sample that continues a clock is then taken as a new start."""
        if self.stale or self.last_accept_s is None:
            return False
        if now_s - self.last_accept_s <= self.timeout_s:
            return False
        self.stale = True
        self.counts["stale_odom_events"] += 1
        return True

    @property
    def rejected(self) -> int:
        return sum(v for k, v in self.counts.items() if k.startswith("rejected"))
