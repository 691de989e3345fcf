"""Integrator backstepping, Eqs. (16)-(17).

Symbols (arrays ``(...,)`` unless noted):

    pose = [x, y, φ]          measured CM pose in ``odom`` [m, m, rad], ``(..., 3)``
    e = [e_x, e_y, e_φ]       tracking error in the body frame, Eq. (16), ``(..., 3)``
    v = [v_x, ω]              measured body velocity [m/s, rad/s], ``(..., 2)``
    v_y                       measured lateral body velocity [m/s]
    v_r, ω_r, v̇_r, ω̇_r        reference speed, yaw rate and their rates (ReferenceSample)
    v_c = [v_xc, ω_c]         velocity command, Eq. (16), ``(..., 2)``
    u                         control input (commanded acceleration), Eq. (17), ``(..., 2)``
    k1 [1/s], k2 [1/m²], k3 [1/m], k4 [1/s]   gains

Eq. (16):

    e   = R(φ)ᵀ [x_r - x, y_r - y, φ_r - φ]
    ė   = [-v_x + ω e_y + v_r cos e_φ,  -ω e_x + v_r sin e_φ - v_y,  ω_r - ω]
    v_c = [v_r cos e_φ + k1 e_x,  ω_r + k2 v_r e_y + k3 v_r sin e_φ]

Eq. (17): u = v̇_c + k4 (v_c - v); the torque then follows from the nominal model,
τ = computed_torque(params, v, u, ICR_x) (Eq. 7, :mod:`ductbot_control.core.model`).

Deviations from the print (see docs/control.md):

* ė_y includes ``-v_y``: the exact derivative of e_y for a body that also slides sideways
  (skid-steer: v_y = -ICR_x ω). The paper's ė (a unicycle) has v_y = 0; pass ``v_y=0`` for it.
* v̇_c: the paper prints v̈_r cos e_φ and φ̇_r in the feed-forward term; the derivative of v_c
  has v̇_r cos e_φ and ω̇_r (:func:`velocity_command_dot`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.model import stack_last
from ductbot_control.core.references import ReferenceSample

FloatArray = NDArray[np.float64]

__all__ = [
    "BacksteppingGains",
    "control_input",
    "error_rate",
    "tracking_error",
    "velocity_command",
    "velocity_command_dot",
    "wrap_angle",
]


@dataclass(frozen=True)
class BacksteppingGains:
    """Gains of Eqs. (16)-(17): k1 [1/s], k2 [1/m²], k3 [1/m], k4 [1/s], all > 0."""

    k1: float
    k2: float
    k3: float
    k4: float

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3", "k4"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


def wrap_angle(angle_rad: ArrayLike) -> FloatArray:
    """Wrap to (-π, π]."""
    a = np.asarray(angle_rad, dtype=float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def tracking_error(pose: ArrayLike, ref: ReferenceSample) -> FloatArray:
    """Body-frame tracking error e = [e_x, e_y, e_φ] (Eq. 16), e_φ wrapped to (-π, π]."""
    p = np.asarray(pose, dtype=float)
    x, y, phi = p[..., 0], p[..., 1], p[..., 2]
    dx, dy = ref.x_m - x, ref.y_m - y
    c, s = np.cos(phi), np.sin(phi)
    return stack_last(c * dx + s * dy, -s * dx + c * dy, wrap_angle(ref.yaw_rad - phi))


def error_rate(
    e: ArrayLike, v: ArrayLike, ref: ReferenceSample, v_y: ArrayLike = 0.0
) -> FloatArray:
    """ė of Eq. (16) with the lateral-slip term: ė_y = -ω e_x + v_r sin e_φ - v_y."""
    e_ = np.asarray(e, dtype=float)
    v_ = np.asarray(v, dtype=float)
    e_x, e_y, e_phi = e_[..., 0], e_[..., 1], e_[..., 2]
    v_x, omega = v_[..., 0], v_[..., 1]
    v_r = ref.v_mps
    return stack_last(
        -v_x + omega * e_y + v_r * np.cos(e_phi),
        -omega * e_x + v_r * np.sin(e_phi) - np.asarray(v_y, dtype=float),
        ref.omega_radps - omega,
    )


def velocity_command(e: ArrayLike, ref: ReferenceSample, gains: BacksteppingGains) -> FloatArray:
    """v_c = [v_r cos e_φ + k1 e_x, ω_r + k2 v_r e_y + k3 v_r sin e_φ] (Eq. 16)."""
    e_ = np.asarray(e, dtype=float)
    e_x, e_y, e_phi = e_[..., 0], e_[..., 1], e_[..., 2]
    v_r = ref.v_mps
    return stack_last(
        v_r * np.cos(e_phi) + gains.k1 * e_x,
        ref.omega_radps + gains.k2 * v_r * e_y + gains.k3 * v_r * np.sin(e_phi),
    )


def velocity_command_dot(
    e: ArrayLike, e_dot: ArrayLike, ref: ReferenceSample, gains: BacksteppingGains
) -> FloatArray:
    """Time derivative of v_c (Eq. 16, corrected):

        v̇_xc = v̇_r cos e_φ - v_r sin e_φ ė_φ + k1 ė_x
        ω̇_c  = ω̇_r + k2 (v̇_r e_y + v_r ė_y) + k3 (v̇_r sin e_φ + v_r cos e_φ ė_φ)

    (the print has v̈_r for v̇_r and φ̇_r for ω̇_r in the first column)."""
    e_ = np.asarray(e, dtype=float)
    ed = np.asarray(e_dot, dtype=float)
    e_y, e_phi = e_[..., 1], e_[..., 2]
    v_r, v_r_dot = ref.v_mps, ref.v_dot_mps2
    s, c = np.sin(e_phi), np.cos(e_phi)
    return stack_last(
        v_r_dot * c - v_r * s * ed[..., 2] + gains.k1 * ed[..., 0],
        ref.omega_dot_radps2
        + gains.k2 * (v_r_dot * e_y + v_r * ed[..., 1])
        + gains.k3 * (v_r_dot * s + v_r * c * ed[..., 2]),
    )


def control_input(v_c: ArrayLike, v_c_dot: ArrayLike, v: ArrayLike, k4: float) -> FloatArray:
    """u = v̇_c + K4 (v_c - v), K4 = k4 I (Eq. 17)."""
    return np.asarray(v_c_dot, dtype=float) + k4 * (
        np.asarray(v_c, dtype=float) - np.asarray(v, dtype=float)
    )
