"""The orphan watch of the nodes (ductbot_control.ros.supervisor), with a fake supervisor."""

from __future__ import annotations

import os
import threading

import pytest

from ductbot_control.ros import supervisor


def test_supervisor_gone_compares_the_parent_with_the_named_supervisor(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(supervisor.SUPERVISOR_ENV, raising=False)
    assert not supervisor.supervisor_gone()  # no supervisor: never an orphan
    monkeypatch.setenv(supervisor.SUPERVISOR_ENV, str(os.getppid()))
    assert not supervisor.supervisor_gone()
    monkeypatch.setenv(supervisor.SUPERVISOR_ENV, str(os.getppid() + 1))
    assert supervisor.supervisor_gone()


def test_an_orphan_is_asked_to_stop_then_exits_hard_after_the_grace() -> None:
    gone = threading.Event()
    stopped = threading.Event()
    exits: list[int] = []
    exited = threading.Event()

    def hard_exit(code: int) -> None:
        exits.append(code)
        exited.set()

    supervisor.watch_supervisor("node", stopped.set, grace_s=0.2, period_s=0.01,
                                gone=gone.is_set, hard_exit=hard_exit)
    assert not stopped.wait(0.1) and not exits  # supervisor alive: nothing happens
    gone.set()
    assert stopped.wait(5.0)
    assert not exited.wait(0.1)  # the clean stop gets its grace first
    assert exited.wait(5.0) and exits == [supervisor.ORPHAN_EXIT_CODE]


def test_a_node_without_a_supervisor_is_never_stopped() -> None:
    calls: list[str] = []
    watch = supervisor.watch_supervisor("node", lambda: calls.append("stop"), grace_s=0.0,
                                        period_s=0.01, gone=lambda: False,
                                        hard_exit=lambda code: calls.append("exit"))
    watch.join(0.2)
    assert watch.is_alive() and calls == []
