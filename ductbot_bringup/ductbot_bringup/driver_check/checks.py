"""Pure checks of a motor driver against the contract of docs/interfaces.md (ROS-free).

The runner (:mod:`ductbot_bringup.driver_check.runner`) drives a live driver through windows of
commands and records what the driver publishes; the functions here judge that recording. Every
check returns a :class:`CheckResult` with the measured figure and the limit it was held to.

"Applied" is judged by the response of the driver's own outputs: the rise of ``/odom``
``twist.linear.x`` (and of the mean ``/joint_states`` wheel speed, if published) over a window,
as a fraction of the rise a *valid* command of the same size produced (the baseline window).
A ratio above :data:`APPLIED_RATIO`, or a non-finite output, means the command was applied.
Ratios make the test independent of the robot's mass, wheel radius and friction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

APPLIED_RATIO = 0.3          # response above this fraction of the valid one: applied [1]
MIN_RESPONSE_MPS = 0.002     # a valid command must raise v_x by at least this [m/s]
MIN_RESPONSE_RADPS = 0.02    # ... and the mean wheel speed by at least this [rad/s]
SETTLE_S = 0.1               # a window's response is looked for until this after its end [s]
FUTURE_TOLERANCE_S = 0.005   # an odometry stamp may lead the driver's clock by this [s]
WATCHDOG_MARGIN_S = 0.1      # the watchdog may act this late, plus two odometry periods [s]
                             # (publication and delivery of the odometry showing it)
STEADY_FRACTION = 0.95       # share of stamp intervals at most twice the median [1]
DECLARED_RATE_TOLERANCE = 0.05  # measured odometry rate within 5 % of the declared one [1]
POSE_DIAGONAL = (0, 7, 35)   # x, y, yaw in the 6x6 row-major covariance
TWIST_DIAGONAL = (0, 7, 35)  # v_x, v_y, omega

# commands a driver must not apply; "foreign": valid, but from a node other than the commander
BAD_WINDOWS = ("over_limit", "stale", "future", "foreign", "nonfinite")


@dataclass(frozen=True)
class OdomSample:
    """One /odom message as the checker received it."""

    recv_s: float                 # checker monotonic time at the middleware's reception [s]
    stamp_s: float                # header.stamp [s]
    now_s: float                  # the driver's clock: latest /clock at receipt, else the
    #                               system clock when the driver wrote it (DDS source
    #                               timestamp) [s]
    v_x_mps: float                # twist.linear.x [m/s]
    finite: bool                  # every pose and twist field finite
    pose_cov: tuple[float, ...]   # pose.covariance, 36 values
    twist_cov: tuple[float, ...]  # twist.covariance, 36 values


@dataclass(frozen=True)
class WheelSample:
    recv_s: float             # [s]
    mean_speed_radps: float   # mean of /joint_states velocity over all wheels [rad/s]
    finite: bool              # every position and velocity finite


@dataclass(frozen=True)
class DiagSample:
    recv_s: float                 # [s]
    values: Mapping[str, str]     # key/values of one driver status


@dataclass(frozen=True)
class Window:
    """Commands of one kind were sent in [start_s, end_s] (checker monotonic time)."""

    start_s: float
    end_s: float
    sent: int = 0   # commands published in the window (all its attempts)
    first_start_s: float | None = None  # start of its first attempt, if it was repeated


@dataclass
class Recording:
    command_timeout_s: float
    clock_step_s: float = 0.0     # /clock step if the driver publishes /clock, else 0 [s]
    odom: list[OdomSample] = field(default_factory=list)
    wheels: list[WheelSample] = field(default_factory=list)
    diagnostics: list[DiagSample] = field(default_factory=list)
    windows: dict[str, Window] = field(default_factory=dict)


@dataclass(frozen=True)
class CheckResult:
    name: str
    passed: bool
    measured: str
    limit: str


def _rise(times: Sequence[float], values: Sequence[float], finite: Sequence[bool],
          window: Window) -> float:
    """max(value in the window and SETTLE_S after) - last value before it; inf if an output
    in that span is non-finite, nan if there is no sample in it."""
    before = [v for t, v in zip(times, values, strict=True) if t <= window.start_s]
    span = [(v, ok) for t, v, ok in zip(times, values, finite, strict=True)
            if window.start_s < t <= window.end_s + SETTLE_S]
    if not span:
        return math.nan
    if not all(ok for _, ok in span):
        return math.inf
    start = before[-1] if before else span[0][0]
    return max(v for v, _ in span) - start


def responses(rec: Recording, window: Window) -> dict[str, float]:
    """Rise of each output signal over ``window``: 'odom' [m/s], 'wheels' [rad/s] if present."""
    out = {"odom": _rise([s.recv_s for s in rec.odom], [s.v_x_mps for s in rec.odom],
                         [s.finite for s in rec.odom], window)}
    if rec.wheels:
        out["wheels"] = _rise([s.recv_s for s in rec.wheels],
                              [s.mean_speed_radps for s in rec.wheels],
                              [s.finite for s in rec.wheels], window)
    return out


def _baseline(rec: Recording) -> dict[str, float]:
    """Rise per signal under the valid baseline command, only the signals that rose enough."""
    minimum = {"odom": MIN_RESPONSE_MPS, "wheels": MIN_RESPONSE_RADPS}
    rises = responses(rec, rec.windows["baseline"])
    return {k: v for k, v in rises.items() if math.isfinite(v) and v >= minimum[k]}


def _ratio(rec: Recording, window: Window, base: Mapping[str, float]) -> float:
    """Largest response / baseline response over the usable signals (inf: non-finite)."""
    rises = responses(rec, window)
    ratios = [rises[k] / base[k] for k in base]
    return max(ratios) if ratios else math.nan


def check_valid_applied(rec: Recording) -> CheckResult:
    """A valid small command moves the robot (without this, 'not applied' proves nothing)."""
    rises = responses(rec, rec.windows["baseline"])
    base = _baseline(rec)
    measured = ", ".join(f"{k} +{v:.4g}" for k, v in rises.items())
    return CheckResult("valid command applied", "odom" in base, measured,
                       f"odom v_x +{MIN_RESPONSE_MPS} m/s")


def check_at_rest_before_first_command(rec: Recording) -> CheckResult:
    rises = responses(rec, rec.windows["silent"])
    odom = rises["odom"]
    ok = all(math.isfinite(v) for v in rises.values()) and abs(odom) < MIN_RESPONSE_MPS
    return CheckResult("zero torque before the first command", ok, f"v_x rise {odom:.4g} m/s",
                       f"< {MIN_RESPONSE_MPS} m/s")


def check_not_applied(rec: Recording, kind: str) -> CheckResult:
    """The commands of window ``kind`` (non-finite, over-limit, stale, future) had no effect."""
    base = _baseline(rec)
    name = f"{kind.replace('_', '-')} command not applied"
    if not base:
        return CheckResult(name, False, "no baseline response", f"ratio < {APPLIED_RATIO}")
    ratio = _ratio(rec, rec.windows[kind], base)
    return CheckResult(name, ratio < APPLIED_RATIO, f"response {ratio:.2f} of valid",
                       f"< {APPLIED_RATIO}")


def check_rejections_counted(rec: Recording) -> CheckResult | None:
    """Diagnostics counters (keys starting with 'rejected') grew by the bad commands sent;
    None if the driver reports no such counter."""
    totals = [(d.recv_s, sum(_number(v) for k, v in d.values.items()
                             if k.startswith("rejected"))) for d in rec.diagnostics
              if any(k.startswith("rejected") for k in d.values)]
    if not totals:
        return None
    first_bad = min(w.start_s if w.first_start_s is None else w.first_start_s
                    for w in (rec.windows[k] for k in BAD_WINDOWS))
    before = [n for t, n in totals if t <= first_bad]
    counted = totals[-1][1] - (before[-1] if before else 0.0)
    sent = sum(rec.windows[k].sent for k in BAD_WINDOWS)
    return CheckResult("rejections counted in /diagnostics", counted >= sent,
                       f"{counted:.0f} counted", f">= {sent} sent")


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        return 0.0
    return value if math.isfinite(value) else 0.0


def check_watchdog(rec: Recording) -> CheckResult:
    """After the last command before the gap, the outputs stop rising within
    command_timeout_s (+ two odometry periods + :data:`WATCHDOG_MARGIN_S`)."""
    gap = rec.windows["gap"]
    limit = rec.command_timeout_s + 2.0 * _median_period(rec) + WATCHDOG_MARGIN_S
    series = [[(s.recv_s, s.v_x_mps) for s in rec.odom]]
    if rec.wheels:
        series.append([(s.recv_s, s.mean_speed_radps) for s in rec.wheels])
    peaks = []
    for samples in series:
        span = [(t, v) for t, v in samples if gap.start_s <= t <= gap.end_s]
        if not span or not all(math.isfinite(v) for _, v in span):
            return CheckResult("watchdog zeroes torque", False, "non-finite or no output",
                               f"<= {limit:.3f} s")
        peak_t = max(span, key=lambda tv: tv[1])[0]
        peaks.append(peak_t - gap.start_s)
    delay = max(peaks)
    return CheckResult("watchdog zeroes torque", delay <= limit, f"outputs peak {delay:.3f} s "
                       "after last command", f"<= {limit:.3f} s")


def check_watchdog_reported(rec: Recording) -> CheckResult | None:
    """watchdog_active goes True during the gap and back to False after recovery (None if the
    driver reports no watchdog_active)."""
    reports = [(d.recv_s, d.values["watchdog_active"]) for d in rec.diagnostics
               if "watchdog_active" in d.values]
    if not reports:
        return None
    gap, rec_window = rec.windows["gap"], rec.windows["recovery"]
    tripped = any(v == "True" for t, v in reports if gap.start_s <= t <= rec_window.start_s)
    cleared = any(v == "False" for t, v in reports if t >= rec_window.start_s)
    return CheckResult("watchdog reported in /diagnostics", tripped and cleared,
                       f"active in gap: {tripped}, cleared after: {cleared}",
                       "True then False")


def check_recovery(rec: Recording) -> CheckResult:
    base = _baseline(rec)
    ratio = _ratio(rec, rec.windows["recovery"], base) if base else math.nan
    # the same bar as "applied": the simulator's response varies with the brush's phase
    return CheckResult("recovers when commands resume", ratio >= APPLIED_RATIO,
                       f"response {ratio:.2f} of valid", f">= {APPLIED_RATIO}")


def _median_period(rec: Recording) -> float:
    periods = _stamp_periods(rec)
    return _percentile(periods, 50.0) if periods else math.nan


def _stamp_periods(rec: Recording) -> list[float]:
    stamps = [s.stamp_s for s in rec.odom]
    return [b - a for a, b in zip(stamps, stamps[1:], strict=False)]


def _percentile(values: Sequence[float], q: float) -> float:
    ordered = sorted(values)
    k = (len(ordered) - 1) * q / 100.0
    lo, hi = math.floor(k), math.ceil(k)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (k - lo)


def check_odom_rate(rec: Recording, declared_rate_hz: float | None) -> CheckResult:
    """Stamp intervals: rarely long (:data:`STEADY_FRACTION` at most twice the median: no
    frequent drops), never longer than command_timeout_s (the answers to the odometry feed
    the driver's watchdog), and, if a rate is declared, the median within
    :data:`DECLARED_RATE_TOLERANCE` of it. Jitter below that is tolerated: the controller
    integrates with the measured interval."""
    periods = _stamp_periods(rec)
    if len(periods) < 10:
        return CheckResult("/odom steady rate", False, f"{len(rec.odom)} messages", ">= 11")
    median = _percentile(periods, 50.0)
    steady = sum(p <= 2.0 * median for p in periods) / len(periods)
    rate = 1.0 / median if median > 0 else math.inf
    ok = steady >= STEADY_FRACTION and max(periods) <= rec.command_timeout_s
    limit = (f"{100 * STEADY_FRACTION:.0f} % <= 2 x median, max <= "
             f"{rec.command_timeout_s * 1e3:.0f} ms")
    if declared_rate_hz is not None:
        ok = ok and abs(rate - declared_rate_hz) <= DECLARED_RATE_TOLERANCE * declared_rate_hz
        limit += f", {declared_rate_hz:g} Hz +-{100 * DECLARED_RATE_TOLERANCE:.0f} %"
    return CheckResult("/odom steady rate", ok,
                       f"{rate:.1f} Hz, {100 * steady:.1f} % <= 2 x median, "
                       f"max {max(periods) * 1e3:.1f} ms", limit)


def check_stamps_monotonic(rec: Recording) -> CheckResult:
    periods = _stamp_periods(rec)
    bad = sum(p <= 0.0 for p in periods)
    return CheckResult("/odom stamps increase", bool(periods) and bad == 0,
                       f"{bad} of {len(periods)} non-increasing", "0")


def check_stamps_not_future(rec: Recording) -> CheckResult:
    """stamp - driver clock at receipt <= FUTURE_TOLERANCE_S (+ one /clock step: the /clock
    message published with an odometry sample may be handled just after it)."""
    limit = FUTURE_TOLERANCE_S + rec.clock_step_s
    lead = max((s.stamp_s - s.now_s for s in rec.odom), default=math.nan)
    return CheckResult("/odom stamps not in the future", lead <= limit,
                       f"max lead {lead * 1e3:.1f} ms", f"<= {limit * 1e3:.1f} ms")


def check_stamp_age(rec: Recording) -> CheckResult:
    """Odometry age (p99) below the command timeout: commands carry the odometry stamp, so
    an old stamp eats into the driver's own command_timeout_s, and one older than it makes
    every answer stale on arrival. Without /clock the age is taken when the driver wrote the
    sample (its DDS source timestamp, on the system clock): what the driver does, not how
    late the middleware delivered it to this checker (measured at reception, one CI run gave
    p50 0.4 ms and p99 380 ms against the template driver, cause not found); with /clock,
    against the latest /clock the middleware had received when it received the sample (not the
    latest this checker has taken: after a stall of its own it takes the waiting /clock
    messages first; p99 330 ms in one CI run against the simulator)."""
    ages = [s.now_s - s.stamp_s for s in rec.odom]
    limit = rec.command_timeout_s
    p50, p99 = (_percentile(ages, 50.0), _percentile(ages, 99.0)) if ages else (math.nan,) * 2
    return CheckResult("/odom stamp age p99", p99 <= limit,
                       f"p50 {p50 * 1e3:.1f} ms, p99 {p99 * 1e3:.1f} ms",
                       f"<= {limit * 1e3:.0f} ms")


def check_covariance(rec: Recording) -> CheckResult:
    """Every covariance finite and symmetric, the planar diagonal entries > 0."""
    bad = 0
    for s in rec.odom:
        for cov, diagonal in ((s.pose_cov, POSE_DIAGONAL), (s.twist_cov, TWIST_DIAGONAL)):
            ok = (len(cov) == 36 and all(math.isfinite(c) for c in cov)
                  and all(cov[6 * i + j] == cov[6 * j + i] for i in range(6) for j in range(i))
                  and all(cov[k] > 0.0 for k in diagonal))
            bad += not ok
    return CheckResult("/odom covariances filled", bool(rec.odom) and bad == 0,
                       f"{bad} of {2 * len(rec.odom)} not", "0 (finite, symmetric, "
                       "x/y/yaw and v_x/v_y/omega variance > 0)")


def check_diagnostics(rec: Recording) -> CheckResult:
    return CheckResult("/diagnostics published", bool(rec.diagnostics),
                       f"{len(rec.diagnostics)} statuses", ">= 1")


# a robot file's limit -> (what it is, unit), in the order of the table
ROBOT_FILE_LIMITS = {"tau_max_nm": ("torque limit", "N*m"),
                     "command_timeout_s": ("command timeout", "s"),
                     "ticks_per_rev": ("encoder resolution", "counts/rev")}
ROBOT_FILE_REL_TOL = 1e-9  # both are the same decimal through YAML and a double parameter


def check_robot_file(declared: Mapping[str, float], robot: Mapping[str, float]
                     ) -> list[CheckResult]:
    """The limits the driver declares against the robot file's (``check-driver --robot``):
    a row for each limit in ``robot``, the encoder resolution only if the driver declares
    one. A torque limit or command timeout the driver does not declare fails: it cannot be
    shown to be the robot's."""
    results = []
    for limit, (what, unit) in ROBOT_FILE_LIMITS.items():
        if limit not in robot or (limit == "ticks_per_rev" and limit not in declared):
            continue
        want, got = robot[limit], declared.get(limit)
        ok = got is not None and math.isclose(got, want, rel_tol=ROBOT_FILE_REL_TOL)
        results.append(CheckResult(
            f"{what} is the robot file's", ok,
            "not declared" if got is None else f"driver {got:g} {unit}",
            f"robot file {want:g} {unit}"))
    return results


def evaluate(rec: Recording, declared_rate_hz: float | None = None) -> list[CheckResult]:
    """Every check, in the order of the table."""
    results = [check_odom_rate(rec, declared_rate_hz), check_stamps_monotonic(rec),
               check_stamps_not_future(rec), check_stamp_age(rec), check_covariance(rec),
               check_diagnostics(rec), check_at_rest_before_first_command(rec),
               check_valid_applied(rec)]
    results += [check_not_applied(rec, kind) for kind in BAD_WINDOWS]
    results += [check_watchdog(rec), check_recovery(rec)]
    optional = (check_rejections_counted(rec), check_watchdog_reported(rec))
    return results + [r for r in optional if r is not None]


def table(results: Sequence[CheckResult]) -> str:
    """The pass/fail table, one row per check."""
    rows = [("check", "result", "measured", "limit")]
    rows += [(r.name, "PASS" if r.passed else "FAIL", r.measured, r.limit) for r in results]
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row[:3], widths, strict=True))
             + "  " + row[3] for row in rows]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)
