"""Fixtures and helpers for tests that run real ROS processes over DDS on loopback.

Each test gets its own ROS_DOMAIN_ID (a machine-wide lease), LOCALHOST discovery, a ProcessGroup
whose processes are stopped by PID at teardown, and an rclpy node in its own context.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from ductbot_bringup.graph.processes import DomainLease, ProcessGroup, ros_environment
from ductbot_control.core.clock_watch import ClockWatch

HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if Path(str(item.fspath)).is_relative_to(HERE):
            item.add_marker(pytest.mark.ros)


@pytest.fixture
def ros_domain() -> Iterator[int]:
    lease = DomainLease()
    yield lease.domain_id
    lease.release()


@pytest.fixture
def ros_env(ros_domain: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Environment for child ROS processes; the test process itself uses the same settings."""
    env = ros_environment(ros_domain, log_dir=tmp_path / "ros_log")
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOG_DIR"):
        monkeypatch.setenv(key, env[key])
    return env


@pytest.fixture
def processes() -> Iterator[ProcessGroup]:
    group = ProcessGroup()
    yield group
    group.stop_all(grace_s=5.0)


@pytest.fixture
def ros_node(ros_env: dict[str, str]) -> Iterator[object]:
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("test_probe", context=context)
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def python_argv(script: Path, *args: str) -> list[str]:
    return [sys.executable, str(script), *args]


class SimProbe:
    """Subscriptions on ``node`` recording the statuses named ``status_names``, the applied
    torque of every step and the latest /clock [ns] (through a ClockWatch: a test's own bad
    /clock messages do not move it)."""

    def __init__(self, node: Any, status_names: Sequence[str]) -> None:
        import ductbot_control.ros.topics as topics
        from ductbot_control.ros.qos import message_class, qos_for

        self.statuses: dict[str, list[dict[str, str]]] = {name: [] for name in status_names}
        self.applied: list[tuple[float, float]] = []
        self.clock_ns = 0
        self.clock_watch = ClockWatch(max_step_s=10.0)
        for topic, callback in ((topics.DIAGNOSTICS, self._on_diagnostics),
                                (topics.SIM_TRUTH, self._on_truth),
                                (topics.CLOCK, self._on_clock)):
            node.create_subscription(message_class(topic.type_name), topic.name, callback,
                                     qos_for(topic))

    def _on_diagnostics(self, msg: Any) -> None:
        for status in msg.status:
            if status.name in self.statuses:
                self.statuses[status.name].append({kv.key: kv.value for kv in status.values})

    def _on_truth(self, msg: Any) -> None:
        self.applied.append((msg.left_applied_nm, msg.right_applied_nm))

    def _on_clock(self, msg: Any) -> None:
        stamp_ns = msg.clock.sec * 10**9 + msg.clock.nanosec
        if self.clock_watch.offer(stamp_ns, time.monotonic()):
            self.clock_ns = stamp_ns
