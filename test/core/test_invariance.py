"""Closed loop: rotating and translating the start pose and the reference moves the result alike.

Plant, brush and controller work in the body frame, so a rigid motion of the whole problem
(initial pose + reference) must move the closed-loop trajectory by the same motion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_bringup.offline.closed_loop import closed_loop
from ductbot_control.core.controller import make_controller
from ductbot_control.core.params import load_platform_params
from ductbot_control.core.references import LineReference
from ductbot_sim.core.brush import BrushParams
from ductbot_sim.core.plant import PlantParams, initial_state

DT_S = 0.01


def moved_run(controller_name: str, fidelity: str, shift: tuple[float, float, float],
              steps: int = 500) -> np.ndarray:
    """(steps, 3) poses of a 5 s run whose start pose and line reference are moved by
    ``shift`` = (dx, dy, rotation)."""
    dx, dy, rot = shift
    c, s = math.cos(rot), math.sin(rot)

    def moved(x: float, y: float) -> tuple[float, float]:
        return c * x - s * y + dx, s * x + c * y + dy

    platform = load_platform_params()
    params = PlantParams(platform=platform, brush=BrushParams(F_p_n=20.0), fidelity=fidelity)
    reference = LineReference(*moved(0.0, 0.0), yaw_rad=rot, speed_mps=0.05)
    state = initial_state(*moved(-0.02, 0.05), rot + 0.1, params=params)
    controller = make_controller(controller_name, platform)
    r_n = np.random.default_rng(7).uniform(size=(1, steps))
    rec = closed_loop([params], [controller], [reference], state, r_n, steps, DT_S)
    return rec.x[0, :, :3]


@pytest.mark.parametrize("fidelity", ["rigid", "slip"])
@pytest.mark.parametrize("controller_name", ["backstepping", "pd_backstepping"])
def test_rigid_motion_of_problem_moves_closed_loop_trajectory(
        controller_name: str, fidelity: str) -> None:
    dx, dy, rot = 1.5, -0.7, 2.0
    base = moved_run(controller_name, fidelity, (0.0, 0.0, 0.0))
    moved = moved_run(controller_name, fidelity, (dx, dy, rot))
    c, s = math.cos(rot), math.sin(rot)
    expected_x = c * base[:, 0] - s * base[:, 1] + dx
    expected_y = s * base[:, 0] + c * base[:, 1] + dy
    np.testing.assert_allclose(moved[:, 0], expected_x, atol=1e-9)
    np.testing.assert_allclose(moved[:, 1], expected_y, atol=1e-9)
    np.testing.assert_allclose(moved[:, 2], base[:, 2] + rot, atol=1e-9)
    assert np.ptp(base[:, 0]) > 0.1  # the platform really drove
