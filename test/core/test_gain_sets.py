"""Named gain sets and the disturbance extension wired into the tracking controllers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from ductbot_bringup.graph.node_params import node_parameters
from ductbot_bringup.offline.runner import run_batch
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_bringup.offline.scenario_schema import FEEDBACKS
from ductbot_control.core.controller import (
    ControllerInput,
    gain_set_names,
    load_controller_config,
    make_controller,
)
from ductbot_control.core.disturbance import DS_Z_Y
from ductbot_control.core.gain_sets import FEEDBACK_MODES
from ductbot_control.core.nested import flatten
from ductbot_control.core.params import PlatformParams
from ductbot_control.core.references import PaperSineReference, make_reference

PARAMS = PlatformParams()


def test_the_file_names_the_three_sets_and_product_is_the_default() -> None:
    assert {"paper_printed", "paper_read", "product"} <= set(gain_set_names())
    assert load_controller_config() == load_controller_config(gain_set="product")
    with pytest.raises(ValueError, match="unknown gain set 'nope'"):
        load_controller_config(gain_set="nope")


def test_printed_eq18_is_one_kp_with_the_5_and_quarter_factors_and_differs_from_read() -> None:
    printed = load_controller_config(gain_set="paper_printed")["pd_backstepping"]
    read = load_controller_config(gain_set="paper_read")["pd_backstepping"]
    k_p = printed["kp"][0]
    assert_allclose(printed["kp"], np.multiply(k_p, (1.0, 5.0, 0.25)))
    assert_allclose(printed["kd"], np.multiply(printed["kp"], 0.01))  # k_p (...) dt at 100 Hz
    assert printed["kp"] != read["kp"]
    ref = PaperSineReference().sample(7.0)
    state = ControllerInput(0.3, 0.12, 0.2, 0.04, 0.0, 0.05)
    tau_p, _ = make_controller("pd_backstepping", PARAMS,
                               load_controller_config(gain_set="paper_printed")).compute(
        state, ref, 0.01)
    tau_r, _ = make_controller("pd_backstepping", PARAMS,
                               load_controller_config(gain_set="paper_read")).compute(
        state, ref, 0.01)
    assert not np.allclose(tau_p, tau_r)


def test_the_paper_sets_leave_the_extension_off_the_product_turns_the_integral_on() -> None:
    for name in ("paper_printed", "paper_read"):
        ctrl = make_controller("pd_backstepping", PARAMS, load_controller_config(gain_set=name))
        assert not ctrl.disturbance.enabled  # type: ignore[attr-defined]
    product = make_controller("pd_backstepping", PARAMS, load_controller_config())
    assert product.disturbance.integral  # type: ignore[attr-defined]


def test_the_product_retunes_only_the_named_keys_per_feedback() -> None:
    plain = load_controller_config(gain_set="product")
    assert FEEDBACK_MODES == FEEDBACKS  # the modes the scenario key accepts
    # wheel odometry keeps the set's own gains
    assert load_controller_config(gain_set="product", feedback="wheel_odometry") == plain

    def changed(feedback: str) -> set[str]:
        tuned = flatten(load_controller_config(gain_set="product", feedback=feedback))
        return {k for k, v in tuned.items() if flatten(plain).get(k) != v}

    assert changed("truth") == {"backstepping.k2", "backstepping.k3", "pd_backstepping.kp",
                                "pd_backstepping.kd", "disturbance.ki_y",
                                "disturbance.error_limit_m", "disturbance.error_limit_s"}
    # the localizer's override: the lateral / heading loop only (docs/control.md "Round 5")
    assert changed("localizer") == {"backstepping.k2", "backstepping.k3", "backstepping.k4",
                                    "pd_backstepping.kp", "pd_backstepping.kd",
                                    "pd_backstepping.k4", "pd_backstepping.derivative_cutoff_hz",
                                    "disturbance.ki_y", "disturbance.integral_band_m"}
    for feedback in FEEDBACK_MODES:
        tuned = load_controller_config(gain_set="product", feedback=feedback)
        pd, bs = tuned["pd_backstepping"], tuned["backstepping"]
        # the e_x channel is the set's own
        assert pd["kp"][0] == plain["pd_backstepping"]["kp"][0] == bs["k1"]
        assert pd["kd"][0] == plain["pd_backstepping"]["kd"][0]
        # bumpless switch: the backstepping law keeps the PD's lateral P gains and k4
        assert pd["kp"][1:] == [bs["k2"], bs["k3"]] and pd["k4"] == bs["k4"]
    for name in ("paper_printed", "paper_read"):  # the paper's laws do not depend on it
        for feedback in FEEDBACK_MODES:
            assert load_controller_config(gain_set=name, feedback=feedback) == \
                load_controller_config(gain_set=name)


@pytest.mark.parametrize("feedback", ["truth", "localizer"])
def test_the_offline_runner_and_the_graph_node_get_the_same_gains(feedback: str) -> None:
    scenario = load_scenario("default", [f"feedback={feedback}"])
    gains = flatten(scenario.build_controller_gains(), "gains.")
    node = node_parameters(scenario, "lockstep", recording=True)["tracking_controller"]
    assert {k: v for k, v in node.items() if k.startswith("gains.")} == gains
    expected = load_controller_config(gain_set="product", feedback=feedback)
    assert gains["gains.pd_backstepping.kp"] == expected["pd_backstepping"]["kp"]
    # what the offline runner builds is that law
    ctrl = scenario.build_controller()
    ref = PaperSineReference().sample(7.0)
    state = ControllerInput(0.3, 0.12, 0.2, 0.04, 0.0, 0.05)
    tau, _ = ctrl.compute(state, ref, 0.01)
    tau_direct, _ = make_controller("pd_backstepping", scenario.build_controller_params(),
                                    expected).compute(state, ref, 0.01)
    assert_allclose(tau, tau_direct, rtol=0.0, atol=0.0)


def test_bad_feedback_overrides_are_one_clear_error(tmp_path: Path) -> None:
    base = {"gain_set": "s", "gain_sets": {"s": {"pd_backstepping": {"kp": [1.0, 2.0, 3.0]}}}}
    for bad, match in (({"truht": {"pd_backstepping": {"kp": [1.0, 2.0, 2.0]}}}, "feedback modes"),
                       ({"truth": {"observer": {"l1": 1.0}}}, "'observer' must name a section"),
                       ([1, 2], "feedback modes")):
        base["gain_sets"]["s"]["feedback_overrides"] = bad  # type: ignore[index]
        path = tmp_path / "c.yaml"
        path.write_text(yaml.safe_dump(base))
        with pytest.raises(ValueError, match=match):
            load_controller_config(path, feedback="truth")


def test_scenarios_select_their_sets() -> None:
    assert load_scenario("default").controller.gain_set == "product"
    assert load_scenario("duct_bend").controller.gain_set == "product"
    with pytest.raises(ValueError, match="controller.gain_set"):
        dataclasses.replace(load_scenario("default").controller, gain_set="fastest")


def test_the_integral_removes_the_bias_the_paper_law_keeps() -> None:
    """A constant lateral creep on a straight reference: the plain law settles on an offset,
    the product set (integral on e_y) drives it to zero."""
    reference = make_reference({"type": "line", "x0_m": 0.0, "y0_m": 0.0, "yaw_rad": 0.0,
                                "speed_mps": 0.05})
    finals = {}
    for name in ("paper_read", "product"):
        ctrl = make_controller("backstepping", PARAMS, load_controller_config(gain_set=name))
        x, y, phi, dt = 0.0, 0.0, 0.0, 0.01
        for k in range(6000):  # v = v_c exactly, plus a creep of -3 mm/s to the right
            r = reference.sample(k * dt)
            _, d = ctrl.compute(ControllerInput(x, y, phi, 0.05, -0.003, 0.0), r, dt)
            v, omega = float(d.v_c[0]), float(d.v_c[1])
            x += dt * (v * np.cos(phi) + 0.003 * np.sin(phi))
            y += dt * (v * np.sin(phi) - 0.003 * np.cos(phi))
            phi += dt * omega
        finals[name] = float(d.e_y_m)
    # the plain law: e_y = -(k3/k2) v_y / v_r = -(16/100)(-0.003)/0.05 = 9.6 mm
    assert_allclose(finals["paper_read"], 0.0096, rtol=0.02)
    assert abs(finals["product"]) < 1e-4


def test_a_runtime_switch_carries_the_integral_over() -> None:
    cfg = load_controller_config()
    bs = make_controller("backstepping", PARAMS, cfg)
    ref = PaperSineReference().sample(7.0)
    state = ControllerInput(float(ref.x_m) - 0.002, float(ref.y_m) + 0.004, float(ref.yaw_rad),
                            0.05, 0.0, 0.0)
    for _ in range(50):
        bs.compute(state, ref, 0.01)
    z_y = bs.disturbance_state[0, DS_Z_Y]  # type: ignore[attr-defined]
    assert z_y != 0.0
    pd = make_controller("pd_backstepping", PARAMS, cfg, previous=bs)
    pd.compute(state, ref, 0.01)
    # the integral went on from the handed-over value: one more step of e_y dt
    e_y = pd.compute(state, ref, 0.01)[1].e_y_m
    assert_allclose(pd.disturbance_state[0, DS_Z_Y], z_y + 2 * 0.01 * e_y)  # type: ignore[attr-defined]
    pd.reset()
    assert pd.disturbance_state is None  # type: ignore[attr-defined]


def test_bad_disturbance_sections_are_rejected() -> None:
    cfg = load_controller_config()
    with pytest.raises(ValueError, match="unknown key"):
        make_controller("backstepping", PARAMS, {**cfg, "disturbance": {"ki_z": 1.0}})
    with pytest.raises(ValueError, match="ki_y"):
        make_controller("backstepping", PARAMS, {**cfg, "disturbance": {"ki_y": -1.0}})
    with pytest.raises(ValueError, match="integral must be true or false"):
        make_controller("backstepping", PARAMS, {**cfg, "disturbance": {"integral": 1}})


def test_the_product_lateral_loop_is_damped_against_the_creep_it_meets() -> None:
    """docs/control.md "Product default": in left turns the creep slope s (v_y = v_0 + s |ω|,
    fitted on the slip plant at 40 N) eats the heading damping, so the product needs
    k3/k2 > |s| and the creep-coupled Routh condition a2 a1 > a0; the paper's reading fails it."""
    from ductbot_bringup.offline.runner import run_scenario
    from ductbot_bringup.studies.control_physics import creep_slope

    # fitted on the true pose, as docs/control.md's table (the localizer's estimate noise
    # flattens the fit: -0.093 m against -0.104 m on the truth)
    run = run_scenario(load_scenario("default", ["brush.F_p_n=40", "feedback=truth"])).series
    _, slope, r = creep_slope(run, 2.0, 10.0)
    assert slope < 0.0 and r < -0.8  # the creep grows with the turn rate
    v_r = 0.05

    def left_turn_routh(k2: float, k3: float, ki: float) -> tuple[float, float, float]:
        """(a2, a1, a2 a1 - a0) of the creep-coupled lateral loop in a left turn."""
        a2, a1, a0 = v_r * (k3 + slope * k2), slope * v_r * ki + v_r**2 * k2, v_r**2 * ki
        return a2, a1, a2 * a1 - a0

    # each of the product's heading loops (its own, the localizer's and the true pose's
    # overrides): k3/k2 above the slope, ki_y below 90 % of the left-turn Routh bound
    for feedback in FEEDBACK_MODES:
        cfg = load_controller_config(gain_set="product", feedback=feedback)
        _, k2, k3 = cfg["pd_backstepping"]["kp"]
        assert cfg["disturbance"]["integral"] and k3 / k2 > abs(slope)
        assert min(left_turn_routh(k2, k3, cfg["disturbance"]["ki_y"])) > 0.0
        # the bound on ki_y at this slope: a2 a1 = a0
        d = k3 + slope * k2
        assert cfg["disturbance"]["ki_y"] < 0.9 * d * v_r * k2 / (1.0 - slope * d)
    # the first product set (paper_read's lateral gains with ki_y = 20) fails it
    _, k2, k3 = load_controller_config(gain_set="paper_read")["pd_backstepping"]["kp"]
    assert left_turn_routh(k2, k3, 20.0)[2] < 0.0


