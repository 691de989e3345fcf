"""Brush-duct interaction disturbance, paper Eqs. (10)-(14).

Symbols:
    theta(t)  upper-arm angle from the horizontal, arm reaching to the left (+y) wall [rad]
              theta = theta_0 - dtheta cos(2 pi f t), f = 1 / arm_period_s (not in the paper)
    F'_s      = F_p (2/pi) atan(k_s sin(2 pi f t))                                     (Eq. 14)
    F_s       = |F'_s + 0.05 r_n F'_s|, r_n ~ U(0, 1) drawn once per control period    (Eq. 13)
    z_l, z_r  side loads [N] (Eq. 10, m_1 sign corrected in z_r):
              z_l = m g/2 + F_s sin(theta)/2 + cos(theta)/(2t) (-F_s r_b + m_b g l + m_1 g l/2)
              z_r = m g/2 + F_s sin(theta)/2 + cos(theta)/(2t) ( F_s r_b - m_b g l - m_1 g l/2)
    F_zi      = [(L-a)/L z_l, (L-a)/L z_r, a/L z_r, a/L z_l], wheels 1 FL, 2 FR, 3 RR, 4 RL
    f_y       = {m_b g l cos(theta) + t (z_r - z_l)} / r_b = F_s cos(theta)             (Eq. 11)
    W_L       = t - (m_b l + m_1 l / 2) cos(theta) / m, left side to CM distance [m] (Eq. 15)

The wall reaction acts along the arm onto the joint: its vertical part F_s sin(theta) loads the
wheels (sum F_zi = m g + F_s sin(theta), m includes arm and brush), its lateral part f_y pushes
the platform toward -y at the joint height r_b (the "r" of Eq. (10), not the wheel radius),
which rolls load onto the right side. In the dynamics the brush enters only through these
wheel loads and the body force (0, -f_y) at the joint, with yaw moment -x_joint f_y; Eq. (15)'s
I(theta, q, q_dot) is not used (docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.model import stack_last
from ductbot_control.core.params import PlatformParams

__all__ = ["MATH_BACKEND", "NUMPY_BACKEND", "BrushLoads", "BrushParams", "arm_angle",
           "brush_components", "brush_force",
           "brush_loads", "smooth_sign"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BrushParams:
    """Brush force and arm-motion parameters (geometry and masses live in PlatformParams)."""

    F_p_n: float = 30.0  # nominal reactive normal force F_p [N] (paper: 20-40 N; 30 N mid-range)
    arm_period_s: float = 2.0  # reciprocating period 1/f [s] (paper: 1-2 s)
    k_s: float = 10.0  # smooth-sign gain of Eqs. (12), (14), > 1
    noise_fraction: float = 0.05  # the 0.05 of Eq. (13)
    theta_0_rad: float = math.pi / 3  # mean arm angle (not in paper)
    delta_theta_rad: float = math.pi / 12  # arm swing amplitude (not in paper)
    enabled: bool = True  # False: no wall contact (F_s = 0), arm parked vertical

    def __post_init__(self) -> None:
        for name in ("F_p_n", "arm_period_s", "k_s", "noise_fraction", "theta_0_rad",
                     "delta_theta_rad"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                value
            ):
                raise ValueError(f"{name} must be a finite real number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.F_p_n < 0.0:
            raise ValueError(f"F_p_n must be >= 0, got {self.F_p_n!r}")
        if self.arm_period_s <= 0.0:
            raise ValueError(f"arm_period_s must be > 0, got {self.arm_period_s!r}")
        if self.k_s <= 1.0:
            raise ValueError(f"k_s must be > 1 (Eq. (12)), got {self.k_s!r}")
        if self.noise_fraction < 0.0:
            raise ValueError(f"noise_fraction must be >= 0, got {self.noise_fraction!r}")
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled must be a bool, got {self.enabled!r}")

    @property
    def f_hz(self) -> float:
        """Reciprocating-motion frequency f = 1 / arm_period_s [Hz]."""
        return 1.0 / self.arm_period_s


@dataclass(frozen=True)
class BrushLoads:
    """Brush state and the loads it puts on the platform at one instant (arrays (...,))."""

    theta_rad: Array
    theta_dot_radps: Array
    F_s_n: Array  # Eq. (13) wall normal force
    F_p_n: float
    r_n: Array
    F_z_n: Array  # (..., 4) wheel normal loads, brush and arm gravity included
    F_y_n: Array  # (..., 4) lateral brush load per wheel, Eq. (11), in the direction of f_y
    f_y_n: Array  # total lateral push (toward -y)
    W_L_m: Array  # left side to CM distance
    body_force_n: Array  # (..., 3) (F_x, F_y, M_z) on the body, body frame, about the CM


def smooth_sign(sigma: ArrayLike, k_s: float) -> Array:
    """Eq. (12): (2/pi) atan(k_s sigma) -> sgn(sigma) as k_s -> inf."""
    return (2.0 / np.pi) * np.arctan(k_s * np.asarray(sigma, float))


def arm_angle(brush: BrushParams, t_s: ArrayLike) -> tuple[Array, Array]:
    """Arm angle theta(t) = theta_0 - dtheta cos(2 pi f t) and its rate [rad, rad/s].

    The paper gives no profile; this one reverses (theta_dot = 0) where sin(2 pi f t) = 0, i.e.
    where Eq. (14)'s F'_s changes sign, so F_s vanishes at the reversal points.
    """
    wt = 2.0 * np.pi * brush.f_hz * np.asarray(t_s, float)
    theta = brush.theta_0_rad - brush.delta_theta_rad * np.cos(wt)
    theta_dot = 2.0 * np.pi * brush.f_hz * brush.delta_theta_rad * np.sin(wt)
    return theta, theta_dot


def brush_force(brush: BrushParams, t_s: ArrayLike, r_n: ArrayLike) -> Array:
    """Eqs. (13)-(14): F_s = |F'_s (1 + noise_fraction r_n)|, in [0, (1 + noise) F_p] [N]."""
    F_s_prime = brush.F_p_n * smooth_sign(np.sin(2.0 * np.pi * brush.f_hz * np.asarray(t_s)),
                                          brush.k_s)
    return np.abs(F_s_prime * (1.0 + brush.noise_fraction * np.asarray(r_n, float)))


