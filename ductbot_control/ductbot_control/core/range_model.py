r"""Predicted side-ranger readings from the duct map, and their Jacobian (ROS-free).

A ranger mounted at body (x_i, y_i) pointing gamma_i (+pi/2 left, -pi/2 right) with its cone
sampled by rays at offsets alpha_j (the simulator's first-echo model, ``ductbot_sim.core.duct``)
sees the wall of the duct of width W. With the CM at (s, y_d, psi_d) in the duct frame, the
sensor's map position q = p_CM + R(theta(s) + psi_d) (x_i, y_i) is projected on the map's centre
line: its own station s_i (the foot point, two Newton steps from s + x_i cos psi_d -
y_i sin psi_d), its lateral offset eta_i = n(theta(s_i)) . (q - c(s_i)); each ray makes
beta_ij = theta(s) + psi_d + gamma_i + alpha_j - theta(s_i) with the tangent there, and the
first echo is

.. math::

    r_i = \min_j \begin{cases}
        (W/2 - \eta_i)/\sin\beta_{ij} & \sin\beta_{ij} > 0 \text{ (left wall)}\\
        (W/2 + \eta_i)/(-\sin\beta_{ij}) & \sin\beta_{ij} < 0 \text{ (right wall)}
    \end{cases}

which is the issue's r_i = W/2 -+ (y_d + x_i sin psi_d) - offset_i with the cone and the
bend, plus the wall's own sagitta over the beam's along-duct travel u = r cos beta
(left wall curvature kappa_i / (1 - kappa_i W/2), right kappa_i / (1 + kappa_i W/2), kappa_i
the map's at s_i): r <- r + kappa_wall (r cos beta)^2 / (2 |sin beta|) on the left, minus on
the right.

Interpretation: the first version took the curvature at the CM's s for every sensor (the
centre line curving by kappa(s) xi^2 / 2 over the sensor's along-duct offset xi). Where the
curvature changes within the sensors' +-0.1 m (a bend's entry and exit) that model was wrong by
up to 6.5 mm, and it could not say which s the rangers see: at duct_bend's entry the front
rangers saw the curving walls as a heading error, which the filter's kappa(s) correlation
turned into an 80 mm run of s the wrong way (docs/sensing.md "Results"). Evaluated at each
sensor's own station the prediction depends on s exactly where the walls change, so
dr/ds enters H.

Jacobian. dr/dy_d and dr/dpsi_d are analytic: forward-mode derivatives carried through the
evaluation above, so they are the derivatives of the function computed (to rounding), not of
an idealised curve. The CM's map point c(s) does not move with y_d or psi_d; the sensor's does,
dq = n(theta(s)) dy_d + R'(theta(s) + psi_d) (x_i, y_i) dpsi_d; each foot-point step
s_i <- s_i + t(theta_i).(q - c(s_i)) is differentiated as written, with the table's
interpolation in s_i's cell (dc/ds its chord, dtheta/ds its slope); then
d eta_i = n(theta_i).(dq - dc) - (t(theta_i).(q - c)) d theta_i, d beta = d psi_d - d theta_i
and the chosen ray's r = gap / sin beta + sagitta differentiated in gap and beta (kappa is
constant in a cell). At the converged foot point this is the textbook d eta_i = n.dq,
d s_i = t.dq / (1 - kappa eta_i); after the two steps the difference is the steps' residual.
dr/ds stays a central difference over +- half the map's table step: the tabulated curve is
linear in each 5 mm cell, so its derivative in s is the cell's (with a step in theta's slope
at each cell edge where the curvature changes, and the chords' ripple); the slope over one
whole cell is the walls' change along the duct that the filter should see, and the ripple,
periodic over a cell, cancels in it. Where the map is one uniform arc or straight over every
station the difference looks up (``_uniform``), shifting s by one cell moves the whole
configuration rigidly along the curve, so the difference is 0 in exact arithmetic: there it
is 0 without the two evaluations (on straights and in constant arcs, most readings).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ductbot_control.core.duct_map import grid_lookup
from ductbot_control.core.jit import kernel

__all__ = ["UNIFORM_KAPPA_TOL", "UNIFORM_REACH_STEPS", "predicted_range", "ray_offsets",
           "sensor_range"]

# dr/ds is 0 where the map is one uniform arc or straight over all the central difference
# looks up: the stations of the evaluation at s +- this many table steps (a half-step shift
# of s moves a foot-point iterate by 1 / (1 - kappa eta) half steps, at most 2 steps for
# kappa eta <= 0.75; the lookup's cell is checked whole) ...
UNIFORM_REACH_STEPS = 4.0
# ... with the cells' curvature equal within this [1/m] (rounding of the tabulation; a step
# that small changes dr/ds by far less than H_S_BLIND)
UNIFORM_KAPPA_TOL = 1e-9


def ray_offsets(fov_rad: float, n_rays: int) -> NDArray[np.float64]:
    """Ray angles of a cone relative to its axis (edges and centre, as the simulator)."""
    if n_rays <= 1:
        return np.zeros(1)
    return np.linspace(-0.5 * fov_rad, 0.5 * fov_rad, n_rays)


@kernel
def _curve(table: NDArray[np.float64], step_m: float, s_m: float
           ) -> tuple[float, float, float, float, float, float, float]:
    """``grid_lookup``'s (x, y, theta, kappa) at ``s_m`` and the slopes of its interpolation
    there (dx/ds, dy/ds [-], dtheta/ds [1/m]): the cell's chord and theta step over the step;
    beyond the ends the straight continuation (cos theta, sin theta, 0)."""
    x, y, th, kappa = grid_lookup(table, step_m, s_m)
    u = s_m / step_m
    if u <= 0.0 or u >= table.shape[0] - 1:
        return x, y, th, kappa, math.cos(th), math.sin(th), 0.0
    a, b = table[int(u)], table[int(u) + 1]
    return (x, y, th, kappa, (b[0] - a[0]) / step_m, (b[1] - a[1]) / step_m,
            (b[2] - a[2]) / step_m)


@kernel
def _uniform(table: NDArray[np.float64], step_m: float, lo_m: float, hi_m: float) -> bool:
    """Whether the tabulated curve is one uniform arc (or straight) on [lo_m, hi_m]: every
    cell's curvature and theta step that of the first within ``UNIFORM_KAPPA_TOL``, and
    straight if the interval reaches beyond an end (where the curve continues straight)."""
    if not lo_m <= hi_m:  # NaN
        return False
    n = table.shape[0]
    i0 = int(min(max(lo_m / step_m, 0.0), n - 1.0))
    i1 = int(min(max(hi_m / step_m + 1.0, 0.0), n - 1.0))
    kappa = table[i0, 3] if i0 < n - 1 else 0.0
    tol = UNIFORM_KAPPA_TOL * step_m
    for j in range(i0, i1):
        if (abs(table[j, 3] - kappa) > UNIFORM_KAPPA_TOL
                or abs(table[j + 1, 2] - table[j, 2] - kappa * step_m) > tol):
            return False
    return abs(kappa) <= UNIFORM_KAPPA_TOL or (lo_m >= 0.0 and hi_m <= (n - 1) * step_m)


@kernel
def _rays(gamma_i_rad: float, alphas_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """cos and sin of each ray's direction gamma_i + alpha_j in the body frame, (2, R)."""
    rays = np.empty((2, alphas_rad.shape[0]))
    for j in range(alphas_rad.shape[0]):
        rays[0, j], rays[1, j] = math.cos(gamma_i_rad + alphas_rad[j]), math.sin(
            gamma_i_rad + alphas_rad[j])
    return rays


