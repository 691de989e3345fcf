"""Duct geometry, side ultrasonic range sensors and footprint-wall contact.

A ``Duct`` is a set of wall segments in the world (odom) frame, so bends are polylines: a
straight duct is two wall lines (``straight_duct``), a bent one the mitred offsets of a centre
polyline (``polyline_duct``).

Ultrasonic model (sensor_msgs/Range, REP 117): the beam is a cone of ``fov_rad`` sampled by
``n_rays`` rays (edges and centre); the reading is the nearest wall hit by any ray (the first
echo), plus Gaussian noise N(0, noise_std_m). Readings above max_range_m are +inf, below
min_range_m -inf; a dropout (probability dropout_prob: no echo received) reads +inf.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.params import PlatformParams

__all__ = ["Duct", "UltrasonicSensor", "default_sensors", "footprint_contact", "polyline_duct",
           "ranges", "straight_duct"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Duct:
    """Duct walls: ``walls_m`` (n, 2, 2) segments [[x0, y0], [x1, y1]] [m], world frame."""

    walls_m: Array
    width_m: float

    def __post_init__(self) -> None:
        walls = np.asarray(self.walls_m, float)
        if walls.ndim != 3 or walls.shape[1:] != (2, 2) or walls.shape[0] == 0:
            raise ValueError(f"walls_m must have shape (n, 2, 2), got {walls.shape}")
        if not np.all(np.isfinite(walls)):
            raise ValueError("walls_m must be finite")
        if not (math.isfinite(self.width_m) and self.width_m > 0.0):
            raise ValueError(f"width_m must be finite and > 0, got {self.width_m!r}")
        object.__setattr__(self, "walls_m", walls)


def polyline_duct(centreline_m: ArrayLike, width_m: float) -> Duct:
    """Duct of constant ``width_m`` around a centre polyline (k, 2), walls mitred at bends."""
    c = np.asarray(centreline_m, float)
    if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 2:
        raise ValueError(f"centreline_m must have shape (k >= 2, 2), got {c.shape}")
    seg = np.diff(c, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    if np.any(length <= 0.0):
        raise ValueError("centreline_m has repeated points")
    n = np.stack([-seg[:, 1], seg[:, 0]], axis=-1) / length[:, None]  # left normals
    # vertex offsets: end normals, mitre (n_a + n_b) / (1 + n_a . n_b) at interior vertices
    n_a, n_b = np.vstack([n[:1], n]), np.vstack([n, n[-1:]])
    miter = (n_a + n_b) / (1.0 + np.sum(n_a * n_b, axis=1))[:, None]
    half = 0.5 * width_m
    walls = []
    for side in (half, -half):
        v = c + side * miter
        walls.append(np.stack([v[:-1], v[1:]], axis=1))
    return Duct(walls_m=np.concatenate(walls), width_m=float(width_m))


def straight_duct(
    width_m: float = 0.8,
    length_m: float = 20.0,
    x0_m: float = -1.0,
    y0_m: float = 0.0,
    yaw_rad: float = 0.0,
) -> Duct:
    """Straight duct whose centre line starts at (x0, y0) and runs ``length_m`` along ``yaw``."""
    end = (x0_m + length_m * math.cos(yaw_rad), y0_m + length_m * math.sin(yaw_rad))
    return polyline_duct([(x0_m, y0_m), end], width_m)


@dataclass(frozen=True)
class UltrasonicSensor:
    """Range sensor mounted at body pose (x, y, yaw); defaults like an HC-SR04-class sensor."""

    name: str
    x_m: float
    y_m: float
    yaw_rad: float
    min_range_m: float = 0.02
    max_range_m: float = 4.0
    fov_rad: float = math.radians(15.0)
    noise_std_m: float = 0.003
    dropout_prob: float = 0.0
    n_rays: int = 5

    def __post_init__(self) -> None:
        for name in ("x_m", "y_m", "yaw_rad", "min_range_m", "max_range_m", "fov_rad",
                     "noise_std_m", "dropout_prob"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite, got {getattr(self, name)!r}")
        if not 0.0 <= self.min_range_m < self.max_range_m:
            raise ValueError(
                f"need 0 <= min_range_m < max_range_m, got {self.min_range_m!r}, "
                f"{self.max_range_m!r}"
            )
        if not 0.0 <= self.fov_rad < math.pi:
            raise ValueError(f"fov_rad must be in [0, pi), got {self.fov_rad!r}")
        if self.noise_std_m < 0.0:
            raise ValueError(f"noise_std_m must be >= 0, got {self.noise_std_m!r}")
        if not 0.0 <= self.dropout_prob <= 1.0:
            raise ValueError(f"dropout_prob must be in [0, 1], got {self.dropout_prob!r}")
        if self.n_rays < 1:
            raise ValueError(f"n_rays must be >= 1, got {self.n_rays!r}")


def default_sensors(params: PlatformParams | None = None) -> tuple[UltrasonicSensor, ...]:
    """Left and right side sensors at the CM station, on the sides, pointing +-90 deg."""
    t = (params or PlatformParams()).t_m
    return (UltrasonicSensor("left", 0.0, t, 0.5 * math.pi),
            UltrasonicSensor("right", 0.0, -t, -0.5 * math.pi))


def _cross(ax: Array, ay: Array, bx: Array, by: Array) -> Array:
    return ax * by - ay * bx


@functools.lru_cache(maxsize=16)
def _sensor_arrays(sensors: tuple[UltrasonicSensor, ...]) -> tuple[Array, ...]:
    """Per-sensor constants of :func:`ranges` (read-only): ray angles in the body frame
    (S, R, 1), mount x, y (S, 1, 1), noise std, dropout probability, min and max range (S,)."""
    offs = [np.linspace(-0.5 * s.fov_rad, 0.5 * s.fov_rad, s.n_rays) if s.n_rays > 1
            else np.zeros(1) for s in sensors]
    n_r = max(len(o) for o in offs)
    ang = np.array([np.resize(s.yaw_rad + o, n_r) for s, o in zip(sensors, offs, strict=True)])
    out = (ang[:, :, None],
           np.array([s.x_m for s in sensors])[:, None, None],
           np.array([s.y_m for s in sensors])[:, None, None],
           *(np.array([getattr(s, f) for s in sensors]) for f in (
               "noise_std_m", "dropout_prob", "min_range_m", "max_range_m")))
    for a in out:
        a.flags.writeable = False
    return out


def ranges(
    duct: Duct,
    pose: ArrayLike,
    sensors: Sequence[UltrasonicSensor],
    rng: np.random.Generator | None = None,
) -> Array:
    """Range readings (..., n_sensors) [m] at body poses (..., 3) = [X, Y, phi].

    Without ``rng`` the readings are noise- and dropout-free. With it, one normal and one
    uniform draw per reading are taken (always, so the stream does not depend on the scene).
    """
    pose = np.asarray(pose, float)
    if pose.shape[-1:] != (3,):
        raise ValueError(f"pose must have shape (..., 3), got {pose.shape}")
    X, Y, phi = (pose[..., i, None, None, None] for i in range(3))  # (..., 1, 1, 1)
    ang, sx, sy, std, p_drop, r_min, r_max = _sensor_arrays(tuple(sensors))
    c, s_ = np.cos(phi), np.sin(phi)
    ox, oy = X + c * sx - s_ * sy, Y + s_ * sx + c * sy  # (..., S, 1, 1)
    beam = phi + ang  # (..., S, R, 1)
    dx, dy = np.cos(beam), np.sin(beam)
    P = duct.walls_m[:, 0]
    E = duct.walls_m[:, 1] - P
    qx, qy = P[:, 0] - ox, P[:, 1] - oy  # (..., S, 1, W)
    den = _cross(dx, dy, E[:, 0], E[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = _cross(qx, qy, E[:, 0], E[:, 1]) / den
        u = _cross(qx, qy, dx, dy) / den
    hit = (np.abs(den) > 1e-12) & (dist >= 0.0) & (u >= 0.0) & (u <= 1.0)
    out = np.min(np.where(hit, dist, np.inf), axis=(-2, -1))  # (..., S)
    if rng is not None:
        out = out + std * rng.standard_normal(out.shape)
        dropped = rng.random(out.shape) < p_drop
    else:
        dropped = np.zeros(out.shape, bool)
    out = np.where(out > r_max, np.inf, np.where(out < r_min, -np.inf, out))
    return np.where(dropped, np.inf, out)


def footprint_contact(
    duct: Duct, pose: ArrayLike, params: PlatformParams, margin_m: float = 0.0
) -> NDArray[np.bool_]:
    """True where the platform rectangle touches or crosses a wall, shape (...,).

    The rectangle spans x in [-(L - a), a], y in [-t, t] about the CM, grown by ``margin_m``
    (wheel width, bumpers); segment-rectangle test by Liang-Barsky clipping.
    """
    pose = np.asarray(pose, float)
    if pose.shape[-1:] != (3,):
        raise ValueError(f"pose must have shape (..., 3), got {pose.shape}")
    X, Y, phi = (pose[..., i, None] for i in range(3))
    c, s = np.cos(phi), np.sin(phi)
    w = duct.walls_m
    d0x, d0y, d1x, d1y = w[:, 0, 0] - X, w[:, 0, 1] - Y, w[:, 1, 0] - X, w[:, 1, 1] - Y
    x0 = c * d0x + s * d0y  # body frame, (..., W)
    y0 = -s * d0x + c * d0y
    x1 = c * d1x + s * d1y
    y1 = -s * d1x + c * d1y
    dx, dy = x1 - x0, y1 - y0
    x_min, x_max = -(params.L_m - params.a_m) - margin_m, params.a_m + margin_m
    y_min, y_max = -params.t_m - margin_m, params.t_m + margin_m
    lo, hi = np.zeros(x0.shape), np.ones(x0.shape)
    inside = np.ones(x0.shape, bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for p, q in ((-dx, x0 - x_min), (dx, x_max - x0), (-dy, y0 - y_min), (dy, y_max - y0)):
            ratio = q / p
            lo = np.where(p < 0.0, np.maximum(lo, ratio), lo)
            hi = np.where(p > 0.0, np.minimum(hi, ratio), hi)
            inside &= (p != 0.0) | (q >= 0.0)
    return np.any(inside & (lo <= hi), axis=-1)