def brush_components(
    brush: BrushParams, platform: PlatformParams, t_s: Any, r_n: Any, xp: Any = np
) -> tuple[Any, ...]:
    """Eqs. (10)-(14) on plain components, for the plant's inner loop.

    ``xp`` provides sin, cos, atan (``math`` for floats, a numpy shim for arrays). Returns
    (theta, F_s, z_l, z_r, f_y, W_L); wheel loads follow as in :func:`brush_loads`.
    """
    p = platform
    t = p.t_m
    g_l = p.g_mps2 * p.l_arm_m
    if not brush.enabled:
        return (0.5 * math.pi + 0.0 * t_s, 0.0 * t_s, 0.5 * p.weight_n + 0.0 * t_s,
                0.5 * p.weight_n + 0.0 * t_s, 0.0 * t_s, t + 0.0 * t_s)
    wt = (2.0 * math.pi * brush.f_hz) * t_s
    theta = brush.theta_0_rad - brush.delta_theta_rad * xp.cos(wt)
    F_s = abs(brush.F_p_n * (2.0 / math.pi) * xp.atan(brush.k_s * xp.sin(wt))
              * (1.0 + brush.noise_fraction * r_n))
    c, s = xp.cos(theta), xp.sin(theta)
    common = 0.5 * p.weight_n + 0.5 * F_s * s
    # Paper's z_r prints +m_1 g l/2: the arm weight's roll moment loads the left side (like the
    # brush weight), so it enters z_r with a minus; then z_l + z_r = m g + F_s sin(theta).
    roll = (c / (2.0 * t)) * (F_s * p.r_b_m - (p.m_b_kg + 0.5 * p.m_1_kg) * g_l)
    f_y = F_s * c
    W_L = t - (p.m_b_kg + 0.5 * p.m_1_kg) * p.l_arm_m * c / p.m_kg
    return theta, F_s, common - roll, common + roll, f_y, W_L


