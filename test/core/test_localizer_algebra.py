"""The localizer's compiled linear algebra and range Jacobian against their plain definitions:
the analytic dr/dy_d, dr/dpsi_d against central differences, the expanded Joseph update and
the sparse covariance prediction against the dense matrix products they replace."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_bringup.offline.scenario import load_scenario
from ductbot_control.core.duct_map import make_duct_map
from ductbot_control.core.localizer_kernels import ekf_scalar_update, propagate_covariance
from ductbot_control.core.params import PlatformParams
from ductbot_control.core.range_model import predicted_range, ray_offsets, sensor_range
from ductbot_sim.core.sensors import RangerParams, ranger_layout

SENSORS = ranger_layout(RangerParams(), PlatformParams())


def _random_spd(rng: np.random.Generator) -> np.ndarray:
    a = rng.normal(size=(6, 6)) * rng.uniform(1e-3, 1e-1, size=6)
    return a @ a.T + np.eye(6) * 1e-8


def test_analytic_range_jacobian_matches_central_differences():
    """dr/dy_d and dr/dpsi_d (forward mode through the range model) equal central differences
    of ``sensor_range`` over 1e-6 within 1e-6 at 900 random poses per ranger, a third of them
    across duct_bend's entry and a third across its exit (where the curvature steps from 0 to
    1.25 1/m within the sensors' stations), including poses beyond the map's ends; dr/ds is
    the central difference over half the table step, or 0 where that is rounding (< 1e-9).

    Tolerance: the difference's rounding is ~eps r / h = 3e-10 and its truncation
    h^2 r''' / 6 < 1e-12; a table cell edge within +-h (the interpolation's slope jumps there)
    moves the difference by at most the jump times the share of the stencil past the edge
    (6e-8 measured). |dr/dy_d| is ~1 here and |dr/dpsi_d| 0.003-1.1 m/rad."""
    m = load_scenario("duct_bend").build_duct_map()
    rng = np.random.default_rng(11)
    n = 300
    s = np.concatenate([rng.uniform(-0.3, m.length_m + 0.3, n), rng.uniform(2.8, 3.2, n),
                        rng.uniform(4.05, 4.5, n)])
    y = rng.uniform(-0.15, 0.15, 3 * n)
    psi = rng.uniform(-0.25, 0.25, 3 * n)
    h = 1e-6
    sees_s = skipped = 0
    for q in SENSORS:
        al = ray_offsets(q.fov_rad, q.n_rays)

        def f(ss, yy, pp, q=q, al=al):
            return sensor_range(m.table, m.step_m, ss, yy, pp, 0.4, q.x_m, q.y_m, q.yaw_rad, al)

        for ss, yy, pp in zip(s, y, psi, strict=True):
            r, d_s, d_y, d_psi = predicted_range(m.table, m.step_m, ss, yy, pp, 0.4, q.x_m,
                                                 q.y_m, q.yaw_rad, al)
            assert r == f(ss, yy, pp)
            assert d_y == pytest.approx((f(ss, yy + h, pp) - f(ss, yy - h, pp)) / (2 * h),
                                        abs=1e-6)
            assert d_psi == pytest.approx((f(ss, yy, pp + h) - f(ss, yy, pp - h)) / (2 * h),
                                          abs=1e-6)
            # dr/ds: the central difference over half the table step (0 where the map is
            # uniform around the stations: the difference is rounding there)
            half = 0.5 * m.step_m
            d_s_cd = (f(ss + half, yy, pp) - f(ss - half, yy, pp)) / (2 * half)
            assert d_s == d_s_cd or (d_s == 0.0 and abs(d_s_cd) < 1e-9)
            sees_s += abs(d_s) > 0.05
            skipped += d_s == 0.0 != d_s_cd
    assert sees_s > 100  # the bend's entry and exit poses do see s
    assert skipped > 100  # the arc's and the straights' poses


def test_analytic_range_jacobian_on_a_straight_is_the_wall_geometry():
    """On a straight duct the left front ranger reads (W/2 - y_d - x_i sin psi - y_i cos psi)
    / cos psi along its centre ray (the edge rays are longer): dr/dy_d = -1 / cos psi and
    dr/dpsi_d the derivative of that in closed form."""
    m = make_duct_map([(-1.0, 0.0), (9.0, 0.0)], 0.8)
    q = SENSORS[0]
    x_i, y_i = q.x_m, q.y_m
    for y, psi in ((0.02, 0.05), (-0.1, -0.2), (0.0, 0.0)):
        gap = 0.4 - y - x_i * math.sin(psi) - y_i * math.cos(psi)
        r, d_s, d_y, d_psi = predicted_range(m.table, m.step_m, 3.0, y, psi, 0.4, x_i, y_i,
                                             q.yaw_rad, np.zeros(1))
        assert r == pytest.approx(gap / math.cos(psi), abs=1e-12)
        assert d_s == 0.0
        assert d_y == pytest.approx(-1.0 / math.cos(psi), rel=1e-12)
        d_gap = -x_i * math.cos(psi) + y_i * math.sin(psi)
        assert d_psi == pytest.approx(
            d_gap / math.cos(psi) + gap * math.sin(psi) / math.cos(psi) ** 2, rel=1e-9,
            abs=1e-15)


@pytest.mark.parametrize("s_gain", [1.0, 0.126, 0.0, 0.5])
def test_expanded_joseph_update_equals_the_joseph_form(s_gain):
    """x + K nu and P - K ph^T - ph K^T + S K K^T (ph = P H^T) equal x + K nu and
    (I - K H) P (I - K H)^T + K r K^T to rounding (1e-13 of max |P|) for 200 random SPD
    covariances and readings, the partial gain of s included; P stays exactly symmetric; a
    gated reading leaves x and P as they were."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        P0 = _random_spd(rng)
        h = np.array([rng.choice([0.0, rng.normal() * 0.1]), rng.choice([-1.0, 1.0]),
                      rng.normal() * 0.3, 0.0, 0.0, 0.0])
        r_var = rng.uniform(1e-6, 1e-4)
        s_var = h @ P0 @ h + r_var
        nu = rng.normal() * math.sqrt(s_var)
        x0 = rng.normal(size=6)
        x, P = x0.copy(), P0.copy()
        accepted, d2 = ekf_scalar_update(x, P, h[0], h[1], h[2], nu, r_var, 1e9, s_gain)
        assert accepted and d2 == pytest.approx(nu * nu / s_var, rel=1e-12)
        k = P0 @ h / s_var
        k[0] *= s_gain
        ikh = np.eye(6) - np.outer(k, h)
        joseph = ikh @ P0 @ ikh.T + r_var * np.outer(k, k)
        np.testing.assert_allclose(x, x0 + k * nu, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(P, joseph, rtol=0.0, atol=1e-13 * np.abs(P0).max())
        assert np.array_equal(P, P.T)
        x, P = x0.copy(), P0.copy()
        assert not ekf_scalar_update(x, P, h[0], h[1], h[2], nu, r_var, 0.5 * d2, s_gain)[0]
        assert np.array_equal(x, x0) and np.array_equal(P, P0)


def test_sparse_covariance_prediction_equals_the_dense_product():
    """``propagate_covariance`` (F's rows s, y_d, psi_d, F[v_c, v_c], identity rows b_g and
    k_e) equals F P F^T + q g g^T of the dense F to rounding (1e-14 of max |P|), with F's
    zeros where ekf_predict has them and with every entry of those rows filled; P stays
    exactly symmetric."""
    rng = np.random.default_rng(8)
    for trial in range(200):
        P0 = _random_spd(rng)
        rows = rng.normal(size=(3, 6)) * 0.01 + np.eye(6)[:3]
        if trial % 2 == 0:  # ekf_predict's pattern: no b_g column in rows s, y_d; y_d no s
            rows[0, 3] = rows[1, 0] = rows[1, 3] = 0.0
        f_vc = 1.0 - rng.uniform(0.0, 0.01)
        g = np.concatenate([rng.normal(size=3) * 0.01, np.zeros(3)])
        q_g = rng.uniform(0.0, 1e-3)
        F = np.eye(6)
        F[:3] = rows
        F[4, 4] = f_vc
        P = P0.copy()
        propagate_covariance(P, tuple(rows[0]), tuple(rows[1]), tuple(rows[2]), f_vc,
                             tuple(g), q_g)
        np.testing.assert_allclose(P, F @ P0 @ F.T + q_g * np.outer(g, g), rtol=0.0,
                                   atol=1e-14 * np.abs(P0).max())
        assert np.array_equal(P, P.T)
