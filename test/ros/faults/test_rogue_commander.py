"""A rogue process on the domain cannot drive the plant, nor stop it, once commands are signed.

platform_sim runs in realtime with a command key (docs/security.md, "Authenticated commands")
and the probe node as its commander, sending signed commands at 50 Hz. A separate rogue
process (test/ros/rogue_commander.py) sends 1,000 valid but unsigned commands of a marker
torque stamped with the current /clock: none is applied, each one is counted as
rejected_foreign, a WARN names the rogue, and the commander's torque is applied at every step
meanwhile (the run goes on). A replayed signed command is refused too.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from test_safety import (
    DISCOVERY_S,
    SIM_STATUS,
    Probe,
    applied,
    start_node,
    torques,
    values,
)

from ductbot_bringup.graph.processes import ProcessGroup
from ductbot_control import control_messages as cm
from ductbot_control.core.command_auth import CommandSigner, new_key, write_key
from ductbot_control.ros import topics

HERE = Path(__file__).resolve().parents[1]
TAU_NM = 0.3
MARKER_NM = 0.777  # within the 0.95 N*m limit: only its sender makes it invalid
ROGUE_COMMANDS = 1000
ROGUE_WINDOW_S = 60.0  # generous: 10 s of traffic on 2 shared cores
COMMAND_TIMEOUT_S = 1.0


def test_a_rogue_process_is_rejected_counted_named_and_the_run_goes_on(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    from diagnostic_msgs.msg import DiagnosticStatus

    key = new_key()
    key_file = write_key(tmp_path / "secrets" / "command_key", key)
    signer = CommandSigner(key)
    probe = Probe(ros_node).listen(topics.CLOCK, topics.SIM_TRUTH, topics.DIAGNOSTICS)
    pub = probe.publisher(topics.WHEEL_TORQUES)
    sim = start_node(processes, ros_env, tmp_path, "ductbot_sim", "platform_sim",
                     "time_mode:=realtime", "required_subscribers.odom:=0",
                     "required_subscribers.clock:=1", "required_subscribers.diagnostics:=1",
                     "commander_node:=/test_probe", f"command_key_file:={key_file}",
                     # generous: this process starved of CPU must not trip the watchdog (a
                     # rogue that blocked the commander still would, within 1 s)
                     f"command_timeout_s:={COMMAND_TIMEOUT_S}")
    sent: list[Any] = []

    def command() -> None:
        if probe.clock_ns >= 0:
            sent.append(cm.sign(torques(probe.clock_ns, TAU_NM, TAU_NM), signer))
            pub.publish(sent[-1])
    ros_node.create_timer(0.02, command)

    def commanded(m: Any) -> bool:
        return applied(m) == (TAU_NM, TAU_NM)
    assert probe.until(lambda: any(commanded(m) for m in probe.truth()), DISCOVERY_S), \
        "the commander's signed torque is applied"
    start = len(probe.truth())
    rogue = processes.start("rogue", [sys.executable, str(HERE / "rogue_commander.py"),
                                      str(ROGUE_COMMANDS), str(MARKER_NM)], ros_env,
                            log_path=tmp_path / "rogue.log")

    def latest(key: str) -> int:
        statuses = probe.statuses(SIM_STATUS)
        return int(values(statuses[-1])[key]) if statuses else -1

    def rogue_done() -> bool:
        return "ACKED" in (tmp_path / "rogue.log").read_text() and \
            latest("rejected_foreign") >= ROGUE_COMMANDS
    assert probe.until(rogue_done, ROGUE_WINDOW_S), (tmp_path / "rogue.log").read_text()
    assert f"ACKED {ROGUE_COMMANDS}" in (tmp_path / "rogue.log").read_text()
    during = probe.truth(start)
    assert not any(MARKER_NM in applied(m) for m in probe.truth()), "no rogue command applied"
    others = [applied(m) for m in during if not commanded(m)]
    assert not others, (f"{len(others)} of {len(during)} steps without the commander's torque "
                        f"({sorted(set(others))}), watchdog trips {latest('watchdog_trips')}")
    assert latest("rejected_foreign") == ROGUE_COMMANDS
    assert latest("watchdog_trips") == 0
    warns = [s for s in probe.statuses(SIM_STATUS)
             if s.level == DiagnosticStatus.WARN and "/rogue" in s.message]
    assert warns and "commander's applied" in warns[-1].message

    replay_mark = len(probe.statuses(SIM_STATUS))
    pub.publish(sent[0])  # a recorded signed command, sent again
    assert probe.until(lambda: latest("rejected_replayed") == 1, DISCOVERY_S)
    assert latest("rejected_foreign") == ROGUE_COMMANDS
    assert len(probe.statuses(SIM_STATUS)) > replay_mark
    processes.stop(rogue, grace_s=5.0)
    assert sim.poll() is None


def test_a_second_commander_is_an_error_with_zero_torque_until_it_is_gone(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    """Two publishers named like the commander (both could hold the key): ERROR, zero torque
    held while both publish, the commander's torque again once the second one is gone. The
    delay from the second one's discovery to the ERROR is printed (liveness bound only)."""
    import time

    from diagnostic_msgs.msg import DiagnosticStatus

    key = new_key()
    key_file = write_key(tmp_path / "secrets" / "command_key", key)
    signer = CommandSigner(key)
    probe = Probe(ros_node).listen(topics.CLOCK, topics.SIM_TRUTH, topics.DIAGNOSTICS)
    pub = probe.publisher(topics.WHEEL_TORQUES)
    start_node(processes, ros_env, tmp_path, "ductbot_sim", "platform_sim",
               "time_mode:=realtime", "required_subscribers.odom:=0",
               "required_subscribers.clock:=1", "required_subscribers.diagnostics:=1",
               "commander_node:=/test_probe", f"command_key_file:={key_file}",
               f"command_timeout_s:={COMMAND_TIMEOUT_S}")
    ros_node.create_timer(0.02, lambda: probe.clock_ns >= 0 and pub.publish(
        cm.sign(torques(probe.clock_ns, TAU_NM, TAU_NM), signer)))

    def applying(since: int) -> bool:
        return any(applied(m) == (TAU_NM, TAU_NM) for m in probe.truth(since))
    assert probe.until(lambda: applying(0), DISCOVERY_S)
    second = processes.start("second", [sys.executable, str(HERE / "rogue_commander.py"),
                                        str(ROGUE_COMMANDS), str(TAU_NM), "0.01", "test_probe"],
                             ros_env, log_path=tmp_path / "second.log")
    assert probe.until(lambda: ros_node.count_publishers(topics.WHEEL_TORQUES.name) >= 2,
                       DISCOVERY_S)
    seen_s = time.monotonic()

    def error_count() -> int:
        return sum(s.level == DiagnosticStatus.ERROR and "two publishers named /test_probe"
                   in s.message for s in probe.statuses(SIM_STATUS))
    assert probe.until(lambda: error_count() > 0, DISCOVERY_S)
    print(f"duplicate commander: ERROR {time.monotonic() - seen_s:.3f} s after the probe "
          "discovered it")
    mark = len(probe.truth())
    assert probe.until(lambda: len(probe.truth()) > mark + 100, DISCOVERY_S)
    held = probe.truth(mark)
    assert all(applied(m) == (0.0, 0.0) for m in held), "zero torque while both publish"
    processes.stop(second, grace_s=5.0)
    mark = len(probe.truth())
    assert probe.until(lambda: applying(mark), DISCOVERY_S), "recovers once it is gone"
