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
:func:`saturation_block`), so u holds while saturated and follows u_pos again as soon as
u_pos turns back: no wind-up, no undershoot, no permanent offset. Without holds,
Δu_k = kp Δs_k + kd Δd_k exactly.

Feed-through for Eq. (17): v̇'_c is analytic, u̇_j = kp_j ṡ_j + kd_j (ṡ_j - d_j)/τ_f with
τ_f = max(1/(2π f_c), dt) (the continuous low-pass ḋ = (ṡ - d)/τ_f), ṡ from ė; a held
channel contributes u̇_j = 0.

Kernels: :func:`pd_channels` advances the three channels held in a controller state row (the
``CS_*`` indices of ``ductbot_control.core.control_law``); the gains come from the controller
row (``C_*``). The per-period pipeline is ``control_law.control_period``.

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eq. (18).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ductbot_control.core.jit import kernel

__all__ = [
    "CS_D",
    "CS_S_PREV",
    "CS_STARTED",
    "CS_U",
    "PDBacksteppingGains",
    "filter_coefficient",
    "pd_channels",
    "saturation_block",
    "velocity_command_pd",
    "velocity_command_pd_dot",
]

# PD part of a controller state row: previous signal s, filtered derivative d, output u (3
# channels each), and 1.0 once the first sample has been taken
CS_S_PREV, CS_D, CS_U, CS_STARTED = 0, 3, 6, 9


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


@kernel
def _eta(cutoff_hz, dt_s):
    return 1.0 - np.exp(-2.0 * np.pi * cutoff_hz * dt_s)


def filter_coefficient(cutoff_hz: float, dt_s: float) -> float:
    """η = 1 - exp(-2π f_c dt) of the first-order derivative low-pass, in (0, 1)."""
    if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
        raise ValueError(f"cutoff_hz must be finite and > 0, got {cutoff_hz!r}")
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    return float(_eta(cutoff_hz, dt_s))


@kernel
def saturation_block(sat_L, sat_R, v_r, j):
    """Whether channel ``j``'s positive (first) and negative (second) increments are dropped,
    given the motor saturation signs ``sat_L``, ``sat_R`` (+1 at +τ_max, -1 at -τ_max, 0 free)
    and the reference speed v_r.

    With τ_L = (r/2)(F - M/t), τ_R = (r/2)(F + M/t) (Eq. 7) a rise of u_1 raises both
    torques, a rise of u_2 or u_3 (scaled by v_r in Eq. 18') lowers τ_L and raises τ_R. A
    direction is blocked only where both motors are at the limit that it pushes towards: while
    one side is free an increment still changes the applied torque."""
    w = np.sign(v_r)  # sign of ∂ω_c/∂u_2,3
    g_l, g_r = (1.0, 1.0) if j == 0 else (-w, w)
    push_l = np.sign(sat_L) * g_l  # > 0: a positive increment pushes τ_L further in
    push_r = np.sign(sat_R) * g_r
    return (push_l > 0.0) and (push_r > 0.0), (push_l < 0.0) and (push_r < 0.0)


@kernel
def pd_channels(kp, kd, cutoff_hz, cs, s, s_dot, dt_s, sat_L, sat_R, v_r, u_dot):
    """One sample of the three incremental PD channels held in ``cs`` (updated in place).

    Parameters
    ----------
    kp, kd : (3,) float64
        P and D gains.
    cutoff_hz : float
        Derivative low-pass cut-off f_c [Hz].
    cs : (>= 10,) float64
        Controller state row (``CS_S_PREV``, ``CS_D``, ``CS_U``, ``CS_STARTED``).
    s, s_dot : (3,) float64
        Signal [e_x, e_y, sin e_φ] and its rate.
    dt_s : float
        Sampling period [s].
    sat_L, sat_R, v_r : float
        Last saturation signs and the reference speed (:func:`saturation_block`).
    u_dot : (3,) float64
        Output: u̇ of the sample; u is left in ``cs[CS_U:CS_U + 3]``.
    """
    eta = _eta(cutoff_hz, dt_s)
    tau_f = max(1.0 / (2.0 * np.pi * cutoff_hz), dt_s)
    started = cs[CS_STARTED] != 0.0
    for j in range(3):
        if not started:
            d, u, held = 0.0, kp[j] * s[j], False
        else:
            u_prev = cs[CS_U + j]
            d = (1.0 - eta) * cs[CS_D + j] + eta * (s[j] - cs[CS_S_PREV + j]) / dt_s
            # increment to the positional value: kp Δs + kd Δd unless a hold is pending
            du = kp[j] * s[j] + kd[j] * d - u_prev
            block_up, block_down = saturation_block(sat_L, sat_R, v_r, j)
            held = (block_up and du > 0.0) or (block_down and du < 0.0)
            u = u_prev if held else u_prev + du
        ud = 0.0 if held else kp[j] * s_dot[j] + kd[j] * (s_dot[j] - d) / tau_f
        s_j = s[j]
        # an overflow must not poison the history: restart such channels from rest
        if not (np.isfinite(s_j) and np.isfinite(d) and np.isfinite(u) and np.isfinite(ud)):
            s_j = d = u = ud = 0.0
        cs[CS_S_PREV + j], cs[CS_D + j], cs[CS_U + j] = s_j, d, u
        u_dot[j] = ud
    cs[CS_STARTED] = 1.0


@kernel
def velocity_command_pd(e_yaw, v_r, omega_r, u_1, u_2, u_3):
    """v'_c = [v_r cos e_φ + u_1, ω_r + v_r (u_2 + u_3)] (Eq. 18') [m/s, rad/s]."""
    return v_r * np.cos(e_yaw) + u_1, omega_r + v_r * (u_2 + u_3)


@kernel
def velocity_command_pd_dot(e_yaw, e_yaw_dot, v_r, v_r_dot, omega_r_dot, u_1_dot, u_2, u_3,
                            u_2_dot, u_3_dot):
    """d/dt of Eq. (18'): [v̇_r cos e_φ - v_r sin e_φ ė_φ + u̇_1,
    ω̇_r + v̇_r (u_2 + u_3) + v_r (u̇_2 + u̇_3)] [m/s², rad/s²]."""
    return (v_r_dot * np.cos(e_yaw) - v_r * np.sin(e_yaw) * e_yaw_dot + u_1_dot,
            omega_r_dot + v_r_dot * (u_2 + u_3) + v_r * (u_2_dot + u_3_dot))
