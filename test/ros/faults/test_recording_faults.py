"""Faults around recording, with real processes over DDS on loopback: hostile stamps, a stop
during start-up, a SIGKILLed supervisor, a full disk, recovering a live bag, a damaged bag."""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from ductbot_bringup.bags.bag_files import flushed_messages
from ductbot_bringup.bags.recorder import report_path
from ductbot_bringup.cli.main import main
from ductbot_bringup.graph.processes import (
    ManagedProcess,
    ProcessGroup,
    wait_for_exits,
    wait_until,
)
from ductbot_control.ros.topics import GRAPH_TOPICS, WHEEL_TORQUES

from conftest import HERE as ROS_TESTS
from discovery import spin_until


def start_recorder(processes: ProcessGroup, env: dict[str, str], bag: Path,
                   *extra: str, prefix: tuple[str, ...] = ()) -> ManagedProcess:
    argv = [sys.executable, *prefix, "-m", "ductbot_bringup.bags.recorder", "--out", str(bag),
            *extra]
    return processes.start("recorder", argv, env, log_path=bag.parent / "recorder.log")


def log_of(proc: ManagedProcess) -> str:
    assert proc.log_path is not None
    return proc.log_path.read_text(errors="replace")


def metadata_counts(bag: Path) -> dict[str, int]:
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]}


def torques(sec: int, nanosec: int = 0, left_nm: float = 0.1) -> Any:
    from ductbot_msgs.msg import WheelTorques

    msg = WheelTorques(left_nm=left_nm, right_nm=-left_nm)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return msg