def brush_loads(
    brush: BrushParams, platform: PlatformParams, t_s: ArrayLike, r_n: ArrayLike
) -> BrushLoads:
    """Brush state and platform loads at time ``t_s`` with the period's ``r_n`` (Eqs. (10)-(14)).

    Lateral loads per wheel (Eq. (11)) split f_y between the sides in proportion to the side
    loads (the paper gives only y_l + y_r = f_y). Negative side loads (lift-off) are clipped to 0.
    """
    t_arr = np.asarray(t_s, float)
    r_arr = np.asarray(r_n, float)
    theta, F_s, z_l, z_r, f_y, W_L = brush_components(brush, platform, t_arr, r_arr, NUMPY_BACKEND)
    shape = np.broadcast_shapes(t_arr.shape, r_arr.shape)
    # fresh arrays: broadcast only those that do not have the batch shape already
    theta, F_s, z_l, z_r, f_y, W_L = (
        a if (a := np.asarray(x, float)).shape == shape else np.broadcast_to(a, shape)
        for x in (theta, F_s, z_l, z_r, f_y, W_L))
    z_l, z_r = np.maximum(z_l, 0.0), np.maximum(z_r, 0.0)
    theta_dot = (np.broadcast_to(arm_angle(brush, t_arr)[1], shape) if brush.enabled
                 else np.zeros(shape))
    front = (platform.L_m - platform.a_m) / platform.L_m
    rear = platform.a_m / platform.L_m
    F_z = stack_last(front * z_l, front * z_r, rear * z_r, rear * z_l)
    share_l = z_l / (z_l + z_r)
    y_l, y_r = f_y * share_l, f_y * (1.0 - share_l)
    F_y = stack_last(front * y_l, front * y_r, rear * y_r, rear * y_l)
    body = stack_last(0.0, -f_y, -platform.x_joint_m * f_y)
    return BrushLoads(theta_rad=theta, theta_dot_radps=theta_dot, F_s_n=F_s, F_p_n=brush.F_p_n,
                      r_n=np.broadcast_to(r_arr, shape), F_z_n=F_z, F_y_n=F_y, f_y_n=f_y,
                      W_L_m=W_L, body_force_n=body)


class _NumpyFunctions:
    """The few math functions the plant's inner loop uses, numpy (array) versions."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    atan = staticmethod(np.arctan)
    atan2 = staticmethod(np.arctan2)
    tanh = staticmethod(np.tanh)
    maximum = staticmethod(np.maximum)

    @staticmethod
    def max3(a: Any, b: Any, c: Any) -> Any:
        return np.maximum(np.maximum(a, b), c)

    # state vectors of the plant's RK4: one (n, ...) array, one ufunc call per operation
    pack = staticmethod(np.array)

    @staticmethod
    def axpy(y: Any, h: float, k: list[Any]) -> Any:
        """y + h k for a packed state ``y`` and a derivative list ``k``."""
        return y + h * np.array(k)

    @staticmethod
    def rk4(y: Any, h6: float, k1: list[Any], k2: list[Any], k3: list[Any], k4: list[Any]) -> Any:
        """y + h/6 (k1 + 2 (k2 + k3) + k4)."""
        K2, K3 = np.array(k2), np.array(k3)
        return y + h6 * (np.array(k1) + 2.0 * (K2 + K3) + np.array(k4))


class _MathFunctions:
    """The same functions for Python floats (an order of magnitude faster than 0-d arrays)."""

    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    atan = staticmethod(math.atan)
    atan2 = staticmethod(math.atan2)
    tanh = staticmethod(math.tanh)
    maximum = staticmethod(max)
    max3 = staticmethod(max)

    @staticmethod
    def pack(y: list[Any]) -> list[Any]:
        return y

    @staticmethod
    def axpy(y: list[Any], h: float, k: list[Any]) -> list[Any]:
        return [a + h * d for a, d in zip(y, k, strict=True)]

    @staticmethod
    def rk4(
        y: list[Any], h6: float, k1: list[Any], k2: list[Any], k3: list[Any], k4: list[Any]
    ) -> list[Any]:
        return [a + h6 * (d1 + 2.0 * (d2 + d3) + d4)
                for a, d1, d2, d3, d4 in zip(y, k1, k2, k3, k4, strict=True)]


NUMPY_BACKEND = _NumpyFunctions()
MATH_BACKEND = _MathFunctions()
