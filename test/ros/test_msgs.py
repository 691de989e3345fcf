"""ductbot_msgs: every type round-trips through CDR and crosses a process boundary over DDS."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from ductbot_bringup.graph.processes import ProcessGroup

from conftest import python_argv
from discovery import spin_until, wait_for_publishers
from msg_samples import DUCTBOT_TYPES, message_class, messages_equal, sample_message

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("type_name", DUCTBOT_TYPES)
def test_serialize_round_trip(type_name: str) -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    cls = message_class(f"ductbot_msgs/msg/{type_name}")
    original = sample_message(cls, seed=3.0)
    decoded = deserialize_message(serialize_message(original), cls)
    assert messages_equal(decoded, original)
    assert not messages_equal(decoded, sample_message(cls, seed=4.0))


def test_received_intact_from_another_process(
    ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path
) -> None:
    from peer_publisher import LATCHED

    type_names = [f"ductbot_msgs/msg/{t}" for t in DUCTBOT_TYPES]
    received: dict[str, Any] = {}
    for type_name in type_names:
        cls = message_class(type_name)
        short = type_name.split("/")[-1]
        ros_node.create_subscription(
            cls, f"/xproc/{short}", lambda msg, short=short: received.setdefault(short, msg),
            LATCHED)
    peer = processes.start("peer", python_argv(HERE / "peer_publisher.py", "/xproc", *type_names),
                           ros_env, log_path=tmp_path / "peer.log")
    for t in DUCTBOT_TYPES:
        assert wait_for_publishers(ros_node, f"/xproc/{t}", timeout_s=20.0), (
            f"no publisher for /xproc/{t} discovered; peer log:\n"
            + (tmp_path / "peer.log").read_text())
    assert spin_until(ros_node, lambda: len(received) == len(DUCTBOT_TYPES), timeout_s=20.0), (
        f"received only {sorted(received)}")
    assert peer.poll() is None, "peer exited early"
    for t in DUCTBOT_TYPES:
        assert messages_equal(received[t], sample_message(message_class(f"ductbot_msgs/msg/{t}")))


def test_the_vendored_tf2_msgs_has_jazzys_type_hash(ros_node: Any) -> None:
    """vendor/tf2_msgs: /tf's type as RViz, Foxglove and tf2 know it (rosbags bundles Jazzy's
    definitions: an independent source of the hash)."""
    from rosbags.typesys import Stores, get_typestore
    from tf2_msgs.msg import TFMessage

    ros_node.create_publisher(TFMessage, "/hash_probe/tf", 1)
    (info,) = ros_node.get_publishers_info_by_topic("/hash_probe/tf")
    expected = get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage")
    assert str(info.topic_type_hash) == expected
