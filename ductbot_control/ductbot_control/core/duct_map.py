r"""The duct map: centre line and width in the ``map`` frame, and the duct (Frenet) frame.

One description shared by the simulator (its walls are ``polyline_duct(centreline_m,
width_m)``) and the localizer (which must not import the simulator). The map is the centre
polyline (k, 2) and the width W. The duct frame of a pose is (s, y_d, psi_d): arc length
along the centre line, lateral offset of the CM from it (left +) and heading relative to its
tangent.

Interpretation (the paper gives no duct geometry): a polyline's tangent jumps at its vertices,
so the map's centre line is the smooth curve whose tangent angle theta(s) is linear between
the segment midpoints (a chain of circular arcs: the curvature kappa is constant between two
midpoints, exactly 1/R for a sampled arc of radius R). It stays within a fraction of a
millimetre of the polyline for the scenarios' 5 cm samples. The curve is tabulated every
``GRID_STEP_M``; lookups are linear interpolations (compiled kernels, ``jit.kernel``).

.. math::

    \mathbf{p}(s, y_d) = \mathbf{c}(s) + y_d\,\mathbf{n}(\theta(s)),\qquad
    \varphi = \theta(s) + \psi_d,\qquad \kappa(s) = \mathrm{d}\theta / \mathrm{d}s

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper): the duct the platform cleans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.jit import kernel

__all__ = ["DuctMap", "GRID_STEP_M", "frenet_to_map", "frenet_to_map_rows", "grid_lookup",
           "make_duct_map", "map_to_frenet", "map_to_frenet_rows", "nearest_index_from",
           "wrap_angle"]

Array = NDArray[np.float64]
GRID_STEP_M = 0.005


@kernel
def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class DuctMap:
    """Centre line (k, 2) [m] in ``map`` and width [m]; the tabulated curve (see module doc)."""

    centreline_m: Array
    width_m: float
    step_m: float = GRID_STEP_M
    # tabulated curve, filled by __post_init__: x, y, theta, kappa at s = i * step_m
    table: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.centreline_m, float)
        if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 2:
            raise ValueError(f"centreline_m must have shape (k >= 2, 2), got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise ValueError("centreline_m must be finite")
        if not (math.isfinite(self.width_m) and self.width_m > 0.0):
            raise ValueError(f"width_m must be finite and > 0, got {self.width_m!r}")
        if not (math.isfinite(self.step_m) and self.step_m > 0.0):
            raise ValueError(f"step_m must be finite and > 0, got {self.step_m!r}")
        seg = np.diff(c, axis=0)
        length = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(length <= 1e-9):
            raise ValueError("centreline_m has repeated points")
        object.__setattr__(self, "centreline_m", c)
        object.__setattr__(self, "table", _tabulate(c, length, np.arctan2(seg[:, 1], seg[:, 0]),
                                                    self.step_m))

    @property
    def length_m(self) -> float:
        """Arc length of the centre line [m]."""
        return float((self.table.shape[0] - 1) * self.step_m)

    def to_map(self, s_m: float, y_d_m: float, psi_d_rad: float) -> tuple[float, float, float]:
        """Map pose (x_m, y_m, yaw_rad) of a duct-frame pose."""
        return frenet_to_map(self.table, self.step_m, s_m, y_d_m, psi_d_rad)

    def to_duct(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[float, float, float]:
        """Duct-frame pose (s_m, y_d_m, psi_d_rad) of a map pose (nearest centre point)."""
        return map_to_frenet(self.table, self.step_m, x_m, y_m, yaw_rad)

    def curvature(self, s_m: float) -> float:
        """kappa(s) [1/m] (0 beyond the ends)."""
        return grid_lookup(self.table, self.step_m, s_m)[3]

    def walls_xy(self) -> Array:
        """Left and right wall curves, (2, n, 2) [m]: c(s) +- W/2 n(theta(s))."""
        x, y, th = self.table[:, 0], self.table[:, 1], self.table[:, 2]
        h = 0.5 * self.width_m
        n = np.stack([-np.sin(th), np.cos(th)], axis=-1)
        centre = np.stack([x, y], axis=-1)
        return np.stack([centre + h * n, centre - h * n])


def make_duct_map(centreline_m: ArrayLike, width_m: float) -> DuctMap:
    """A :class:`DuctMap` from a centre polyline (k, 2) [m] and a width [m]."""
    return DuctMap(centreline_m=np.asarray(centreline_m, float), width_m=float(width_m))


def _tabulate(c: Array, length: Array, heading: Array, step_m: float) -> Array:
    """(n, 4) table [x, y, theta, kappa] every ``step_m`` of the smooth centre line."""
    heading = np.unwrap(heading)
    s_vertex = np.concatenate([[0.0], np.cumsum(length)])
    s_mid = s_vertex[:-1] + 0.5 * length
    n = max(2, math.ceil(s_vertex[-1] / step_m) + 1)
    s = np.arange(n) * step_m
    theta = np.interp(s, s_mid, heading)
    kappa = np.zeros(n)
    if len(s_mid) > 1:
        slopes = np.diff(heading) / np.diff(s_mid)
        j = np.searchsorted(s_mid, s, side="right") - 1
        inside = (j >= 0) & (j < len(slopes))
        kappa[inside] = slopes[j[inside]]
    # positions: exact chord of each step's arc (theta linear over the step, to first order)
    th0, th1 = theta[:-1], theta[1:]
    half = 0.5 * (th1 - th0)
    chord = step_m * np.sinc(half / np.pi)
    mid = th0 + half
    x = c[0, 0] + np.concatenate([[0.0], np.cumsum(chord * np.cos(mid))])
    y = c[0, 1] + np.concatenate([[0.0], np.cumsum(chord * np.sin(mid))])
    table = np.stack([x, y, theta, kappa], axis=-1)
    table.flags.writeable = False
    return table


@kernel
def grid_lookup(table: Array, step_m: float, s_m: float) -> tuple[float, float, float, float]:
    """(x, y, theta, kappa) of the centre line at ``s_m``; beyond the ends the curve continues
    straight along its end tangent (kappa = 0)."""
    n = table.shape[0]
    u = s_m / step_m
    if u <= 0.0 or u >= n - 1:
        i = 0 if u <= 0.0 else n - 1
        ds = s_m - i * step_m
        th = table[i, 2]
        return table[i, 0] + ds * math.cos(th), table[i, 1] + ds * math.sin(th), th, 0.0
    i = int(u)
    f = u - i
    a, b = table[i], table[i + 1]
    return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), a[3])


@kernel
def frenet_to_map(table: Array, step_m: float, s_m: float, y_d_m: float, psi_d_rad: float
                  ) -> tuple[float, float, float]:
    r"""Map pose of a duct-frame pose.

    .. math:: (x, y) = \mathbf{c}(s) + y_d (-\sin\theta(s), \cos\theta(s)),\quad
              \varphi = \theta(s) + \psi_d

    Parameters
    ----------
    table : ndarray, shape (n, 4)
        :attr:`DuctMap.table`.
    step_m : float
        Table step [m].
    s_m, y_d_m, psi_d_rad : float
        Arc length [m], lateral offset [m] (left +), heading to the duct [rad].

    Returns
    -------
    tuple of float
        ``(x_m, y_m, yaw_rad)`` in ``map``, yaw wrapped to [-pi, pi).

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper).
    """
    x, y, th, _ = grid_lookup(table, step_m, s_m)
    return x - y_d_m * math.sin(th), y + y_d_m * math.cos(th), wrap_angle(th + psi_d_rad)


@kernel
def nearest_index(table: Array, x_m: float, y_m: float) -> int:
    """Index of the table point nearest to (x_m, y_m) [m], the first of equals (0 for a NaN
    point, as ``np.argmin``): one pass, no temporary arrays (it runs once per sample)."""
    best, i_best = math.inf, 0
    for i in range(table.shape[0]):
        d2 = (table[i, 0] - x_m) ** 2 + (table[i, 1] - y_m) ** 2
        if d2 < best:
            best, i_best = d2, i
    return i_best


# table points are at most one step apart (chords of step_m arcs); this margin covers rounding
_STEP_MARGIN = 1.0 + 1e-9


@kernel
def nearest_index_from(table: Array, step_m: float, x_m: float, y_m: float, hint: int) -> int:
    """:func:`nearest_index`'s index (the first of equals; 0 for a NaN point), found from a
    guess ``hint`` (e.g. the previous sample's index) instead of one pass over the table.

    Exact, not a local search: consecutive table points lie at most ``step_m`` apart, so when
    point i is at distance d_i from (x, y) the next m points are at least d_i - m step_m away;
    those that cannot come strictly closer than the best so far are skipped (one fewer than
    the bound allows). A good ``hint`` makes the best distance small from the start, so a
    series visits a few dozen of the table's points instead of all (``map_to_frenet_rows``).
    """
    n = table.shape[0]
    if not (math.isfinite(x_m) and math.isfinite(y_m)):
        return nearest_index(table, x_m, y_m)
    hint = min(max(hint, 0), n - 1)
    i_best = hint
    best = (table[hint, 0] - x_m) ** 2 + (table[hint, 1] - y_m) ** 2
    if not best < math.inf:  # a NaN table point: the plain pass decides
        return nearest_index(table, x_m, y_m)
    reach = step_m * _STEP_MARGIN
    # below d2 = (|best| + 2 reach)^2 the skip would be 0 (or 1 at a rounding edge): step on
    # without the square roots (visiting a point more never changes the result)
    near = (math.sqrt(best) + 2.0 * reach) ** 2
    i = 0
    while i < n:
        d2 = (table[i, 0] - x_m) ** 2 + (table[i, 1] - y_m) ** 2
        if d2 < best or (d2 == best and i < i_best):
            best, i_best = d2, i
            near = (math.sqrt(best) + 2.0 * reach) ** 2
        if d2 > best and not d2 < near:  # NaN: no skip
            i += max(int((math.sqrt(d2) - math.sqrt(best)) / reach) - 1, 0)
        i += 1
    return i_best


@kernel
def map_to_frenet(table: Array, step_m: float, x_m: float, y_m: float, yaw_rad: float
                  ) -> tuple[float, float, float]:
    r"""Duct-frame pose of a map pose: nearest table point, refined along its tangent.

    .. math:: s = s_i + \mathbf{t}_i\cdot(\mathbf{p} - \mathbf{c}_i),\quad
              y_d = \mathbf{n}_i\cdot(\mathbf{p} - \mathbf{c}_i),\quad
              \psi_d = \varphi - \theta(s)

    (the global nearest point: correct for offsets below the bends' radius, as in a duct).

    Parameters
    ----------
    table : ndarray, shape (n, 4)
        :attr:`DuctMap.table`.
    step_m : float
        Table step [m].
    x_m, y_m, yaw_rad : float
        Map pose [m, m, rad].

    Returns
    -------
    tuple of float
        ``(s_m, y_d_m, psi_d_rad)``, psi_d wrapped to [-pi, pi).

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper).
    """
    return _frenet_at(table, step_m, x_m, y_m, yaw_rad, nearest_index(table, x_m, y_m))


@kernel
def _frenet_at(table: Array, step_m: float, x_m: float, y_m: float, yaw_rad: float, i: int
               ) -> tuple[float, float, float]:
    """:func:`map_to_frenet` given the nearest table point's index i."""
    th = table[i, 2]
    dx, dy = x_m - table[i, 0], y_m - table[i, 1]
    s_m = i * step_m + math.cos(th) * dx + math.sin(th) * dy
    y_d = -math.sin(th) * dx + math.cos(th) * dy
    th_s = grid_lookup(table, step_m, s_m)[2]
    return s_m, y_d, wrap_angle(yaw_rad - th_s)


@kernel
def map_to_frenet_rows(table: Array, step_m: float, poses: Array) -> Array:
    """:func:`map_to_frenet` of every row of ``poses`` (n, 3) [m, m, rad]: (n, 3) of
    ``(s_m, y_d_m, psi_d_rad)`` (one compiled call for a series, not one per sample; the
    nearest point found from the previous row's, :func:`nearest_index_from`: same result)."""
    out = np.empty((poses.shape[0], 3))
    i = 0
    for k in range(poses.shape[0]):
        x, y = poses[k, 0], poses[k, 1]
        i = nearest_index_from(table, step_m, x, y, i)
        out[k, 0], out[k, 1], out[k, 2] = _frenet_at(table, step_m, x, y, poses[k, 2], i)
    return out


@kernel
def frenet_to_map_rows(table: Array, step_m: float, frenet: Array) -> Array:
    """:func:`frenet_to_map` of every row of ``frenet`` (n, 3) of ``(s_m, y_d_m, psi_d_rad)``:
    (n, 3) of ``(x_m, y_m, yaw_rad)``."""
    out = np.empty((frenet.shape[0], 3))
    for k in range(frenet.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = frenet_to_map(table, step_m, frenet[k, 0],
                                                        frenet[k, 1], frenet[k, 2])
    return out
