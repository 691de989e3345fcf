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

References
----------
"Advanced Backstepping Trajectory Control for Skid-Steered Duct-Cleaning Mobile Platforms"
(skid-steering PD-backstepping paper, /work/shared/paper): Eqs. (10)-(11), (16).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.brush import BrushParams, brush_loads

__all__ = ["creep_slope", "push_to_capacity", "stroke_push_to_capacity"]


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
