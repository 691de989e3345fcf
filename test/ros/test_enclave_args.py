"""The bringup's enclave arguments (--network secured) are ros-args rcl accepts.

This install has no DDS-Security (docs/security.md), so nothing here enforces a policy: the
test shows that the probe's init parses the ``--enclave`` pair the bringup gives every process
(and fails on a malformed one), which is what a full ROS 2 install then enforces.
"""

from __future__ import annotations

import os

import pytest

from ductbot_bringup.graph.network import NetworkChoice
from ductbot_bringup.graph.probe import Probe


def test_the_probe_starts_in_its_enclave_and_a_malformed_enclave_argument_is_refused(
        ros_domain: int) -> None:
    assert os.environ.get("ROS_SECURITY_ENABLE", "") != "true"  # parsed, not enforced here
    secured = NetworkChoice("secured", "LOCALHOST", "")
    probe = Probe(ros_domain, ros_args=secured.ros_args("ductbot_bringup"))
    try:
        assert probe.context.ok() and probe.node.get_name() == "ductbot_bringup"
    finally:
        probe.close()
    with pytest.raises(RuntimeError, match="enclave"):  # rclpy's RCLError
        Probe(ros_domain, ros_args=["--enclave"])
