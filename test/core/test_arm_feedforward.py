"""Arm-state feed-forward (ductbot_control.core.arm_feedforward) and which arm sample the node
uses (ductbot_control.core.arm_state_link)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_control.core.arm_feedforward import (
    ArmMeasurement,
    arm_loads,
    creep_balance,
)
from ductbot_control.core.arm_state_link import ArmStateLink
from ductbot_control.core.backstepping import tracking_error
from ductbot_control.core.controller import (
    ControllerInput,
    load_controller_config,
    make_controller,
)
from ductbot_control.core.model import rigid_acceleration
from ductbot_control.core.params import PlatformParams, platform_row
from ductbot_control.core.references import LineReference
from ductbot_sim.core.brush import BrushParams, brush_components
from ductbot_sim.core.plant import PlantParams, plant_row

PARAMS = PlatformParams()
ROW = platform_row(PARAMS)
THETA_RAD, F_S_N = math.pi / 3, 40.0  # a constant brush load: arm at 60 deg pressing 40 N


def _rigid_run(mode: str, t_end_s: float = 30.0, dt_s: float = 0.01) -> np.ndarray:
    """PD-backstepping (paper_read: no integral) against the rigid model with a constant brush
    load on a straight line, starting on it; returns the final (e_x, e_y, e_yaw)."""
    config = load_controller_config(gain_set="paper_read")
    config["arm_feedforward"] = {"mode": mode}
    law = make_controller("pd_backstepping", PARAMS, config)
    ref = LineReference(speed_mps=0.05)
    z_l, z_r, f_y, W_L = arm_loads(ROW, THETA_RAD, F_S_N)
    z = z_l + z_r
    z_f, z_b = (PARAMS.L_m - PARAMS.a_m) / PARAMS.L_m * z, PARAMS.a_m / PARAMS.L_m * z
    arm = ArmMeasurement(THETA_RAD, 0.0, F_S_N)
    x = y = yaw = 0.0
    v, w = 0.05, 0.0
    n_sub = 10
    for k in range(round(t_end_s / dt_s)):
        tau, _ = law.compute(ControllerInput(x, y, yaw, v, 0.0, w), ref.sample(k * dt_s), dt_s,
                             arm)
        tau_L, tau_R = (min(max(float(t), -PARAMS.tau_max_nm), PARAMS.tau_max_nm) for t in tau)
        h = dt_s / n_sub
        for _ in range(n_sub):  # the plant: Eq. (6) with the brush's loads and push
            v_dot, w_dot = rigid_acceleration(ROW, PARAMS.c_rr, v, w, tau_L, tau_R, 0.0, z_l, z_r,
                                              z_f, z_b, W_L, -f_y, -PARAMS.x_joint_m * f_y)
            x, y, yaw = x + h * v * math.cos(yaw), y + h * v * math.sin(yaw), yaw + h * w
            v, w = v + h * v_dot, w + h * w_dot
    r = ref.sample(t_end_s)
    return np.array(tracking_error(x, y, yaw, float(r.x_m), float(r.y_m), float(r.yaw_rad)))


def test_a_constant_brush_load_is_rejected_without_steady_offset_on_the_rigid_plant() -> None:
    without = _rigid_run("none")
    with_ff = _rigid_run("loads")
    # the brush's extra rolling resistance c_rr F_s sin(theta) leaves e_x ~ dR / (m k1 k4)
    assert abs(without[0]) > 3e-3
    assert abs(with_ff[0]) < 1e-4 and abs(with_ff[1]) < 1e-4 and abs(with_ff[2]) < 1e-4


def test_no_arm_sample_or_mode_none_gives_exactly_the_laws_without_feed_forward() -> None:
    ref = LineReference(speed_mps=0.05).sample(np.array([0.3, 1.0]))
    state = ControllerInput(np.array([0.01, 0.04]), np.array([0.02, -0.01]), np.array([0.1, 0.0]),
                            np.array([0.04, 0.05]), np.array([0.001, 0.0]),
                            np.array([0.02, -0.03]))
    arm = ArmMeasurement(np.array([1.0, 1.2]), np.array([0.3, -0.3]), np.array([30.0, 35.0]))
    results = []
    for mode, given in (("none", None), ("none", arm), ("loads", None), ("loads", arm)):
        config = load_controller_config(gain_set="product")
        config["arm_feedforward"] = {"mode": mode}
        law = make_controller("pd_backstepping", PARAMS, config)
        results.append(law.compute(state, ref, 0.01, given)[0])
    assert np.array_equal(results[0], results[1]) and np.array_equal(results[0], results[2])
    assert not np.allclose(results[0], results[3])  # on with a sample: the torque changes


def test_the_simulator_brush_and_the_feed_forward_share_the_load_geometry() -> None:
    row = plant_row(PlantParams(brush=BrushParams(F_p_n=40.0)))
    for t_s, r_n in ((0.3, 0.2), (1.1, 0.9)):
        theta, _, F_s, z_l, z_r, f_y, W_L = brush_components(row, t_s, r_n)
        assert arm_loads(row, theta, F_s) == (z_l, z_r, f_y, W_L)
        assert z_l + z_r == pytest.approx(PARAMS.m_kg * PARAMS.g_mps2 + F_s * math.sin(theta))


@pytest.mark.parametrize("omega", [0.0, 0.05, -0.1])
def test_the_creep_velocity_balances_the_push_and_saturates_beyond_the_capacity(
    omega: float,
) -> None:
    mu_y, v_sy, a, b, z_f, z_b = 0.3, 0.005, 0.15, 0.15, 40.0, 38.0

    def friction(v_y: float) -> float:
        return mu_y * (z_f * math.tanh((v_y + omega * a) / v_sy)
                       + z_b * math.tanh((v_y - omega * b) / v_sy))

    push = -15.0
    assert friction(creep_balance(mu_y, v_sy, a, b, omega, z_f, z_b, push)) == pytest.approx(
        push, abs=1e-9)
    beyond = creep_balance(mu_y, v_sy, a, b, omega, z_f, z_b, -1.1 * mu_y * (z_f + z_b))
    assert friction(beyond) == pytest.approx(-mu_y * (z_f + z_b), rel=1e-6)


def test_the_link_answers_with_the_arm_sample_of_the_same_stamp() -> None:
    link = ArmStateLink(wait_s=0.1)
    assert link.offer(10, math.nan, 0.0, 30.0) is None  # rejected
    assert link.offer(10, 1.0, 0.0, -1.0) is None  # negative force: rejected
    assert link.counts["arm_rejected"] == 2
    assert link.wait(20, "odom 20", now_s=5.0) is None
    assert link.offer(10, 1.0, 0.0, 30.0) is None  # older sample: still waiting
    resolved = link.offer(20, 1.1, 0.2, 31.0)
    assert resolved is not None and resolved.payload == "odom 20"
    assert link.take(20) == ArmMeasurement(1.1, 0.2, 31.0) and link.waiting is None
    assert link.counts["arm_used"] == 1


def test_the_link_rejects_stamps_on_no_clock_and_values_no_arm_reaches() -> None:
    link = ArmStateLink(wait_s=0.1, future_tolerance_s=0.5)
    latest_ns = 10 * 10**9  # the controller's time: the latest answered odometry
    for stamp_ns, angle, rate, force in ((-1, 1.0, 0.0, 30.0),  # negative stamp
                                         (latest_ns + 10**9, 1.0, 0.0, 30.0),  # 1 s ahead
                                         (latest_ns, 1e308, 0.0, 30.0),
                                         (latest_ns, 1.0, -math.inf, 30.0),
                                         (latest_ns, 1.0, 0.0, 1e308)):
        assert link.offer(stamp_ns, angle, rate, force, latest_ns) is None
    assert link.counts["arm_rejected"] == 5 and not link.samples
    link.offer(latest_ns + 10**8, 1.0, 0.0, 30.0, latest_ns)  # 0.1 s ahead: kept
    assert link.has(latest_ns + 10**8) and link.counts["arm_rejected"] == 5


def test_the_link_gives_up_on_a_missing_arm_sample_and_counts_it() -> None:
    link = ArmStateLink(wait_s=0.1)
    link.wait(30, "odom 30", now_s=1.0)
    assert link.overdue(1.05) is None
    overdue = link.overdue(1.1)
    assert overdue is not None and link.take(overdue.stamp_ns) is None
    link.wait(40, "odom 40", now_s=2.0)
    earlier = link.wait(50, "odom 50", now_s=2.01)  # a newer odometry came first
    assert earlier is not None and earlier.stamp_ns == 40 and link.take(40) is None
    assert link.offer(60, 1.0, 0.0, 30.0) is not None  # a newer arm sample resolves 50
    assert link.take(50) is None
    assert link.counts["arm_missing"] == 3 and link.waiting is None
