"""Run metrics, defined once for the offline runner and the bag analyser.

``compute_metrics(series, transient_s=10.0, settle_band_m=0.01, icr_omega_min_radps=0.02)``
takes a series (see ``series.py``: equal-length 1-D arrays keyed by column name, ``t_s``
required) and returns a flat dict. Let ``t0 = t_s[0]``; the *steady window* is the samples
with ``t_s >= t0 + transient_s``.
Each metric is ``None`` when a column it needs is absent (e.g. the truth columns of a bag
recorded on a real robot) and ``NaN`` when its window holds no samples. Definitions:

- ``peak_abs_e_x_m``, ``peak_abs_e_y_m``, ``peak_abs_e_yaw_rad``: max |e| over the steady window.
- ``rms_e_x_m``, ``rms_e_y_m``, ``rms_e_yaw_rad``: sqrt(mean(e²)) over the steady window.
- ``settling_time_s``: with the position error norm rho = sqrt(e_x² + e_y²) over the *whole run*,
  the time from ``t0`` to the first sample after the last sample with rho > ``settle_band_m``
  (the moment rho enters the band for good). 0.0 if rho never leaves the band. ``inf`` if the last
  sample is still outside the band (never settles within the run); ``settled`` is then False.
- ``rms_e_v_r_mps`` (v_r - v_x), ``rms_e_omega_r_radps`` (omega_r - omega): RMS velocity error
  to the reference; ``rms_e_v_c_mps`` (v_c - v_x), ``rms_e_omega_c_radps`` (omega_c - omega): RMS
  error to the controller's object velocity v_c, Eq. (17). Steady window.
- ``saturation_fraction``: fraction of *all* samples with ``sat_L`` or ``sat_R`` set.
- ``max_abs_slip``: max |slip_i| over the steady window and the wheel columns ``slip_1..slip_4``
  present (NaN samples ignored). Steady window because Eq. (9)'s ratio is ill-conditioned while
  the wheels spin up from rest (r omega -> 0).
- ``mean_abs_slip``: mean |slip_i| over the same samples and wheels (robust to the rare huge
  ratios of a wheel passing through r omega = 0).
- ``icr_x_min_m``, ``icr_x_max_m``, ``icr_x_median_m``: range and median of the true ``icr_x_m``
  over the steady-window samples with |omega| >= ``icr_omega_min_radps`` (all finite samples if
  the series has no ``omega_radps``). ICR_x = -v_y / omega is ill-conditioned near omega = 0
  (the paper's sine needs only |omega_r| <= 0.003 rad/s), so near-straight samples are dropped.
- ``wall_contact_any`` (bool), ``wall_contact_fraction``: whether / which fraction of *all* samples
  have ``wall_contact`` set.

Tracking and velocity errors and the ICR range are steady-state quantities, so they skip the
start-up transient (the initial offset -0.02 m, 0.05 m of Table 1 dominates otherwise); so does
the slip ratio (see above). Settling, saturation and wall contact are events that matter whenever
they happen: whole run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

SLIP_COLUMNS: tuple[str, ...] = ("slip_1", "slip_2", "slip_3", "slip_4")
_ERRORS: tuple[str, ...] = ("e_x_m", "e_y_m", "e_yaw_rad")
_VELOCITY_ERRORS: tuple[str, ...] = (
    "e_v_r_mps",
    "e_omega_r_radps",
    "e_v_c_mps",
    "e_omega_c_radps",
)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else float("nan")


def settling_time(t_s: np.ndarray, rho_m: np.ndarray, band_m: float) -> float:
    """Time from ``t_s[0]`` until ``rho_m`` enters ``[0, band_m]`` for good (see module doc).

    0.0 if it never leaves the band, ``inf`` if the last sample is outside the band.
    """
    outside = np.flatnonzero(~(rho_m <= band_m))  # NaN counts as outside
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == len(t_s) - 1:
        return float("inf")
    return float(t_s[last + 1] - t_s[0])


def compute_metrics(
    series: Mapping[str, np.ndarray],
    *,
    transient_s: float = 10.0,
    settle_band_m: float = 0.01,
    icr_omega_min_radps: float = 0.02,
) -> dict[str, Any]:
    """Metrics of one run (definitions in the module docstring)."""
    if transient_s < 0.0 or not np.isfinite(transient_s):
        raise ValueError(f"transient_s must be finite and >= 0, got {transient_s!r}")
    if not settle_band_m > 0.0:
        raise ValueError(f"settle_band_m must be > 0, got {settle_band_m!r}")
    if not icr_omega_min_radps >= 0.0:
        raise ValueError(f"icr_omega_min_radps must be >= 0, got {icr_omega_min_radps!r}")
    if "t_s" not in series:
        raise ValueError("series: missing column 't_s'")
    t = np.asarray(series["t_s"], dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"series: 't_s' must be a non-empty 1-D array, got shape {t.shape}")

    def col(name: str) -> np.ndarray | None:
        if name not in series:
            return None
        values = np.asarray(series[name], dtype=float)
        if values.shape != t.shape:
            raise ValueError(
                f"series: column {name!r} has shape {values.shape}, expected {t.shape}"
            )
        return values

    steady = t >= t[0] + transient_s
    out: dict[str, Any] = {"duration_s": float(t[-1] - t[0]), "transient_s": float(transient_s)}

    for name in _ERRORS:
        e = col(name)
        out[f"peak_abs_{name}"] = None if e is None else _peak(e[steady])
        out[f"rms_{name}"] = None if e is None else _rms(e[steady])

    e_x, e_y = col("e_x_m"), col("e_y_m")
    if e_x is None or e_y is None:
        out["settling_time_s"] = None
        out["settled"] = None
    else:
        ts = settling_time(t, np.hypot(e_x, e_y), settle_band_m)
        out["settling_time_s"] = ts
        out["settled"] = bool(np.isfinite(ts))
    out["settle_band_m"] = float(settle_band_m)

    for name in _VELOCITY_ERRORS:
        e = col(name)
        out[f"rms_{name}"] = None if e is None else _rms(e[steady])

    sat_l, sat_r = col("sat_L"), col("sat_R")
    if sat_l is None and sat_r is None:
        out["saturation_fraction"] = None
    else:
        sat = np.zeros(t.shape, dtype=bool)
        for s in (sat_l, sat_r):
            if s is not None:
                sat |= s > 0.5
        out["saturation_fraction"] = float(np.mean(sat))

    slips = [s for s in (col(n) for n in SLIP_COLUMNS) if s is not None]
    if not slips:
        out["max_abs_slip"] = out["mean_abs_slip"] = None
    else:
        abs_slip = np.abs(np.stack(slips)[:, steady])
        abs_slip = abs_slip[np.isfinite(abs_slip)]
        out["max_abs_slip"] = float(np.max(abs_slip)) if abs_slip.size else float("nan")
        out["mean_abs_slip"] = float(np.mean(abs_slip)) if abs_slip.size else float("nan")

    icr, omega = col("icr_x_m"), col("omega_radps")
    if icr is None:
        out["icr_x_min_m"] = out["icr_x_max_m"] = out["icr_x_median_m"] = None
    else:
        use = steady & np.isfinite(icr)
        if omega is not None:
            use &= np.abs(omega) >= icr_omega_min_radps
        v = icr[use]
        out["icr_x_min_m"] = float(np.min(v)) if v.size else float("nan")
        out["icr_x_max_m"] = float(np.max(v)) if v.size else float("nan")
        out["icr_x_median_m"] = float(np.median(v)) if v.size else float("nan")

    contact = col("wall_contact")
    if contact is None:
        out["wall_contact_any"] = out["wall_contact_fraction"] = None
    else:
        out["wall_contact_any"] = bool(np.any(contact > 0.5))
        out["wall_contact_fraction"] = float(np.mean(contact > 0.5))
    return out


def to_json_safe(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """Replace non-finite floats (``inf`` settling time, ``NaN``) by None for strict JSON."""
    return {
        k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in metrics.items()
    }