@kernel
def _echo_slope(ex_d: float, ey_d: float, th_d: float, yaw_d: float, c_i: float, s_n: float,
                along_m: float, side: float, sb: float, cb: float, gap_m: float,
                kappa_wall: float) -> float:
    """Derivative of the chosen ray's range along one direction, from the derivatives of the
    sensor's offset from its foot point (ex_d, ey_d [m per unit]), of theta_i (th_d) and of
    the yaw (yaw_d); c_i, s_n: cos, sin theta_i; along_m: t(theta_i).(q - c) [m]; side +1
    (left wall) or -1; sb = |sin beta|, cb = cos beta; gap_m = W/2 -+ eta [m]."""
    eta_d = -along_m * th_d - s_n * ex_d + c_i * ey_d
    beta_d = yaw_d - th_d
    gap_d = -side * eta_d
    sb_d = side * cb * beta_d  # |sin beta| = side sin beta
    cb_d = -side * sb * beta_d
    # r = gap / sb + kappa_wall gap^2 cb^2 / (2 sb^3)
    return (gap_d / sb - gap_m * sb_d / (sb * sb)
            + 0.5 * kappa_wall * gap_m / (sb * sb * sb)
            * (2.0 * gap_d * cb * cb + 2.0 * gap_m * cb * cb_d - 3.0 * gap_m * cb * cb * sb_d / sb))


