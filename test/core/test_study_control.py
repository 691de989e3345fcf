"""``ductbot study control``: the cases it runs and the report it writes (short runs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ductbot_bringup.cli import main as cli
from ductbot_bringup.studies import control as study


def test_the_study_covers_every_law_period_and_wrong_model() -> None:
    cases = study.cases((2.0, 1.0))
    assert len(cases) == len(set(cases))
    for law in study.LAWS:
        for period in (2.0, 1.0):
            variants = {c.variant for c in cases if c.law == law and c.period_s == period}
            assert {"nominal", "twin", "duct_bend", "duct_bend_exact",
                    *study.WRONG_MODELS} <= variants
    twin = study.scenario_for(study.Case("product", 2.0, 40.0, "twin"), 10.0)
    r0 = twin.build_reference().sample(0.0)
    assert (twin.initial_pose.x_m, twin.initial_pose.y_m) == (float(r0.x_m), float(r0.y_m))
    wrong = study.scenario_for(study.Case("PD as read", 2.0, 40.0, "mass +50 %"), 10.0)
    assert wrong.build_platform_params().m_kg == pytest.approx(1.5 * study.M_KG)
    assert wrong.controller.nominal_model  # the controller keeps the nominal mass
    eased = study.scenario_for(study.Case("product", 2.0, 40.0, "duct_bend", "duct_bend"), 10.0)
    exact = study.scenario_for(study.Case("product", 2.0, 40.0, "duct_bend_exact", "duct_bend"),
                               10.0)
    assert eased.reference["transition_m"] > 0.0 and exact.reference["transition_m"] == 0.0


def test_study_control_writes_the_goal_table_and_figures(tmp_path: Path) -> None:
    assert cli.main(["study", "control", "--duration", "0.5", "--periods", "2",
                     "--out", str(tmp_path)]) == 0
    text = (tmp_path / "control-study.md").read_text()
    assert "| figure | " + " | ".join(study.LAWS) + " |" in text
    for row in ("rms e_y at 40 / 20 N", "settling to the periodic steady state",
                *study.WRONG_MODELS,
                "duct_bend at 40 N, clothoid-eased", "duct_bend at 40 N, exact arc",
                "`v_slip_reg_mps`", "`C_s`", "## Creep coupling",
                "max push / capacity", "model keeps 0.3", "## Sliding crab",
                "rms e_y, crab held [mm]"):
        assert row in text, row
    assert {p.name for p in (tmp_path / "figures").iterdir()} == {
        "control_errors_40n.png", "control_duct_bend.png"}


def test_bad_periods_are_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["study", "control", "--periods", "2,x"]) == 2
    assert "--periods" in capsys.readouterr().err


def test_creep_slope_recovers_a_known_linear_creep() -> None:
    from ductbot_bringup.studies.control_physics import creep_slope

    t = np.arange(0.0, 60.0, 0.01)
    omega = 0.04 * np.sin(2 * np.pi * t / 60.0)
    v_y = -0.002 - 0.12 * np.abs(omega) + 0.003 * np.sin(2 * np.pi * t / 2.0)  # arm wave
    v0, slope, r = creep_slope({"t_s": t, "v_y_mps": v_y, "omega_radps": omega}, 2.0, 10.0)
    assert v0 == pytest.approx(-0.002, abs=2e-4) and slope == pytest.approx(-0.12, rel=0.05)
    assert r < -0.99


def test_push_exceeds_capacity_only_where_the_friction_cannot_hold() -> None:
    from ductbot_bringup.studies.control_physics import push_to_capacity

    t = np.arange(0.0, 20.0, 0.01)
    series = {"t_s": t, "F_s_n": np.full_like(t, 40.0), "theta_rad": np.full_like(t, np.pi / 4)}
    push, weight = 40.0 * np.cos(np.pi / 4), 7.823 * 9.81 + 40.0 * np.sin(np.pi / 4)
    rho, over = push_to_capacity(series, 0.3, 7.823, 9.81, 10.0)
    assert rho == pytest.approx(push / (0.3 * weight)) and over == 0.0
    rho, over = push_to_capacity(series, 0.9 * push / weight, 7.823, 9.81, 10.0)
    assert rho == pytest.approx(1 / 0.9) and over == 1.0


def test_the_stroke_bound_brackets_the_ratio_a_run_measures() -> None:
    """``stroke_push_to_capacity`` (Eq. 13's noise at its largest) bounds the ratio measured on
    a run of the same draw, from above and within the noise's 5 % from below; it scales as
    1/μ_y, and a heavier platform or no brush lowers it."""
    import dataclasses

    from ductbot_bringup.offline.runner import run_scenario
    from ductbot_bringup.offline.scenario import load_scenario
    from ductbot_bringup.studies.control_physics import push_to_capacity, stroke_push_to_capacity

    scenario = load_scenario("default", ["brush.F_p_n=40", "duration_s=20",
                                         "plant.overrides.mu_y=0.25"])
    platform, brush = scenario.build_platform_params(), scenario.brush
    bound = stroke_push_to_capacity(brush, platform)
    measured, _ = push_to_capacity(run_scenario(scenario).series, platform.mu_y,
                                   platform.m_kg, platform.g_mps2, 0.0)
    assert bound / (1.0 + brush.noise_fraction) * 0.99 <= measured <= bound
    half_mu = dataclasses.replace(platform, mu_y=0.5 * platform.mu_y)
    assert stroke_push_to_capacity(brush, half_mu) == pytest.approx(2.0 * bound, rel=1e-12)
    heavier = dataclasses.replace(platform, m_kg=1.5 * platform.m_kg)
    assert stroke_push_to_capacity(brush, heavier) < bound
    assert stroke_push_to_capacity(dataclasses.replace(brush, enabled=False), platform) == 0.0


def test_the_crab_bound_is_the_creep_within_capacity_and_a_slide_beyond_it() -> None:
    """``stroke_slide``: within the capacity (μ_y 0.3, 40 N) the body only creeps (a few mm/s,
    sub-mm e_y with the heading held); beyond it (0.21) the mean slide is several times larger,
    the crab angle that carries it is asin(−v̄_y / v_r), the slide grows with the arm period
    (a longer push beyond the capacity) and with the draw r_n, and no brush means no slide."""
    import dataclasses
    import math

    from ductbot_bringup.studies.control_physics import stroke_slide
    from ductbot_control.core.params import PlatformParams
    from ductbot_sim.core.brush import BrushParams

    nominal, slippery = PlatformParams(), dataclasses.replace(PlatformParams(), mu_y=0.21)
    brush = BrushParams(F_p_n=40.0, arm_period_s=2.0)
    held = stroke_slide(brush, nominal, 0.05)
    assert -0.006 < held.mean_v_y_mps < 0.0 and held.crab_rms_e_y_m < 1e-3
    beyond = stroke_slide(brush, slippery, 0.05)
    assert beyond.mean_v_y_mps < 4.0 * held.mean_v_y_mps
    assert beyond.crab_angle_rad == pytest.approx(math.asin(-beyond.mean_v_y_mps / 0.05))
    assert beyond.crab_rms_e_y_m > 5.0 * held.crab_rms_e_y_m
    shorter = stroke_slide(dataclasses.replace(brush, arm_period_s=1.0), slippery, 0.05)
    assert shorter.mean_v_y_mps > beyond.mean_v_y_mps
    assert shorter.crab_rms_e_y_m < beyond.crab_rms_e_y_m
    assert stroke_slide(brush, slippery, 0.05, r_n=1.0).mean_v_y_mps < beyond.mean_v_y_mps
    assert math.isnan(stroke_slide(brush, slippery, 0.01).crab_angle_rad)  # |v̄_y| > v_r
    off = stroke_slide(dataclasses.replace(brush, enabled=False), slippery, 0.05)
    assert off.mean_v_y_mps == 0.0 and off.crab_rms_e_y_m == 0.0
