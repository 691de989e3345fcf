"""Runtime parameter changes of the control nodes, in-process (no spinning needed: rclpy runs
the on-set and post-set callbacks inside ``set_parameters``).

The on-set callback only validates; the post-set callback applies; a change rebuilds only
what it touches (``odom_timeout_s`` keeps the control law and its PD state).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest


@pytest.fixture
def controller(ros_env: dict[str, str]) -> Iterator[Any]:
    import rclpy

    from ductbot_control.tracking_controller_node import TrackingControllerNode

    rclpy.init(domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = TrackingControllerNode()
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def set_param(node: Any, name: str, value: object) -> Any:
    from rclpy.parameter import Parameter

    return node.set_parameters([Parameter(name, value=value)])[0]


def test_odom_timeout_change_keeps_the_law_and_updates_the_gate(controller: Any) -> None:
    law = controller.law
    assert set_param(controller, "odom_timeout_s", 0.8).successful
    assert controller.law is law  # the PD state lives in the law object: not reset
    assert controller.gate.timeout_s == controller.gate.future_tolerance_s == 0.8
    assert controller.cfg.odom_timeout_s == 0.8


def test_gain_change_rebuilds_the_law(controller: Any) -> None:
    law = controller.law
    assert set_param(controller, "gains.pd_backstepping.k4", 12.0).successful
    assert controller.law is not law
    assert controller.cfg.gains["pd_backstepping"]["k4"] == 12.0


def test_refused_change_has_no_side_effect(controller: Any) -> None:
    law, cfg = controller.law, controller.cfg
    result = set_param(controller, "odom_timeout_s", -1.0)
    assert not result.successful and "odom_timeout_s" in result.reason
    assert controller.law is law and controller.cfg is cfg
    assert controller.params.built is cfg
    assert controller.gate.timeout_s == cfg.odom_timeout_s


def test_arm_feedforward_mode_switches_at_runtime_and_a_bad_mode_is_refused(
        controller: Any) -> None:
    assert controller.law.arm_ff.mode == "loads"  # the product default
    assert set_param(controller, "gains.arm_feedforward.mode", "none").successful
    assert controller.law.arm_ff.mode == "none"
    law = controller.law
    result = set_param(controller, "gains.arm_feedforward.mode", "bogus")
    assert not result.successful and "arm_feedforward.mode" in result.reason
    assert controller.law is law and controller.law.arm_ff.mode == "none"
    assert set_param(controller, "arm_state_wait_s", 0.2).successful
    assert controller.arm.wait_s == 0.2 and controller.law is law
