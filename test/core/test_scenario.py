"""Scenario schema: loading, overrides, validation, round trip, grid expansion."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ductbot_bringup.offline.scenario import (
    expand_grid,
    load_scenario,
    scenario_from_dict,
    shipped_scenarios,
)

REQUIRED = {
    "default",
    "paper_backstepping_40n",
    "paper_pd_backstepping_40n",
    "straight_no_brush",
    "duct_bend",
    "rigid_default",
}


def test_shipped_scenarios_exist_and_load() -> None:
    assert REQUIRED <= set(shipped_scenarios())
    for name in shipped_scenarios():
        scenario = load_scenario(name)
        assert scenario.name == name


def test_default_matches_the_brief() -> None:
    s = load_scenario("default")
    assert s.reference["type"] == "paper_sine"
    assert s.controller.type == "pd_backstepping"
    assert s.plant.fidelity == "slip"
    assert s.brush.enabled and s.brush.F_p_n == 30.0 and s.brush.arm_period_s == 2.0
    assert s.duration_s == 60.0
    assert (s.initial_pose.x_m, s.initial_pose.y_m) == (-0.02, 0.05)
    assert s.substeps == 10 and s.n_steps == 6000


def test_overrides_are_parsed_as_yaml_scalars() -> None:
    s = load_scenario(
        "default",
        ["brush.F_p_n=40", "controller.type=backstepping", "brush.enabled=false",
         "plant.overrides.mu_y=0.2", "seed=7"],
    )
    assert s.brush.F_p_n == 40.0 and isinstance(s.brush.F_p_n, float)
    assert s.controller.type == "backstepping"
    assert s.brush.enabled is False
    assert dict(s.plant.overrides) == {"mu_y": 0.2}
    assert s.seed == 7


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("brush.F_p=40", "brush.F_p"),
        ("nonsense=1", "nonsense"),
        ("duration_s=-1", "duration_s"),
        ("physics_rate_hz=150", "physics_rate_hz"),
        ("physics_rate_hz=50", "physics_rate_hz"),
        ("brush.enabled=3", "brush.enabled"),
        ("brush.F_p_n=abc", "brush.F_p_n"),
        ("brush.F_p_n=-1", "brush.F_p_n"),
        ("brush.k_s=0.5", "brush.k_s"),
        ("controller.type=pid", "controller.type"),
        ("plant.fidelity=soft", "plant.fidelity"),
        ("seed=1.5", "seed"),
        ("brush=3", "brush"),
        ("reference.type=spiral", "reference"),
        ("reference.v_r_mps=-1", "reference"),
    ],
)
def test_bad_values_raise_value_error_naming_the_key(override: str, key: str) -> None:
    with pytest.raises(ValueError, match=f"'{key}'"):
        load_scenario("default", [override])


def test_malformed_override_and_unknown_name() -> None:
    with pytest.raises(ValueError, match="key.path=value"):
        load_scenario("default", ["brush.F_p_n"])
    with pytest.raises(ValueError, match="no_such_scenario"):
        load_scenario("no_such_scenario")


def test_round_trip_through_yaml(tmp_path: Path) -> None:
    s = load_scenario("duct_bend", ["plant.overrides.mu_x=0.4"])
    path = tmp_path / "resolved.yaml"
    path.write_text(yaml.safe_dump(s.to_dict()))
    assert load_scenario(path) == s
    assert scenario_from_dict(s.to_dict()) == s


def test_missing_sections_take_defaults(tmp_path: Path) -> None:
    path = tmp_path / "mini.yaml"
    path.write_text("duration_s: 5.0\n")
    s = load_scenario(path)
    assert s.name == "mini"
    assert s.reference["type"] == "paper_sine"
    assert s.brush.F_p_n == 30.0


def test_grid_is_the_cartesian_product() -> None:
    base = load_scenario("default")
    types = ("backstepping", "pd_backstepping")
    grid = expand_grid(base, ["brush.F_p_n=20,30,40", "controller.type=" + ",".join(types)])
    assert len(grid) == 6
    combos = {(g.brush.F_p_n, g.controller.type) for g in grid}
    assert combos == {(f, c) for f in (20.0, 30.0, 40.0) for c in types}
    assert len({g.name for g in grid}) == 6
    with pytest.raises(ValueError, match="grid"):
        expand_grid(base, ["brush.F_p_n"])