@kernel
def _first_echo(table: NDArray[np.float64], step_m: float, s_m: float, y_d_m: float,
                c_psi: float, s_psi: float, half_width_m: float, x_i_m: float, y_i_m: float,
                rays: NDArray[np.float64], slopes: bool
                ) -> tuple[float, float, float, float, float]:
    """(r [m], dr/dy_d [-], dr/dpsi_d [m/rad], s_lo, s_hi [m]) of one ranger (module docstring;
    s_lo, s_hi: the lowest and highest arc length it looked the map up at) at heading
    cos, sin psi_d = ``c_psi``, ``s_psi``, its rays given as cos and sin of gamma_i + alpha_j
    (``rays`` (2, R)); the derivatives (forward mode, two directions: _y and _p) only with
    ``slopes``, else 0. Angles are added as products of their cosines and sines: 8 trig calls
    per evaluation instead of 14 + 2R."""
    cx, cy, th, _ = grid_lookup(table, step_m, s_m)
    sn_th, cs_th = math.sin(th), math.cos(th)
    cw, sw = cs_th * c_psi - sn_th * s_psi, sn_th * c_psi + cs_th * s_psi  # of the yaw
    qx = cx - y_d_m * sn_th + x_i_m * cw - y_i_m * sw
    qy = cy + y_d_m * cs_th + x_i_m * sw + y_i_m * cw
    qx_y, qy_y = -sn_th, cs_th
    qx_p, qy_p = -x_i_m * sw - y_i_m * cw, x_i_m * cw - y_i_m * sw
    s_i = s_m + x_i_m * c_psi - y_i_m * s_psi
    si_y, si_p = 0.0, -x_i_m * s_psi - y_i_m * c_psi
    s_lo, s_hi = min(s_m, s_i), max(s_m, s_i)
    for _ in range(2):  # the sensor's foot point on the centre line
        ax, ay, th_i, _, ax_s, ay_s, th_s = _curve(table, step_m, s_i)
        c_i, s_n = math.cos(th_i), math.sin(th_i)
        ex, ey = qx - ax, qy - ay
        if slopes:  # d(t.e) = (n.e) d theta_i + t.(dq - dc)
            eta_n = -s_n * ex + c_i * ey
            si_y += (eta_n * th_s * si_y + c_i * (qx_y - ax_s * si_y)
                     + s_n * (qy_y - ay_s * si_y))
            si_p += (eta_n * th_s * si_p + c_i * (qx_p - ax_s * si_p)
                     + s_n * (qy_p - ay_s * si_p))
        s_i += c_i * ex + s_n * ey
        s_lo, s_hi = min(s_lo, s_i), max(s_hi, s_i)
    ax, ay, th_i, kappa, ax_s, ay_s, th_s = _curve(table, step_m, s_i)
    c_i, s_n = math.cos(th_i), math.sin(th_i)
    ex, ey = qx - ax, qy - ay
    eta = -s_n * ex + c_i * ey
    c_rel, s_rel = cw * c_i + sw * s_n, sw * c_i - cw * s_n  # of yaw - theta_i
    kappa_left = kappa / (1.0 - kappa * half_width_m)
    kappa_right = kappa / (1.0 + kappa * half_width_m)
    best = math.inf
    # the chosen ray: side (+1 left wall, -1 right), |sin beta|, cos beta, gap, wall curvature
    side = sb_best = cb_best = gap_best = kw_best = 0.0
    for j in range(rays.shape[1]):  # beta_j = yaw - theta_i + gamma_i + alpha_j
        sb = s_rel * rays[0, j] + c_rel * rays[1, j]
        cb = c_rel * rays[0, j] - s_rel * rays[1, j]
        if sb > 1e-9:
            gap, kappa_wall, sd = half_width_m - eta, kappa_left, 1.0
        elif sb < -1e-9:
            gap, kappa_wall, sb, sd = half_width_m + eta, -kappa_right, -sb, -1.0
        else:
            continue
        r = gap / sb
        if 0.0 <= r < best:
            best = r + 0.5 * kappa_wall * gap * gap * cb * cb / (sb * sb * sb)
            side, sb_best, cb_best, gap_best, kw_best = sd, sb, cb, gap, kappa_wall
    if not (slopes and best < math.inf):
        return best, 0.0, 0.0, s_lo, s_hi
    along = c_i * ex + s_n * ey
    d_y = _echo_slope(qx_y - ax_s * si_y, qy_y - ay_s * si_y, th_s * si_y, 0.0, c_i, s_n, along,
                      side, sb_best, cb_best, gap_best, kw_best)
    d_psi = _echo_slope(qx_p - ax_s * si_p, qy_p - ay_s * si_p, th_s * si_p, 1.0, c_i, s_n,
                        along, side, sb_best, cb_best, gap_best, kw_best)
    return best, d_y, d_psi, s_lo, s_hi


