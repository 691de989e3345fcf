"""The Fast DDS profile of ros_environment (graph/fastdds_profile.xml): a reliable writer's
samples are acknowledged within a fraction of a second even on a slow topic. Fast DDS's
default heartbeat period is 3 s and a reader acknowledges on a heartbeat, so a node's last
/diagnostics status (1 Hz) was acknowledged up to 3 s after it was sent, and each node's
orderly stop waited its 2 s ack timeout (ductbot_control.ros.lifecycle) for it: 4.4-6.3 s
for the 4 nodes of a run at load 6-9, 0.6-0.7 s with the profile."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from ductbot_bringup.graph.processes import (
    FASTDDS_PROFILE,
    FASTDDS_PROFILE_ENV,
    ProcessGroup,
    ros_environment,
    wait_until,
)

from conftest import HERE
from discovery import spin_until

SAMPLES = 5
# well under the default 3 s heartbeat period, far over the profile's 0.1 s on 2 loaded cores
ACK_TIMEOUT_S = 1.5


def test_ros_environment_names_the_profile_unless_the_caller_named_one() -> None:
    env = ros_environment(3, base={})
    assert env[FASTDDS_PROFILE_ENV] == str(FASTDDS_PROFILE) and FASTDDS_PROFILE.is_file()
    own = ros_environment(3, base={FASTDDS_PROFILE_ENV: "/etc/my_profile.xml"})
    assert own[FASTDDS_PROFILE_ENV] == "/etc/my_profile.xml"


def test_each_sample_of_a_slow_reliable_topic_is_acknowledged_promptly(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    """One sample at a time, each after the previous one was acknowledged: without the
    profile, every one after the first waits for the next 3 s heartbeat."""
    from diagnostic_msgs.msg import DiagnosticArray

    from ductbot_control.ros import topics
    from ductbot_control.ros.qos import qos_for

    ros_node.create_subscription(DiagnosticArray, "/ack_check", lambda msg: None,
                                 qos_for(topics.DIAGNOSTICS))
    log = tmp_path / "writer.log"
    writer = processes.start("ack_writer", [sys.executable, str(HERE / "ack_writer.py"),
                                            "/ack_check", str(SAMPLES), str(ACK_TIMEOUT_S)],
                             ros_env, log_path=log)
    assert spin_until(ros_node, lambda: writer.poll() is not None, 60.0), log.read_text()
    assert wait_until(lambda: "ACKS" in log.read_text(), 5.0), log.read_text()
    line = next(ln for ln in log.read_text().splitlines() if ln.startswith("ACKS"))
    assert line.split()[1:] == ["1"] * SAMPLES, line
