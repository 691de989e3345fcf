"""The recorder: every message lands in a finalised, readable MCAP bag; SIGKILL loss is bounded."""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path
from typing import Any

from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

from ductbot_bringup.bags.bag_files import flushed_messages
from ductbot_bringup.bags.recorder import report_path
from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import ProcessGroup, wait_until

from conftest import python_argv

HERE = Path(__file__).resolve().parent
N = 3000


def start_recorder(processes: ProcessGroup, env: dict[str, str], bag: Path,
                   *extra: str) -> Any:
    argv = [sys.executable, "-m", "ductbot_bringup.bags.recorder", "--out", str(bag),
            "--topics", "/wheel_torques", *extra]
    return processes.start("recorder", argv, env, log_path=bag.parent / "recorder.log")


def start_burst(processes: ProcessGroup, env: dict[str, str], log: Path,
                period_s: float = 0.0) -> Any:
    return processes.start("burst", python_argv(HERE / "burst_publisher.py", "/wheel_torques",
                                                str(N), str(period_s)), env, log_path=log)


def test_sigint_finalises_a_bag_with_every_message(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    recorder = start_recorder(processes, ros_env, bag)
    log = tmp_path / "burst.log"
    start_burst(processes, ros_env, log)
    assert wait_until(lambda: log.exists() and "ACKED" in log.read_text(), 60.0), log.read_text()
    assert f"ACKED {N}" in log.read_text()
    recorder.popen.send_signal(signal.SIGINT)
    assert processes.stop(recorder, grace_s=20.0) == 0, (tmp_path / "recorder.log").read_text()

    assert (bag / "metadata.yaml").is_file()
    with AnyReader([bag], default_typestore=ductbot_typestore()) as reader:
        rows = [(c.topic, t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages()]
        qos = reader.connections[0].ext.offered_qos_profiles
    assert len(rows) == N
    assert [round(m.left_nm / 0.001) for _, _, m in rows] == list(range(N))
    # log time = header stamp (k ms)
    assert [t for _, t, _ in rows] == [k * 1_000_000 for k in range(N)]
    assert qos and qos[0].reliability.name == "RELIABLE"
    with open(next(bag.glob("*.mcap")), "rb") as f:
        assert sum(1 for _ in read_ros2_messages(f)) == N
    report = json.loads(report_path(bag).read_text())
    assert report["messages"]["/wheel_torques"] == N
    assert report["lost_total"] == 0


def test_sigkill_loses_at_most_the_open_chunk(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    recorder = start_recorder(processes, ros_env, bag, "--flush-period-s", "0.2")
    log = tmp_path / "burst.log"
    start_burst(processes, ros_env, log)
    assert wait_until(lambda: log.exists() and "ACKED" in log.read_text(), 60.0)
    mcap_file = next(bag.glob("*.mcap"))
    # Readiness by observation: wait until a flush made the messages durable, then SIGKILL.
    assert wait_until(lambda: flushed_messages(mcap_file) == N, 30.0)
    recorder.popen.send_signal(signal.SIGKILL)
    processes.stop(recorder)
    assert not (bag / "metadata.yaml").exists()
    assert flushed_messages(mcap_file) == N


def test_split_by_duration_gives_complete_parts_holding_every_message(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    recorder = start_recorder(processes, ros_env, bag, "--split-duration-s", "0.5",
                              "--flush-period-s", "0.1")
    log = tmp_path / "burst.log"
    start_burst(processes, ros_env, log, period_s=0.0005)  # >= 1.5 s of traffic
    assert wait_until(lambda: log.exists() and "ACKED" in log.read_text(), 60.0)
    recorder.popen.send_signal(signal.SIGINT)
    assert processes.stop(recorder, grace_s=20.0) == 0
    parts = sorted(bag.glob("part_*"))
    assert len(parts) >= 2
    values = []
    for part in parts:
        assert (part / "metadata.yaml").is_file()
        with AnyReader([part], default_typestore=ductbot_typestore()) as reader:
            values += [round(reader.deserialize(raw, c.msgtype).left_nm / 0.001)
                       for c, _, raw in reader.messages()]
    assert values == list(range(N))
    assert json.loads(report_path(bag).read_text())["lost_total"] == 0
