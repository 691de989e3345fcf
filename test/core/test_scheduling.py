"""The realtime scheduling of the node processes (ductbot_control.ros.scheduling) and which
processes of a run get it (ductbot_bringup.graph.bringup.node_environment)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from ductbot_bringup.graph.bringup import REALTIME_NODES, node_environment
from ductbot_control.ros import scheduling
from ductbot_control.ros.scheduling import (
    PRIORITY_ENV,
    REALTIME_PRIORITY,
    apply_priority,
    requested_priority,
)


@pytest.mark.parametrize("value, priority", [(None, 0), ("", 0), (" ", 0), ("0", 0),
                                             ("10", 10), (" 99 ", 99), ("1", 1)])
def test_requested_priority_reads_0_to_99_and_unset_as_normal(value: str | None,
                                                              priority: int) -> None:
    env = {} if value is None else {PRIORITY_ENV: value}
    assert requested_priority(env) == priority


@pytest.mark.parametrize("value", ["abc", "-1", "100", "1.5", "1e1", "\u0663", "10 20",
                                   "9" * 400])
def test_requested_priority_refuses_anything_else_in_one_line(value: str) -> None:
    with pytest.raises(ValueError, match=PRIORITY_ENV) as info:
        requested_priority({PRIORITY_ENV: value})
    assert "\n" not in str(info.value)


def test_apply_priority_sets_sched_fifo_at_the_requested_priority(
        monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[int, int, int]] = []
    monkeypatch.setattr(scheduling.os, "sched_setscheduler",
                        lambda pid, policy, param: calls.append((pid, policy,
                                                                 param.sched_priority)))
    assert apply_priority({PRIORITY_ENV: "12"}) is None
    assert apply_priority({PRIORITY_ENV: "0"}) is None
    assert apply_priority({}) is None
    assert calls == [(0, os.SCHED_FIFO, 12)]


def test_a_refusal_by_the_operating_system_is_one_warning_line(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(pid: int, policy: int, param: os.sched_param) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(scheduling.os, "sched_setscheduler", refuse)
    warning = apply_priority({PRIORITY_ENV: "10"})
    assert warning is not None and "normal priority" in warning and "\n" not in warning


def test_a_process_runs_at_the_policy_or_says_why_not() -> None:
    code = ("import os, sys; from ductbot_control.ros.scheduling import apply_priority; "
            "w = apply_priority(os.environ); "
            "print(w if w else (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority))")
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, PRIORITY_ENV: "3"},
                         capture_output=True, text=True, check=True, timeout=60).stdout.strip()
    assert out == f"({os.SCHED_FIFO}, 3)" or "refused by the operating system" in out, out


def test_only_the_realtime_path_of_a_realtime_run_gets_the_priority() -> None:
    base = {"ROS_DOMAIN_ID": "7"}
    for name in REALTIME_NODES:
        env = node_environment(base, name, "realtime")
        assert env == {**base, PRIORITY_ENV: str(REALTIME_PRIORITY)}
        assert PRIORITY_ENV not in node_environment(base, name, "lockstep")
    for name in ("recorder", "reference_publisher"):
        assert node_environment({**base, PRIORITY_ENV: "20"}, name, "realtime") == base
    # a value the user set is kept in realtime (0: off) and never reaches a lockstep node
    user = {**base, PRIORITY_ENV: "0"}
    assert node_environment(user, "platform_sim", "realtime")[PRIORITY_ENV] == "0"
    assert PRIORITY_ENV not in node_environment({**base, PRIORITY_ENV: "20"}, "platform_sim",
                                                "lockstep")
    assert base == {"ROS_DOMAIN_ID": "7"}  # not modified
