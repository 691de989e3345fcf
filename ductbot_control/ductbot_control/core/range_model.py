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
dr/ds enters H. The Jacobian is by central differences (the projection and the map's
tabulated curve have no convenient closed form): over ``JAC_STEP`` in y_d and psi_d, over half
the map's table step in s (the slope over one 5 mm table cell, not the cell's own
interpolation ripple).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ductbot_control.core.duct_map import grid_lookup
from ductbot_control.core.jit import kernel

__all__ = ["JAC_STEP", "predicted_range", "ray_offsets", "sensor_range"]

JAC_STEP = 1e-6  # central-difference step of dr/dy_d [m] and dr/dpsi_d [rad]


def ray_offsets(fov_rad: float, n_rays: int) -> NDArray[np.float64]:
    """Ray angles of a cone relative to its axis (edges and centre, as the simulator)."""
    if n_rays <= 1:
        return np.zeros(1)
    return np.linspace(-0.5 * fov_rad, 0.5 * fov_rad, n_rays)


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
    cx, cy, th, _ = grid_lookup(table, step_m, s_m)
    yaw = th + psi_d_rad
    cw, sw = math.cos(yaw), math.sin(yaw)
    qx = cx - y_d_m * math.sin(th) + x_i_m * cw - y_i_m * sw
    qy = cy + y_d_m * math.cos(th) + x_i_m * sw + y_i_m * cw
    s_i = s_m + x_i_m * math.cos(psi_d_rad) - y_i_m * math.sin(psi_d_rad)
    for _ in range(2):  # the sensor's foot point on the centre line
        ax, ay, th_i, _ = grid_lookup(table, step_m, s_i)
        s_i += math.cos(th_i) * (qx - ax) + math.sin(th_i) * (qy - ay)
    ax, ay, th_i, kappa = grid_lookup(table, step_m, s_i)
    eta = -math.sin(th_i) * (qx - ax) + math.cos(th_i) * (qy - ay)
    base = yaw + gamma_i_rad - th_i
    kappa_left = kappa / (1.0 - kappa * half_width_m)
    kappa_right = kappa / (1.0 + kappa * half_width_m)
    best = math.inf
    for alpha in alphas_rad:
        sb = math.sin(base + alpha)
        cb = math.cos(base + alpha)
        if sb > 1e-9:
            gap, kappa_wall = half_width_m - eta, kappa_left
        elif sb < -1e-9:
            gap, kappa_wall, sb = half_width_m + eta, -kappa_right, -sb
        else:
            continue
        r = gap / sb
        if 0.0 <= r < best:
            best = r + 0.5 * kappa_wall * gap * gap * cb * cb / (sb * sb * sb)
    return best


@kernel
def predicted_range(table: NDArray[np.float64], step_m: float, s_m: float, y_d_m: float,
                    psi_d_rad: float, half_width_m: float, x_i_m: float, y_i_m: float,
                    gamma_i_rad: float, alphas_rad: NDArray[np.float64]
                    ) -> tuple[float, float, float, float]:
    r"""Predicted reading of one ranger (:func:`sensor_range`, same parameters) and its
    Jacobian by central differences (over half the table step in s, ``JAC_STEP`` in y_d and
    psi_d).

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
    w, xi, yi, gi, al = half_width_m, x_i_m, y_i_m, gamma_i_rad, alphas_rad
    r = sensor_range(table, step_m, s_m, y_d_m, psi_d_rad, w, xi, yi, gi, al)
    if not math.isfinite(r):
        return r, 0.0, 0.0, 0.0
    h = 0.5 * step_m
    d_s = (sensor_range(table, step_m, s_m + h, y_d_m, psi_d_rad, w, xi, yi, gi, al)
           - sensor_range(table, step_m, s_m - h, y_d_m, psi_d_rad, w, xi, yi, gi, al)) / (2 * h)
    h = JAC_STEP
    d_y = (sensor_range(table, step_m, s_m, y_d_m + h, psi_d_rad, w, xi, yi, gi, al)
           - sensor_range(table, step_m, s_m, y_d_m - h, psi_d_rad, w, xi, yi, gi, al)) / (2 * h)
    d_psi = (sensor_range(table, step_m, s_m, y_d_m, psi_d_rad + h, w, xi, yi, gi, al)
             - sensor_range(table, step_m, s_m, y_d_m, psi_d_rad - h, w, xi, yi, gi, al)
             ) / (2 * h)
    if not (math.isfinite(d_s) and math.isfinite(d_y) and math.isfinite(d_psi)):
        return r, 0.0, 0.0, 0.0
    return r, d_s, d_y, d_psi
