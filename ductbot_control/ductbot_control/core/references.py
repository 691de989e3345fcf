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
* :class:`DuctPathReference` -- line and arc segments at constant speed, optionally eased
  by clothoids (``transition_m``; geometry and kernel in :mod:`ductbot_control.core.duct_path`).

:func:`make_reference` builds one from a scenario mapping.

Kernel: every reference is also a flat row (``Reference.row()``: ``REF_TYPE`` then its
parameters, a duct path's segment starts after ``duct_path.N_PATH_HEAD``) that
:func:`reference_sample` evaluates in compiled code; ``sample`` is that kernel over an array
of times.

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Sec. 4.1 (the sine test trajectory).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.duct_path import (
    ArcSegment,
    LineSegment,
    Segment,
    duct_path_sample,
    ease_segments,
    path_row,
)
from ductbot_control.core.jit import kernel

FloatArray = NDArray[np.float64]

__all__ = [
    "START_MODES",
    "N_SAMPLE",
    "DuctPathReference",
    "LineReference",
    "PaperSineReference",
    "Reference",
    "ReferenceSample",
    "make_reference",
    "reference_sample",
]

# reference row: type code, then parameters (see each class's ``row``)
REF_TYPE = 0
SINE, LINE, DUCT_PATH = 0.0, 1.0, 2.0
# reference_sample's outputs (ReferenceSample fields after t_s)
SAMPLE_FIELDS = ("x_m", "y_m", "yaw_rad", "v_mps", "omega_radps", "v_dot_mps2",
                 "omega_dot_radps2")
N_SAMPLE = 7
# reference.start: "origin" the spec's own pose at t = 0 (the default); "at_robot" to be placed
# at the robot's pose (ductbot_control.core.reference_anchor); "anchored" placed so already
START_MODES = ("origin", "at_robot", "anchored")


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
    """Anything that can be sampled at times ``t_s`` (scalar or array) and has a kernel row."""

    def sample(self, t_s: ArrayLike) -> ReferenceSample: ...

    def row(self) -> FloatArray: ...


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


@kernel
def _from_curve(x, y, xd, yd, xdd, ydd, xddd, yddd):
    """Heading, speed, yaw rate and their rates from the first three time derivatives of a
    regular planar curve (speed > 0): the 7 outputs of :func:`reference_sample`."""
    v2 = xd * xd + yd * yd
    v = np.sqrt(v2)
    v_dot = (xd * xdd + yd * ydd) / v
    n = xd * ydd - yd * xdd  # v² ω
    n_dot = xd * yddd - yd * xddd
    omega = n / v2
    omega_dot = n_dot / v2 - 2.0 * n * (xd * xdd + yd * ydd) / (v2 * v2)
    return x, y, np.arctan2(yd, xd), v, omega, v_dot, omega_dot


@kernel
def reference_sample(rr, t_s):
    """The reference of row ``rr`` at time ``t_s`` [s]: (x [m], y [m], φ_r [rad], v_r [m/s],
    ω_r [rad/s], v̇_r [m/s²], ω̇_r [rad/s²]); see the classes for each type's equations."""
    kind = rr[REF_TYPE]
    if kind == SINE:
        v_r, a, x0, y0, psi = rr[1], rr[2], rr[4], rr[5], rr[6]
        w = 2.0 * np.pi * rr[3] / 60.0
        s, c = np.sin(w * t_s), np.cos(w * t_s)
        lx, ly, yaw, v, omega, v_dot, omega_dot = _from_curve(
            v_r * t_s, a * s, v_r, a * w * c, 0.0, -a * w * w * s, 0.0, -a * w * w * w * c)
        # the curve rotated by psi about (x0, y0): speeds and rates are unchanged (psi = 0
        # gives the unrotated values bit for bit: 1.0 * u - 0.0 * v == u)
        cp, sp = np.cos(psi), np.sin(psi)
        return (x0 + (cp * lx - sp * ly), y0 + (sp * lx + cp * ly), yaw + psi, v, omega, v_dot,
                omega_dot)
    if kind == LINE:
        x0, y0, yaw, speed, t0 = rr[1], rr[2], rr[3], rr[4], rr[5]
        d = speed * max(t_s - t0, 0.0)
        return (x0 + d * np.cos(yaw), y0 + d * np.sin(yaw), yaw,
                speed if t_s >= t0 else 0.0, 0.0, 0.0, 0.0)
    return duct_path_sample(rr, t_s)


@kernel
def _sample_all(rr, t_s, out):
    for i in range(t_s.shape[0]):
        (out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5],
         out[i, 6]) = reference_sample(rr, t_s[i])


def _sample(rr: FloatArray, t_s: ArrayLike) -> ReferenceSample:
    t = _times(t_s)
    out = np.empty((t.size, N_SAMPLE))
    _sample_all(rr, np.ascontiguousarray(t).reshape(-1), out)
    fields = {name: out[:, j].reshape(t.shape) for j, name in enumerate(SAMPLE_FIELDS)}
    return ReferenceSample(t_s=t, **fields)


class _Sampled:
    """``sample`` of a reference by its kernel row."""

    def row(self) -> FloatArray:
        raise NotImplementedError

    def sample(self, t_s: ArrayLike) -> ReferenceSample:
        """The reference at times ``t_s`` (scalar or array): :func:`reference_sample`."""
        return _sample(self.row(), t_s)


