"""A finished run's authenticated commands replayed into a new run with the same
``--command-key`` (docs/security.md, "Authenticated commands"): each is refused and counted
``rejected_foreign``, none is applied and the new run's own commands are all still accepted.

With the simulator, a given key is only the root of the run's key: the bringup derives a
fresh one per run from it and a random nonce (graph/run_key.py). Before that, both runs
tagged with the key itself and numbered their commands from 1, so a replayed command with a
counter above the new run's was authentic to the plant, and once one was verified the new
run's own commands (lower counters) were refused as ``rejected_replayed`` (this test then:
``rejected_replayed`` 201, ``rejected_foreign`` 0, replayed 2 s into the new run).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from rclpy.duration import Duration
from rosbags.highlevel import AnyReader

from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import ProcessGroup, wait_until
from ductbot_control.core.command_auth import new_key, write_key

from conftest import SimProbe
from discovery import spin_until

SIM = "platform_sim: command"
TIMEOUT_S = 300.0  # two lockstep runs on 2 shared cores, kernels compiled after a change
REJECTED = ("rejected_frame", "rejected_foreign", "rejected_future", "rejected_nonfinite",
            "rejected_out_of_range", "rejected_replayed", "rejected_stale")


def run_argv(domain: int, out: Path, key_file: Path, duration_s: float) -> list[str]:
    return [sys.executable, "-m", "ductbot_bringup.cli", "run", "default", "--duration",
            str(duration_s), "--domain-id", str(domain), "--out", str(out), "--command-key",
            str(key_file), "--quiet"]


def test_a_recorded_runs_commands_replayed_into_a_new_run_are_refused(
        ros_env: dict[str, str], ros_domain: int, processes: ProcessGroup, ros_node: Any,
        tmp_path: Path) -> None:
    import ductbot_control.ros.topics as topics
    from ductbot_control.ros.qos import message_class, qos_for

    key_file = write_key(tmp_path / "keys" / "command_key", new_key())
    first = processes.start("first run", run_argv(ros_domain, tmp_path / "a", key_file, 2.0),
                            ros_env, log_path=tmp_path / "a.log")
    assert wait_until(lambda: first.poll() is not None, TIMEOUT_S)
    assert first.poll() == 0, (tmp_path / "a.log").read_text()
    with AnyReader([tmp_path / "a" / "bag"], default_typestore=ductbot_typestore()) as reader:
        recorded = [bytes(raw) for conn, _, raw in reader.messages()
                    if conn.topic == topics.WHEEL_TORQUES.name]
    assert len(recorded) >= 200, len(recorded)  # 2 s at 100 Hz, every one signed

    probe = SimProbe(ros_node, [SIM])
    run = processes.start("second run", run_argv(ros_domain, tmp_path / "b", key_file, 300.0),
                          ros_env, log_path=tmp_path / "b.log")
    replay = ros_node.create_publisher(message_class(topics.WHEEL_TORQUES.type_name),
                                       topics.WHEEL_TORQUES.name, qos_for(topics.WHEEL_TORQUES))
    # as soon as the new run's simulator steps (the simulator and the recorder matched): the
    # replayed counters run ahead of the new run's own
    assert spin_until(ros_node, lambda: bool(probe.statuses[SIM])
                      and replay.get_subscription_count() >= 2, TIMEOUT_S), \
        (tmp_path / "b.log").read_text()
    for raw in recorded:
        replay.publish(raw)  # the recorded bytes: tags and counters as the first run sent them
    assert replay.wait_for_all_acked(Duration(seconds=30))

    def latest() -> dict[str, str]:
        return probe.statuses[SIM][-1] if probe.statuses[SIM] else {}
    spin_until(ros_node, lambda: sum(int(latest().get(k, 0)) for k in REJECTED)
               >= len(recorded), TIMEOUT_S)
    replayed_at_ns = probe.clock_ns
    applied_before = len(probe.applied)
    # the new run steps on: its own commands after the replay are applied (not refused)
    assert spin_until(ros_node, lambda: probe.clock_ns > replayed_at_ns + 2e9, TIMEOUT_S)
    sim = latest()
    assert int(sim["rejected_foreign"]) == len(recorded), sim
    assert sim["rejected_replayed"] == "0", sim
    # but the controller's late answer to a step the plant ran with zero torque (a lockstep
    # miss: the graph starved on a loaded machine), stale, one per miss
    assert int(sim["rejected_stale"]) == int(sim["lockstep_misses"]), sim
    assert all(int(sim[k]) == 0 for k in REJECTED if k not in (
        "rejected_foreign", "rejected_stale")), sim
    after = probe.applied[applied_before:]
    assert after and any(a != (0.0, 0.0) for a in after)
    assert run.poll() is None, (tmp_path / "b.log").read_text()
    assert processes.stop(run, grace_s=30.0) == 130, (tmp_path / "b.log").read_text()
