"""Physical limits behind the control study's numbers (``ductbot study control``).

Two measurements from recorded series, both used in docs/control.md:

* **Creep slope**: the lateral creep of the slip plant grows with the yaw rate. Per arm period
  (one window of ``period_s``) the means of v_y and |ω| are fitted by

  .. math:: \\bar v_y = v_0 + s \\, |\\bar\\omega|

  (least squares). With ω following ω_c, s enters the lateral loop of Eq. (16) as
  ∂v_y/∂ω = s sign ω, and in left turns (ω > 0, s < 0) the loop's damping term becomes
  v_r (k_3 + s k_2): the lateral loop needs k_3 / k_2 > |s| (docs/control.md, "Creep coupling").

* **Lateral friction capacity**: the brush pushes the platform toward −y with
  f_y = F_s cos θ (Eq. 11) while the four wheels can resist at most μ_y Σ F_z =
  μ_y (m g + F_s sin θ) (Eq. 10; the tanh law reaches it only while sliding). Where the ratio

  .. math:: \\rho = \\frac{F_s \\cos\\theta}{\\mu_y (m g + F_s \\sin\\theta)}

  exceeds 1 no controller of the platform's own torques can stop the lateral slide: the
  traction acts along the body, the push across it. :func:`stroke_push_to_capacity` gives
  the largest ρ of a draw before it runs (one stroke of the brush model at Eq. 13's largest
  noise, r_n = 1): the robustness study splits its draws by it.

* **Sliding crab**: beyond the capacity the body's lateral equation,
  m (v̇_y + ω v_x) = −f_y − R_y(v_y, ω), holds no torque at all (the traction acts along x), so
  no law can stop the slide; a heading turned into the push by α (e_φ = −α) only makes the
  path's motion carry it, ė_y = v_r sin e_φ − ω e_x − v_y. :func:`stroke_slide` integrates
  the slide of one stroke at ω = 0 (the plant's lateral law, ``model.resistances``) and gives
  its mean v̄_y, the constant crab angle that cancels it, α = asin(−v̄_y / v_r), and the
  e_y that is left with that angle held, e_y(t) = ∫(v̄_y − v_y) dt: the best a constant crab
  can do, a lower bound for any law that turns the heading slowly (docs/control.md,
  "Sliding crab").

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper): Eqs. (10)-(11), (16).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ductbot_control.core.model import resistances
from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.brush import BrushParams, brush_loads

__all__ = ["SlideBound", "creep_slope", "push_to_capacity", "stroke_push_to_capacity",
           "stroke_slide"]


def creep_slope(series: Mapping[str, np.ndarray], period_s: float, transient_s: float
                ) -> tuple[float, float, float]:
    """(v_0 [m/s], s [m], correlation r) of the per-period fit above, after ``transient_s``.

    ``series`` needs ``t_s``, ``v_y_mps`` and ``omega_radps`` (one sample per control period).
    """
    t = np.asarray(series["t_s"])
    keep = t >= t[0] + transient_s
    dt = float(t[1] - t[0])
    n = max(1, round(period_s / dt))
    v_y, omega = np.asarray(series["v_y_mps"])[keep], np.asarray(series["omega_radps"])[keep]
    k = v_y.size // n
    if k < 3:
        return float("nan"), float("nan"), float("nan")
    vy_mean = v_y[:k * n].reshape(k, n).mean(axis=1)
    w_mean = np.abs(omega[:k * n].reshape(k, n).mean(axis=1))
    slope, v0 = np.polyfit(w_mean, vy_mean, 1)
    return float(v0), float(slope), float(np.corrcoef(w_mean, vy_mean)[0, 1])


def push_to_capacity(series: Mapping[str, np.ndarray], mu_y: float, m_kg: float,
                     g_mps2: float, transient_s: float) -> tuple[float, float]:
    """(max ρ, fraction of samples with ρ > 1) after ``transient_s`` (module docstring); NaN
    for an empty window.

    ``series`` needs ``t_s``, ``F_s_n`` and ``theta_rad``; ``m_kg`` is the platform's mass
    (arm and brush included), ``mu_y`` the plant's lateral coefficient.
    """
    t = np.asarray(series["t_s"])
    keep = t >= t[0] + transient_s
    F_s, theta = np.asarray(series["F_s_n"])[keep], np.asarray(series["theta_rad"])[keep]
    if F_s.size == 0:
        return float("nan"), float("nan")
    rho = F_s * np.cos(theta) / (mu_y * (m_kg * g_mps2 + F_s * np.sin(theta)))
    return float(np.max(rho)), float(np.mean(rho > 1.0))


def stroke_push_to_capacity(brush: BrushParams, platform: PlatformParams,
                            samples: int = 2000) -> float:
    """Largest ρ (module docstring) over one arm stroke of ``brush`` on ``platform`` (its mass
    and μ_y), at ``samples`` equally spaced phases with Eq. (13)'s noise at its largest
    (r_n = 1); 0 for a disabled brush. The arm's motion does not depend on the platform's, so
    this bounds what :func:`push_to_capacity` can measure on any run of the draw."""
    if not brush.enabled:
        return 0.0
    t = np.linspace(0.0, brush.arm_period_s, samples, endpoint=False)
    loads = brush_loads(brush, platform, t, np.ones_like(t))
    series = {"t_s": t, "F_s_n": loads.F_s_n, "theta_rad": loads.theta_rad}
    return push_to_capacity(series, platform.mu_y, platform.m_kg, platform.g_mps2, 0.0)[0]


@dataclass(frozen=True)
class SlideBound:
    """:func:`stroke_slide`'s result: mean body slide v̄_y [m/s] (negative: toward the push),
    its largest |v_y| [m/s], the crab angle α = asin(−v̄_y / v_r) [rad] (NaN where
    |v̄_y| > v_r: no heading carries it) and, with α held, the rms and peak-to-peak of e_y [m]."""

    mean_v_y_mps: float
    peak_v_y_mps: float
    crab_angle_rad: float
    crab_rms_e_y_m: float
    crab_ptp_e_y_m: float


def stroke_slide(brush: BrushParams, platform: PlatformParams, v_r_mps: float,
                 r_n: float = 0.5, strokes: int = 6, dt_s: float = 2e-4) -> SlideBound:
    """The lateral slide under the brush with the heading held (module docstring, "Sliding
    crab").

    Integrates m v̇_y = −f_y − R_y(v_y) at ω = 0 (explicit Euler, ``dt_s`` well below the
    friction law's time constant m v_sy / (μ_y Σ F_z) ≈ 1.7 ms) over ``strokes`` arm periods
    from rest, with Eq. (13)'s draw held at ``r_n`` (0.5: the mean push, 1: the largest), and
    evaluates the last stroke (periodic by then: the slide stops between the pushes).

    Parameters
    ----------
    brush, platform : BrushParams, PlatformParams
        The plant's brush and platform (its μ_y, v_sy, mass and geometry).
    v_r_mps : float
        Reference path speed [m/s] (> 0).
    r_n : float
        Eq. (13)'s uniform draw, held [-].
    strokes : int
        Arm periods integrated (>= 2).
    dt_s : float
        Integration step [s].
    """
    t = np.arange(0.0, strokes * brush.arm_period_s, dt_s)
    loads = brush_loads(brush, platform, t, np.full(t.shape, r_n))
    F_z = loads.F_z_n
    z_l, z_r = F_z[:, 0] + F_z[:, 3], F_z[:, 1] + F_z[:, 2]
    z_f, z_b = F_z[:, 0] + F_z[:, 1], F_z[:, 2] + F_z[:, 3]
    f_y, y_l = loads.f_y_n, loads.W_L_m
    p, b = platform, platform.L_m - platform.a_m
    v_y = np.empty(t.size)
    v = 0.0
    for i in range(t.size):
        v_y[i] = v
        R_y = resistances(p.c_rr, p.mu_y, p.v_sx_mps, p.v_sy_mps, p.a_m, b, v_r_mps, v, 0.0,
                          z_l[i], z_r[i], z_f[i], z_b[i], y_l[i], y_l[i] - p.w_m)[1]
        v += dt_s * (-f_y[i] - R_y) / p.m_kg
    last = v_y[t >= (strokes - 1) * brush.arm_period_s]
    mean = float(np.mean(last))
    e_y = np.cumsum(mean - last) * dt_s
    e_y -= np.mean(e_y)
    ratio = -mean / v_r_mps
    return SlideBound(mean, float(np.max(np.abs(last))),
                      math.asin(ratio) if abs(ratio) <= 1.0 else math.nan,
                      float(np.sqrt(np.mean(e_y ** 2))), float(np.ptp(e_y)))