@dataclass(frozen=True)
class PaperSineReference(_Sampled):
    """The paper's test trajectory (Sec. 4.1), rotated by ``yaw0_rad`` (ψ) about its start:

        .. math::

            [X_r, Y_r](t) = [x_0, y_0] + R(ψ) [v_r t, A \\sin(Ω t)],    Ω = 2π f / 60  [rad/s]

    (Eq. of Sec. 4.1 for ψ = 0; ψ ≠ 0 only places the path elsewhere: ``anchor_spec``).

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
    yaw0_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("v_r_mps", "amplitude_m", "f", "x0_m", "y0_m", "yaw0_rad"):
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

    def row(self) -> FloatArray:
        """Kernel row: [SINE, v_r, A, f, x0, y0, ψ]."""
        return np.array([SINE, self.v_r_mps, self.amplitude_m, self.f, self.x0_m, self.y0_m,
                         self.yaw0_rad])


@dataclass(frozen=True)
class LineReference(_Sampled):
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

    def row(self) -> FloatArray:
        """Kernel row: [LINE, x0, y0, yaw, speed, t0]."""
        return np.array([LINE, self.x0_m, self.y0_m, self.yaw_rad, self.speed_mps, self.t0_s])


@dataclass(frozen=True)
class DuctPathReference(_Sampled):
    """A duct centre line of line and arc ``segments`` traversed at constant ``speed_mps``
    from pose (x0, y0, yaw0) starting at ``t0_s``, its arcs eased by clothoids of
    ``transition_m`` [m] (:func:`duct_path.ease_segments`; 0: the exact centre line).

    v_r is constant, v̇_r = 0. Exact centre line (``transition_m`` = 0): ω_r = v_r κ is
    piecewise constant and jumps at line/arc joints (Eq. (16)'s feed-forward sees the step),
    ω̇_r = 0. Eased: ω_r is continuous, ω̇_r = v_r² dκ/ds on the clothoids. Before ``t0_s`` the
    reference waits at the start pose; after the end it stops at the end pose
    (v_r = ω_r = 0), it does not extrapolate."""

    segments: tuple[Segment, ...]
    speed_mps: float = 0.05
    x0_m: float = 0.0
    y0_m: float = 0.0
    yaw0_rad: float = 0.0
    t0_s: float = 0.0
    transition_m: float = 0.0
    _row: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("speed_mps", "x0_m", "y0_m", "yaw0_rad", "t0_s", "transition_m"):
            _finite(name, getattr(self, name))
        if self.speed_mps <= 0.0:
            raise ValueError(f"speed_mps must be > 0, got {self.speed_mps!r}")
        if len(self.segments) == 0:
            raise ValueError("segments must not be empty")
        object.__setattr__(self, "segments", tuple(self.segments))
        path = ease_segments(self.segments, self.transition_m)
        object.__setattr__(self, "_row", path_row(path, self.speed_mps, self.t0_s, self.x0_m,
                                                  self.y0_m, self.yaw0_rad, DUCT_PATH))

    @property
    def length_m(self) -> float:
        """Length of the path traversed (eased if ``transition_m`` > 0) [m]."""
        return float(self._row[3])

    @property
    def duration_s(self) -> float:
        """Time to traverse the whole path [s]."""
        return float(self._row[5])

    def centreline(self) -> DuctPathReference:
        """The duct centre line this path is eased from (``transition_m`` = 0)."""
        return dataclasses.replace(self, transition_m=0.0)

    def row(self) -> FloatArray:
        """Kernel row (:func:`duct_path.path_row`): [DUCT_PATH, speed, t0, length, n_segments,
        duration], then per segment (s0, x0, y0, yaw0, κ0, dκ/ds)."""
        return self._row.copy()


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
    {"arc": {"radius_m": 0.5, "angle_rad": 1.57}}, {"line": 1.0}], "speed_mps": 0.05,
    "transition_m": 0.4}``.

    Omitted keys take the dataclass defaults; ``start`` (:data:`START_MODES`) is where the
    graph places the reference (``reference_anchor.anchor_spec``), not part of its shape.
    Unknown types or keys raise ValueError.
    """
    if "type" not in spec:
        raise ValueError(f"reference spec needs a 'type', got keys {sorted(spec)}")
    kind = spec["type"]
    if spec.get("start", "origin") not in START_MODES:  # where the graph places it
        raise ValueError(f"reference start must be one of {START_MODES}, got {spec['start']!r}")
    args = {k: v for k, v in spec.items() if k not in ("type", "start")}
    if kind == "paper_sine":
        _check_keys(kind, args, {"v_r_mps", "amplitude_m", "f", "x0_m", "y0_m", "yaw0_rad"})
        return PaperSineReference(**{k: float(v) for k, v in args.items()})
    if kind == "line":
        _check_keys(kind, args, {"x0_m", "y0_m", "yaw_rad", "speed_mps", "t0_s"})
        return LineReference(**{k: float(v) for k, v in args.items()})
    if kind == "duct_path":
        _check_keys(kind, args, {"segments", "speed_mps", "x0_m", "y0_m", "yaw0_rad", "t0_s",
                                 "transition_m"})
        if "segments" not in args:
            raise ValueError("reference type 'duct_path' needs 'segments'")
        raw: Sequence[Any] = args.pop("segments")
        if isinstance(raw, (str, Mapping)) or not isinstance(raw, Sequence):
            raise ValueError(f"segments must be a list, got {raw!r}")
        return DuctPathReference(
            segments=tuple(_segment(s) for s in raw), **{k: float(v) for k, v in args.items()}
        )
    raise ValueError(f"unknown reference type {kind!r} (expected paper_sine, line, duct_path)")

