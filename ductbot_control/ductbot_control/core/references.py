"""Reference trajectories for the tracking controllers.

A reference is sampled at time ``t_s`` (scalar or array ``(...,)``) and returns the
ReferenceState fields that Eq. (16) needs:

    x_m, y_m         reference CM position in ``odom`` [m]
    yaw_rad          reference heading φ_r [rad] (tangent to the path, unwrapped)
    v_mps            path speed v_r [m/s]
    omega_radps      reference yaw rate ω_r [rad/s]
    v_dot_mps2       v̇_r [m/s²]
    omega_dot_radps2 ω̇_r [rad/s²]

Every reference moves along its heading (ṗ_r = v_r [cos φ_r, sin φ_r]); Eq. (16)'s error
dynamics assume exactly that.

Implementations:

* :class:`PaperSineReference` -- Sec. 4.1, [X_r, Y_r] = [v_r t, A sin(2π f t / 60)].
* :class:`LineReference` -- a straight line at constant speed.
* :class:`DuctPathReference` -- line and arc segments at constant speed.

:func:`make_reference` builds one from a scenario mapping.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "DuctPathReference",
    "LineReference",
    "PaperSineReference",
    "Reference",
    "ReferenceSample",
    "make_reference",
]


@dataclass(frozen=True)
class ReferenceSample:
    """Reference state at times ``t_s``; every field has the shape of ``t_s``."""

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    yaw_rad: FloatArray
    v_mps: FloatArray
    omega_radps: FloatArray
    v_dot_mps2: FloatArray
    omega_dot_radps2: FloatArray


class Reference(Protocol):
    """Anything that can be sampled at times ``t_s`` (scalar or array)."""

    def sample(self, t_s: ArrayLike) -> ReferenceSample: ...


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _times(t_s: ArrayLike) -> FloatArray:
    t = np.asarray(t_s, dtype=float)
    if not np.all(np.isfinite(t)):
        raise ValueError(f"t_s must be finite, got {t_s!r}")
    return t


def _from_curve(
    t: FloatArray,
    x: FloatArray,
    y: FloatArray,
    d1: tuple[FloatArray, FloatArray],
    d2: tuple[FloatArray, FloatArray],
    d3: tuple[FloatArray, FloatArray],
) -> ReferenceSample:
    """Heading, speed, curvature rate and their derivatives from the first three
    time derivatives (Ẋ, Ẏ), (Ẍ, Ÿ), (X⃛, Y⃛) of a regular planar curve (speed > 0)."""
    (xd, yd), (xdd, ydd), (xddd, yddd) = d1, d2, d3
    v2 = xd * xd + yd * yd
    v = np.sqrt(v2)
    v_dot = (xd * xdd + yd * ydd) / v
    n = xd * ydd - yd * xdd  # v² ω
    n_dot = xd * yddd - yd * xddd
    omega = n / v2
    omega_dot = n_dot / v2 - 2.0 * n * (xd * xdd + yd * ydd) / (v2 * v2)
    return ReferenceSample(
        t_s=t,
        x_m=x,
        y_m=y,
        yaw_rad=np.arctan2(yd, xd),
        v_mps=v,
        omega_radps=omega,
        v_dot_mps2=v_dot,
        omega_dot_radps2=omega_dot,
    )


@dataclass(frozen=True)
class PaperSineReference:
    """The paper's test trajectory (Sec. 4.1):

        X_r(t) = x0 + v_r t,    Y_r(t) = y0 + A sin(Ω t),    Ω = 2π f / 60  [rad/s]

    with ``f`` in cycles per 60 s (the paper writes ``t/60`` and never gives f; f = 1 gives
    a 60 s period, i.e. 3 m of duct per period at v_r = 0.05 m/s).

    Note: the paper calls v_r "the forward speed", but X_r = v_r t makes v_r the *x* speed;
    the path speed is v = v_r sqrt(1 + (A Ω / v_r)² cos²(Ω t)) ≥ v_r (0.0542 m/s at the steep
    zero crossings for the paper's values). Heading, speed and yaw rate are the analytic
    tangent quantities of the curve.
    """

    v_r_mps: float = 0.05
    amplitude_m: float = 0.2
    f: float = 1.0
    x0_m: float = 0.0
    y0_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("v_r_mps", "amplitude_m", "f", "x0_m", "y0_m"):
            _finite(name, getattr(self, name))
        if self.v_r_mps <= 0.0:
            # the heading atan2(Ẏ, Ẋ) is undefined at zero x-speed
            raise ValueError(f"v_r_mps must be > 0, got {self.v_r_mps!r}")
        if self.f < 0.0:
            raise ValueError(f"f must be >= 0, got {self.f!r}")

    @property
    def angular_frequency_radps(self) -> float:
        """Ω = 2π f / 60 [rad/s]."""
        return 2.0 * math.pi * self.f / 60.0

    def sample(self, t_s: ArrayLike) -> ReferenceSample:
        t = _times(t_s)
        w = self.angular_frequency_radps
        a = self.amplitude_m
        s, c = np.sin(w * t), np.cos(w * t)
        zero = np.zeros_like(t)
        return _from_curve(
            t,
            self.x0_m + self.v_r_mps * t,
            self.y0_m + a * s,
            (np.full_like(t, self.v_r_mps), a * w * c),
            (zero, -a * w**2 * s),
            (zero, -a * w**3 * c),
        )


@dataclass(frozen=True)
class LineReference:
    """Straight line from (x0, y0) with heading ``yaw_rad`` at constant ``speed_mps``.

    Before ``t0_s`` the reference waits at the start point with v_r = 0 (it does not
    extrapolate backwards)."""

    x0_m: float = 0.0
    y0_m: float = 0.0
    yaw_rad: float = 0.0
    speed_mps: float = 0.05
    t0_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("x0_m", "y0_m", "yaw_rad", "speed_mps", "t0_s"):
            _finite(name, getattr(self, name))
        if self.speed_mps < 0.0:
            raise ValueError(f"speed_mps must be >= 0, got {self.speed_mps!r}")

    def sample(self, t_s: ArrayLike) -> ReferenceSample:
        t = _times(t_s)
        moving = t >= self.t0_s
        s = self.speed_mps * np.maximum(t - self.t0_s, 0.0)
        zero = np.zeros_like(t)
        return ReferenceSample(
            t_s=t,
            x_m=self.x0_m + s * math.cos(self.yaw_rad),
            y_m=self.y0_m + s * math.sin(self.yaw_rad),
            yaw_rad=np.full_like(t, self.yaw_rad),
            v_mps=np.where(moving, self.speed_mps, 0.0),
            omega_radps=zero,
            v_dot_mps2=zero,
            omega_dot_radps2=zero.copy(),
        )


@dataclass(frozen=True)
class LineSegment:
    """Straight segment of ``length_m`` > 0."""

    length_m: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0.0):
            raise ValueError(f"line length_m must be finite and > 0, got {self.length_m!r}")

    @property
    def curvature_1pm(self) -> float:
        return 0.0


@dataclass(frozen=True)
class ArcSegment:
    """Circular arc of ``radius_m`` > 0 turning by ``angle_rad`` (> 0 left/CCW, < 0 right)."""

    radius_m: float
    angle_rad: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise ValueError(f"arc radius_m must be finite and > 0, got {self.radius_m!r}")
        if not (math.isfinite(self.angle_rad) and self.angle_rad != 0.0):
            raise ValueError(f"arc angle_rad must be finite and non-zero, got {self.angle_rad!r}")

    @property
    def length_m(self) -> float:
        return self.radius_m * abs(self.angle_rad)

    @property
    def curvature_1pm(self) -> float:
        return math.copysign(1.0 / self.radius_m, self.angle_rad)


Segment = LineSegment | ArcSegment


@dataclass(frozen=True)
class DuctPathReference:
    """Line and arc segments traversed at constant ``speed_mps`` from pose
    (x0, y0, yaw0) starting at ``t0_s``.

    v_r is constant and ω_r = v_r κ is piecewise constant (κ the segment curvature); we do
    not smooth the curvature steps, so v̇_r = ω̇_r = 0 everywhere (ω_r jumps at line/arc
    joints -- Eq. (16)'s feed-forward sees the step). Before ``t0_s`` the reference waits at
    the start pose; after the end it stops at the end pose (v_r = ω_r = 0), it does not
    extrapolate."""

    segments: tuple[Segment, ...]
    speed_mps: float = 0.05
    x0_m: float = 0.0
    y0_m: float = 0.0
    yaw0_rad: float = 0.0
    t0_s: float = 0.0
    _starts: tuple[FloatArray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("speed_mps", "x0_m", "y0_m", "yaw0_rad", "t0_s"):
            _finite(name, getattr(self, name))
        if self.speed_mps <= 0.0:
            raise ValueError(f"speed_mps must be > 0, got {self.speed_mps!r}")
        if len(self.segments) == 0:
            raise ValueError("segments must not be empty")
        object.__setattr__(self, "segments", tuple(self.segments))
        object.__setattr__(self, "_starts", self._segment_starts())  # cached segment starts

    @property
    def length_m(self) -> float:
        """Total path length [m]."""
        return float(sum(seg.length_m for seg in self.segments))

    @property
    def duration_s(self) -> float:
        """Time to traverse the whole path [s]."""
        return self.length_m / self.speed_mps

    def _segment_starts(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """Arc length, x, y, yaw at the start of each segment and its curvature."""
        n = len(self.segments)
        s0, x0, y0, yaw0 = (np.zeros(n) for _ in range(4))
        s, x, y, yaw = 0.0, self.x0_m, self.y0_m, self.yaw0_rad
        for i, seg in enumerate(self.segments):
            s0[i], x0[i], y0[i], yaw0[i] = s, x, y, yaw
            x, y, yaw = _advance(seg.curvature_1pm, seg.length_m, x, y, yaw)
            s += seg.length_m
        return s0, x0, y0, yaw0, np.array([seg.curvature_1pm for seg in self.segments])

    def sample(self, t_s: ArrayLike) -> ReferenceSample:
        t = _times(t_s)
        total = self.length_m
        s = np.clip(self.speed_mps * (t - self.t0_s), 0.0, total)
        moving = (t >= self.t0_s) & (t < self.t0_s + self.duration_s)
        s0, x0, y0, yaw0, kappa = self._starts
        idx = np.clip(np.searchsorted(s0, s, side="right") - 1, 0, len(self.segments) - 1)
        x, y, yaw = _advance(kappa[idx], s - s0[idx], x0[idx], y0[idx], yaw0[idx])
        zero = np.zeros_like(t)
        return ReferenceSample(
            t_s=t,
            x_m=x,
            y_m=y,
            yaw_rad=yaw,
            v_mps=np.where(moving, self.speed_mps, 0.0),
            omega_radps=np.where(moving, self.speed_mps * kappa[idx], 0.0),
            v_dot_mps2=zero,
            omega_dot_radps2=zero.copy(),
        )


def _advance(kappa: Any, d: Any, x: Any, y: Any, yaw: Any) -> tuple[Any, Any, Any]:
    """Pose after arc length ``d`` along constant curvature ``kappa`` (0 = straight)."""
    kappa, d = np.asarray(kappa, dtype=float), np.asarray(d, dtype=float)
    yaw_end = yaw + kappa * d
    straight = np.abs(kappa) < 1e-12
    k = np.where(straight, 1.0, kappa)
    dx = np.where(straight, d * np.cos(yaw), (np.sin(yaw_end) - np.sin(yaw)) / k)
    dy = np.where(straight, d * np.sin(yaw), (np.cos(yaw) - np.cos(yaw_end)) / k)
    return x + dx, y + dy, yaw_end


def _check_keys(kind: str, spec: Mapping[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise ValueError(f"unknown keys for reference type {kind!r}: {unknown}")


def _segment(spec: Any) -> Segment:
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise ValueError(
            f"a segment must be {{'line': length_m}} or {{'arc': {{...}}}}, got {spec!r}"
        )
    ((kind, value),) = spec.items()
    if kind == "line":
        return LineSegment(length_m=float(value))
    if kind == "arc":
        if not isinstance(value, Mapping):
            raise ValueError(f"arc segment needs radius_m and angle_rad, got {value!r}")
        _check_keys("arc segment", value, {"radius_m", "angle_rad"})
        missing = sorted({"radius_m", "angle_rad"} - set(value))
        if missing:
            raise ValueError(f"arc segment is missing {missing}")
        return ArcSegment(radius_m=float(value["radius_m"]), angle_rad=float(value["angle_rad"]))
    raise ValueError(f"unknown segment type {kind!r} (expected 'line' or 'arc')")


def make_reference(spec: Mapping[str, Any]) -> Reference:
    """Build a reference from a scenario mapping, e.g.

    ``{"type": "paper_sine", "v_r_mps": 0.05, "amplitude_m": 0.2, "f": 1.0}``,
    ``{"type": "line", "speed_mps": 0.05, "yaw_rad": 0.0}``,
    ``{"type": "duct_path", "segments": [{"line": 1.0},
    {"arc": {"radius_m": 0.5, "angle_rad": 1.57}}], "speed_mps": 0.05}``.

    Omitted keys take the dataclass defaults. Unknown types or keys raise ValueError.
    """
    if "type" not in spec:
        raise ValueError(f"reference spec needs a 'type', got keys {sorted(spec)}")
    kind = spec["type"]
    args = {k: v for k, v in spec.items() if k != "type"}
    if kind == "paper_sine":
        _check_keys(kind, args, {"v_r_mps", "amplitude_m", "f", "x0_m", "y0_m"})
        return PaperSineReference(**{k: float(v) for k, v in args.items()})
    if kind == "line":
        _check_keys(kind, args, {"x0_m", "y0_m", "yaw_rad", "speed_mps", "t0_s"})
        return LineReference(**{k: float(v) for k, v in args.items()})
    if kind == "duct_path":
        _check_keys(kind, args, {"segments", "speed_mps", "x0_m", "y0_m", "yaw0_rad", "t0_s"})
        if "segments" not in args:
            raise ValueError("reference type 'duct_path' needs 'segments'")
        raw: Sequence[Any] = args.pop("segments")
        if isinstance(raw, (str, Mapping)) or not isinstance(raw, Sequence):
            raise ValueError(f"segments must be a list, got {raw!r}")
        return DuctPathReference(
            segments=tuple(_segment(s) for s in raw), **{k: float(v) for k, v in args.items()}
        )
    raise ValueError(f"unknown reference type {kind!r} (expected paper_sine, line, duct_path)")
