"""A plausible rogue /clock during a `ductbot run`: a second publisher that answers each of the
simulator's /clock messages with its stamp + 3 ms (monotonic, within a step of the run's
time). No node can tell its messages from the simulator's (rclpy gives no publisher identity;
core/clock_watch.py refuses only negative, backward and jumping stamps), so the behaviour is
to warn with the publisher count, not to refuse: the reference publisher reports
``clock_publishers`` 2 (WARN), the supervisor a WARN line and ``clock_publishers`` 2 in
``RUN/supervision.json``, and the run is unchanged: it reaches its duration, exit 0, one
/reference/state per control period at exactly the step stamps (the rogue's stamps fall inside
the periods the simulator's open; no node of the control loop runs on /clock).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import ProcessGroup

from conftest import SimProbe
from discovery import spin_until

DURATION_S = 5.0
PERIOD_NS = 10_000_000  # the default scenario's control period
OFFSET_NS = 3_000_000  # the rogue's lead on the simulator's stamp
REFERENCE = "reference_publisher"
TIMEOUT_S = 300.0  # a 5 s lockstep run on 2 shared cores, kernels compiled after a change


def test_a_plausible_second_clock_is_reported_with_the_publisher_count_and_changes_nothing(
        ros_env: dict[str, str], ros_domain: int, processes: ProcessGroup, ros_node: Any,
        tmp_path: Path) -> None:
    import ductbot_control.ros.topics as topics
    from ductbot_control.ros.qos import message_class, qos_for

    probe = SimProbe(ros_node, [REFERENCE])
    clock_type = message_class(topics.CLOCK.type_name)
    rogue = ros_node.create_publisher(clock_type, topics.CLOCK.name, qos_for(topics.CLOCK))
    sent: list[int] = []

    def on_clock(msg: Any) -> None:
        stamp_ns = msg.clock.sec * 10**9 + msg.clock.nanosec
        if stamp_ns % PERIOD_NS:  # our own message back
            return
        t_ns = stamp_ns + OFFSET_NS
        out = clock_type()
        out.clock.sec, out.clock.nanosec = t_ns // 10**9, t_ns % 10**9
        rogue.publish(out)
        sent.append(t_ns)
    ros_node.create_subscription(clock_type, topics.CLOCK.name, on_clock, qos_for(topics.CLOCK))
    run_dir, log = tmp_path / "run", tmp_path / "run.log"
    run = processes.start("ductbot run", [
        sys.executable, "-m", "ductbot_bringup.cli", "run", "default", "--duration",
        str(DURATION_S), "--domain-id", str(ros_domain), "--out", str(run_dir), "--quiet"],
        ros_env, log_path=log)
    assert spin_until(ros_node, lambda: run.poll() is not None, TIMEOUT_S), log.read_text()
    assert run.poll() == 0, log.read_text()
    assert len(sent) >= 100, len(sent)  # the rogue published throughout the run
    outcome = json.loads((run_dir / "outcome.json").read_text())
    assert not outcome["cut_short"] and outcome["reached_s"] == DURATION_S, outcome
    supervision = json.loads((run_dir / "supervision.json").read_text())
    assert supervision["clock_publishers"] == 2, supervision
    assert "warning: /clock had 2 publishers" in log.read_text()
    assert any(s.get("clock_publishers") == "2" for s in probe.statuses[REFERENCE]), \
        probe.statuses[REFERENCE][-1:]
    with AnyReader([run_dir / "bag"], default_typestore=ductbot_typestore()) as reader:
        states = [reader.deserialize(raw, conn.msgtype) for conn, _, raw in reader.messages()
                  if conn.topic == topics.REFERENCE_STATE.name]
        clocks = [log_ns for conn, log_ns, _ in reader.messages()
                  if conn.topic == topics.CLOCK.name]
    steps = round(DURATION_S * 1e9 / PERIOD_NS)
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in states] == [
        k * PERIOD_NS for k in range(steps + 1)]
    # the bag holds both clocks, on one timeline within the run's span
    rogue_logged = [t for t in clocks if t % PERIOD_NS]
    assert rogue_logged and max(clocks) <= steps * PERIOD_NS + OFFSET_NS
    assert np.all(np.asarray(rogue_logged) % PERIOD_NS == OFFSET_NS)
