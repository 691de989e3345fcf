"""Online estimate of the longitudinal ICR position ICR_x (beyond the paper).

Eq. (8): ICR_x = -v_y / ω, with v_y, ω the measured lateral and yaw body velocities.
The ratio is only informative while turning, so a sample updates the estimate only where
|ω| > ``omega_threshold_radps``; there the clamped measurement is low-passed,

    ICR_x,k = ICR_x,k-1 + α (clip(-v_y/ω, -limit, limit) - ICR_x,k-1),  α = 1 - exp(-dt/T)

and elsewhere the estimate holds. ``limit_m`` bounds it to a plausible range (the caller
passes e.g. L/2: the ICR of a four-wheeled skid-steer lies within the wheelbase).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = ["IcrEstimator", "IcrEstimatorConfig"]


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


class IcrEstimator:
    """Batched low-passed ICR_x estimate; the batch shape is set by the first update."""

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

    def update(self, v_y: ArrayLike, omega: ArrayLike, dt_s: float) -> FloatArray:
        """Feed one odometry sample (v_y [m/s], ω [rad/s], ``(...,)``); returns the estimate."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
        cfg = self.config
        vy, w = np.broadcast_arrays(np.asarray(v_y, dtype=float), np.asarray(omega, dtype=float))
        turning = np.abs(w) > cfg.omega_threshold_radps
        measured = np.clip(-vy / np.where(turning, w, 1.0), -cfg.limit_m, cfg.limit_m)
        turning &= np.isfinite(measured)
        alpha = 1.0 - math.exp(-dt_s / cfg.time_constant_s)
        prev = np.broadcast_to(self._icr, w.shape)
        self._icr = np.where(turning, prev + alpha * (measured - prev), prev)
        return self._icr.copy()