@kernel
def sensor_range(table: NDArray[np.float64], step_m: float, s_m: float, y_d_m: float,
                 psi_d_rad: float, half_width_m: float, x_i_m: float, y_i_m: float,
                 gamma_i_rad: float, alphas_rad: NDArray[np.float64]) -> float:
    r"""Predicted reading [m] of one ranger (module docstring; +inf if no ray points at a
    wall).

    Parameters
    ----------
    table : ndarray, shape (n, 4)
        The duct map's curve (``duct_map.DuctMap.table``).
    step_m : float
        Its step [m].
    s_m, y_d_m, psi_d_rad : float
        Arc length [m], lateral offset [m] (left +) and heading to the duct [rad] of the CM.
    half_width_m : float
        W / 2 [m].
    x_i_m, y_i_m, gamma_i_rad : float
        Sensor mount in the body frame [m, m, rad].
    alphas_rad : ndarray, shape (R,)
        Ray offsets in the cone [rad] (:func:`ray_offsets`).

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper): the side
    ultrasonic sensors measuring the distance to the duct walls.
    """
    return _first_echo(table, step_m, s_m, y_d_m, math.cos(psi_d_rad), math.sin(psi_d_rad),
                       half_width_m, x_i_m, y_i_m, _rays(gamma_i_rad, alphas_rad), False)[0]


@kernel
def predicted_range(table: NDArray[np.float64], step_m: float, s_m: float, y_d_m: float,
                    psi_d_rad: float, half_width_m: float, x_i_m: float, y_i_m: float,
                    gamma_i_rad: float, alphas_rad: NDArray[np.float64]
                    ) -> tuple[float, float, float, float]:
    r"""Predicted reading of one ranger (:func:`sensor_range`, same parameters) and its
    Jacobian: dr/dy_d and dr/dpsi_d analytic, dr/ds a central difference over half the table
    step, 0 where the map is one uniform arc or straight over everything the difference looks
    up (module docstring).

    Returns
    -------
    tuple of float
        ``(r_m, dr_ds, dr_dy_d, dr_dpsi_d)``: range [m] (+inf if no ray points at a wall)
        and its partial derivatives [-, -, m/rad] (0 where the range is not finite).

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper).
    """
    w, xi, yi, y = half_width_m, x_i_m, y_i_m, y_d_m
    c, sn, rays = math.cos(psi_d_rad), math.sin(psi_d_rad), _rays(gamma_i_rad, alphas_rad)
    r, d_y, d_psi, s_lo, s_hi = _first_echo(table, step_m, s_m, y, c, sn, w, xi, yi, rays, True)
    if not math.isfinite(r):
        return r, 0.0, 0.0, 0.0
    h = 0.5 * step_m
    if _uniform(table, step_m, s_lo - UNIFORM_REACH_STEPS * step_m,
                s_hi + UNIFORM_REACH_STEPS * step_m):
        d_s = 0.0
    else:
        d_s = (_first_echo(table, step_m, s_m + h, y, c, sn, w, xi, yi, rays, False)[0]
               - _first_echo(table, step_m, s_m - h, y, c, sn, w, xi, yi, rays, False)[0]
               ) / (2 * h)
    if not (math.isfinite(d_s) and math.isfinite(d_y) and math.isfinite(d_psi)):
        return r, 0.0, 0.0, 0.0
    return r, d_s, d_y, d_psi
