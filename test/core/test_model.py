"""Reduced model: S, A, Mbar, Cbar, Bbar, resistances, Eq. (7) and its inverse, Eqs. (8)-(9)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core.model import (
    A_matrix,
    S_matrix,
    computed_torque,
    coriolis_vector,
    icr_from_velocity,
    input_matrix,
    reduced_mass_matrix,
    resistive_forces,
    rigid_acceleration,
    slip_ratio,
    wheel_positions_m,
)
from ductbot_control.core.params import PlatformParams

P = PlatformParams()
RNG = np.random.default_rng(7)
PHI = RNG.uniform(-np.pi, np.pi, 50)
ICR = RNG.uniform(-0.1, 0.1, 50)


def test_constraint_annihilates_kinematics():
    S, A = S_matrix(PHI, ICR), A_matrix(PHI, ICR)
    assert S.shape == (50, 3, 2) and A.shape == (50, 1, 3)
    assert_allclose(np.swapaxes(S, -1, -2) @ np.swapaxes(A, -1, -2), 0.0, atol=1e-15)


def test_S_maps_body_velocity_with_lateral_speed_minus_icr_omega():
    v_x, omega = 0.3, 0.5
    q_dot = S_matrix(PHI, ICR) @ np.array([v_x, omega])
    v_y = -ICR * omega
    assert_allclose(q_dot[:, 0], np.cos(PHI) * v_x - np.sin(PHI) * v_y)
    assert_allclose(q_dot[:, 1], np.sin(PHI) * v_x + np.cos(PHI) * v_y)
    assert_allclose(q_dot[:, 2], omega)


def test_reduced_mass_matrix_is_StMS_symmetric_positive_definite():
    S = S_matrix(PHI, ICR)
    M = np.diag([P.m_kg, P.m_kg, P.I_kgm2])
    Mbar = reduced_mass_matrix(P, ICR)
    assert_allclose(Mbar, np.swapaxes(S, -1, -2) @ M @ S, atol=1e-14)
    assert_allclose(Mbar, np.swapaxes(Mbar, -1, -2))
    assert np.all(np.linalg.eigvalsh(Mbar) > 0.0)


def test_coriolis_is_StMSdot_v():
    v = np.array([0.2, -0.7])
    h = 1e-6
    S_dot = (S_matrix(PHI + h * v[1], ICR) - S_matrix(PHI - h * v[1], ICR)) / (2 * h)
    M = np.diag([P.m_kg, P.m_kg, P.I_kgm2])
    expected = np.swapaxes(S_matrix(PHI, ICR), -1, -2) @ M @ S_dot @ v
    assert_allclose(coriolis_vector(P, v, ICR), expected, atol=1e-8)


def test_input_matrix_is_StE_from_wheel_geometry():
    # left motor: force tau/r forward at y = +t; right motor at y = -t
    for phi, icr in zip(PHI[:5], ICR[:5], strict=True):
        c, s = np.cos(phi), np.sin(phi)
        E = np.array([[c, c], [s, s], [-P.t_m, P.t_m]]) / P.r_m
        assert_allclose(S_matrix(phi, icr).T @ E, input_matrix(P), atol=1e-14)


def test_wheel_positions_follow_numbering_and_W_L():
    pos = wheel_positions_m(P)
    assert_allclose(pos, [[0.15, 0.115], [0.15, -0.115], [-0.15, -0.115], [-0.15, 0.115]])
    shifted = wheel_positions_m(P, W_L_m=np.array([0.1, 0.12]))
    assert shifted.shape == (2, 4, 2)
    assert_allclose(shifted[:, 0, 1] - shifted[:, 1, 1], P.w_m)
    assert_allclose(shifted[1, 0, 1], 0.12)


def test_resistances_straight_and_pure_rotation():
    F_z = P.static_wheel_loads_n
    R_x, R_y, M_r = resistive_forces(P, 0.1, 0.0, 0.0, F_z)
    assert R_x == pytest.approx(P.c_rr * P.weight_n * np.tanh(0.1 / P.v_sx_mps))
    assert R_y == pytest.approx(0.0) and M_r == pytest.approx(0.0)
    R_x, R_y, M_r = resistive_forces(P, 0.0, 0.0, 1.0, F_z)
    assert R_x == pytest.approx(0.0, abs=1e-12) and R_y == pytest.approx(0.0, abs=1e-12)
    assert M_r > 0.0  # opposes the positive yaw rate
    R_x, _, _ = resistive_forces(P, 0.1, 0.0, 0.0, F_z, coulomb_mu_x=0.5)
    assert R_x == pytest.approx(0.5 * P.weight_n, rel=1e-6)


def test_resistances_dissipate_power():
    v = RNG.normal(0.0, 0.2, (200, 3))
    R_x, R_y, M_r = resistive_forces(P, v[:, 0], v[:, 1], v[:, 2], P.static_wheel_loads_n)
    assert np.all(R_x * v[:, 0] + R_y * v[:, 1] + M_r * v[:, 2] >= 0.0)


def test_computed_torque_inverts_rigid_acceleration_batched():
    v = np.stack([RNG.uniform(-0.2, 0.2, 50), RNG.uniform(-0.5, 0.5, 50)], axis=-1)
    u = RNG.normal(0.0, 0.3, (50, 2))
    tau = computed_torque(P, v, u, ICR)
    assert tau.shape == (50, 2)
    assert_allclose(rigid_acceleration(P, v, tau, ICR, P.static_wheel_loads_n), u, atol=1e-12)
    one = computed_torque(P, v[3], u[3], ICR[3])
    assert_allclose(one, tau[3], rtol=1e-13)


def test_rigid_external_lateral_force_acts_only_through_offset_from_icr():
    v, tau = np.array([0.0, 0.0]), np.zeros(2)
    F_z = P.static_wheel_loads_n
    lateral = rigid_acceleration(P, v, tau, 0.05, F_z, external_body_force=(0.0, 10.0, 0.0))
    assert lateral[0] == 0.0
    assert lateral[1] == pytest.approx(-0.05 * 10.0 / (P.I_kgm2 + P.m_kg * 0.05**2))
    assert_allclose(rigid_acceleration(P, v, tau, 0.0, F_z, (0.0, 10.0, 0.0)), 0.0)


def test_symmetric_torque_at_rest_accelerates_straight():
    acc = rigid_acceleration(P, [0.0, 0.0], [0.5, 0.5], 0.0, P.static_wheel_loads_n)
    assert acc[0] == pytest.approx(2 * 0.5 / P.r_m / P.m_kg)
    assert acc[1] == pytest.approx(0.0)


def test_slip_ratio_sign_and_regularisation():
    assert slip_ratio(0.05, 2.0, 0.08) == pytest.approx((0.1 - 0.08) / 0.1)  # driving > 0
    assert slip_ratio(0.05, 2.0, 0.12) == pytest.approx(-0.2)  # braking < 0
    assert slip_ratio(0.05, -2.0, -0.08) == pytest.approx(0.2)  # driving backwards
    locked = slip_ratio(0.05, 0.0, 0.1, v_reg_mps=1e-3)
    assert np.isfinite(locked) and locked == pytest.approx(-100.0)
    with pytest.raises(ValueError, match="v_reg_mps"):
        slip_ratio(0.05, 1.0, 0.0, v_reg_mps=0.0)


def test_icr_from_velocity_and_nan_policy():
    icr_x, icr_y = icr_from_velocity([0.1, 0.1], [-0.02, 0.0], [0.5, 0.0])
    assert icr_x[0] == pytest.approx(0.04) and icr_y[0] == pytest.approx(0.2)
    assert np.isnan(icr_x[1]) and np.isnan(icr_y[1])


def test_stack_last_equals_numpy_stack_of_broadcast_arrays():
    from ductbot_control.core.model import stack_last

    cases = [(1.0, 2.0), (np.array(1.0), np.array([2.0, 3.0])),
             (np.arange(6.0).reshape(2, 3), 4.0, np.ones(3))]
    for arrays in cases:
        expected = np.stack(np.broadcast_arrays(*(np.asarray(a, float) for a in arrays)), axis=-1)
        got = stack_last(*arrays)
        assert got.shape == expected.shape
        np.testing.assert_array_equal(got, expected)