def test_a_negative_stamp_is_recorded_and_counted_not_a_crash(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    from rclpy.duration import Duration

    from ductbot_control.ros.qos import qos_for
    from ductbot_msgs.msg import WheelTorques

    bag = tmp_path / "bag"
    recorder = start_recorder(processes, ros_env, bag, "--topics", WHEEL_TORQUES.name)
    pub = ros_node.create_publisher(WheelTorques, WHEEL_TORQUES.name, qos_for(WHEEL_TORQUES))
    assert spin_until(ros_node, lambda: pub.get_subscription_count() >= 1, 30.0), log_of(recorder)
    sent = [torques(1), torques(-1), torques(2), torques(-2_000_000_000, 5), torques(3)]
    for msg in sent:
        pub.publish(msg)
    assert pub.wait_for_all_acked(Duration(seconds=20))
    assert wait_until(lambda: recorder.poll() is None and flushed_messages(
        next(bag.glob("*.mcap"))) == len(sent), 20.0), log_of(recorder)
    recorder.popen.send_signal(signal.SIGINT)
    assert processes.stop(recorder, grace_s=20.0) == 0, log_of(recorder)
    report = json.loads(report_path(bag).read_text())
    assert report["messages"] == {WHEEL_TORQUES.name: len(sent)}
    assert report["log_time_replaced"] == {WHEEL_TORQUES.name: 2}
    assert metadata_counts(bag) == {WHEEL_TORQUES.name: len(sent)}


def test_a_stop_during_start_up_keeps_every_topic_with_count_zero(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    recorder = start_recorder(processes, ros_env, bag)
    names = [t.name for t in GRAPH_TOPICS]
    # stopped as soon as it subscribed everything, before any message
    assert spin_until(ros_node, lambda: all(ros_node.count_subscribers(t) >= 1 for t in names),
                      30.0), log_of(recorder)
    recorder.popen.send_signal(signal.SIGINT)
    assert processes.stop(recorder, grace_s=20.0) == 0, log_of(recorder)
    assert metadata_counts(bag) == dict.fromkeys(names, 0)


def test_sigkill_of_the_supervisor_leaves_no_orphan_and_a_finalised_bag(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "ductbot_bringup.graph.bringup", "default", "--out", str(out),
            "--domain-id", ros_env["ROS_DOMAIN_ID"], "--quiet", "--duration", "600"]
    supervisor = processes.start("bringup", argv, ros_env, log_path=tmp_path / "bringup.log")

    def stepping() -> bool:  # every node started, and the bag holds flushed steps
        pids = out / "pids.json"
        mcap = next((out / "bag").glob("*.mcap"), None)
        # sim, controller, reference, localizer (`default` runs on it), recorder
        return (pids.is_file() and len(json.loads(pids.read_text())) == 5
                and mcap is not None and flushed_messages(mcap) > 100)

    assert wait_until(stepping, 120.0), (tmp_path / "bringup.log").read_text()
    pids = json.loads((out / "pids.json").read_text())
    supervisor.popen.send_signal(signal.SIGKILL)
    supervisor.popen.wait(timeout=10)
    killed = time.monotonic()

    gone_after, all_gone = wait_for_exits(pids, killed, 15.0)
    assert all_gone, gone_after
    print(f"nodes gone after the supervisor's SIGKILL [s]: {gone_after}")
    assert (out / "bag" / "metadata.yaml").is_file()  # the recorder finalised on SIGTERM


def test_a_full_disk_names_the_recorder_and_the_bag_and_suggests_recover(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    # a 64 KiB file-size limit stands in for a full filesystem (EFBIG instead of ENOSPC)
    limit = ("-c", "import resource, runpy, signal, sys; "
             "resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536)); "
             "signal.signal(signal.SIGXFSZ, signal.SIG_IGN); sys.argv[0] = 'recorder'; "
             "runpy.run_module('ductbot_bringup.bags.recorder', run_name='__main__')")
    recorder = processes.start("recorder", [sys.executable, *limit, "--out", str(bag),
                                            "--topics", WHEEL_TORQUES.name,
                                            "--flush-period-s", "0.1"],
                               ros_env, log_path=tmp_path / "recorder.log")
    processes.start("burst", [sys.executable, str(ROS_TESTS / "burst_publisher.py"),
                              WHEEL_TORQUES.name, "3000"], ros_env,
                    log_path=tmp_path / "burst.log")
    assert wait_until(lambda: recorder.poll() is not None, 60.0), log_of(recorder)
    assert recorder.poll() == 1
    line = next(ln for ln in log_of(recorder).splitlines() if ln.startswith("recorder: error"))
    assert f"cannot write the bag {bag}" in line and f"ductbot recover {bag}" in line
    assert "Traceback" not in log_of(recorder)


def test_recover_refuses_a_bag_whose_writer_is_alive_and_bounds_the_loss_of_a_copy(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    import shutil

    from rclpy.duration import Duration

    from ductbot_bringup.bags.recover import recover
    from ductbot_control.ros.qos import qos_for
    from ductbot_msgs.msg import WheelTorques

    bag = tmp_path / "bag"
    recorder = start_recorder(processes, ros_env, bag, "--topics", WHEEL_TORQUES.name,
                              "--flush-period-s", "0.2")
    pub = ros_node.create_publisher(WheelTorques, WHEEL_TORQUES.name, qos_for(WHEEL_TORQUES))
    assert spin_until(ros_node, lambda: pub.get_subscription_count() >= 1, 30.0), log_of(recorder)
    for sec in range(1, 6):
        pub.publish(torques(sec))
    assert pub.wait_for_all_acked(Duration(seconds=20))
    assert wait_until(lambda: flushed_messages(next(bag.glob("*.mcap"))) == 5, 20.0)
    assert main(["recover", str(bag), "--out", str(tmp_path / "rescued")]) == 2
    err = capsys.readouterr().err
    assert "still being written by process" in err and str(recorder.pid) in err
    assert not (tmp_path / "rescued").exists()
    # a copy taken while it is written has no writer: recovered, the loss bounded by its notes
    shutil.copytree(bag, tmp_path / "copy")
    result = recover(tmp_path / "copy")
    assert result.messages_saved == 5 and result.discarded_bytes >= 0
    assert result.last_flush is not None and result.last_flush.messages_written == 5
    assert result.last_flush.last_log_time_ns == 5 * 10**9  # the stamps of the 5 messages
    assert "at most its flush period (0.2 s of wall time)" in result.summary()


def test_replay_of_a_damaged_bag_is_one_line_and_exit_2(
        tmp_path: Path, ros_env: dict[str, str], capsys: pytest.CaptureFixture[str]) -> None:
    sys.path.append(str(ROS_TESTS.parent / "core"))  # the synthetic-bag helpers
    from bag_samples import damage_middle, synthetic_series, write_bag

    bag = tmp_path / "bag"
    write_bag(bag, synthetic_series(2000, 0.01))
    damage_middle(next(bag.glob("*.mcap")), seed=0)
    assert main(["replay", str(bag), "--rate", "1000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "damaged bag" in err and "ductbot recover" in err, err
