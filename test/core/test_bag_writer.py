"""BagWriter: one clock per bag, hostile stamps, every topic in the metadata (ROS-free)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from bag_samples import header, make
from rosbags.highlevel import AnyReader

from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.bags.writer import FUTURE_TOLERANCE_NS, BagWriter

STORE = ductbot_typestore()
WALL_NS = 1_797_398_580_881_000_000  # a wall-clock receive time (2026)
PERIOD_NS = 10_000_000


def clock(t_ns: int) -> bytes:
    stamp = make(STORE, "builtin_interfaces/msg/Time", sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return bytes(STORE.serialize_cdr(make(STORE, "rosgraph_msgs/msg/Clock", clock=stamp),
                                     "rosgraph_msgs/msg/Clock"))


def torques(sec: int, nanosec: int = 0) -> bytes:
    msg = make(STORE, "ductbot_msgs/msg/WheelTorques", header=header(STORE, 0))
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    return bytes(STORE.serialize_cdr(msg, "ductbot_msgs/msg/WheelTorques"))


def markers() -> bytes:
    return bytes(STORE.serialize_cdr(make(STORE, "visualization_msgs/msg/MarkerArray"),
                                     "visualization_msgs/msg/MarkerArray"))


def sim_bag(path: Path) -> BagWriter:
    writer = BagWriter(path)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.add_topic("/wheel_torques", "ductbot_msgs/msg/WheelTorques")
    writer.add_topic("/duct/markers", "visualization_msgs/msg/MarkerArray")
    return writer


def log_times(path: Path) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {}
    with AnyReader([path], default_typestore=STORE) as reader:
        for conn, t_ns, _ in reader.messages():
            out.setdefault(conn.topic, []).append(t_ns)
    return out


def metadata(path: Path) -> dict[str, Any]:
    info: dict[str, Any] = yaml.safe_load((path / "metadata.yaml").read_text())
    return info["rosbag2_bagfile_information"]


def test_negative_and_future_stamps_are_recorded_at_the_run_clock_and_counted(
        tmp_path: Path) -> None:
    writer = sim_bag(tmp_path / "bag")
    writer.write("/clock", clock(0), WALL_NS)
    writer.write("/clock", clock(5 * PERIOD_NS), WALL_NS)
    writer.write("/wheel_torques", torques(-1), WALL_NS, sequence=1)           # negative
    writer.write("/wheel_torques", torques(3600), WALL_NS, sequence=2)         # 1 h ahead
    writer.write("/wheel_torques", torques(WALL_NS // 10**9), WALL_NS, sequence=3)  # wall clock
    writer.write("/wheel_torques", torques(0, 5 * PERIOD_NS), WALL_NS, sequence=4)  # usable
    report = writer.close()
    assert report["messages"] == {"/clock": 2, "/wheel_torques": 4, "/duct/markers": 0}
    assert report["log_time_replaced"] == {"/wheel_torques": 3}
    assert log_times(tmp_path / "bag")["/wheel_torques"] == [5 * PERIOD_NS] * 4


def test_a_stamp_within_the_tolerance_ahead_of_the_clock_is_kept(tmp_path: Path) -> None:
    writer = sim_bag(tmp_path / "bag")
    writer.write("/clock", clock(PERIOD_NS), WALL_NS)
    writer.write("/wheel_torques", torques(*divmod(PERIOD_NS + FUTURE_TOLERANCE_NS, 10**9)),
                 WALL_NS)
    writer.close()
    assert log_times(tmp_path / "bag")["/wheel_torques"] == [PERIOD_NS + FUTURE_TOLERANCE_NS]


def test_a_latched_message_before_the_first_step_is_logged_on_the_sim_clock(
        tmp_path: Path) -> None:
    writer = sim_bag(tmp_path / "bag")
    writer.write("/duct/markers", markers(), WALL_NS)  # before anything fixed the timeline
    for k in range(1, 101):
        writer.write("/clock", clock(k * PERIOD_NS), WALL_NS + k)
    writer.write("/duct/markers", markers(), WALL_NS + 200)  # a re-publication mid-run
    writer.close()
    times = log_times(tmp_path / "bag")
    assert times["/duct/markers"] == [PERIOD_NS, 100 * PERIOD_NS]
    info = metadata(tmp_path / "bag")
    assert info["starting_time"]["nanoseconds_since_epoch"] == PERIOD_NS
    assert info["duration"]["nanoseconds"] == 99 * PERIOD_NS
    assert info["ros_distro"] == "jazzy"


def test_without_any_stamp_messages_keep_their_receive_time(tmp_path: Path) -> None:
    writer = sim_bag(tmp_path / "bag")
    writer.write("/duct/markers", markers(), WALL_NS)
    writer.write("/duct/markers", markers(), WALL_NS + 7)
    writer.close()
    assert log_times(tmp_path / "bag")["/duct/markers"] == [WALL_NS, WALL_NS + 7]


def test_a_truncated_payload_is_recorded_and_counted(tmp_path: Path) -> None:
    writer = sim_bag(tmp_path / "bag")
    writer.write("/clock", clock(PERIOD_NS), WALL_NS)
    writer.write("/wheel_torques", b"\x00\x01\x00\x00\x01", WALL_NS)
    report = writer.close()
    assert report["log_time_replaced"] == {"/wheel_torques": 1}
    assert log_times(tmp_path / "bag")["/wheel_torques"] == [PERIOD_NS]


def test_every_registered_topic_is_in_the_metadata_with_its_count(tmp_path: Path) -> None:
    writer = sim_bag(tmp_path / "bag")
    writer.write("/clock", clock(PERIOD_NS), WALL_NS)
    writer.close()
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in metadata(tmp_path / "bag")["topics_with_message_count"]}
    assert counts == {"/clock": 1, "/wheel_torques": 0, "/duct/markers": 0}
