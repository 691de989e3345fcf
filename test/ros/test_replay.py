"""Replay: republished bytes equal the bag's, /clock follows the log time, a replay re-recorded
by our recorder yields the same messages, bad input exits 2; recover after SIGKILLing the
recorder mid-run."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Any

import pytest
from rosbags.highlevel import AnyReader

from ductbot_bringup.graph.processes import ProcessGroup, wait_until

from discovery import spin_until

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "core"))
from bag_samples import ALL_TOPICS, synthetic_series, write_bag  # noqa: E402

N = 40  # samples of 0.1 s each: 4 s of log time, replayed at rate 4


def pad4(raw: bytes) -> bytes:
    """CDR bytes as DDS delivers them: zero-padded to a multiple of 4 (rosbags does not pad)."""
    return raw + b"\0" * (-len(raw) % 4)


def _bag_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """topic -> [(log time, padded CDR bytes)] in log-time order."""
    out: dict[str, list[tuple[int, bytes]]] = {}
    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, pad4(bytes(raw))))
    return out


def _replay_argv(bag: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "ductbot_bringup.cli.main", "replay", str(bag), "--rate", "4",
            "--wait-for-subscribers", "30", *extra]


def test_replay_matches_the_bag_live_and_rerecorded(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    """Live subscribers get the bag's bytes and /clock its log times; our recorder, recording
    the replay, writes a bag with the same messages (bytes and log times)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from ductbot_control.ros.qos import message_class

    bag = write_bag(tmp_path / "bag", synthetic_series(N))
    expected = _bag_messages(bag)
    recorded = tmp_path / "recorded"
    recorder = processes.start(
        "recorder", [sys.executable, "-m", "ductbot_bringup.bags.recorder", "--out", str(recorded),
                     "--topics", "/clock", *ALL_TOPICS], ros_env,
        log_path=tmp_path / "recorder.log")
    received: dict[str, list[bytes]] = {t: [] for t in ALL_TOPICS}
    clocks: list[int] = []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
    for topic in ALL_TOPICS:
        ros_node.create_subscription(message_class(types[topic]), topic,
                                     lambda data, topic=topic: received[topic].append(data),
                                     qos, raw=True)
    ros_node.create_subscription(
        Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), qos)
    assert spin_until(ros_node, lambda: all(ros_node.count_subscribers(t) >= 2
                                            for t in ("/clock", *ALL_TOPICS)), timeout_s=30.0), (
        (tmp_path / "recorder.log").read_text())
    player = processes.start("replay", _replay_argv(bag, "--clock", "--min-subscribers", "2"),
                             ros_env,
                             log_path=tmp_path / "replay.log")
    log_times = sorted({t for msgs in expected.values() for t, _ in msgs})
    done = spin_until(ros_node, lambda: len(clocks) == len(log_times) and all(
        len(received[t]) == len(expected[t]) for t in ALL_TOPICS), timeout_s=60.0)
    assert done, ({t: len(v) for t, v in received.items()}, len(clocks),
                  (tmp_path / "replay.log").read_text())
    assert wait_until(lambda: player.poll() is not None, timeout_s=30.0)
    assert player.poll() == 0, (tmp_path / "replay.log").read_text()
    for topic in ALL_TOPICS:
        assert received[topic] == [raw for _, raw in expected[topic]], topic
    assert clocks == log_times

    recorder.popen.send_signal(signal.SIGINT)
    assert wait_until(lambda: recorder.poll() is not None, timeout_s=30.0)
    assert recorder.poll() == 0, (tmp_path / "recorder.log").read_text()
    rerecorded = _bag_messages(recorded)
    assert [t for t, _ in rerecorded.pop("/clock")] == log_times  # Clock's log time: its stamp
    assert rerecorded == expected


