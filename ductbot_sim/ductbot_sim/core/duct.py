"""Duct geometry, side ultrasonic range sensors and footprint-wall contact.

A ``Duct`` is a set of wall segments in the world (odom) frame, so bends are polylines: a
straight duct is two wall lines (``straight_duct``), a bent one the mitred offsets of a centre
polyline (``polyline_duct``).

Ultrasonic model (sensor_msgs/Range, REP 117): the beam is a cone of ``fov_rad`` sampled by
``n_rays`` rays (edges and centre); the reading is the nearest wall hit by any ray (the first
echo), plus Gaussian noise N(0, noise_std_m). Readings above max_range_m are +inf, below
min_range_m -inf; a dropout (probability dropout_prob: no echo received) reads +inf.

Kernels: :func:`ray_distance` (one ray against every wall) and :func:`footprint_touches` (one
pose's rectangle against every wall); ``ranges`` and ``footprint_contact`` run them over poses
of any batch shape. Noise and dropout draws are taken from the caller's generator before the
kernel runs (one normal and one uniform per reading), so they never depend on the scene.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core import jit
from ductbot_control.core.jit import kernel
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
        jit.warm_up("duct")  # kernels loaded before the first reading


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


@kernel
def ray_distance(walls_m, ox_m, oy_m, angle_rad):
    """Distance [m] from (ox, oy) along the world direction ``angle_rad`` to the nearest wall
    segment of ``walls_m`` (n, 2, 2); +inf if no wall is hit (parallel walls never are)."""
    dx, dy = np.cos(angle_rad), np.sin(angle_rad)
    best = np.inf
    for i in range(walls_m.shape[0]):
        px, py = walls_m[i, 0, 0], walls_m[i, 0, 1]
        ex, ey = walls_m[i, 1, 0] - px, walls_m[i, 1, 1] - py
        qx, qy = px - ox_m, py - oy_m
        den = dx * ey - dy * ex
        if abs(den) > 1e-12:
            dist = (qx * ey - qy * ex) / den
            u = (qx * dy - qy * dx) / den
            if dist >= 0.0 and 0.0 <= u <= 1.0 and dist < best:
                best = dist
    return best


@kernel
def _ranges_all(walls_m, poses, ang, mount, noise, dropped, out):
    """Noisy readings out (N, S) of poses (N, 3) for sensors with ray angles ang (S, R), mounts
    (S, 5) = (x, y, noise std, min, max) and the pre-drawn noise / dropout flags (N, S)."""
    for n in range(poses.shape[0]):
        X, Y, phi = poses[n, 0], poses[n, 1], poses[n, 2]
        c, s = np.cos(phi), np.sin(phi)
        for j in range(ang.shape[0]):
            sx, sy = mount[j, 0], mount[j, 1]
            ox, oy = X + c * sx - s * sy, Y + s * sx + c * sy
            r = np.inf
            for k in range(ang.shape[1]):
                r = min(r, ray_distance(walls_m, ox, oy, phi + ang[j, k]))
            r = r + mount[j, 2] * noise[n, j]
            if r > mount[j, 4]:
                r = np.inf
            elif r < mount[j, 3]:
                r = -np.inf
            out[n, j] = np.inf if dropped[n, j] else r


@functools.lru_cache(maxsize=16)
def _sensor_arrays(sensors: tuple[UltrasonicSensor, ...]) -> tuple[Array, Array, Array]:
    """Per-sensor constants of :func:`ranges` (read-only): ray angles in the body frame (S, R)
    (shorter fans repeat their rays), mounts (S, 5) = (x, y, noise std, min, max range), the
    dropout probabilities (S,)."""
    offs = [np.linspace(-0.5 * s.fov_rad, 0.5 * s.fov_rad, s.n_rays) if s.n_rays > 1
            else np.zeros(1) for s in sensors]
    n_r = max(len(o) for o in offs)
    ang = np.array([np.resize(s.yaw_rad + o, n_r) for s, o in zip(sensors, offs, strict=True)])
    mount = np.array([(s.x_m, s.y_m, s.noise_std_m, s.min_range_m, s.max_range_m)
                      for s in sensors])
    p_drop = np.array([s.dropout_prob for s in sensors])
    for a in (ang, mount, p_drop):
        a.flags.writeable = False
    return ang, mount, p_drop


def _warm_up() -> None:
    """Load (or compile) the kernels of :func:`ranges` and :func:`footprint_contact`."""
    walls = np.array([[[0.0, 1.0], [1.0, 1.0]]])
    ang, mount, _ = _sensor_arrays(default_sensors())
    _ranges_all(walls, np.zeros((1, 3)), ang, mount, np.zeros((1, 2)), np.zeros((1, 2), bool),
                np.empty((1, 2)))
    _contact_all(walls, np.zeros((1, 3)), np.zeros(4), np.empty(1, bool))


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
    ang, mount, p_drop = _sensor_arrays(tuple(sensors))
    shape = pose.shape[:-1] + (len(sensors),)
    if rng is not None:
        noise = rng.standard_normal(shape)
        dropped = rng.random(shape) < p_drop
    else:
        noise, dropped = np.zeros(shape), np.zeros(shape, bool)
    out = np.empty(shape)
    _ranges_all(duct.walls_m, np.ascontiguousarray(pose).reshape(-1, 3), ang, mount,
                noise.reshape(-1, len(sensors)), dropped.reshape(-1, len(sensors)),
                out.reshape(-1, len(sensors)))
    return out


@kernel
def footprint_touches(walls_m, X_m, Y_m, yaw_rad, x_min, x_max, y_min, y_max):
    """Whether the body rectangle [x_min, x_max] x [y_min, y_max] [m] at pose (X, Y, yaw)
    touches or crosses a wall segment (Liang-Barsky clipping of each segment, body frame)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    for i in range(walls_m.shape[0]):
        d0x, d0y = walls_m[i, 0, 0] - X_m, walls_m[i, 0, 1] - Y_m
        d1x, d1y = walls_m[i, 1, 0] - X_m, walls_m[i, 1, 1] - Y_m
        x0, y0 = c * d0x + s * d0y, -s * d0x + c * d0y
        x1, y1 = c * d1x + s * d1y, -s * d1x + c * d1y
        dx, dy = x1 - x0, y1 - y0
        lo, hi, inside = 0.0, 1.0, True
        for p, q in ((-dx, x0 - x_min), (dx, x_max - x0), (-dy, y0 - y_min), (dy, y_max - y0)):
            if p < 0.0:
                lo = max(lo, q / p)
            elif p > 0.0:
                hi = min(hi, q / p)
            elif q < 0.0:
                inside = False
        if inside and lo <= hi:
            return True
    return False


@kernel
def _contact_all(walls_m, poses, box, out):
    for n in range(poses.shape[0]):
        out[n] = footprint_touches(walls_m, poses[n, 0], poses[n, 1], poses[n, 2], box[0],
                                   box[1], box[2], box[3])


def footprint_contact(
    duct: Duct, pose: ArrayLike, params: PlatformParams, margin_m: float = 0.0
) -> NDArray[np.bool_]:
    """True where the platform rectangle touches or crosses a wall, shape (...,).

    The rectangle spans x in [-(L - a), a], y in [-t, t] about the CM, grown by ``margin_m``
    (wheel width, bumpers); :func:`footprint_touches` per pose.
    """
    pose = np.asarray(pose, float)
    if pose.shape[-1:] != (3,):
        raise ValueError(f"pose must have shape (..., 3), got {pose.shape}")
    box = np.array([-(params.L_m - params.a_m) - margin_m, params.a_m + margin_m,
                    -params.t_m - margin_m, params.t_m + margin_m])
    out = np.empty(pose.shape[:-1], bool)
    _contact_all(duct.walls_m, np.ascontiguousarray(pose).reshape(-1, 3), box, out.reshape(-1))
    return out


jit.register_warm_up("duct", [__file__], _warm_up, 1.0)
