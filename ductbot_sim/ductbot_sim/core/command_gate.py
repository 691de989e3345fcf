"""The simulator's safety state machines, ROS-free: command checks, lockstep gate, watchdog.

The platform_sim node converts messages and calls these; every decision about a command is
made here and unit-tested without ROS (test/core/test_command_gate.py).

- :class:`CommandChecker`: a torque command is applied only if it is in the contract's frame
  (``base_link`` by default, ``rejected_frame`` otherwise), both torques are finite, within
  the motor limit ``tau_max_nm`` (0.95 N·m, Table 1 of the paper), and its stamp lies in the
  window ``[now - stale_after_ns, now + future_tolerance_ns]`` of the node's own clock (sim
  time: the stamp of the latest published odometry). Checking both directions rejects a
  command stamped in the future and one stamped on the wall clock while the plant runs on sim
  time (about 1.8e18 ns ahead of it).
- :class:`LockstepGate`: in lockstep the plant waits for the command answering its latest
  odometry (same stamp); an older stamp is stale, a newer one from the future, the answer to
  the final odometry (after the run's duration) expected and not a rejection.
- :class:`Watchdog`: zero torque once no valid command came for ``timeout_s`` (realtime) or a
  lockstep answer did not come in time; counts trips and the time spent tripped.
- :class:`DeadlineCounter`: realtime steps that started more than one period late.

Every rejection is counted under the name it has in the node's /diagnostics values.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from ductbot_control.core.frames import BASE_FRAME, REJECTED_FRAME

ACCEPTED = "accepted"
REJECTED_NONFINITE = "rejected_nonfinite"
REJECTED_OUT_OF_RANGE = "rejected_out_of_range"
REJECTED_STALE = "rejected_stale"
REJECTED_FUTURE = "rejected_future"
REJECTIONS = (REJECTED_FRAME, REJECTED_NONFINITE, REJECTED_OUT_OF_RANGE, REJECTED_STALE,
              REJECTED_FUTURE)
# Relative slack on the torque limit: a controller saturating at exactly tau_max_nm may round
# its last bit up; anything beyond 1e-9 relative is out of range.
LIMIT_SLACK = 1e-9


@dataclass
class CommandChecker:
    """Checks one torque command's values and stamp; counts every rejection by reason.

    Parameters
    ----------
    tau_max_nm : float
        Motor torque limit [N·m]; ``|tau| > tau_max_nm (1 + 1e-9)`` is rejected.
    stale_after_ns : int
        A stamp older than ``now_ns - stale_after_ns`` is stale [ns].
    future_tolerance_ns : int
        A stamp newer than ``now_ns + future_tolerance_ns`` is from the future [ns].
    frame_id : str
        The frame id a command must carry (the torques are about the body's axles).
    """

    tau_max_nm: float
    stale_after_ns: int
    future_tolerance_ns: int
    frame_id: str = BASE_FRAME
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECTIONS, 0))

    def check(self, tau_nm: Sequence[float], stamp_ns: int, now_ns: int, frame_id: str) -> str:
        """The verdict on ``tau_nm`` = (left, right) [N·m] stamped ``stamp_ns`` in ``frame_id``
        at node time ``now_ns``: :data:`ACCEPTED` or the rejection counter it was counted
        under."""
        if frame_id != self.frame_id:
            verdict = REJECTED_FRAME
        elif not all(math.isfinite(x) for x in tau_nm):
            verdict = REJECTED_NONFINITE
        elif any(abs(x) > self.tau_max_nm * (1.0 + LIMIT_SLACK) for x in tau_nm):
            verdict = REJECTED_OUT_OF_RANGE
        elif stamp_ns > now_ns + self.future_tolerance_ns:
            verdict = REJECTED_FUTURE
        elif stamp_ns < now_ns - self.stale_after_ns:
            verdict = REJECTED_STALE
        else:
            return ACCEPTED
        self.counts[verdict] += 1
        return verdict

    def reject(self, verdict: str) -> None:
        """Counts a rejection decided elsewhere (the lockstep gate's stamp match)."""
        self.counts[verdict] += 1

    @property
    def rejected(self) -> int:
        return sum(self.counts.values())


ADVANCE = "advance"
FINAL_ANSWER = "final_answer"


@dataclass
class LockstepGate:
    """Which odometry stamp the lockstep plant waits an answer for, and since when.

    Parameters
    ----------
    timeout_s : float
        Wall time to wait for the answer before stepping with zero torque (a miss) [s].
    """

    timeout_s: float
    awaiting_ns: int | None = None
    waiting_since_s: float | None = None
    final_ns: int | None = None
    misses: int = 0

    def published(self, stamp_ns: int, now_s: float) -> None:
        """Odometry stamped ``stamp_ns`` went out at wall time ``now_s``: await its answer."""
        self.awaiting_ns, self.waiting_since_s = stamp_ns, now_s

    def finished(self, stamp_ns: int) -> None:
        """The final odometry (stamped ``stamp_ns``) went out: no step follows."""
        self.awaiting_ns = self.waiting_since_s = None
        self.final_ns = stamp_ns

    def offer(self, stamp_ns: int) -> str:
        """Verdict on a valid command stamped ``stamp_ns``: :data:`ADVANCE` (it answers the
        awaited odometry; the gate stops waiting), :data:`FINAL_ANSWER` (it answers the final
        odometry: expected, neither applied nor a rejection), else ``rejected_stale`` /
        ``rejected_future`` relative to the latest odometry stamp."""
        if self.awaiting_ns is not None and stamp_ns == self.awaiting_ns:
            self.awaiting_ns = self.waiting_since_s = None
            return ADVANCE
        if self.final_ns is not None and stamp_ns == self.final_ns:
            return FINAL_ANSWER
        latest = self.awaiting_ns if self.awaiting_ns is not None else self.final_ns
        return REJECTED_FUTURE if latest is not None and stamp_ns > latest else REJECTED_STALE

    def timed_out(self, now_s: float) -> bool:
        """True (once, counted as a miss) when the awaited answer is ``timeout_s`` late."""
        if self.waiting_since_s is None or now_s - self.waiting_since_s <= self.timeout_s:
            return False
        self.awaiting_ns = self.waiting_since_s = None
        self.misses += 1
        return True


@dataclass
class Watchdog:
    """Zero torque while tripped: no valid command for ``timeout_s`` (polled), or tripped.

    Parameters
    ----------
    timeout_s : float
        Longest wall-time gap between valid commands before the watchdog trips [s].
    """

    timeout_s: float
    active: bool = False
    trips: int = 0
    last_feed_s: float | None = None
    _active_since_s: float | None = None
    _active_total_s: float = 0.0

    def start(self, now_s: float) -> None:
        """Starts the timeout (the first command is due within ``timeout_s`` of the start)."""
        self.last_feed_s = now_s

    def feed(self, now_s: float) -> bool:
        """A valid command arrived; returns True if this cleared a trip."""
        self.last_feed_s = now_s
        return self._set(False, now_s)

    def trip(self, now_s: float) -> bool:
        """Trips now (a lockstep miss); returns True if it was not tripped."""
        return self._set(True, now_s)

    def poll(self, now_s: float) -> bool:
        """Trips if the last feed is older than ``timeout_s``; returns True on a change."""
        if self.last_feed_s is not None and now_s - self.last_feed_s > self.timeout_s:
            return self._set(True, now_s)
        return False

    def active_time_s(self, now_s: float) -> float:
        """Total wall time spent tripped so far [s]."""
        running = now_s - self._active_since_s if self._active_since_s is not None else 0.0
        return self._active_total_s + running

    def _set(self, active: bool, now_s: float) -> bool:
        if active == self.active:
            return False
        self.active = active
        if active:
            self.trips += 1
            self._active_since_s = now_s
        elif self._active_since_s is not None:
            self._active_total_s += now_s - self._active_since_s
            self._active_since_s = None
        return True


@dataclass
class DeadlineCounter:
    """Realtime steps that started more than one period after their due time.

    Step k is due at ``start_s + k period_s``; a step that starts later than one period after
    its due time missed its deadline (the plant could not keep up with the wall clock).
    """

    period_s: float
    start_s: float | None = None
    misses: int = 0
    worst_lateness_s: float = 0.0

    def step(self, k: int, now_s: float) -> None:
        """Step ``k`` starts at wall time ``now_s``."""
        if self.start_s is None:
            self.start_s = now_s - k * self.period_s
        lateness_s = now_s - (self.start_s + k * self.period_s)
        self.worst_lateness_s = max(self.worst_lateness_s, lateness_s)
        self.misses += lateness_s > self.period_s

