"""Run metrics, defined once for the offline runner, the studies and the bag analyser.

``compute_metrics(series, *, transient_s=10.0, settle_band_m=0.005, ...)`` takes a series (see
``series.py``: equal-length 1-D arrays keyed by column name, ``t_s`` required) and returns a flat
dict; docs/metrics.md is the reference (every key, its window and why). Let ``t0 = t_s[0]``;
the *steady window* is the samples with ``t_s >= t0 + transient_s``. A metric is ``None`` when a
column it needs is absent (e.g. the truth columns of a bag recorded on a real robot) and ``NaN``
when its window holds no samples; a series with no samples at all (a run that died before its
first step) has NaN statistics and None flags (``settled``, ``unstable``, ...: not measured).
In short:

- ``mean_e_*`` (signed **steady bias**), ``std_e_*`` (**fluctuation**: rms about the mean),
  ``rms_e_*`` (total: rms² = mean² + std²), ``peak_abs_e_*``: steady window.
- ``settling_time_s``: time from ``t0`` until |e - e_ss| (position norm) enters
  ``settle_band_m`` for good, where e_ss(t) is the **periodic steady state**: from a run that
  starts on the reference (``steady_state=``, interpolated in time), else the last
  ``fold_periods`` periods of this run folded by ``period_s`` (the arm period), else the
  steady-window mean (a constant bias). ``settling_reference`` says which one was used.
- ``unstable`` means **growth**: ``diverged`` (a non-finite error or |e| > ``divergence_m``) or
  the error envelope growing (peak |e| of the last third of the steady window more than
  ``growth_ratio`` times that of the first third, and above the band). A bounded error, however
  large, is not unstable.
- velocity errors, saturation, slip, ICR range and wall contact as before (docs/metrics.md).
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
SETTLING_REFERENCES: tuple[str, ...] = ("run", "folded", "mean")
SETTLE_BAND_M = 0.005  # default settling band about e_ss [m]: ~10 % of the paper's start offset


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def _peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else float("nan")


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if x.size else float("nan")


def _std(x: np.ndarray) -> float:
    return float(np.std(x)) if x.size else float("nan")


def settling_time(t_s: np.ndarray, rho_m: np.ndarray, band_m: float) -> float:
    """Time from ``t_s[0]`` until ``rho_m`` enters ``[0, band_m]`` for good.

    0.0 if it never leaves the band, ``inf`` if the last sample is outside the band; NaN
    counts as outside; NaN for no samples."""
    if t_s.size == 0:
        return float("nan")
    outside = np.flatnonzero(~(rho_m <= band_m))
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last == len(t_s) - 1:
        return float("inf")
    return float(t_s[last + 1] - t_s[0])


def fold_periodic(t_s: np.ndarray, e: np.ndarray, period_s: float, n_periods: int) -> np.ndarray:
    """Periodic steady state e_ss(t) of ``e`` estimated from its last ``n_periods`` periods.

    The samples of ``[t_end - n_periods P, t_end]`` are binned by phase ``(t - t0) mod P``
    (one bin per sample period) and averaged; e_ss at every sample of the run is the mean of
    its phase bin. Requires uniform-enough sampling that every bin holds a sample (else the
    empty bins are NaN, i.e. never settled there)."""
    if not (np.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f"period_s must be finite and > 0, got {period_s!r}")
    if n_periods < 1:
        raise ValueError(f"fold_periods must be >= 1, got {n_periods!r}")
    if t_s.size == 0:
        return np.zeros(0)
    dt = float(np.median(np.diff(t_s))) if t_s.size > 1 else period_s
    n_bins = max(1, int(round(period_s / dt)))
    phase = np.mod(t_s - t_s[0], period_s) / period_s
    bins = np.minimum((phase * n_bins + 0.5).astype(int) % n_bins, n_bins - 1)
    tail = (t_s >= t_s[-1] - n_periods * period_s + 0.5 * dt) & np.isfinite(e)
    sums = np.bincount(bins[tail], weights=e[tail], minlength=n_bins)
    counts = np.bincount(bins[tail], minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        profile = sums / counts
    return profile[bins]


def _steady_state_reference(
    t: np.ndarray,
    e: dict[str, np.ndarray],
    steady: np.ndarray,
    steady_state: Mapping[str, np.ndarray] | None,
    period_s: float | None,
    fold_periods: int,
) -> tuple[str, dict[str, np.ndarray]]:
    if steady_state is not None:
        t_ss = np.asarray(steady_state["t_s"], dtype=float)
        if t_ss.ndim != 1 or t_ss.size < 2 or np.any(np.diff(t_ss) <= 0.0):
            raise ValueError("steady_state: 't_s' must be an increasing 1-D array of >= 2 samples")
        out = {}
        for name in e:
            if name not in steady_state:
                raise ValueError(f"steady_state: missing column {name!r}")
            ref = np.asarray(steady_state[name], dtype=float)
            if ref.shape != t_ss.shape:
                raise ValueError(f"steady_state: column {name!r} has shape {ref.shape}, "
                                 f"expected {t_ss.shape}")
            rel = t - t[0] if t.size else t
            interp = np.interp(rel, t_ss - t_ss[0], ref)
            out[name] = np.where(rel <= t_ss[-1] - t_ss[0] + 1e-9, interp, np.nan)
        return "run", out
    if period_s is not None:
        return "folded", {n: fold_periodic(t, v, period_s, fold_periods) for n, v in e.items()}
    return "mean", {n: np.full(t.shape, _mean(v[steady & np.isfinite(v)])) for n, v in e.items()}


def envelope_ratio(rho_m: np.ndarray) -> tuple[float, float, float]:
    """(ratio, first, last): peak of ``rho_m`` over its last third / over its first third.

    NaN for fewer than 3 samples; ``inf`` if the first third is exactly zero and the last not."""
    n = rho_m.size // 3
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    first, last = float(np.max(rho_m[:n])), float(np.max(rho_m[-n:]))
    if first == 0.0:
        return (0.0 if last == 0.0 else float("inf")), first, last
    return last / first, first, last


def _stability(
    e_x: np.ndarray, e_y: np.ndarray, steady: np.ndarray, band_m: float,
    growth_ratio: float, divergence_m: float,
) -> dict[str, Any]:
    rho = np.hypot(e_x, e_y)
    finite = np.isfinite(rho)
    diverged = bool(not np.all(finite) or np.max(rho, initial=0.0) > divergence_m)
    ratio, first, last = envelope_ratio(rho[steady & finite])
    growing = bool(np.isfinite(last) and ratio > growth_ratio and last > band_m)
    return {"envelope_ratio": ratio, "envelope_first_m": first, "envelope_last_m": last,
            "diverged": diverged, "error_growing": growing, "unstable": diverged or growing}


def check_settings(transient_s: float, settle_band_m: float, icr_omega_min_radps: float = 0.02,
                   growth_ratio: float = 2.0, divergence_m: float = 0.5) -> None:
    """Raises ValueError for settings :func:`compute_metrics` refuses (a verb checks its
    flags with this before it runs or writes anything)."""
    if transient_s < 0.0 or not np.isfinite(transient_s):
        raise ValueError(f"transient_s must be finite and >= 0, got {transient_s!r}")
    for name, value in (("settle_band_m", settle_band_m), ("growth_ratio", growth_ratio),
                        ("divergence_m", divergence_m)):
        if not value > 0.0:
            raise ValueError(f"{name} must be > 0, got {value!r}")
    if not icr_omega_min_radps >= 0.0:
        raise ValueError(f"icr_omega_min_radps must be >= 0, got {icr_omega_min_radps!r}")


def compute_metrics(
    series: Mapping[str, np.ndarray],
    *,
    transient_s: float = 10.0,
    settle_band_m: float = SETTLE_BAND_M,
    icr_omega_min_radps: float = 0.02,
    steady_state: Mapping[str, np.ndarray] | None = None,
    period_s: float | None = None,
    fold_periods: int = 3,
    growth_ratio: float = 2.0,
    divergence_m: float = 0.5,
) -> dict[str, Any]:
    """Metrics of one run (definitions in the module docstring and docs/metrics.md).

    ``steady_state``: the series (``t_s``, ``e_x_m``, ``e_y_m``) of the same scenario started on
    the reference, the periodic steady state e_ss for ``settling_time_s``; without it,
    ``period_s`` folds the last ``fold_periods`` periods of this run; without both, e_ss is the
    steady-window mean."""
    check_settings(transient_s, settle_band_m, icr_omega_min_radps, growth_ratio, divergence_m)
    if "t_s" not in series:
        raise ValueError("series: missing column 't_s'")
    t = np.asarray(series["t_s"], dtype=float)
    if t.ndim != 1:
        raise ValueError(f"series: 't_s' must be a 1-D array, got shape {t.shape}")

    def col(name: str) -> np.ndarray | None:
        if name not in series:
            return None
        values = np.asarray(series[name], dtype=float)
        if values.shape != t.shape:
            raise ValueError(
                f"series: column {name!r} has shape {values.shape}, expected {t.shape}"
            )
        return values

    steady = t >= (t[0] if t.size else 0.0) + transient_s
    out: dict[str, Any] = {"duration_s": float(t[-1] - t[0]) if t.size else float("nan"),
                           "transient_s": float(transient_s)}

    for name in _ERRORS:
        e = col(name)
        w = None if e is None else e[steady]
        for stat, fn in (("peak_abs", _peak), ("rms", _rms), ("mean", _mean), ("std", _std)):
            out[f"{stat}_{name}"] = None if w is None else fn(w)

    e_x, e_y = col("e_x_m"), col("e_y_m")
    out["settle_band_m"] = float(settle_band_m)
    if e_x is None or e_y is None:
        for key in ("settling_time_s", "settled", "settling_reference", "envelope_ratio",
                    "envelope_first_m", "envelope_last_m", "diverged", "error_growing",
                    "unstable"):
            out[key] = None
    else:
        kind, e_ss = _steady_state_reference(t, {"e_x_m": e_x, "e_y_m": e_y}, steady,
                                             steady_state, period_s, fold_periods)
        ts = settling_time(t, np.hypot(e_x - e_ss["e_x_m"], e_y - e_ss["e_y_m"]), settle_band_m)
        out["settling_time_s"] = ts
        out["settled"] = bool(np.isfinite(ts))
        out["settling_reference"] = kind
        out.update(_stability(e_x, e_y, steady, settle_band_m, growth_ratio, divergence_m))
        if t.size == 0:  # nothing measured: no flag either way
            out.update(dict.fromkeys(("settled", "diverged", "error_growing", "unstable")))

    for name in _VELOCITY_ERRORS:
        e = col(name)
        out[f"rms_{name}"] = None if e is None else _rms(e[steady])

    # flags: fractions of the samples where they are known (NaN before a topic's first message)
    flags = [s for s in (col("sat_L"), col("sat_R")) if s is not None]
    if not flags:
        out["saturation_fraction"] = None
    else:
        known = np.all([np.isfinite(s) for s in flags], axis=0)
        saturated = np.any([s > 0.5 for s in flags], axis=0)
        out["saturation_fraction"] = _mean(saturated[known])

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
        known = contact[np.isfinite(contact)]
        out["wall_contact_any"] = bool(np.any(known > 0.5)) if known.size else None
        out["wall_contact_fraction"] = _mean(known > 0.5)
    return out


def to_json_safe(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """Replace non-finite floats (``inf`` settling time, ``NaN``) by None for strict JSON."""
    return {
        k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in metrics.items()
    }