def test_the_true_pose_error_limit_keeps_a_hand_placed_start_off_the_wall() -> None:
    """A within-capacity draw of the robustness study (training draw 70) placed 32 mm ahead
    and 33 mm to the side of the reference: without the start-up limit the turn slides the
    platform into the wall; with it (the product's true-pose set) it stays off and is back
    within the limit 4 s after the limit's window (docs/control.md "Round 4")."""
    draw = ["feedback=truth", "duration_s=12", "seed=71", "brush.F_p_n=29.48",
            "brush.arm_period_s=1.864", "plant.overrides.mu_y=0.2934",
            "plant.overrides.c_rr=0.02677", "plant.overrides.C_s=4.436",
            "initial_pose.x_m=0.0316", "initial_pose.y_m=0.03267"]
    limits = load_controller_config(gain_set="product", feedback="truth")["disturbance"]
    limit, window_s = limits["error_limit_m"], limits["error_limit_s"]
    limited, unlimited = (r.series for r in run_batch(
        [load_scenario("default", draw + extra)
         for extra in ([], ["controller.gains.disturbance.error_limit_m=1000.0"])],
        with_ranges=False))
    assert np.any(unlimited["wall_contact"] > 0)
    assert not np.any(limited["wall_contact"] > 0)
    late = limited["t_s"] >= window_s + 4.0
    assert np.all(np.abs(limited["e_x_m"][late]) < limit)
    assert np.all(np.abs(limited["e_y_m"][late]) < limit)
