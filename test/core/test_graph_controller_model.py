"""The graph's tracking_controller gets the scenario's controller keys, nominal_model included."""

from __future__ import annotations

from ductbot_bringup.graph.node_params import node_parameters
from ductbot_bringup.offline.scenario import load_scenario

NOMINAL_MASS_KG = 7.823  # platform.yaml, set `default`


def _params(*overrides: str) -> dict[str, dict[str, object]]:
    return node_parameters(load_scenario("default", list(overrides)), "lockstep", recording=True)


def test_nominal_model_gives_the_controller_the_set_without_overrides() -> None:
    params = _params("plant.overrides.m_kg=11.7", "plant.overrides.c_rr=0.05",
                     "controller.nominal_model=true")
    assert params["platform_sim"]["platform.m_kg"] == 11.7
    assert params["platform_sim"]["platform.c_rr"] == 0.05
    assert params["tracking_controller"]["platform.m_kg"] == NOMINAL_MASS_KG
    assert params["tracking_controller"]["platform.c_rr"] == 0.025


def test_without_nominal_model_the_controller_knows_the_overridden_plant() -> None:
    params = _params("plant.overrides.m_kg=11.7")
    assert params["tracking_controller"]["platform.m_kg"] == 11.7


def test_every_controller_key_reaches_the_node() -> None:
    params = _params("controller.type=backstepping", "controller.gain_set=paper_read",
                     "controller.icr_x_m=0.05", "controller.gains.k2=120")["tracking_controller"]
    assert params["controller"] == "backstepping"
    assert params["icr_x_m"] == 0.05 and params["icr_x_mode"] == "fixed"
    assert params["gains.backstepping.k2"] == 120.0
    assert params["gains.disturbance.integral"] is False  # paper_read: extension off
