"""Which /clock messages a node that runs on them takes, ROS-free.

/clock is the run's time source (sim time, published by platform_sim once per step) and any
process on the domain can publish on it. rclpy's own TimeSource (``use_sim_time``) applies every
message as it comes: a negative stamp raises ``ValueError`` inside the executor, and an older or
far later one moves the node's clock back or hours ahead. No node of ``ductbot run`` uses it
(every node runs with ``use_sim_time: false``: the controller and localizer on their inputs'
stamps, the simulator on its own steps); the reference publisher runs on its /clock
subscription (``state_trigger: clock``) through this watch, and the recorder keeps one timeline
on its own (ductbot_bringup.bags.writer).

A message is taken only if its stamp is not negative (``clock_negative``), not before the
latest taken one (``clock_backwards``) and at most ``max_step_s`` after it (``clock_jumps``: an
hour ahead, or wall time on sim time). The simulator steps one control period per message, so
these are a rogue's or a wrong clock's. After ``restart_after_s`` of wall time without a taken
message, the next non-negative one is a new start whatever its stamp (``clock_restarts``: a
simulator or replay restarted on a new clock); the bound exceeds the lockstep plant's longest
wait for an answer, so a run that only pauses does not hand its clock to a rogue. Without
publisher identity (rclpy gives none) a rogue publishing a plausible clock is not detected;
the node reports how many publishers /clock has.
"""

from __future__ import annotations

from dataclasses import dataclass, field

CLOCK_NEGATIVE, CLOCK_BACKWARDS, CLOCK_JUMPS = "clock_negative", "clock_backwards", "clock_jumps"
CLOCK_RESTARTS = "clock_restarts"
COUNTERS = (CLOCK_NEGATIVE, CLOCK_BACKWARDS, CLOCK_JUMPS, CLOCK_RESTARTS)
RESTART_AFTER_S = 10.0  # above platform_sim's lockstep_timeout_s (5 s) [s]


@dataclass
class ClockWatch:
    """Decides for each /clock stamp whether the node's time moves to it.

    Parameters
    ----------
    max_step_s : float
        Largest accepted step ahead of the latest taken stamp [s].
    restart_after_s : float
        Wall time without a taken message after which the next one is a new start [s].
    """

    max_step_s: float
    restart_after_s: float = RESTART_AFTER_S
    last_ns: int | None = None
    last_taken_s: float | None = None
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTERS, 0))

    def offer(self, stamp_ns: int, now_s: float) -> bool:
        """Whether the clock moves to ``stamp_ns`` [ns], arriving at monotonic ``now_s`` [s]."""
        if stamp_ns < 0:
            self.counts[CLOCK_NEGATIVE] += 1
            return False
        if self.last_ns is not None and self.last_taken_s is not None:
            if now_s - self.last_taken_s > self.restart_after_s:
                self.counts[CLOCK_RESTARTS] += 1
            elif stamp_ns < self.last_ns:
                self.counts[CLOCK_BACKWARDS] += 1
                return False
            elif stamp_ns - self.last_ns > self.max_step_s * 1e9:
                self.counts[CLOCK_JUMPS] += 1
                return False
        self.last_ns, self.last_taken_s = stamp_ns, now_s
        return True

    @property
    def rejected(self) -> int:
        return sum(self.counts[k] for k in (CLOCK_NEGATIVE, CLOCK_BACKWARDS, CLOCK_JUMPS))
