"""reference.start: at_robot: the anchored reference starts at the robot's pose, with its
speeds and rates unchanged (a rigid motion); the scenario anchors it at the initial pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_bringup.offline.scenario import load_scenario
from ductbot_control.core.reference_anchor import anchor_spec
from ductbot_control.core.references import PaperSineReference, make_reference

SPECS = {
    "paper_sine": {"type": "paper_sine", "v_r_mps": 0.05, "amplitude_m": 0.2, "f": 1.0},
    "line": {"type": "line", "speed_mps": 0.05, "yaw_rad": -0.4, "t0_s": 1.0},
    "duct_path": {"type": "duct_path", "speed_mps": 0.05, "yaw0_rad": 0.2, "segments": [
        {"line": 0.5}, {"arc": {"radius_m": 0.5, "angle_rad": 1.57}}, {"line": 0.5}]},
}
T_S = np.linspace(0.0, 60.0, 241)


def wrap(a: np.ndarray) -> np.ndarray:
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


@pytest.mark.parametrize("kind", sorted(SPECS))
@pytest.mark.parametrize("x_m, y_m, yaw_rad", [(1.0, -2.0, 0.7), (-0.02, 0.05, 0.0),
                                               (0.3, 0.1, 3.0)])
def test_the_anchored_reference_starts_at_the_robot_and_moves_rigidly(
        kind: str, x_m: float, y_m: float, yaw_rad: float) -> None:
    spec = SPECS[kind]
    moved = anchor_spec(spec, x_m, y_m, yaw_rad)
    assert moved["start"] == "anchored"
    a, b = make_reference(spec).sample(T_S), make_reference(moved).sample(T_S)
    assert (float(b.x_m[0]), float(b.y_m[0])) == pytest.approx((x_m, y_m), abs=1e-12)
    assert float(wrap(b.yaw_rad[0] - yaw_rad)) == pytest.approx(0.0, abs=1e-12)
    # a rigid motion: turned by the same angle everywhere, distances from the start kept
    turn = float(b.yaw_rad[0] - a.yaw_rad[0])
    np.testing.assert_allclose(wrap(b.yaw_rad - a.yaw_rad - turn), 0.0, atol=1e-9)
    c, s = math.cos(turn), math.sin(turn)
    dx, dy = a.x_m - a.x_m[0], a.y_m - a.y_m[0]
    np.testing.assert_allclose(b.x_m - x_m, c * dx - s * dy, atol=1e-9)
    np.testing.assert_allclose(b.y_m - y_m, s * dx + c * dy, atol=1e-9)
    for name in ("v_mps", "omega_radps", "v_dot_mps2", "omega_dot_radps2"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-12)


def test_an_unturned_sine_is_the_papers_bit_for_bit() -> None:
    ref = PaperSineReference(v_r_mps=0.05, amplitude_m=0.2, f=1.0, y0_m=0.01).sample(T_S)
    omega = 2.0 * math.pi / 60.0
    assert np.array_equal(ref.x_m, 0.05 * T_S)
    assert np.array_equal(ref.y_m, 0.01 + 0.2 * np.sin(omega * T_S))


def test_start_modes_are_checked_and_the_anchor_must_be_finite() -> None:
    with pytest.raises(ValueError, match="reference start must be one of"):
        make_reference({**SPECS["line"], "start": "somewhere"})
    with pytest.raises(ValueError, match="anchor yaw_rad must be finite"):
        anchor_spec(SPECS["line"], 0.0, 0.0, math.nan)
    assert make_reference({**SPECS["line"], "start": "at_robot"}).sample(2.0).x_m == \
        make_reference(SPECS["line"]).sample(2.0).x_m  # start is placement, not shape


def test_the_scenario_anchors_at_robot_at_its_initial_pose_and_keeps_origin_otherwise() -> None:
    plain = load_scenario("default", [])
    assert plain.reference_spec() == dict(plain.to_dict()["reference"])  # today's behaviour
    placed = load_scenario("default", ["reference.start=at_robot",
                                       "initial_pose.yaw_rad=0.3"])
    r0 = placed.build_reference().sample(0.0)
    p = placed.initial_pose
    assert (float(r0.x_m), float(r0.y_m), float(r0.yaw_rad)) == pytest.approx(
        (p.x_m, p.y_m, p.yaw_rad), abs=1e-12)
    assert placed.build_duct_map() is not None  # the duct follows the turned sine
