"""PlatformParams: YAML sets, derived quantities, validation, traction margin."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_control.core.params import PlatformParams, load_platform_params


def test_default_set_equals_dataclass_defaults():
    assert load_platform_params() == PlatformParams()


def test_paper_literal_set_is_table1_with_coulomb_resistance():
    p = load_platform_params(set_name="paper_literal")
    assert (p.L_m, p.a_m, p.w_m, p.r_m) == (0.3, 0.15, 0.23, 0.05)
    assert (p.I_kgm2, p.m_kg, p.tau_max_nm) == (0.19, 7.823, 0.95)
    assert (p.mu_x, p.mu_y) == (0.5, 0.1)
    assert p.c_rr == p.mu_x


def test_overrides_apply_and_unknown_keys_are_named():
    assert load_platform_params(overrides={"mu_y": 0.6}).mu_y == 0.6
    with pytest.raises(ValueError, match="bogus"):
        load_platform_params(overrides={"bogus": 1.0})
    with pytest.raises(ValueError, match="nope"):
        load_platform_params(set_name="nope")


def test_unknown_key_in_yaml_is_named(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("default:\n  L_m: 0.4\n  wheel_count: 4\n")
    with pytest.raises(ValueError, match="wheel_count"):
        load_platform_params(path)
    path.write_text("default:\n  L_m: 0.4\n")
    assert load_platform_params(path).L_m == 0.4


def test_derived_properties_by_hand():
    p = PlatformParams(a_m=0.1)
    mg = 7.823 * 9.81
    assert p.t_m == pytest.approx(0.115)
    # front wheels carry (L - a)/L of each side's half weight
    assert_allclose(p.static_wheel_loads_n,
                    np.array([0.2, 0.2, 0.1, 0.1]) / 0.3 * mg / 2)
    assert p.static_wheel_loads_n.sum() == pytest.approx(mg)
    assert p.traction_limit_n == pytest.approx(0.5 * mg)
    assert p.motor_traction_limit_n == pytest.approx(38.0)
    assert p.max_yaw_moment_nm == pytest.approx(0.115 * 38.0)
    assert p.rolling_resistance_n == pytest.approx(0.025 * mg)
    loads = p.static_wheel_loads_n
    assert p.turning_resistance_moment_nm == pytest.approx(
        p.mu_y * (0.1 * (loads[0] + loads[1]) + 0.2 * (loads[2] + loads[3])))


def test_traction_margin_numbers():
    literal = load_platform_params(set_name="paper_literal")
    # Coulomb resistance mu_x m g = 38.4 N exceeds the 38.0 N the motors can deliver
    assert literal.c_rr * literal.weight_n == pytest.approx(38.37, abs=0.01)
    assert literal.c_rr * literal.weight_n > literal.motor_traction_limit_n
    default = PlatformParams()
    assert default.rolling_resistance_n < 0.1 * default.motor_traction_limit_n
    # the default mu_y leaves a yaw-moment margin for turning about the CM
    assert default.turning_resistance_moment_nm < default.max_yaw_moment_nm


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"a_m": 0.3}, "a_m"), ({"a_m": 0.0}, "a_m"), ({"m_kg": -1.0}, "m_kg"),
     ({"r_m": math.nan}, "r_m"), ({"mu_y": math.inf}, "mu_y"), ({"c_rr": -0.1}, "c_rr"),
     ({"m_b_kg": 4.0, "m_1_kg": 4.0}, "m_b_kg"), ({"L_m": "0.3"}, "L_m")],
)
def test_invalid_values_raise_naming_the_field(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PlatformParams(**kwargs)


def test_params_are_frozen_floats():
    p = PlatformParams(L_m=1)
    assert isinstance(p.L_m, float)
    with pytest.raises(AttributeError):
        p.L_m = 2.0  # type: ignore[misc]
    assert np.isfinite(p.static_wheel_loads_n).all()
