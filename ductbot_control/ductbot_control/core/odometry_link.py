"""How the odometry link bends the driver contract, ROS-free: rate, odometry age, command age.

The tracking controller reports these in its /diagnostics (docs/interfaces.md):

- ``odom_rate_hz``: odometry arrivals per second over the last ``window_s`` of wall time,
  against ``control_rate_hz`` (a driver at 50 Hz next to ``control_rate_hz: 100`` gets a
  warning: the law's nominal first step and the reference schedule assume the declared rate;
  only next to a driver, as a lockstep simulator runs as fast as the graph answers);
- ``odom_age_p99_ms``: wall time at arrival - odometry stamp (the driver's stamping and the
  transport); ``command_age_p99_ms``: wall time at publication of the answer - the same stamp,
  i.e. the age the driver sees when it checks the command against its ``command_timeout_s``.

Ages are measured only for stamps on the wall clock (within :data:`WALL_STAMP_WINDOW_S` of
now): with the simulator the stamps are sim time and an age against the wall is meaningless.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

WALL_STAMP_WINDOW_S = 60.0   # a stamp this close to the wall clock is on it [s]
RATE_TOLERANCE = 0.1         # odometry rate within 10 % of control_rate_hz [1]
AGE_SAMPLES = 1000           # ages kept for the percentiles [1]


def _p99(values: deque[float]) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)]


@dataclass
class OdometryLink:
    """Parameters: ``control_rate_hz`` [Hz] the declared rate; ``window_s`` [s] the rate's
    averaging window; ``command_timeout_s`` [s] the driver's timeout the command age is held
    against."""

    control_rate_hz: float
    command_timeout_s: float = 0.2
    window_s: float = 1.0
    arrivals_s: deque[float] = field(default_factory=deque)
    odom_ages_s: deque[float] = field(default_factory=lambda: deque(maxlen=AGE_SAMPLES))
    command_ages_s: deque[float] = field(default_factory=lambda: deque(maxlen=AGE_SAMPLES))

    def odometry(self, arrival_s: float, stamp_s: float, wall_s: float) -> None:
        """A sample stamped ``stamp_s`` arrived at monotonic ``arrival_s``, wall ``wall_s``."""
        self.arrivals_s.append(arrival_s)
        while self.arrivals_s and self.arrivals_s[0] <= arrival_s - self.window_s:
            self.arrivals_s.popleft()
        if abs(wall_s - stamp_s) < WALL_STAMP_WINDOW_S:
            self.odom_ages_s.append(wall_s - stamp_s)

    def command(self, stamp_s: float, wall_s: float) -> None:
        """The answer stamped ``stamp_s`` went out at wall time ``wall_s``."""
        if abs(wall_s - stamp_s) < WALL_STAMP_WINDOW_S:
            self.command_ages_s.append(wall_s - stamp_s)

    def rate_hz(self, now_s: float) -> float:
        """Mean arrival rate over the arrivals of the last ``window_s`` (monotonic ``now_s``):
        (n - 1) / their span, so a window only partly filled (the start) is not low."""
        recent = [t for t in self.arrivals_s if t > now_s - self.window_s]
        span = recent[-1] - recent[0] if len(recent) > 1 else 0.0
        return (len(recent) - 1) / span if span > 0 else 0.0

    def report(self, now_s: float) -> tuple[dict[str, str], str | None]:
        """(diagnostics values, a warning or None) at monotonic ``now_s``."""
        rate = self.rate_hz(now_s)
        values = {"odom_rate_hz": f"{rate:.1f}",
                  "control_rate_hz": f"{self.control_rate_hz:g}"}
        warnings = []
        off = abs(rate - self.control_rate_hz) > RATE_TOLERANCE * self.control_rate_hz
        if self.odom_ages_s and rate > 0 and off:  # wall-clock stamps: a driver, not lockstep
            warnings.append(f"odometry at {rate:.0f} Hz, control_rate_hz "
                            f"{self.control_rate_hz:g}")
        for key, ages in (("odom_age_p99_ms", self.odom_ages_s),
                          ("command_age_p99_ms", self.command_ages_s)):
            if ages:
                values[key] = f"{1e3 * _p99(ages):.1f}"
        if self.command_ages_s and _p99(self.command_ages_s) > 0.5 * self.command_timeout_s:
            warnings.append(f"command age p99 {values['command_age_p99_ms']} ms > half the "
                            f"driver's command_timeout_s {self.command_timeout_s:g} s")
        return values, "; ".join(warnings) or None
