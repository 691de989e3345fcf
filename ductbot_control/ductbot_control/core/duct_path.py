"""Duct path geometry: line, arc and clothoid segments, the easing of a duct centre line's
curvature steps, and the kernel that samples a duct path reference.

A duct's centre line is lines and circular arcs; its curvature steps at every joint, and a
reference that follows it exactly commands a step of ω_r = v_r κ. :func:`ease_segments` turns
it into the path a planner would give a skid-steer robot: every arc is entered and left through
a clothoid (curvature linear in arc length) of length ``transition_m`` L, so κ, and ω_r, are
continuous (ω̇_r = v_r² dκ/ds is piecewise constant).

Easing (the classical railway transition curve, our choice; the paper has no duct path): the
eased arc keeps the duct arc's centre and turns at the smaller radius R_c = R − p, where p is
the clothoids' shift (p ≈ L² / (24 R_c)); each clothoid starts on the duct's straight k ≈ L/2
before the arc's tangent point. Entry and exit straights are therefore exactly the duct's
centre line, and across the bend the path lies inside the duct centre line by at most p
(13 mm for L = 0.5 m, R = 0.8 m): a small, known offset toward the bend's inside, which the
localizer and the wall clearance see as an ordinary lateral offset.

Kernel row of a path (:func:`path_row`): a head of ``N_PATH_HEAD`` values (type code, speed,
t0, length, number of segments, duration), then per segment ``SEGMENT_STRIDE`` values: arc
length, x, y, yaw at its start, curvature κ0 at its start and dκ/ds (0 for lines and arcs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ductbot_control.core.jit import kernel

__all__ = ["ArcSegment", "ClothoidSegment", "LineSegment", "N_PATH_HEAD", "SEGMENT_STRIDE",
           "Segment", "advance", "clothoid_advance", "duct_path_sample", "ease_segments",
           "path_row"]

N_PATH_HEAD = 6
SEGMENT_STRIDE = 6
# 6-point Gauss-Legendre nodes and weights on [-1, 1]
_GL_X = np.array([-0.9324695142031521, -0.6612093864662645, -0.2386191860831969,
                  0.2386191860831969, 0.6612093864662645, 0.9324695142031521])
_GL_W = np.array([0.1713244923791704, 0.3607615730481386, 0.4679139345726910,
                  0.4679139345726910, 0.3607615730481386, 0.1713244923791704])
_PANEL_RAD = 0.1  # heading change per quadrature panel (< 3e-15 m from 0.001 rad panels)


@kernel
def advance(kappa, d, x, y, yaw):
    """Pose after arc length ``d`` [m] along constant curvature ``kappa`` [1/m] (0 = straight)."""
    yaw_end = yaw + kappa * d
    if abs(kappa) < 1e-12:
        return x + d * np.cos(yaw), y + d * np.sin(yaw), yaw_end
    return (x + (np.sin(yaw_end) - np.sin(yaw)) / kappa,
            y + (np.cos(yaw) - np.cos(yaw_end)) / kappa, yaw_end)


@kernel
def clothoid_advance(kappa0, dkappa, d, x, y, yaw):
    """Pose after arc length ``d`` [m] along curvature κ(u) = ``kappa0`` + ``dkappa`` u [1/m]:
    yaw(u) = yaw + κ0 u + dκ u²/2, position by composite Gauss-Legendre quadrature of
    (cos, sin) yaw(u) (the Fresnel integrals)."""
    swing = abs(kappa0) * d + 0.5 * abs(dkappa) * d * d
    n = 1 + int(swing / _PANEL_RAD)
    h = d / n
    sx, sy = 0.0, 0.0
    for j in range(n):
        mid = (j + 0.5) * h
        for q in range(6):
            u = mid + 0.5 * h * _GL_X[q]
            a = yaw + kappa0 * u + 0.5 * dkappa * u * u
            sx += _GL_W[q] * np.cos(a)
            sy += _GL_W[q] * np.sin(a)
    return x + 0.5 * h * sx, y + 0.5 * h * sy, yaw + kappa0 * d + 0.5 * dkappa * d * d


@kernel
def duct_path_sample(rr, t_s):
    """The duct path reference of row ``rr`` (:func:`path_row`) at time ``t_s`` [s]: (x [m],
    y [m], φ_r [rad], v_r [m/s], ω_r = v_r κ [rad/s], v̇_r = 0, ω̇_r = v_r² dκ/ds [rad/s²]);
    at rest (v_r = ω_r = ω̇_r = 0) before t0 and after the end."""
    speed, t0, total, n_seg, duration = rr[1], rr[2], rr[3], int(rr[4]), rr[5]
    s = min(max(speed * (t_s - t0), 0.0), total)
    moving = t_s >= t0 and t_s < t0 + duration
    i = 0
    while i + 1 < n_seg and rr[N_PATH_HEAD + SEGMENT_STRIDE * (i + 1)] <= s:
        i += 1
    k = N_PATH_HEAD + SEGMENT_STRIDE * i
    kappa, dkappa, d = rr[k + 4], rr[k + 5], s - rr[k]
    if dkappa == 0.0:
        x, y, yaw = advance(kappa, d, rr[k + 1], rr[k + 2], rr[k + 3])
    else:
        x, y, yaw = clothoid_advance(kappa, dkappa, d, rr[k + 1], rr[k + 2], rr[k + 3])
        kappa = kappa + dkappa * d
    if not moving:
        return x, y, yaw, 0.0, 0.0, 0.0, 0.0
    return x, y, yaw, speed, speed * kappa, 0.0, speed * speed * dkappa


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

    @property
    def curvature_rate_1pm2(self) -> float:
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

    @property
    def curvature_rate_1pm2(self) -> float:
        return 0.0


@dataclass(frozen=True)
class ClothoidSegment:
    """Clothoid of ``length_m`` > 0 whose curvature runs linearly from ``start_curvature_1pm``
    to ``end_curvature_1pm`` [1/m] (built by :func:`ease_segments`)."""

    length_m: float
    start_curvature_1pm: float
    end_curvature_1pm: float

    @property
    def curvature_1pm(self) -> float:
        return self.start_curvature_1pm

    @property
    def curvature_rate_1pm2(self) -> float:
        """dκ/ds [1/m²]."""
        return (self.end_curvature_1pm - self.start_curvature_1pm) / self.length_m


Segment = LineSegment | ArcSegment | ClothoidSegment


def _transition_shift(radius_m: float, transition_m: float) -> tuple[float, float, float]:
    """(R_c, k, τ) of a symmetric line-clothoid-arc-clothoid-line bend concentric with an arc
    of ``radius_m``: the eased radius R_c with R_c + p(R_c) = R (p the clothoid's shift), the
    clothoid's start k before the arc's tangent point along the straight, and the heading
    τ = L / (2 R_c) turned by each clothoid."""
    r_c = radius_m - transition_m**2 / (24.0 * radius_m)
    for _ in range(100):  # fixed point: p depends weakly on R_c (dp/dR_c ≈ −p/R_c)
        x_c, y_c, _ = clothoid_advance(0.0, 1.0 / (r_c * transition_m), transition_m,
                                       0.0, 0.0, 0.0)
        tau = transition_m / (2.0 * r_c)
        shift = y_c - r_c * (1.0 - math.cos(tau))
        r_next = radius_m - shift
        if abs(r_next - r_c) < 1e-15 * radius_m:
            break
        r_c = r_next
    return r_c, x_c - r_c * math.sin(tau), tau


def ease_segments(segments: tuple[Segment, ...], transition_m: float) -> tuple[Segment, ...]:
    """The duct centre line ``segments`` (lines and arcs) with every arc eased by clothoids of
    ``transition_m`` [m] (module docstring); ``transition_m`` = 0 returns ``segments``.

    Every arc must lie between two lines that are long enough to give up the clothoids' k
    (about L/2 each), and turn by more than the clothoids (L / R_c); ValueError otherwise."""
    if not (math.isfinite(transition_m) and transition_m >= 0.0):
        raise ValueError(f"transition_m must be finite and >= 0, got {transition_m!r}")
    if transition_m == 0.0:
        return segments
    lines = [seg.length_m if isinstance(seg, LineSegment) else 0.0 for seg in segments]
    bends: dict[int, tuple[float, float, float]] = {}
    for i, seg in enumerate(segments):
        if not isinstance(seg, ArcSegment):
            continue
        if not (0 < i < len(segments) - 1 and isinstance(segments[i - 1], LineSegment)
                and isinstance(segments[i + 1], LineSegment)):
            raise ValueError(f"transition_m > 0 needs every arc between two lines (arc {i})")
        r_c, k, tau = _transition_shift(seg.radius_m, transition_m)
        if 2.0 * tau >= abs(seg.angle_rad):
            raise ValueError(f"transition_m {transition_m} m is too long for arc {i}: its "
                             f"clothoids turn {2.0 * tau:.3f} rad of its {abs(seg.angle_rad):.3f}")
        bends[i] = (r_c, k, tau)
        lines[i - 1] -= k
        lines[i + 1] -= k
    out: list[Segment] = []
    for i, seg in enumerate(segments):
        if isinstance(seg, LineSegment):
            if lines[i] <= 0.0:
                raise ValueError(f"transition_m {transition_m} m leaves line {i} "
                                 f"({seg.length_m} m) no length")
            out.append(LineSegment(lines[i]))
            continue
        if not isinstance(seg, ArcSegment):
            raise ValueError(f"a duct centre line is lines and arcs, segment {i} is {seg!r}")
        r_c, _, tau = bends[i]
        kappa = math.copysign(1.0 / r_c, seg.angle_rad)
        out += [ClothoidSegment(transition_m, 0.0, kappa),
                ArcSegment(r_c, math.copysign(abs(seg.angle_rad) - 2.0 * tau, seg.angle_rad)),
                ClothoidSegment(transition_m, kappa, 0.0)]
    return tuple(out)


def path_row(segments: tuple[Segment, ...], speed_mps: float, t0_s: float, x0_m: float,
             y0_m: float, yaw0_rad: float, type_code: float) -> np.ndarray:
    """Kernel row of ``segments`` from pose (x0, y0, yaw0) at ``speed_mps`` from ``t0_s``
    (module docstring; ``type_code`` is the reference row's type)."""
    length = float(sum(seg.length_m for seg in segments))
    head = [type_code, speed_mps, t0_s, length, len(segments), length / speed_mps]
    starts = np.empty((len(segments), SEGMENT_STRIDE))
    s, x, y, yaw = 0.0, x0_m, y0_m, yaw0_rad
    for i, seg in enumerate(segments):
        kappa, dkappa = seg.curvature_1pm, seg.curvature_rate_1pm2
        starts[i] = s, x, y, yaw, kappa, dkappa
        if dkappa == 0.0:
            x, y, yaw = advance(kappa, seg.length_m, x, y, yaw)
        else:
            x, y, yaw = clothoid_advance(kappa, dkappa, seg.length_m, x, y, yaw)
        s += seg.length_m
    return np.concatenate([head, starts.ravel()])
