"""Plant: both fidelities, saturation, invariance, convergence, seeding, batching, r_n hold."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core.model import computed_torque, reduced_resistance
from ductbot_control.core.params import PlatformParams, load_platform_params, platform_row
from ductbot_sim.core.brush import BrushParams
from ductbot_sim.core.plant import (
    PlantInputs,
    PlantParams,
    PlantState,
    initial_state,
    observe,
    saturate_torque,
    step,
)

DT = 0.01
NO_BRUSH = BrushParams(enabled=False)
FIDELITIES = ("rigid", "slip")


def run(params, state, taus, seed=0, r_n=None):
    rng = np.random.default_rng(seed)
    for tau in taus:
        state = step(state, PlantInputs(tau_cmd_nm=tau, r_n=r_n), DT, params, rng)
    return state


def pose(state):
    return np.array([state.x_m, state.y_m, state.yaw_rad], float)


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_zero_torque_at_rest_stays_at_rest(fidelity):
    params = PlantParams(fidelity=fidelity, brush=NO_BRUSH)
    end = run(params, initial_state(0.3, -0.1, 0.4), [[0.0, 0.0]] * 200)
    assert_allclose(pose(end), [0.3, -0.1, 0.4], atol=1e-12)
    assert_allclose([end.v_x_mps, end.v_y_mps, end.omega_radps], 0.0, atol=1e-12)


def test_rigid_stays_at_rest_under_brush():
    params = PlantParams(fidelity="rigid", brush=BrushParams(F_p_n=40.0))
    end = run(params, initial_state(0.0, 0.0, 0.0), [[0.0, 0.0]] * 300)
    assert_allclose(pose(end), 0.0, atol=1e-12)


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_symmetric_torque_drives_straight(fidelity):
    params = PlantParams(fidelity=fidelity, brush=NO_BRUSH)
    end = run(params, initial_state(0.0, 0.0, 0.0), [[0.2, 0.2]] * 300)
    assert end.x_m > 1.0
    assert_allclose([end.y_m, end.yaw_rad, end.omega_radps, end.v_y_mps], 0.0, atol=1e-12)


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_zero_torque_in_motion_decelerates_to_stop(fidelity):
    params = PlantParams(fidelity=fidelity, brush=NO_BRUSH)
    state = initial_state(0.0, 0.0, 0.0, v_x_mps=0.3)
    speeds = []
    rng = np.random.default_rng(0)
    for _ in range(1000):
        state = step(state, PlantInputs(tau_cmd_nm=[0.0, 0.0]), DT, params, rng)
        speeds.append(float(state.v_x_mps))
    assert np.all(np.diff(speeds) <= 1e-12)
    assert abs(speeds[-1]) < 1e-3


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_applied_torque_never_exceeds_limit(fidelity):
    params = PlantParams(fidelity=fidelity, brush=NO_BRUSH)
    tau_max = params.platform.tau_max_nm
    cmd = [[100.0, -100.0], [np.nan, 100.0], [-np.inf, np.nan]]
    applied = saturate_torque(cmd, tau_max)
    assert_allclose(applied, [[tau_max, -tau_max], [0.0, tau_max], [-tau_max, 0.0]])
    out = observe(initial_state(0, 0, 0), PlantInputs(tau_cmd_nm=[100.0, np.nan]), params)
    assert_allclose(out.tau_applied_nm, [tau_max, 0.0])
    start = initial_state(0.0, 0.0, 0.0)
    huge = run(params, start, [[100.0, -100.0]] * 50)
    limit = run(params, start, [[tau_max, -tau_max]] * 50)
    assert_allclose(pose(huge), pose(limit), atol=1e-15)
    nan = run(params, start, [[np.nan, np.nan]] * 50)
    assert_allclose(pose(nan), 0.0, atol=1e-15)


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_rigid_motion_of_initial_pose_moves_trajectory(fidelity):
    params = PlantParams(fidelity=fidelity, brush=NO_BRUSH, icr_x_m=0.03)
    taus = [[0.3, 0.5]] * 100 + [[0.6, -0.2]] * 100
    base = run(params, initial_state(0.0, 0.0, 0.0), taus)
    x0, y0, yaw0 = 1.5, -0.7, 2.0
    moved = run(params, initial_state(x0, y0, yaw0), taus)
    c, s = math.cos(yaw0), math.sin(yaw0)
    expected = [x0 + c * base.x_m - s * base.y_m, y0 + s * base.x_m + c * base.y_m,
                base.yaw_rad + yaw0]
    assert_allclose(pose(moved), expected, atol=1e-9)
    assert_allclose([moved.v_x_mps, moved.v_y_mps, moved.omega_radps],
                    [base.v_x_mps, base.v_y_mps, base.omega_radps], atol=1e-9)


def tracking_torque(state, t_s):
    """A fixed smooth P law (speed 0.05 m/s, weaving heading): a deterministic test input."""
    e_v = 0.05 - float(state.v_x_mps)
    e_phi = 0.2 * math.sin(0.3 * t_s) - float(state.yaw_rad)
    yaw = 3.0 * e_phi - 0.5 * float(state.omega_radps)
    return [20.0 * e_v - yaw, 20.0 * e_v + yaw]


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_halving_physics_step_changes_20s_run_below_1mm(fidelity):
    ends = []
    for physics_dt_s in (1e-3, 5e-4):
        params = PlantParams(fidelity=fidelity, brush=BrushParams(F_p_n=30.0),
                             physics_dt_s=physics_dt_s)
        state, rng = initial_state(0.0, 0.0, 0.0), np.random.default_rng(8)
        for k in range(2000):
            state = step(state, PlantInputs(tracking_torque(state, k * DT)), DT, params, rng)
        ends.append(state)
    a, b = ends
    assert a.x_m > 0.8  # it did move
    assert np.hypot(a.x_m - b.x_m, a.y_m - b.y_m) < 1e-3
    assert abs(a.yaw_rad - b.yaw_rad) < 1e-3


def test_same_seed_same_run_other_seed_other_brush_force():
    params = PlantParams(brush=BrushParams(F_p_n=30.0))
    taus = [[0.2, 0.2]] * 60
    a = run(params, initial_state(0, 0, 0), taus, seed=11)
    b = run(params, initial_state(0, 0, 0), taus, seed=11)
    c = run(params, initial_state(0, 0, 0), taus, seed=12)
    for f in dataclasses.fields(PlantState):
        assert getattr(a, f.name) == getattr(b, f.name)
    assert a.r_n != c.r_n
    zero = PlantInputs(tau_cmd_nm=[0.0, 0.0])
    assert observe(a, zero, params).brush.F_s_n != observe(c, zero, params).brush.F_s_n
    assert a.y_m != c.y_m


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_batch_equals_single_runs(fidelity):
    params = PlantParams(fidelity=fidelity, brush=BrushParams(F_p_n=25.0), icr_x_m=0.02)
    x0 = np.array([0.0, 0.5, -1.0])
    yaw0 = np.array([0.0, 1.0, -2.5])
    v0 = np.array([0.0, 0.1, 0.05])
    r_n = np.array([0.1, 0.5, 0.9])
    taus = [np.array([[0.3, 0.5], [0.9, -0.9], [0.1, 0.2]])] * 80
    batch = run(params, initial_state(x0, 0.1, yaw0, (3,), v_x_mps=v0), taus, r_n=r_n)
    assert batch.x_m.shape == (3,)
    for i in range(3):
        one = run(params, initial_state(x0[i], 0.1, yaw0[i], v_x_mps=v0[i]),
                  [tau[i] for tau in taus], r_n=r_n[i])
        for f in dataclasses.fields(PlantState):
            assert_allclose(getattr(batch, f.name)[i], getattr(one, f.name), rtol=0,
                            atol=1e-12, err_msg=f.name)


def test_batch_draws_one_r_n_per_element_per_period():
    params = PlantParams(brush=BrushParams(F_p_n=25.0))
    state = step(initial_state(np.zeros(4), 0.0, 0.0), PlantInputs([0.1, 0.1]), DT, params,
                 np.random.default_rng(2))
    assert_allclose(state.r_n, np.random.default_rng(2).uniform(0.0, 1.0, 4))


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_paper_literal_cannot_accelerate_at_full_torque(fidelity):
    literal = load_platform_params(set_name="paper_literal")
    full = [[10.0, 10.0]] * 300  # saturated to 0.95 N m each
    end = run(PlantParams(platform=literal, brush=NO_BRUSH, fidelity=fidelity),
              initial_state(0, 0, 0), full)
    # only the creep of the tanh-regularised Coulomb law: v_sx atanh(F_motor / F_coulomb)
    creep = literal.v_sx_mps * math.atanh(
        literal.motor_traction_limit_n / (literal.c_rr * literal.weight_n))
    assert 0.0 <= end.v_x_mps <= 1.01 * creep < 0.02
    default = run(PlantParams(brush=NO_BRUSH, fidelity=fidelity), initial_state(0, 0, 0), full)
    assert default.v_x_mps > 50 * creep


def test_r_n_held_over_period_substeps():
    params = PlantParams(brush=BrushParams(F_p_n=40.0, arm_period_s=1.0))
    start = initial_state(0.0, 0.0, 0.0, v_x_mps=0.05, t_s=0.2)
    rng = np.random.default_rng(4)
    drawn = step(start, PlantInputs([0.3, 0.4]), 0.05, params, rng)
    # exactly one value was taken from the stream for the whole 50-substep period
    expected_rng = np.random.default_rng(4)
    assert drawn.r_n == expected_rng.uniform(0.0, 1.0)
    assert rng.uniform() == expected_rng.uniform()
    forced = step(start, PlantInputs([0.3, 0.4], r_n=float(drawn.r_n)), 0.05, params,
                  np.random.default_rng(99))
    for f in dataclasses.fields(PlantState):
        assert getattr(forced, f.name) == getattr(drawn, f.name)


def _torque(platform, v, u, icr):
    """Eq. (7) at v (the rigid plant's own resistance), [tau_L, tau_R]."""
    row = platform_row(platform)
    return np.array(computed_torque(row, v[0], v[1], u[0], u[1], icr,
                                    *reduced_resistance(row, v[0], v[1], icr)))


def test_rigid_plant_realises_computed_torque():
    platform = PlatformParams()
    params = PlantParams(fidelity="rigid", brush=NO_BRUSH, icr_x_m=0.02)
    v = np.array([0.05, 0.1])
    state = dataclasses.replace(initial_state(0.0, 0.0, 0.0, v_x_mps=v[0]),
                                omega_radps=np.array(v[1]), v_y_mps=np.array(-0.02 * v[1]))
    hold = _torque(platform, v, [0.0, 0.0], 0.02)
    end = run(params, state, [hold] * 10)
    assert_allclose([end.v_x_mps, end.omega_radps], v, atol=1e-9)
    u = np.array([0.2, -0.5])
    nxt = step(state, PlantInputs(_torque(platform, v, u, 0.02)), 0.002,
               dataclasses.replace(params, physics_dt_s=1e-3), np.random.default_rng(0))
    assert_allclose((np.array([nxt.v_x_mps, nxt.omega_radps]) - v) / 0.002, u, rtol=0.02)


def test_slip_fidelity_turning_shows_slip_and_icr():
    params = PlantParams(fidelity="slip", brush=NO_BRUSH)
    end = run(params, initial_state(0.0, 0.0, 0.0), [[0.2, 0.5]] * 300)
    out = observe(end, PlantInputs([0.2, 0.5]), params)
    assert end.omega_radps > 0.0
    lam = out.slip_ratio
    assert lam[1] > 0.0 and lam[1] == lam[2] and lam[0] == lam[3]  # belt-coupled sides
    assert np.isfinite(out.icr_x_m) and abs(out.icr_x_m) < params.platform.L_m
    rigid = PlantParams(fidelity="rigid", brush=NO_BRUSH, icr_x_m=0.04)
    out_rigid = observe(run(rigid, initial_state(0, 0, 0), [[0.2, 0.5]] * 10),
                        PlantInputs([0.2, 0.5]), rigid)
    assert out_rigid.icr_x_m == pytest.approx(0.04)
    assert_allclose(out_rigid.slip_ratio, 0.0)


def test_invalid_period_and_params():
    params = PlantParams()
    with pytest.raises(ValueError, match="dt_s"):
        step(initial_state(0, 0, 0), PlantInputs([0.0, 0.0]), 0.0105, params,
             np.random.default_rng(0))
    with pytest.raises(ValueError, match="fidelity"):
        PlantParams(fidelity="soft")
    with pytest.raises(ValueError, match="integrator"):
        PlantParams(integrator="euler")
    with pytest.raises(ValueError, match="physics_dt_s"):
        PlantParams(physics_dt_s=0.0)


def test_slip_lateral_margin_of_mu_y():
    """mu_y = 0.1 (Table 1) lets the 20 N brush push the platform sideways; the default holds."""
    drift = {}
    for mu_y in (0.1, 0.3):
        params = PlantParams(platform=PlatformParams(mu_y=mu_y), brush=BrushParams(F_p_n=20.0))
        end = run(params, initial_state(0.0, 0.0, 0.0), [[0.0, 0.0]] * 1000)
        drift[mu_y] = -float(end.y_m)  # the push is toward -y
    assert drift[0.1] > 0.5
    assert 0.0 < drift[0.3] < 0.05  # regularisation creep only


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_heading_is_unwrapped_while_spinning(fidelity):
    params = PlantParams(fidelity=fidelity, brush=NO_BRUSH)
    state, rng, phis = initial_state(0.0, 0.0, 0.0), np.random.default_rng(0), []
    for _ in range(400):
        state = step(state, PlantInputs([-0.95, 0.95]), DT, params, rng)
        phis.append(float(state.yaw_rad))
    assert np.all(np.diff(phis) > 0.0) and phis[-1] > 4 * math.pi
    assert_allclose([state.x_m, state.y_m], 0.0, atol=1e-9)
