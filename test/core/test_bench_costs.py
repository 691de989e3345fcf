"""The cost table of ``ductbot bench offline`` replays what the closed loop did."""

from __future__ import annotations

import numpy as np
import pytest

from ductbot_bringup.bench import offline_costs
from ductbot_bringup.offline.closed_loop import closed_loop
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.offline.sensing import scenario_sensing
from ductbot_control.core.control_law import D_TAU_REQ_L, D_TAU_REQ_R
from ductbot_sim.core.plant import initial_state, plant_row
from ductbot_sim.core.plant_kernels import LANES, X_X


@pytest.fixture(scope="module")
def recorded():
    s = load_scenario("default", ["duration_s=0.5"])
    p = s.build_platform_params()
    plant, ctrl, ref = s.build_plant_params(p), s.build_controller(p), s.build_reference()
    r_n = s.rngs()[0].uniform(0.0, 1.0, size=s.n_steps)
    sensing = scenario_sensing(s)
    q = s.initial_pose
    rec = closed_loop([plant], [ctrl], [ref], initial_state(q.x_m, q.y_m, q.yaw_rad),
                      r_n[None], s.n_steps, s.dt_s, sensing=[sensing])
    return s, plant, ctrl, ref, r_n, sensing, rec


def test_replays_redo_the_recorded_periods(recorded):
    s, plant, ctrl, ref, r_n, sen, rec = recorded
    rec_x = np.ascontiguousarray(rec.x[0])
    prows = np.tile(np.array(plant_row(plant)), (LANES, 1))
    tau = np.ascontiguousarray(rec.diag[0][:, [D_TAU_REQ_L, D_TAU_REQ_R]])
    # the plant from each recorded state and torque lands on the next recorded state
    next_x = np.append(rec.x[0, 1:, X_X], rec.final[0, X_X])
    for lanes in (1, LANES):
        assert offline_costs._plant_replay(prows, rec_x, tau, r_n, 10, lanes) == sum(
            next_x.tolist())
    # the sensing replay gives the controller the feedback the loop gave it
    fb = np.ascontiguousarray(rec.fb[0])
    assert offline_costs._sensing_replay(
        3, 2, sen.sensor_row, sen.localizer_row, sen.walls, sen.table, rec_x, sen.sensor_state,
        sen.x, sen.P, sen.localizer_state, sen.noise, s.dt_s) == sum(fb[:, 0].tolist())
    # the controller on that feedback asks for the recorded torques
    cs0 = offline_costs.initial_controller_state(
        1, ctrl.icr_estimator.config.initial_icr_x_m)[0]
    assert offline_costs._controller_replay(
        np.array(plant_row(plant)), np.asarray(ctrl.row), np.asarray(ref.row()), cs0, rec_x, fb,
        s.dt_s) == sum(rec.diag[0, :, 0].tolist())


def test_cost_table_has_every_component_and_sums_to_the_loop(recorded):
    s, plant, ctrl, ref, r_n, sen, _ = recorded
    q = s.initial_pose
    table = offline_costs.component_costs(plant, ctrl, ref, (q.x_m, q.y_m, q.yaw_rad), r_n,
                                          s.n_steps, s.dt_s, sen)
    for col in ("single", "batch"):
        row = table[col]
        assert set(row) == {*offline_costs.COMPONENTS, "measured_loop"}
        assert row["measured_loop"] > 0.0 and row["plant_rk4"] > 0.0
        assert sum(row[c] for c in offline_costs.COMPONENTS) == pytest.approx(
            row["measured_loop"])


def test_cost_table_of_wheel_odometry_without_a_duct_has_no_localizer():
    s = load_scenario("default", ["duration_s=0.3", "feedback=wheel_odometry",
                                  "duct.enabled=false"])
    p = s.build_platform_params()
    q = s.initial_pose
    table = offline_costs.component_costs(
        s.build_plant_params(p), s.build_controller(p), s.build_reference(),
        (q.x_m, q.y_m, q.yaw_rad), s.rngs()[0].uniform(0.0, 1.0, size=s.n_steps), s.n_steps,
        s.dt_s, scenario_sensing(s))
    for col in ("single", "batch"):
        assert table[col]["localizer_update"] == table[col]["localizer_predict"] == 0.0
        assert table[col]["sensors"] > 0.0
