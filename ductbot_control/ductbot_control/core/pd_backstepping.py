"""PD-backstepping, Eq. (18), in the reading documented in docs/control.md.

The printed Eq. (18) is garbled; we read it as

    v'_c = [v_r cos e_φ + u_1,  ω_r + v_r (u_2 + u_3)]                        (18')

where u = [u_1, u_2, u_3] are three incremental PD channels acting on the signals

    s = [e_x, e_y, sin e_φ]                                     ``(..., 3)``

(channel 3 acts on sin e_φ, so the print's trailing ``sin(e_φ)`` is the channel's signal,
not a second factor). Per channel j, with sampling period dt [s]:

    d_k  = (1 - η) d_{k-1} + η (s_k - s_{k-1}) / dt     low-passed derivative of s [1/s]
    Δu_k = kp_j (s_k - s_{k-1}) + kd_j (d_k - d_{k-1})
    u_k  = u_{k-1} + Δu_k                                  incremental form
    η    = 1 - exp(-2π f_c dt) ∈ (0, 1)                   f_c: derivative cut-off [Hz]

The paper's Δd'_k = (D·η - 1) d'_{k-1} + η Δe_k is this filter with D = (1 - η)/η (then
d_k = d_{k-1} + Δd_k = (1 - η) d_{k-1} + η Δe_k); we divide by dt so kd_j is a time
constant-free derivative gain. The printed factors 5 and 1/4 are channel weights of the
paper's single k_p, i.e. the paper is the special case kp = k_p (1, 5, 1/4); we expose
per-channel kp, kd instead. With kd = 0 and kp = (k1, k2, k3), u = (k1 e_x, k2 e_y,
k3 sin e_φ) and v'_c is exactly Eq. (16)'s v_c.

Anti-wind-up (conditional freeze): the increment that brings u to the positional PD value
u_pos = kp s + kd d is dropped where it would push the torques further into saturation while
both motors are already at that limit (``block_up``/``block_down`` from
:func:`saturation_blocks`), so u holds while saturated and follows u_pos again as soon as
u_pos turns back: no wind-up, no undershoot, no permanent offset. Without holds,
Δu_k = kp Δs_k + kd Δd_k exactly.

Feed-through for Eq. (17): v̇'_c is analytic, u̇_j = kp_j ṡ_j + kd_j (ṡ_j - d_j)/τ_f with
τ_f = max(1/(2π f_c), dt) (the continuous low-pass ḋ = (ṡ - d)/τ_f), ṡ from ė; a held
channel contributes u̇_j = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.model import stack_last
from ductbot_control.core.references import ReferenceSample

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "IncrementalPD",
    "PDBacksteppingGains",
    "filter_coefficient",
    "pd_signal",
    "pd_signal_rate",
    "saturation_blocks",
    "velocity_command_pd",
    "velocity_command_pd_dot",
]


def _vec3(name: str, value: object, lower: float, strict: bool) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite values [x, y, phi], got {value!r}")
    if np.any(arr <= lower) if strict else np.any(arr < lower):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {lower}, got {value!r}")
    return float(arr[0]), float(arr[1]), float(arr[2])


@dataclass(frozen=True)
class PDBacksteppingGains:
    """Gains of Eq. (18') and Eq. (17).

    kp: P gains on s = [e_x, e_y, sin e_φ] -- [1/s, 1/m², 1/m], > 0
    kd: D gains on ṡ -- [-, s/m², s/m], >= 0
    k4: velocity-loop gain of Eq. (17) [1/s], > 0
    derivative_cutoff_hz: low-pass cut-off f_c of the derivative [Hz], > 0
    """

    kp: tuple[float, float, float]
    kd: tuple[float, float, float]
    k4: float
    derivative_cutoff_hz: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _vec3("kp", self.kp, 0.0, strict=True))
        object.__setattr__(self, "kd", _vec3("kd", self.kd, 0.0, strict=False))
        for name in ("k4", "derivative_cutoff_hz"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")

    @property
    def filter_time_constant_s(self) -> float:
        """τ_f = 1 / (2π f_c) [s]."""
        return 1.0 / (2.0 * math.pi * self.derivative_cutoff_hz)


def filter_coefficient(cutoff_hz: float, dt_s: float) -> float:
    """η = 1 - exp(-2π f_c dt) of the first-order derivative low-pass, in (0, 1)."""
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
        raise ValueError(f"cutoff_hz must be finite and > 0, got {cutoff_hz!r}")
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * dt_s)


def pd_signal(e: ArrayLike) -> FloatArray:
    """s = [e_x, e_y, sin e_φ], ``(..., 3)``."""
    e_ = np.asarray(e, dtype=float)
    return stack_last(e_[..., 0], e_[..., 1], np.sin(e_[..., 2]))


def pd_signal_rate(e: ArrayLike, e_dot: ArrayLike) -> FloatArray:
    """ṡ = [ė_x, ė_y, cos e_φ ė_φ], ``(..., 3)``."""
    e_ = np.asarray(e, dtype=float)
    ed = np.asarray(e_dot, dtype=float)
    return stack_last(ed[..., 0], ed[..., 1], np.cos(e_[..., 2]) * ed[..., 2])


def velocity_command_pd(e: ArrayLike, ref: ReferenceSample, u_pid: ArrayLike) -> FloatArray:
    """v'_c = [v_r cos e_φ + u_1, ω_r + v_r (u_2 + u_3)] (Eq. 18')."""
    e_phi = np.asarray(e, dtype=float)[..., 2]
    u = np.asarray(u_pid, dtype=float)
    v_r = ref.v_mps
    return stack_last(
        v_r * np.cos(e_phi) + u[..., 0], ref.omega_radps + v_r * (u[..., 1] + u[..., 2])
    )


def velocity_command_pd_dot(
    e: ArrayLike, e_dot: ArrayLike, ref: ReferenceSample, u_pid: ArrayLike, u_pid_dot: ArrayLike
) -> FloatArray:
    """d/dt of Eq. (18'): [v̇_r cos e_φ - v_r sin e_φ ė_φ + u̇_1,
    ω̇_r + v̇_r (u_2 + u_3) + v_r (u̇_2 + u̇_3)]."""
    e_phi = np.asarray(e, dtype=float)[..., 2]
    e_phi_dot = np.asarray(e_dot, dtype=float)[..., 2]
    u = np.asarray(u_pid, dtype=float)
    ud = np.asarray(u_pid_dot, dtype=float)
    v_r, v_r_dot = ref.v_mps, ref.v_dot_mps2
    return stack_last(
        v_r_dot * np.cos(e_phi) - v_r * np.sin(e_phi) * e_phi_dot + ud[..., 0],
        ref.omega_dot_radps2 + v_r_dot * (u[..., 1] + u[..., 2]) + v_r * (ud[..., 1] + ud[..., 2]),
    )


def saturation_blocks(sat_sign: ArrayLike, v_r: ArrayLike) -> tuple[BoolArray, BoolArray]:
    """Channel increments to drop given the motor saturation ``sat_sign`` ``(..., 2)``
    ([τ_L, τ_R], +1 at +τ_max, -1 at -τ_max, 0 free) and the reference speed v_r ``(...,)``.

    With τ_L = (r/2)(F - M/t), τ_R = (r/2)(F + M/t) (Eq. 7) a rise of u_1 raises both
    torques, a rise of u_2 or u_3 (scaled by v_r in Eq. 18') lowers τ_L and raises τ_R. A
    direction is blocked only where both motors are at the limit that it pushes towards.
    Returns ``(block_up, block_down)``, each ``(..., 3)``."""
    sat = np.sign(np.asarray(sat_sign, dtype=float))
    sigma_l, sigma_r = sat[..., 0], sat[..., 1]
    w = np.sign(np.asarray(v_r, dtype=float))  # sign of ∂ω_c/∂u_2,3
    # sign of ∂τ/∂u_j per side, shape (..., 3) each
    g_l = stack_last(1.0, -w, -w)
    g_r = stack_last(1.0, w, w)
    push_l = sigma_l[..., None] * g_l  # > 0: a positive increment pushes τ_L further in
    push_r = sigma_r[..., None] * g_r
    # block only where *both* motors are already at the limit in the pushed direction: while
    # one side is free an increment still changes the applied torque
    block_up = (push_l > 0) & (push_r > 0)
    block_down = (push_l < 0) & (push_r < 0)
    return block_up, block_down


class IncrementalPD:
    """Three incremental PD channels with a low-passed derivative and anti-wind-up.

    State (per batch element): previous signal, filtered derivative d, output u. The first
    :meth:`step` after construction or :meth:`reset` starts at u = kp s with d = 0, so
    engaging the controller (or switching from backstepping with kp = (k1, k2, k3)) is
    bumpless in v'_c; v̇'_c sees the D term's start-up kd ṡ/τ_f, decaying with τ_f."""

    def __init__(self, gains: PDBacksteppingGains) -> None:
        self.gains = gains
        self._kp = np.asarray(gains.kp)
        self._kd = np.asarray(gains.kd)
        self.reset()

    def reset(self) -> None:
        """Forget all history."""
        self._s_prev: FloatArray | None = None
        self._d = np.zeros(3)
        self._u = np.zeros(3)

    def step(
        self,
        s: ArrayLike,
        s_dot: ArrayLike,
        dt_s: float,
        block_up: ArrayLike = False,
        block_down: ArrayLike = False,
    ) -> tuple[FloatArray, FloatArray]:
        """Advance one sample. ``s``, ``s_dot`` ``(..., 3)``; ``block_up/down`` ``(..., 3)``
        drop positive/negative increments. Returns ``(u, u_dot)``, each ``(..., 3)``."""
        eta = filter_coefficient(self.gains.derivative_cutoff_hz, dt_s)
        s_k = np.asarray(s, dtype=float)
        s_dot_k = np.asarray(s_dot, dtype=float)
        if self._s_prev is None:
            d_k = np.zeros_like(s_k)
            u_k = self._kp * s_k
            held = np.zeros(s_k.shape, dtype=bool)
        else:
            if self._s_prev.shape != s_k.shape:
                raise ValueError(
                    f"s shape changed from {self._s_prev.shape} to {s_k.shape}; call reset()"
                )
            d_k = (1.0 - eta) * self._d + eta * (s_k - self._s_prev) / dt_s
            # increment to the positional value: kp Δs + kd Δd unless a hold is pending
            du = self._kp * s_k + self._kd * d_k - self._u
            held = (np.asarray(block_up) & (du > 0)) | (np.asarray(block_down) & (du < 0))
            u_k = np.where(held, self._u, self._u + du)
        tau_f = max(self.gains.filter_time_constant_s, dt_s)
        u_dot = np.where(held, 0.0, self._kp * s_dot_k + self._kd * (s_dot_k - d_k) / tau_f)
        # an overflow must not poison the history: restart such channels from rest
        bad = ~(np.isfinite(s_k) & np.isfinite(d_k) & np.isfinite(u_k) & np.isfinite(u_dot))
        if bad.any():
            s_k, d_k, u_k, u_dot = (np.where(bad, 0.0, a) for a in (s_k, d_k, u_k, u_dot))
        self._s_prev, self._d, self._u = s_k.copy(), d_k, u_k
        return u_k.copy(), u_dot
