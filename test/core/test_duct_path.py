"""Clothoid easing of a duct path (core/duct_path.py): continuous curvature, the classical
shift, entry and exit on the duct's straights, and clear rejections."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ductbot_bringup.offline.scenario import load_scenario
from ductbot_control.core.duct_path import clothoid_advance
from ductbot_control.core.references import DuctPathReference, make_reference

R_M, TURN_RAD, SPEED_MPS = 0.8, math.pi / 2, 0.05
BEND = {"type": "duct_path", "speed_mps": SPEED_MPS, "segments": [
    {"line": 1.0}, {"arc": {"radius_m": R_M, "angle_rad": TURN_RAD}}, {"line": 1.5}]}


def _eased(transition_m: float, turn_rad: float = TURN_RAD) -> DuctPathReference:
    segments = [{"line": 1.0}, {"arc": {"radius_m": R_M, "angle_rad": turn_rad}}, {"line": 1.5}]
    ref = make_reference({**BEND, "segments": segments, "transition_m": transition_m})
    assert isinstance(ref, DuctPathReference)
    return ref


def test_clothoid_quadrature_matches_a_fine_trapezoid_integration() -> None:
    kappa0, dkappa, d = 0.3, 1.7, 1.2  # turns by 1.58 rad
    u = np.linspace(0.0, d, 400_001)
    a = 0.2 + kappa0 * u + 0.5 * dkappa * u * u
    x, y, yaw = clothoid_advance(kappa0, dkappa, d, 1.0, -2.0, 0.2)
    assert_allclose([x, y], [1.0 + np.trapezoid(np.cos(a), u), -2.0 + np.trapezoid(np.sin(a), u)],
                    atol=1e-10)
    assert yaw == pytest.approx(a[-1], abs=1e-14)


def test_zero_transition_is_the_exact_centre_line() -> None:
    exact, zero = make_reference(BEND), _eased(0.0)
    assert np.array_equal(exact.row(), zero.row())
    assert np.array_equal(zero.centreline().row(), exact.row())


@pytest.mark.parametrize("transition_m", [0.3, 0.9])
@pytest.mark.parametrize("turn_rad", [TURN_RAD, -1.4])
def test_eased_bend_has_continuous_yaw_rate_and_keeps_the_duct_straights(
        transition_m: float, turn_rad: float) -> None:
    ref, exact = _eased(transition_m, turn_rad), _eased(0.0, turn_rad)
    t = np.linspace(0.0, ref.duration_s - 1e-6, 200_001)
    s = ref.sample(t)
    # ω_r continuous (the exact path steps by v / R at each joint), ω̇_r its slope
    step = SPEED_MPS / R_M
    assert np.abs(np.diff(exact.sample(t).omega_radps)).max() == pytest.approx(step)
    assert np.abs(np.diff(s.omega_radps)).max() < 1e-3 * step
    assert np.abs(s.omega_dot_radps2).max() == pytest.approx(step / (transition_m / SPEED_MPS),
                                                              rel=0.15)
    # the same total turn; the end pose lies on the duct's exit straight, heading along it
    end, exact_end = ref.sample(1e4), exact.sample(1e4)
    assert end.yaw_rad == pytest.approx(turn_rad, abs=1e-12)
    exit_dir = np.array([math.cos(turn_rad), math.sin(turn_rad)])
    off = np.array([end.x_m - exact_end.x_m, end.y_m - exact_end.y_m])
    assert abs(off @ [-exit_dir[1], exit_dir[0]]) < 1e-12  # across the exit straight
    # the path is shorter (it cuts inside the bend) and starts on the entry straight
    assert ref.length_m < exact.length_m
    assert_allclose(s.y_m[s.x_m < 1.0 - transition_m], 0.0, atol=1e-15)


def test_the_eased_path_lies_inside_the_duct_arc_by_the_clothoid_shift() -> None:
    for transition_m in (0.3, 0.6, 0.9):
        s = _eased(transition_m).sample(np.linspace(0.0, 80.0, 40_001))
        centre = np.array([1.0, R_M])  # the duct arc's centre (turns left from (1, 0))
        inward_m = R_M - np.hypot(s.x_m - centre[0], s.y_m - centre[1])
        in_bend = (s.x_m > 1.0) & (s.y_m < R_M)  # the quarter in which the duct turns
        shift_m = transition_m**2 / (24.0 * R_M)
        # never outside the duct centre line, at most the shift inside it (to higher order)
        assert inward_m[in_bend].min() > -1e-12
        assert inward_m[in_bend].max() == pytest.approx(shift_m, rel=0.07)


def test_the_duct_map_stays_the_exact_centre_line() -> None:
    exact = load_scenario("duct_bend", ["reference.transition_m=0"]).build_duct_map()
    eased = load_scenario("duct_bend", ["reference.transition_m=0.9"]).build_duct_map()
    assert exact is not None and eased is not None
    assert np.array_equal(exact.centreline_m, eased.centreline_m)


@pytest.mark.parametrize(("segments", "transition_m", "match"), [
    (BEND["segments"], -0.1, "transition_m"),
    (BEND["segments"], float("nan"), "transition_m"),
    (BEND["segments"], 1.3, "too long for arc 1"),
    ([{"line": 0.3}, *BEND["segments"][1:]], 0.9, "leaves line 0"),
    ([{"arc": {"radius_m": R_M, "angle_rad": 1.0}}, {"line": 1.0}], 0.2, "between two lines"),
    ([{"line": 1.0}, {"arc": {"radius_m": R_M, "angle_rad": 1.0}}], 0.2, "between two lines"),
])
def test_bad_transitions_are_rejected(segments: list[object], transition_m: float,
                                      match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_reference({**BEND, "segments": segments, "transition_m": transition_m})
