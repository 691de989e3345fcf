"""Reduced model kernels: Eq. (7) against S^T M S, S^T M Ṡ, S^T E built here from the paper's
definitions (CM form), its inverse (Eq. (6)), the resistances and Eqs. (8)-(9)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core.model import (
    computed_torque,
    icr_from_velocity,
    reduced_resistance,
    resistances,
    rigid_acceleration,
    slip_ratio,
    static_side_loads,
)
from ductbot_control.core.params import PlatformParams, platform_row

P = PlatformParams()
ROW = platform_row(P)
RNG = np.random.default_rng(7)
PHI = RNG.uniform(-np.pi, np.pi, 50)
ICR = RNG.uniform(-0.1, 0.1, 50)
Z = static_side_loads(ROW)  # z_l, z_r, z_f, z_b


def S_matrix(phi: float, icr: float) -> np.ndarray:
    """Eqs. (3)-(4) in the CM form: q_dot = S v, v_y = -ICR_x omega."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, icr * s], [s, -icr * c], [0.0, 1.0]])


def _res(c_x, v_x, v_y, omega):
    return resistances(c_x, P.mu_y, P.v_sx_mps, P.v_sy_mps, P.a_m, P.L_m - P.a_m, v_x, v_y,
                       omega, *Z, P.t_m, -P.t_m)


def test_kinematics_satisfy_the_constraint():
    for phi, icr in zip(PHI, ICR, strict=True):
        A = np.array([-np.sin(phi), np.cos(phi), icr])  # Eq. (5), CM form
        assert_allclose(A @ S_matrix(phi, icr), 0.0, atol=1e-15)


def test_computed_torque_is_eq_7_with_the_reduced_matrices():
    M = np.diag([P.m_kg, P.m_kg, P.I_kgm2])
    for phi, icr in zip(PHI[:20], ICR[:20], strict=True):
        v = RNG.uniform(-0.3, 0.3, 2)
        u = RNG.normal(0.0, 0.3, 2)
        S = S_matrix(phi, icr)
        h = 1e-6
        S_dot = (S_matrix(phi + h * v[1], icr) - S_matrix(phi - h * v[1], icr)) / (2 * h)
        c, s = np.cos(phi), np.sin(phi)
        E = np.array([[c, c], [s, s], [-P.t_m, P.t_m]]) / P.r_m
        R_bar = np.array(reduced_resistance(ROW, v[0], v[1], icr))
        expected = np.linalg.solve(S.T @ E, S.T @ M @ S @ u + S.T @ M @ S_dot @ v + R_bar)
        got = computed_torque(ROW, v[0], v[1], u[0], u[1], icr, *R_bar)
        assert_allclose(got, expected, rtol=1e-6, atol=1e-9)


def test_rigid_acceleration_inverts_computed_torque():
    for icr in ICR[:20]:
        v = RNG.uniform(-0.2, 0.2, 2)
        u = RNG.normal(0.0, 0.3, 2)
        tau = computed_torque(ROW, v[0], v[1], u[0], u[1], icr,
                              *reduced_resistance(ROW, v[0], v[1], icr))
        acc = rigid_acceleration(ROW, P.c_rr, v[0], v[1], *tau, icr, *Z, P.t_m, 0.0, 0.0)
        assert_allclose(acc, u, atol=1e-12)


def test_resistances_straight_and_pure_rotation():
    R_x, R_y, M_r = _res(P.c_rr, 0.1, 0.0, 0.0)
    assert R_x == pytest.approx(P.c_rr * P.weight_n * np.tanh(0.1 / P.v_sx_mps))
    assert R_y == pytest.approx(0.0) and M_r == pytest.approx(0.0)
    R_x, R_y, M_r = _res(P.c_rr, 0.0, 0.0, 1.0)
    assert R_x == pytest.approx(0.0, abs=1e-12) and R_y == pytest.approx(0.0, abs=1e-12)
    assert M_r > 0.0  # opposes the positive yaw rate
    R_x, _, _ = _res(0.5, 0.1, 0.0, 0.0)  # Eq. (2) literally: Coulomb mu_x
    assert R_x == pytest.approx(0.5 * P.weight_n, rel=1e-6)


def test_resistances_dissipate_power():
    for v_x, v_y, omega in RNG.normal(0.0, 0.2, (200, 3)):
        R_x, R_y, M_r = _res(P.c_rr, v_x, v_y, omega)
        assert R_x * v_x + R_y * v_y + M_r * omega >= 0.0


def test_rigid_external_lateral_force_acts_only_through_offset_from_icr():
    lateral = rigid_acceleration(ROW, P.c_rr, 0.0, 0.0, 0.0, 0.0, 0.05, *Z, P.t_m, 10.0, 0.0)
    assert lateral[0] == 0.0
    assert lateral[1] == pytest.approx(-0.05 * 10.0 / (P.I_kgm2 + P.m_kg * 0.05**2))
    assert rigid_acceleration(ROW, P.c_rr, 0.0, 0.0, 0.0, 0.0, 0.0, *Z, P.t_m, 10.0, 0.0) == (
        0.0, 0.0)


def test_symmetric_torque_at_rest_accelerates_straight():
    acc = rigid_acceleration(ROW, P.c_rr, 0.0, 0.0, 0.5, 0.5, 0.0, *Z, P.t_m, 0.0, 0.0)
    assert acc[0] == pytest.approx(2 * 0.5 / P.r_m / P.m_kg)
    assert acc[1] == pytest.approx(0.0)


def test_static_loads_are_the_lever_rule():
    z_l, z_r, z_f, z_b = Z
    f = P.static_wheel_loads_n
    assert_allclose([z_l, z_r, z_f, z_b], [f[0] + f[3], f[1] + f[2], f[0] + f[1], f[2] + f[3]])


def test_slip_ratio_sign_and_regularisation():
    assert slip_ratio(0.05, 2.0, 0.08, 1e-3) == pytest.approx((0.1 - 0.08) / 0.1)  # driving
    assert slip_ratio(0.05, 2.0, 0.12, 1e-3) == pytest.approx(-0.2)  # braking < 0
    assert slip_ratio(0.05, -2.0, -0.08, 1e-3) == pytest.approx(0.2)  # driving backwards
    locked = slip_ratio(0.05, 0.0, 0.1, 1e-3)
    assert np.isfinite(locked) and locked == pytest.approx(-100.0)


def test_icr_from_velocity_and_nan_policy():
    icr_x, icr_y = icr_from_velocity(0.1, -0.02, 0.5, 1e-6)
    assert icr_x == pytest.approx(0.04) and icr_y == pytest.approx(0.2)
    assert np.isnan(icr_from_velocity(0.1, 0.0, 0.0, 1e-6)).all()
