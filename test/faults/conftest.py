"""Fixtures of the fault-injection suite: the test/ros ones (a leased ROS_DOMAIN_ID, LOCALHOST
discovery, a ProcessGroup that stops its processes by PID, a probe node), reused as they are,
and the test/ros and test/core helpers (discovery, message samples, synthetic bags) on the path.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROS_TESTS, CORE_TESTS = HERE.parent / "ros", HERE.parent / "core"
for helpers in (ROS_TESTS, CORE_TESTS):
    if str(helpers) not in sys.path:
        sys.path.append(str(helpers))

_spec = importlib.util.spec_from_file_location("ros_test_fixtures", ROS_TESTS / "conftest.py")
assert _spec is not None and _spec.loader is not None
_ros = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_ros)
ros_domain, ros_env, processes, ros_node = _ros.ros_domain, _ros.ros_env, _ros.processes, \
    _ros.ros_node
flushed_messages = _ros.flushed_messages


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if Path(str(item.fspath)).is_relative_to(HERE):
            item.add_marker(pytest.mark.ros)