def test_replay_bad_input_exits_2_with_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from ductbot_bringup.cli.main import main

    cases = {"no such file": [str(tmp_path / "nope")],
             "rate must be": [str(tmp_path), "--rate", "0"]}
    for needle, argv in cases.items():
        assert main(["replay", *argv]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err


def _intact_counts(mcap: Path) -> dict[int, int]:
    """channel id -> messages in the completed chunks of a (growing) MCAP file."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    counts: dict[int, int] = {}
    if not mcap.exists():
        return counts
    with mcap.open("rb") as fh:
        try:
            for record in StreamReader(fh).records:
                if isinstance(record, Message):
                    counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
        except Exception:  # the cut at the end of a file being written
            pass
    return counts


def test_recover_after_sigkilling_the_recorder_mid_run(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    from ductbot_bringup.bags.recover import recover

    bag = write_bag(tmp_path / "bag", synthetic_series(200))  # 20 s log time, 2.5 s at rate 8
    recorded = tmp_path / "killed"
    recorder = processes.start(
        "recorder", [sys.executable, "-m", "ductbot_bringup.bags.recorder", "--out", str(recorded),
                     "--flush-period-s", "0.3", "--topics", *ALL_TOPICS], ros_env,
        log_path=tmp_path / "recorder.log")
    assert spin_until(ros_node, lambda: all(ros_node.count_subscribers(t) >= 1
                                            for t in ALL_TOPICS), timeout_s=30.0)
    player = processes.start("replay", [*_replay_argv(bag), "--rate", "8"], ros_env,
                             log_path=tmp_path / "replay.log")
    mcap = recorded / f"{recorded.name}.mcap"
    assert wait_until(lambda: sum(_intact_counts(mcap).values()) >= 200, timeout_s=60.0)
    assert player.poll() is None, "the replay finished before the kill: not mid-run"
    flushed = sum(_intact_counts(mcap).values())
    recorder.popen.send_signal(signal.SIGKILL)
    assert wait_until(lambda: recorder.poll() is not None, timeout_s=10.0)

    result = recover(recorded)
    assert result.messages_saved >= flushed  # every completed chunk came back
    # the loss is bounded by the recorder's own last flush note (no file times)
    note = result.last_flush
    assert note is not None and note.flush_period_s == 0.3
    assert result.messages_saved >= note.messages_written  # all it had made durable
    # log time advanced between the last two notes (unknown if only one had messages yet)
    assert result.pace is None or result.pace > 0.0
    assert "at most its flush period (0.3 s of wall time)" in result.summary()
    original = _bag_messages(bag)
    saved = _bag_messages(result.output)  # opens with rosbags ...
    for topic, messages in saved.items():
        assert messages == original[topic][: len(messages)], topic  # intact, in order
    from mcap.reader import make_reader

    (out_mcap,) = result.output.glob("*.mcap")
    with out_mcap.open("rb") as fh:  # ... and with the mcap reader (footer, summary)
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == result.messages_saved



def _profile(deadline: tuple[int, int] = (0, 0), liveliness: int = 1,
             lease: tuple[int, int] = (2147483647, 4294967295), reliable: bool = True) -> Any:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    return Qos(QosHistory.KEEP_LAST, 10,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.VOLATILE, QosTime(*deadline), QosTime(1, 500_000_000),
               QosLiveliness(liveliness), QosTime(*lease), False)


def test_replay_offers_the_recorded_deadline_lifespan_and_liveliness_when_uniform() -> None:
    from rclpy.qos import LivelinessPolicy, ReliabilityPolicy

    from ductbot_bringup.bags.replay import qos_from_bag

    uniform = [_profile((0, 100_000_000), 3, (2, 0))] * 2
    qos = qos_from_bag("/x", uniform)
    assert qos.deadline.nanoseconds == 100_000_000
    assert qos.lifespan.nanoseconds == 1_500_000_000
    assert qos.liveliness == LivelinessPolicy.MANUAL_BY_TOPIC
    assert qos.liveliness_lease_duration.nanoseconds == 2_000_000_000
    # mixed offers: the default (unspecified) deadline and liveliness, as ros2 bag play falls
    # back; reliability is combined as before (best effort if any publisher was)
    mixed = qos_from_bag("/x", [_profile((0, 100_000_000), 1), _profile((1, 0), 3, reliable=False)])
    assert mixed.deadline.nanoseconds == 0
    assert mixed.liveliness == LivelinessPolicy.SYSTEM_DEFAULT
    assert mixed.lifespan.nanoseconds == 1_500_000_000  # both offered the same
    assert mixed.reliability == ReliabilityPolicy.BEST_EFFORT
    # rosbag2's spelling of "infinite" stays the rclpy default
    assert qos_from_bag("/x", [_profile()]).liveliness_lease_duration.nanoseconds == 0
