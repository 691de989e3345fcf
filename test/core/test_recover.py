"""Recover: a SIGKILLed writer's completed chunks come back in a bag both readers open."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from bag_samples import ALL_TOPICS, synthetic_series, typestore, write_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from numpy.testing import assert_array_equal
from rosbags.highlevel import AnyReader
from rosbags.interfaces import ConnectionExtRosbag2, QosDurability, QosReliability
from rosbags.rosbag2 import StoragePlugin

from ductbot_bringup.bags.bag_files import BagError, resolve_bag
from ductbot_bringup.bags.reader import read_bag
from ductbot_bringup.bags.recover import recover
from ductbot_bringup.cli import recover as verb_recover

HERE = Path(__file__).resolve().parent
CHUNKS, PER_CHUNK = 4, 50


def _x(odometry: Any) -> float:
    return float(odometry.pose.pose.position.x)


def _killed_recording(tmp_path: Path, storage: str = "mcap") -> Path:
    bag = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), *sys.path])}
    peer = subprocess.Popen([sys.executable, str(HERE / "bag_writer_peer.py"), str(bag),
                             str(CHUNKS), str(PER_CHUNK), storage], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        assert peer.stdout is not None
        line = peer.stdout.readline()
        assert line.split() == ["READY", str(CHUNKS * PER_CHUNK)], line
        peer.send_signal(signal.SIGKILL)
        peer.wait(timeout=10)
    finally:
        if peer.poll() is None:
            peer.kill()
            peer.wait()
    return bag


def assert_rescued_odometry(output: Path) -> None:
    """The durable messages x = 0 .. CHUNKS * PER_CHUNK - 1 of the peer, with their QoS, read
    back by rosbags and by mcap."""
    with AnyReader([output]) as reader:
        (conn,) = reader.connections
        xs = [_x(reader.deserialize(raw, conn.msgtype)) for _, _, raw in reader.messages()]
        assert isinstance(conn.ext, ConnectionExtRosbag2)
        (qos,) = conn.ext.offered_qos_profiles
    assert_array_equal(xs, np.arange(CHUNKS * PER_CHUNK))
    assert qos.reliability == QosReliability.RELIABLE
    assert qos.durability == QosDurability.VOLATILE
    (mcap,) = output.glob("*.mcap")
    with mcap.open("rb") as fh:
        mcap_reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = [_x(m) for *_, m in mcap_reader.iter_decoded_messages()]
    assert_array_equal(decoded, np.arange(CHUNKS * PER_CHUNK))


def test_recover_after_sigkill_saves_every_completed_chunk(tmp_path: Path) -> None:
    bag = _killed_recording(tmp_path)
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="ductbot recover"):
        resolve_bag(bag)

    result = recover(bag, tmp_path / "rescued")
    assert result.messages_saved == CHUNKS * PER_CHUNK
    assert result.per_topic == {"/odom": CHUNKS * PER_CHUNK}
    assert result.damage  # the open chunk never reached the disk: nothing else to discard
    assert result.start_ns == 1_000_000 and result.end_ns == CHUNKS * PER_CHUNK * 1_000_000
    assert result.last_flush is None and result.lost_log_bound_s is None  # not our recorder
    assert "unknown (the bag holds no flush notes" in result.summary()

    assert_rescued_odometry(result.output)
    meta = yaml.safe_load((result.output / "metadata.yaml").read_text())
    assert meta["rosbag2_bagfile_information"]["message_count"] == CHUNKS * PER_CHUNK


def test_recover_of_a_killed_sqlite3_bag_saves_every_committed_transaction(
        tmp_path: Path) -> None:
    bag = _killed_recording(tmp_path, "sqlite3")
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagError, match="ductbot recover"):
        resolve_bag(bag)
    source = {p.name: p.read_bytes() for p in bag.iterdir()}

    result = recover(bag, tmp_path / "rescued")
    assert result.per_topic == {"/odom": CHUNKS * PER_CHUNK}  # the open transaction is lost
    assert "metadata.yaml" in result.damage
    assert result.start_ns == 1_000_000 and result.end_ns == CHUNKS * PER_CHUNK * 1_000_000
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == source  # source untouched
    assert_rescued_odometry(result.output)


def test_recover_of_an_intact_sqlite3_bag_copies_everything(tmp_path: Path) -> None:
    series = synthetic_series(30)
    bag = write_bag(tmp_path / "bag", series, storage=StoragePlugin.SQLITE3)
    result = recover(bag, tmp_path / "copy")
    assert result.damage == "" and result.messages_saved == len(ALL_TOPICS) * 30
    copied = read_bag(result.output).series
    for name, values in series.items():
        np.testing.assert_allclose(copied[name], values, atol=1e-6, err_msg=name)


def test_recover_of_an_intact_bag_copies_everything(tmp_path: Path) -> None:
    series = synthetic_series(40)
    result = recover(write_bag(tmp_path / "bag", series), tmp_path / "copy")
    assert result.damage == "" and result.discarded_bytes == 0
    assert result.messages_saved == len(ALL_TOPICS) * 40
    copied = read_bag(result.output).series
    for name, values in series.items():
        np.testing.assert_allclose(copied[name], values, atol=1e-6, err_msg=name)


def test_recovered_messages_of_a_cut_file_are_a_growing_prefix(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "bag", synthetic_series(2500), topics=["/odom", "/wheel_torques"])
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    with AnyReader([bag]) as reader:
        original = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    counts = []
    for k, fraction in enumerate((0.2, 0.6, 0.95)):  # ~2 chunks of 1 MiB in the file
        cut = tmp_path / f"cut{k}"
        cut.mkdir()
        (cut / "cut.mcap").write_bytes(data[: int(len(data) * fraction)])
        result = recover(cut)
        assert result.output == tmp_path / f"cut{k}_recovered"
        with AnyReader([result.output]) as reader:
            got = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
        assert got == original[: len(got)]
        counts.append(len(got))
    assert counts[0] <= counts[1] <= counts[2] < len(original) and counts[1] > 0


def test_recover_bad_inputs_exit_2_with_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = tmp_path / "x.mcap"
    text.write_text("not mcap")
    bag = write_bag(tmp_path / "bag", synthetic_series(3))
    (tmp_path / "bag_recovered").mkdir()
    empty = tmp_path / "empty"
    empty.mkdir()
    unwritten = tmp_path / "unwritten"  # its writer was killed before writing a byte
    unwritten.mkdir()
    (unwritten / "unwritten.mcap").write_bytes(b"")
    cases = {tmp_path / "nope": "no such file", text: "not an MCAP or sqlite3 file",
             bag: "already exists", empty: "no .mcap or .db3 file",
             unwritten: "empty (0 bytes): its writer died before writing anything"}
    for path, needle in cases.items():
        code = verb_recover.run(argparse.Namespace(bag=path, out=None))
        err = capsys.readouterr().err
        assert code == 2 and needle in err and err.count("\n") == 1, (path, err)


def _clock_msg(t_ns: int) -> bytes:
    from bag_samples import make

    store = typestore()
    stamp = make(store, "builtin_interfaces/msg/Time", sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return bytes(store.serialize_cdr(make(store, "rosgraph_msgs/msg/Clock", clock=stamp),
                                     "rosgraph_msgs/msg/Clock"))


def _snapshot_of_a_live_recording(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """What a SIGKILL leaves of a recording on sim time at 0.1 log s per wall s, flushed
    every 1 s (wall clock faked): 100 /clock messages per flush, two flushes, 50 more in the
    open chunk (in memory: lost). The file is copied while the writer is still open."""
    from ductbot_bringup.bags import writer as writer_module

    wall = iter([1_000 * 10**9, 1_001 * 10**9])
    monkeypatch.setattr(writer_module.time, "time_ns", lambda: next(wall))
    writer = writer_module.BagWriter(tmp_path / "live")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for k in range(250):
        writer.write("/clock", _clock_msg(k * 1_000_000), receive_time_ns=0)  # 1 ms apart
        if k in (99, 199):
            writer.flush(1.0)
    snapshot = tmp_path / "snapshot"
    snapshot.mkdir()
    (snapshot / "snapshot.mcap").write_bytes(next((tmp_path / "live").glob("*.mcap")).read_bytes())
    return snapshot


def test_the_loss_is_bounded_by_the_recorders_last_flush_note_not_file_times(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    snapshot = _snapshot_of_a_live_recording(tmp_path, monkeypatch)
    mcap = next(snapshot.glob("*.mcap"))
    summaries = []
    for mtime in (0, 4_000_000_000):  # 1970 and 2096: a copy's times say nothing
        os.utime(mcap, (mtime, mtime))
        result = recover(snapshot, tmp_path / f"rescued{mtime}")
        assert result.messages_saved == 200 and result.discarded_bytes >= 0
        note = result.last_flush
        assert note is not None and note.messages_written == 200
        assert note.last_log_time_ns == 199 * 1_000_000 and note.flush_period_s == 1.0
        assert result.pace == pytest.approx(0.1)  # 100 ms of log time in 1 s of wall time
        assert result.lost_log_bound_s == pytest.approx(0.1)  # truth: 50 ms lost
        summaries.append(result.summary().replace(str(result.output), "OUT"))
    assert summaries[0] == summaries[1]
    assert "at most its flush period (1 s of wall time)" in summaries[0]
    assert "at most ~0.100 s of log time" in summaries[0]
    assert "saved log time 0.000 s .. 0.199 s" in summaries[0]


def test_a_bag_killed_right_after_it_was_created_recovers_empty(tmp_path: Path) -> None:
    from ductbot_bringup.bags.writer import BagWriter

    BagWriter(tmp_path / "new").add_topic("/clock", "rosgraph_msgs/msg/Clock")  # never closed
    snapshot = tmp_path / "snapshot"
    snapshot.mkdir()
    (snapshot / "snapshot.mcap").write_bytes(next((tmp_path / "new").glob("*.mcap")).read_bytes())
    result = recover(snapshot)  # the header reached the disk at creation
    assert result.messages_saved == 0 and result.damage and result.discarded_bytes == 0
