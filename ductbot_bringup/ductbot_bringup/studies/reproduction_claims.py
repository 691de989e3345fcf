"""The claims of the paper's Sec. 4.1 checked on the reproduction study's runs.

Each claim gets our number, a verdict (reproduced / partly / not reproduced / n/a) and the
criterion, with the one metric definition of docs/metrics.md: settling is onto the periodic
steady state (a twin run started on the reference), instability is growth or divergence
(never a bounded error above a band), tracking is "not unstable, settled, no wall contact".

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper), Sec. 4.1, Figs. 7-12.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ductbot_bringup.studies.reproduction import (
    CONTROLLERS,
    FORCE_PERIOD_S,
    FORCES_N,
    LABEL,
    PERIOD_FORCE_N,
    PERIODS_S,
    SETTLE_BAND_M,
    Case,
    Outcome,
    _dtau_rms,
    _f,
)

__all__ = ["Claim", "claims_table", "evaluate_claims"]


@dataclass(frozen=True)
class Claim:
    """One Sec. 4.1 claim, where the paper shows it, our number and the verdict."""

    text: str
    figure: str
    ours: str
    verdict: str  # reproduced / partly / not reproduced
    reason: str


def _get(outcomes: Mapping[Case, Outcome], fid: str, ctrl: str, F: float, T: float) -> Outcome:
    return outcomes[Case(fid, ctrl, F, T)]


def _m(o: Outcome, key: str) -> float:
    value = o.metrics[key]
    return float("nan") if value is None else float(value)


def _seconds(value: Any) -> str:
    text = _f(value)
    return text if text in ("never", "n/a", "–") else f"{text} s"


def _steady_saturation(o: Outcome) -> float:
    """Fraction of samples after the transient with either motor saturated (the start-up
    from the Table 1 offset saturates at any F_p; the claim is about the brush)."""
    s = o.result.series
    steady = s["t_s"] >= s["t_s"][0] + float(o.metrics["transient_s"])
    sat = (s["sat_L"] > 0.5) | (s["sat_R"] > 0.5)
    return float(np.mean(sat[steady])) if np.any(steady) else float("nan")


def _peak_tau(o: Outcome) -> float:
    s = o.result.series
    return float(np.max(np.abs(np.concatenate([s["tau_req_L_nm"], s["tau_req_R_nm"]]))))


def _why_unsettled(*outs: Outcome) -> str:
    unsettled = [o for o in outs if o.metrics["settled"] is False]
    if not unsettled:
        return ""
    return "; never settled: " + ", ".join(LABEL[o.case.controller] for o in unsettled) + (
        f" still outside the {1e3 * SETTLE_BAND_M:g} mm band around the periodic steady state "
        "at the end of the run")


def _stability(o: Outcome) -> str:
    m = o.metrics
    return (f"unstable: {_f(m['unstable'])} (envelope last/first third "
            f"{_f(m['envelope_ratio'], 1, '.2f')}, diverged: {_f(m['diverged'])}), "
            f"peak |e_y| {_f(m['peak_abs_e_y_m'], 1e3)} mm, "
            f"settling {_seconds(m['settling_time_s'])}, "
            f"wall contact: {_f(m['wall_contact_any'])}")


def _tracks(o: Outcome) -> bool:
    """Tracking: no growth or divergence, settled onto the periodic steady state, no wall."""
    m = o.metrics
    return not m["unstable"] and bool(m["settled"]) and not m["wall_contact_any"]


def _slip_trend(slip: Sequence[float]) -> str:
    if _increasing(slip):
        return "mean |slip| grows with F_p"
    if _increasing(list(slip)[::-1]):
        return "mean |slip| falls as F_p grows: the opposite of the paper"
    return "mean |slip| is not monotone in F_p"


def _increasing(values: Sequence[float]) -> bool:
    return all(b > a for a, b in zip(values, values[1:], strict=False))


def evaluate_claims(outcomes: Mapping[Case, Outcome], fid: str) -> list[Claim]:
    """The claims of Sec. 4.1 checked on plant fidelity ``fid`` (thresholds stated inline)."""
    T2, F20 = FORCE_PERIOD_S, PERIOD_FORCE_N
    bs, pd = "backstepping", "pd_backstepping"
    claims: list[Claim] = []

    sat = {(c, F): _steady_saturation(_get(outcomes, fid, c, F, T2))
           for c in CONTROLLERS for F in FORCES_N}
    ours = "; ".join(f"{LABEL[c]}: " + ", ".join(f"{F:g} N {100 * sat[c, F]:.1f} %"
                                                 for F in FORCES_N) for c in CONTROLLERS)
    hit_high = all(sat[c, F] > 0.0 for c in CONTROLLERS for F in (30.0, 40.0))
    free_low = all(sat[c, 20.0] < 0.01 for c in CONTROLLERS)
    claims.append(Claim(
        "Above 30 N the torques reach the 0.95 N·m limit (not at 20 N)", "Fig. 7b,c", ours,
        "reproduced" if hit_high and free_low else "partly" if hit_high else "not reproduced",
        "saturated samples (either motor) after the start-up transient; 20 N counted free "
        "below 1 %. "
        "Peak requested |τ| at 30 / 40 N: " + ", ".join(
            f"{LABEL[c]} " + "/".join(f"{_peak_tau(_get(outcomes, fid, c, F, T2)):.2f}"
                                      for F in (30.0, 40.0)) for c in CONTROLLERS) + " N·m"))

    dtau = [_dtau_rms(_get(outcomes, fid, pd, F, T2)) for F in FORCES_N]
    claims.append(Claim(
        "The left/right torque difference grows with F_p", "Fig. 7",
        "RMS(τ_R − τ_L), PD-backstepping: " + ", ".join(f"{F:g} N {d:.3f} N·m"
                                                         for F, d in zip(FORCES_N, dtau,
                                                                         strict=True)),
        "reproduced" if _increasing(dtau) else "not reproduced", "monotone in F_p"))

    ov = _get(outcomes, fid, bs, 30.0, T2).overshoot_m
    claims.append(Claim(
        "Backstepping overshoots by about 20 mm at 30 N", "Fig. 8b",
        f"{1e3 * ov:.1f} mm (max |e_y| after the first zero crossing)",
        "reproduced" if 0.010 <= ov <= 0.030 else "partly" if 0.005 <= ov <= 0.060
        else "not reproduced", "reproduced within 10-30 mm, partly within 5-60 mm"))

    bs40 = _get(outcomes, fid, bs, 40.0, T2)
    pd40 = _get(outcomes, fid, pd, 40.0, T2)
    claims.append(Claim(
        "Backstepping becomes unstable at 40 N", "Fig. 8c",
        _stability(bs40),
        "reproduced" if bs40.metrics["unstable"] else "not reproduced",
        "unstable = the error grows (peak of the last third of the steady window > 2x the "
        "first third) or diverges (docs/metrics.md); a bounded error is not instability"))
    claims.append(Claim(
        "PD-backstepping still tracks at 40 N", "Fig. 8c",
        _stability(pd40),
        "reproduced" if _tracks(pd40) else "not reproduced",
        "tracks = not unstable, settled onto the periodic steady state (twin run started on "
        "the reference), no wall contact" + _why_unsettled(pd40)))

    ts_bs = _m(_get(outcomes, fid, bs, F20, T2), "settling_time_s")
    ts_pd = _m(_get(outcomes, fid, pd, F20, T2), "settling_time_s")
    near = (math.isfinite(ts_bs) and math.isfinite(ts_pd) and abs(ts_bs - 25.0) <= 12.5
            and abs(ts_pd - 8.0) <= 4.0)
    faster = ts_pd < 0.9 * ts_bs  # at least 10 % faster: equal times are not a speed-up
    claims.append(Claim(
        "Settling time drops from 25 s (backstepping) to 8 s (PD-backstepping)", "Figs. 8, 11",
        f"20 N, 2 s: backstepping {_seconds(ts_bs)}, PD-backstepping {_seconds(ts_pd)}",
        "reproduced" if near and faster else "partly" if faster else "not reproduced",
        "settling onto the periodic steady state (docs/metrics.md); reproduced if within "
        "±50 % of 25 s and 8 s; partly if only PD is faster (by at least 10 %)"
        + _why_unsettled(_get(outcomes, fid, bs, F20, T2), _get(outcomes, fid, pd, F20, T2))))

    ratios = []
    for F in FORCES_N:
        e_bs = _m(_get(outcomes, fid, bs, F, T2), "rms_e_v_r_mps")
        e_pd = _m(_get(outcomes, fid, pd, F, T2), "rms_e_v_r_mps")
        ratios.append(e_pd / e_bs if e_bs > 0 else float("nan"))
    claims.append(Claim(
        "PD-backstepping halves the velocity error at 0.05 m/s", "Fig. 9",
        "RMS(v_r − v_x) PD/backstepping: " + ", ".join(f"{F:g} N {r:.2f}"
                                                       for F, r in zip(FORCES_N, ratios,
                                                                       strict=True)),
        "reproduced" if all(0.3 <= r <= 0.7 for r in ratios) else
        "partly" if all(r < 1.0 for r in ratios) else "not reproduced",
        "reproduced if every ratio is in 0.3-0.7; partly if PD is always lower"))

    slip = [_m(_get(outcomes, fid, pd, F, T2), "mean_abs_slip") for F in FORCES_N]
    span = [abs(_m(_get(outcomes, fid, pd, F, T2), "icr_x_median_m")) for F in FORCES_N]
    claims.append(Claim(
        "Higher F_p gives more wheel slip and shifts ICR_x", "Fig. 10",
        "PD-backstepping, mean |slip| " + ", ".join(f"{v:.3f}" for v in slip)
        + "; |median ICR_x| " + ", ".join(f"{v:.3f} m" for v in span) + " (20/30/40 N)",
        "n/a" if fid == "rigid" else
        "reproduced" if _increasing(slip) and _increasing(span) else
        "partly" if _increasing(slip) else "not reproduced",
        "rigid plant: no slip and a fixed ICR_x by construction" if fid == "rigid"
        else "reproduced if mean |slip| and the ICR_x offset from the CM both grow with F_p, "
        "partly if only the slip grows (the paper's claim is the slip: 'induces wheel "
        "slippage and shifts the ICR'); " + _slip_trend(slip)))

    ovs = {c: [_get(outcomes, fid, c, F20, T).overshoot_m for T in PERIODS_S]
           for c in CONTROLLERS}
    fl = {c: [_m(_get(outcomes, fid, c, F20, T), "rms_e_y_m") for T in PERIODS_S]
          for c in CONTROLLERS}
    dec = all(_increasing(ovs[c][::-1]) and _increasing(fl[c][::-1]) for c in CONTROLLERS)
    part = any(_increasing(ovs[c][::-1]) or _increasing(fl[c][::-1]) for c in CONTROLLERS)
    claims.append(Claim(
        "A shorter arm period reduces overshoot and fluctuation of the position error",
        "Fig. 11",
        "; ".join(f"{LABEL[c]}: overshoot " + "/".join(f"{1e3 * v:.1f}" for v in ovs[c])
                  + " mm, RMS e_y " + "/".join(f"{1e3 * v:.2f}" for v in fl[c]) + " mm"
                  for c in CONTROLLERS) + " (periods 2/1.5/1 s, 20 N)",
        "reproduced" if dec else "partly" if part else "not reproduced",
        "both quantities decrease as the period shortens, for both controllers"))

    ov_bs = ovs[bs]
    claims.append(Claim(
        "Backstepping: 10-20 mm overshoot over the arm periods", "Fig. 11",
        "/".join(f"{1e3 * v:.1f}" for v in ov_bs) + " mm (2/1.5/1 s)",
        "reproduced" if all(0.010 <= v <= 0.020 for v in ov_bs) else
        "partly" if all(0.005 <= v <= 0.040 for v in ov_bs) else "not reproduced",
        "reproduced within 10-20 mm, partly within 5-40 mm"))

    ev = [_m(_get(outcomes, fid, pd, F20, T), "rms_e_v_r_mps") for T in PERIODS_S]
    claims.append(Claim(
        "PD-backstepping's velocity error grows as the arm period shortens", "Fig. 12",
        "RMS(v_r − v_x) " + "/".join(f"{1e3 * v:.2f}" for v in ev) + " mm/s (2/1.5/1 s)",
        "reproduced" if _increasing(ev) else "not reproduced", "monotone in 1/period"))
    return claims


def claims_table(claims: Sequence[Claim]) -> str:
    """Markdown table of claims."""
    lines = ["| claim (Sec. 4.1) | paper | ours | verdict | criterion / reason |",
             "| --- | --- | --- | --- | --- |"]
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines += [f"| {cell(c.text)} | {c.figure} | {cell(c.ours)} | **{c.verdict}** "
              f"| {cell(c.reason)} |" for c in claims]
    return "\n".join(lines)
