"""1,000 messages of randomised bad content on the command and odometry topics: the simulator
(realtime) and the controller stay alive, count every message as a rejection, apply only
finite torque within the limit, and the recorder's bag of it all is finalised and readable."""

from __future__ import annotations

import json
import math
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np
from rclpy.duration import Duration
from rosbags.highlevel import AnyReader

from ductbot_bringup.bags.recorder import report_path
from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import ManagedProcess, ProcessGroup

from conftest import HERE as ROS_TESTS
from conftest import SimProbe
from discovery import spin_until

N = 1000  # each subscription queue holds 1000: nothing can be lost in between
INSTALL = ROS_TESTS.parents[1] / "install"
HOSTILE_ODOM = "/hostile/odom"
BAD_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5.0, -0.96)


def node(processes: ProcessGroup, env: dict[str, str], log_dir: Path, package: str, name: str,
         *params: str, remap: tuple[str, ...] = ()) -> ManagedProcess:
    argv = [str(INSTALL / package / "lib" / package / name), "--ros-args"]
    for param in params:
        argv += ["-p", param]
    for rule in remap:
        argv += ["-r", rule]
    return processes.start(name, argv, env, log_path=log_dir / f"{name}.log")


def bad_command(rng: np.random.Generator, now_ns: int) -> Any:
    """Finite-in-range torque with a bad stamp, or a bad torque: never acceptable."""
    from ductbot_msgs.msg import WheelTorques

    msg = WheelTorques()
    msg.header.frame_id = rng.choice(["", "odom", "base_link", "x" * 300])
    good = (float(rng.uniform(-0.9, 0.9)), float(rng.uniform(-0.9, 0.9)))
    stamps = (-1_000_000_000, now_ns + 3_600_000_000_000, 1_797_398_580_881_000_000,
              max(0, now_ns - 10**9))
    if rng.uniform() < 0.5:
        msg.left_nm, msg.right_nm = good
        stamp = int(rng.choice(stamps))
    else:
        bad = float(rng.choice(BAD_FLOATS))
        msg.left_nm, msg.right_nm = (bad, good[1]) if rng.uniform() < 0.5 else (good[0], bad)
        stamp = int(rng.choice((*stamps, now_ns)))
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp // 10**9, stamp % 10**9
    return msg


def bad_odometry(rng: np.random.Generator) -> Any:
    """Non-finite somewhere, or a negative stamp: never usable."""
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.frame_id = rng.choice(["", "map", "odom"])
    msg.child_frame_id = "base_link"
    msg.pose.pose.orientation.w = 1.0
    if rng.uniform() < 0.5:
        msg.header.stamp.sec = int(rng.integers(-2**31, 0))
    else:
        msg.header.stamp.sec = int(rng.integers(0, 2**31))
        field = rng.choice(["position.x", "position.y", "orientation.z", "orientation.w"])
        holder = msg.pose.pose.position if field.startswith("position") else \
            msg.pose.pose.orientation
        setattr(holder, field.split(".")[1], float(rng.choice(BAD_FLOATS[:3])))
    return msg


def test_random_bad_content_is_counted_and_never_applied(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: Any, tmp_path: Path) -> None:
    import ductbot_control.ros.topics as topics
    from ductbot_control.ros.qos import message_class, qos_for

    probe = SimProbe(ros_node, ["platform_sim: command", "tracking_controller"])
    statuses = probe.statuses
    bag = tmp_path / "bag"
    recorder = processes.start("recorder", [sys.executable, "-m", "ductbot_bringup.bags.recorder",
                                            "--out", str(bag), "--topics", "/wheel_torques",
                                            "/odom", "/clock"], ros_env,
                               log_path=tmp_path / "recorder.log")
    sim = node(processes, ros_env, tmp_path, "ductbot_sim", "platform_sim", "time_mode:=realtime",
               "required_subscribers.odom:=0", "required_subscribers.diagnostics:=1")
    node(processes, ros_env, tmp_path, "ductbot_control", "reference_publisher")
    # the controller on topics of its own: only the hostile odometry reaches it, and its
    # zero-torque answers do not reach the simulator
    controller = node(processes, ros_env, tmp_path, "ductbot_control", "tracking_controller",
                      "required_subscribers.torques:=0",
                      remap=(f"{topics.ODOM.name}:={HOSTILE_ODOM}",
                             f"{topics.WHEEL_TORQUES.name}:=/hostile/wheel_torques"))
    cmd_pub = ros_node.create_publisher(message_class(topics.WHEEL_TORQUES.type_name),
                                        topics.WHEEL_TORQUES.name, qos_for(topics.WHEEL_TORQUES))
    odom_pub = ros_node.create_publisher(message_class(topics.ODOM.type_name), HOSTILE_ODOM,
                                         qos_for(topics.ODOM))
    # the sim has stepped a while, the recorder reads the commands, the controller subscribed
    # its odometry (it has the reference)
    assert spin_until(ros_node, lambda: probe.clock_ns > 2e9 and cmd_pub.get_subscription_count()
                      >= 2 and odom_pub.get_subscription_count() >= 1, 60.0), \
        (tmp_path / "platform_sim.log").read_text()
    rng = np.random.default_rng(14)
    for _ in range(N):
        cmd_pub.publish(bad_command(rng, probe.clock_ns))
        odom_pub.publish(bad_odometry(rng))
    assert cmd_pub.wait_for_all_acked(Duration(seconds=30))
    assert odom_pub.wait_for_all_acked(Duration(seconds=30))

    def total(v: dict[str, str], keys: tuple[str, ...]) -> int:
        return sum(int(v[k]) for k in keys)

    # the random frame ids (the contract's among them): each message counted once, by its
    # first fault
    sim_keys = ("rejected_frame", "rejected_nonfinite", "rejected_out_of_range",
                "rejected_stale", "rejected_future")
    ctl_keys = ("rejected_frame", "rejected_nonfinite", "rejected_stale", "rejected_future")
    assert spin_until(ros_node, lambda: any(
        total(v, sim_keys) >= N for v in statuses["platform_sim: command"]) and any(
        total(v, ctl_keys) >= N for v in statuses["tracking_controller"]), 60.0), (
        statuses["platform_sim: command"][-1:], statuses["tracking_controller"][-1:])
    sim_v, ctl_v = statuses["platform_sim: command"][-1], statuses["tracking_controller"][-1]
    assert total(sim_v, sim_keys) == N, sim_v  # only this test publishes commands
    assert total(ctl_v, ctl_keys) == N and ctl_v["answered"] == "0", ctl_v
    assert int(sim_v["rejected_frame"]) > 0 and int(ctl_v["rejected_frame"]) > 0
    assert probe.applied and all(a == (0.0, 0.0) for a in probe.applied)  # nothing valid ever came
    assert sim.poll() is None and controller.poll() is None and recorder.poll() is None
    recorder.popen.send_signal(signal.SIGINT)
    assert processes.stop(recorder, grace_s=20.0) == 0, (tmp_path / "recorder.log").read_text()
    with AnyReader([bag], default_typestore=ductbot_typestore()) as reader:
        counts: dict[str, int] = {}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    assert counts["/wheel_torques"] == N and counts["/odom"] > 0
    report = json.loads(report_path(bag).read_text())
    assert report["log_time_replaced"]["/wheel_torques"] > 0
