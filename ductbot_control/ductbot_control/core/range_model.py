r"""Predicted side-ranger readings in the duct frame, and their Jacobian (ROS-free).

A ranger mounted at body (x_i, y_i) pointing gamma_i (+pi/2 left, -pi/2 right) with its cone
sampled by rays at offsets alpha_j (the simulator's first-echo model, ``ductbot_sim.core.duct``)
sees the wall of the duct of width W. With the CM at lateral offset y_d and heading psi_d to
the duct, the sensor sits at tangent-frame coordinates

.. math::

    \xi_i = x_i\cos\psi_d - y_i\sin\psi_d,\qquad
    \eta_i = y_d + x_i\sin\psi_d + y_i\cos\psi_d - \tfrac12\kappa\,\xi_i^2

(the centre line curves away by kappa xi^2 / 2 over xi), its beam makes the angle
beta_ij = psi_d - kappa xi_i + gamma_i + alpha_j with the local tangent, and the first echo is

.. math::

    r_i = \min_j \begin{cases}
        (W/2 - \eta_i)/\sin\beta_{ij} & \sin\beta_{ij} > 0 \text{ (left wall)}\\
        (W/2 + \eta_i)/(-\sin\beta_{ij}) & \sin\beta_{ij} < 0 \text{ (right wall)}
    \end{cases}

which is the issue's r_i = W/2 -+ (y_d + x_i sin psi_d) - offset_i with the cone and the
bend's curvature, plus the wall's own sagitta over the beam's along-duct travel u = r cos beta
(left wall curvature kappa / (1 - kappa W/2), right kappa / (1 + kappa W/2)):
r <- r + kappa_wall (r cos beta)^2 / (2 |sin beta|) on the left, minus on the right.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ductbot_control.core.jit import kernel

__all__ = ["predicted_range", "ray_offsets"]


def ray_offsets(fov_rad: float, n_rays: int) -> NDArray[np.float64]:
    """Ray angles of a cone relative to its axis (edges and centre, as the simulator)."""
    if n_rays <= 1:
        return np.zeros(1)
    return np.linspace(-0.5 * fov_rad, 0.5 * fov_rad, n_rays)


@kernel
def predicted_range(y_d_m: float, psi_d_rad: float, kappa_1pm: float, half_width_m: float,
                    x_i_m: float, y_i_m: float, gamma_i_rad: float,
                    alphas_rad: NDArray[np.float64]) -> tuple[float, float, float]:
    r"""Predicted reading of one ranger and its derivatives (see the module docstring).

    Parameters
    ----------
    y_d_m, psi_d_rad : float
        Lateral offset [m] (left +) and heading to the duct [rad] of the CM.
    kappa_1pm : float
        Centre-line curvature kappa(s) [1/m] (left turn +).
    half_width_m : float
        W / 2 [m].
    x_i_m, y_i_m, gamma_i_rad : float
        Sensor mount in the body frame [m, m, rad].
    alphas_rad : ndarray, shape (R,)
        Ray offsets in the cone [rad] (:func:`ray_offsets`).

    Returns
    -------
    tuple of float
        ``(r_m, dr_dy_d, dr_dpsi_d)``: range [m] (+inf if no ray points at a wall) and its
        partial derivatives [-, m/rad].

    References
    ----------
    "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
    Platforms" (skid-steering PD-backstepping paper, /work/shared/paper): the side
    ultrasonic sensors measuring the distance to the duct walls.
    """
    c, s = math.cos(psi_d_rad), math.sin(psi_d_rad)
    xi = x_i_m * c - y_i_m * s
    dxi = -x_i_m * s - y_i_m * c
    eta = y_d_m + x_i_m * s + y_i_m * c - 0.5 * kappa_1pm * xi * xi
    deta = x_i_m * c - y_i_m * s - kappa_1pm * xi * dxi
    dbeta = 1.0 - kappa_1pm * dxi
    base = psi_d_rad - kappa_1pm * xi + gamma_i_rad
    kappa_left = kappa_1pm / (1.0 - kappa_1pm * half_width_m)
    kappa_right = kappa_1pm / (1.0 + kappa_1pm * half_width_m)
    best, d_y, d_psi = math.inf, 0.0, 0.0
    for alpha in alphas_rad:
        beta = base + alpha
        sb, cb = math.sin(beta), math.cos(beta)
        if sb > 1e-9:
            gap, sign, kappa_wall = half_width_m - eta, -1.0, kappa_left
        elif sb < -1e-9:
            gap, sign, kappa_wall, sb = half_width_m + eta, 1.0, -kappa_right, -sb
            cb = -cb
        else:
            continue
        r = gap / sb
        if 0.0 <= r < best:
            f = cb * cb / (sb * sb * sb)  # sagitta: kappa_wall gap^2 f / 2
            df = (-2.0 * cb * sb * sb - 3.0 * cb * cb * cb) / (sb * sb * sb * sb)
            best = r + 0.5 * kappa_wall * gap * gap * f
            d_y = sign / sb + kappa_wall * gap * f * sign
            d_psi = (sign * deta / sb - gap * cb / (sb * sb) * dbeta
                     + kappa_wall * (gap * sign * deta * f + 0.5 * gap * gap * df * dbeta))
    return best, d_y, d_psi
