"""Online estimate of the longitudinal ICR position ICR_x (beyond the paper).

Eq. (8): ICR_x = -v_y / ω, with v_y, ω the measured lateral and yaw body velocities.
The ratio is only informative while turning, so a sample updates the estimate only where
|ω| > ``omega_threshold_radps``; there the clamped measurement is low-passed,

    ICR_x,k = ICR_x,k-1 + α (clip(-v_y/ω, -limit, limit) - ICR_x,k-1),  α = 1 - exp(-dt/T)

and elsewhere the estimate holds. ``limit_m`` bounds it to a plausible range (the caller
passes e.g. L/2: the ICR of a four-wheeled skid-steer lies within the wheelbase).

:func:`icr_update` is the kernel (one element); the controller keeps the estimate in its state
row, :class:`IcrEstimator` holds it between controllers (a runtime switch hands it over).

References
----------
.. [1] "Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile
   Platforms" (skid-steering PD-backstepping paper), Eq. (8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core.jit import kernel

FloatArray = NDArray[np.float64]

__all__ = ["IcrEstimator", "IcrEstimatorConfig", "icr_update"]


@dataclass(frozen=True)
class IcrEstimatorConfig:
    """omega_threshold_radps > 0 [rad/s], time_constant_s > 0 [s], limit_m > 0 [m],
    initial_icr_x_m [m] (|initial| <= limit)."""

    omega_threshold_radps: float = 0.05
    time_constant_s: float = 2.0
    limit_m: float = 0.15
    initial_icr_x_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("omega_threshold_radps", "time_constant_s", "limit_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.initial_icr_x_m) and abs(self.initial_icr_x_m) <= self.limit_m):
            raise ValueError(
                f"initial_icr_x_m must be finite and within ±limit_m={self.limit_m}, "
                f"got {self.initial_icr_x_m!r}"
            )


@kernel
def icr_update(omega_threshold_radps, time_constant_s, limit_m, icr_x_m, v_y, omega, dt_s):
    """One sample of the estimate [m] (module docstring): the low-passed, clamped -v_y/ω
    where |ω| > the threshold and the measurement is finite, else the previous value."""
    if not abs(omega) > omega_threshold_radps:
        return icr_x_m
    measured = min(max(-v_y / omega, -limit_m), limit_m)
    if not np.isfinite(measured):
        return icr_x_m
    return icr_x_m + (1.0 - np.exp(-dt_s / time_constant_s)) * (measured - icr_x_m)


class IcrEstimator:
    """The estimate of a batch (shape set by the first update), carried between controllers."""

    def __init__(self, config: IcrEstimatorConfig | None = None) -> None:
        self.config = config or IcrEstimatorConfig()
        self.reset()

    def reset(self) -> None:
        """Back to ``initial_icr_x_m``."""
        self._icr: FloatArray = np.asarray(self.config.initial_icr_x_m, dtype=float)

    @property
    def icr_x_m(self) -> FloatArray:
        """Current estimate [m], scalar before the first update."""
        return self._icr.copy()

    def set(self, icr_x_m: ArrayLike) -> None:
        """Store the estimate a controller computed (its state row's value)."""
        self._icr = np.array(icr_x_m, dtype=float)

    def update(self, v_y: ArrayLike, omega: ArrayLike, dt_s: float) -> FloatArray:
        """Feed one odometry sample (v_y [m/s], ω [rad/s], ``(...,)``); returns the estimate."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
        cfg = self.config
        vy, w = np.broadcast_arrays(np.asarray(v_y, dtype=float), np.asarray(omega, dtype=float))
        prev = np.broadcast_to(self._icr, w.shape)
        out = np.empty(w.shape)
        for i in np.ndindex(w.shape):
            out[i] = icr_update(cfg.omega_threshold_radps, cfg.time_constant_s, cfg.limit_m,
                                prev[i], vy[i], w[i], dt_s)
        self._icr = out
        return out.copy()
