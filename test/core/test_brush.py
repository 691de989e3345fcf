"""Brush disturbance, Eqs. (10)-(14)."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.brush import BrushParams, brush_loads

P = PlatformParams()
B = BrushParams(F_p_n=30.0, arm_period_s=1.5)
T = np.linspace(0.0, 6.0, 1201)
R_N = np.random.default_rng(3).uniform(0.0, 1.0, T.shape)


def test_brush_force_bounded_and_zero_at_reversal():
    F_s = brush_loads(B, P, T, R_N).F_s_n
    assert np.all(F_s >= 0.0) and np.all(F_s <= 1.05 * B.F_p_n)
    assert brush_loads(B, P, 0.75, 1.0).F_s_n == pytest.approx(0.0, abs=1e-12)  # sin(2 pi f t) = 0
    peak = brush_loads(B, P, 1.5 / 4, 1.0).F_s_n
    assert peak == pytest.approx(B.F_p_n * 2 / math.pi * math.atan(B.k_s) * 1.05)
    # Eq. (12)'s smooth sign tends to sgn: a steep k_s gives a square wave of amplitude F_p
    steep = brush_loads(BrushParams(F_p_n=30.0, arm_period_s=1.5, k_s=1e6, noise_fraction=0.0),
                        P, T, 0.0).F_s_n
    away = np.abs(np.sin(2 * np.pi * T / 1.5)) > 1e-3
    assert_allclose(steep[away], 30.0, rtol=1e-3)


def test_arm_rate_is_derivative_and_reverses_with_F_s_sign():
    loads = brush_loads(B, P, T, 0.0)
    theta, theta_dot = loads.theta_rad, loads.theta_dot_radps
    assert_allclose(np.gradient(theta, T)[1:-1], theta_dot[1:-1], atol=2e-3)
    wt = 2 * np.pi * B.f_hz * T
    away = np.abs(np.sin(wt)) > 1e-6
    assert np.all(np.sign(theta_dot[away]) == np.sign(np.sin(wt[away])))
    assert_allclose(theta_dot[~away], 0.0, atol=1e-5)


def test_lateral_push_equals_F_s_cos_theta():
    loads = brush_loads(B, P, T, R_N)
    assert_allclose(loads.f_y_n, loads.F_s_n * np.cos(loads.theta_rad), rtol=1e-12)
    # paper's printed z_l, z_r (m_1 term + in both) in the paper's f_y formula: same result
    F_s, th, t, g = loads.F_s_n, loads.theta_rad, P.t_m, P.g_mps2
    mg, gl, r = P.weight_n, g * P.l_arm_m, P.r_b_m
    z_l = mg / 2 + F_s * np.sin(th) / 2 + np.cos(th) / (2 * t) * (
        -F_s * r + P.m_b_kg * gl + P.m_1_kg * gl / 2)
    z_r = mg / 2 + F_s * np.sin(th) / 2 + np.cos(th) / (2 * t) * (
        F_s * r - P.m_b_kg * gl + P.m_1_kg * gl / 2)
    paper_f_y = (P.m_b_kg * gl * np.cos(th) + t * (z_r - z_l)) / r
    assert_allclose(paper_f_y, F_s * np.cos(th), rtol=1e-12, atol=1e-12)
    # our (corrected) side loads with the whole arm gravity moment give the same push
    ours_l = loads.F_z_n[:, 0] + loads.F_z_n[:, 3]
    ours_r = loads.F_z_n[:, 1] + loads.F_z_n[:, 2]
    ours_f_y = ((P.m_b_kg + P.m_1_kg / 2) * gl * np.cos(th) + t * (ours_r - ours_l)) / r
    assert_allclose(ours_f_y, loads.f_y_n, atol=1e-10)


def test_wheel_loads_balance_weight_plus_brush_vertical_force():
    loads = brush_loads(B, P, T, R_N)
    total = P.weight_n + loads.F_s_n * np.sin(loads.theta_rad)
    assert_allclose(loads.F_z_n.sum(axis=-1), total, rtol=1e-12)
    front = (P.L_m - P.a_m) / P.L_m
    assert_allclose(loads.F_z_n[:, 0] / (loads.F_z_n[:, 0] + loads.F_z_n[:, 3]), front)
    assert_allclose(loads.F_y_n.sum(axis=-1), loads.f_y_n, rtol=1e-12)


def test_cm_shift_matches_gravity_load_split():
    loads = brush_loads(BrushParams(F_p_n=0.0), P, T, 0.0)
    z_l = loads.F_z_n[:, 0] + loads.F_z_n[:, 3]
    # lever rule: the left side carries m g (w - W_L) / w
    assert_allclose(z_l, P.weight_n * (P.w_m - loads.W_L_m) / P.w_m, rtol=1e-12)
    assert np.all(loads.W_L_m < P.t_m)  # arm reaching left moves the CM left


def test_disabled_brush_gives_static_loads():
    loads = brush_loads(BrushParams(enabled=False), P, T, R_N)
    assert_allclose(loads.F_z_n, np.broadcast_to(P.static_wheel_loads_n, (T.size, 4)))
    assert_allclose(loads.f_y_n, 0.0)
    assert_allclose(loads.W_L_m, P.t_m)
    assert_allclose(loads.body_force_n, 0.0)


def test_body_force_is_lateral_push_at_the_joint():
    p = PlatformParams(x_joint_m=0.05)
    loads = brush_loads(B, p, T, R_N)
    assert_allclose(loads.body_force_n[:, 1], -loads.f_y_n)
    assert_allclose(loads.body_force_n[:, 2], -0.05 * loads.f_y_n)


def test_invalid_brush_params():
    with pytest.raises(ValueError, match="k_s"):
        BrushParams(k_s=1.0)
    with pytest.raises(ValueError, match="arm_period_s"):
        BrushParams(arm_period_s=0.0)
    with pytest.raises(ValueError, match="F_p_n"):
        BrushParams(F_p_n=math.nan)
