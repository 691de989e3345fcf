"""Randomised bad content on every topic the nodes of a live `ductbot run` subscribe: the
simulator's /wheel_torques, the controller's /brush/state and /reference/trajectory, the duct
localizer's /odom, /imu and every /ultrasonic/<name> (the recorder records them all), and the
supervisor's /diagnostics (simulator-named statuses with garbage progress values). A quarter
of the messages also carry a frame id other than the contract's (docs/interfaces.md, "Frame
ids"): counted ``rejected_frame`` instead. Every node stays alive, counts each bad message
exactly once in its /diagnostics, the applied torque stays finite and within 0.95 N*m, the
supervisor neither fails nor stops the run (it counts each untagged status as forged), and the
interrupted run (exit 130) leaves a finalised, readable bag.

N = 1000 per stream topic, CHUNK of each per simulator step (/clock): a node takes one message
per subscription per executor round, so a whole burst ahead of the graph's own messages would
delay those past the localizer's 1 s stamp tolerance, which then rejects them too (rightly, but
they could no longer be told apart from ours; bursts: test_command_faults.py).
/reference/trajectory is latched with depth 1, so a newer message may replace an unread one:
its few bad trajectories go one at a time, each after the previous one was counted, one with
each block of the /clock flood below (a flood of 1,000 is counted from the sequence numbers
only with one publisher: test_trajectory_flood.py).

/clock gets N bad stamps too (negative, two seconds back, an hour ahead, wall time), from a
second publisher: the reference publisher, the one node that runs on /clock, refuses and counts
each (core/clock_watch.py) and reports both publishers; the recorder keeps one timeline (the
bag's metadata span is its log times' span, within the run's sim time).

The controller's /localizer/odom (its feedback in this localizer run) gets N bad samples too,
after the first flood: wrong header or child frames (``rejected_frame``), finite ones stamped
negative (``rejected_stale``, not answered), and non-finite or impossible ones
(``rejected_nonfinite``, ``rejected_out_of_range``) stamped negative, two seconds back, an
hour ahead or on wall time, which the controller answers with zero torque at the sample's
stamp. Those stamps are never one the plant awaits, so each answer reaches the simulator as
one more counted rejection (an awaited stamp would let the rogue's zero answer take that step
and the real answer be counted stale: safe, but not told apart). Finite samples stamped ahead
or back are left to core/test_odometry_gate.py: whether one arrives after a stale-odometry
timeout (where the gate restarts on the first sample that continues a clock) depends on how
starved the graph is, not a verdict a live test can pin. Not flooded here: the
reference publisher's /reference/anchor (subscribed only next to a driver, ``start:
at_robot``; test_reference_anchor_graph.py).
"""

from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rclpy.duration import Duration
from rosbags.highlevel import AnyReader
from test_random_bad_input import BAD_FLOATS, bad_command

from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import ProcessGroup

from conftest import SimProbe
from discovery import spin_until

N = 1000
CHUNK = 20  # messages per topic per simulator step
CLOCK_BLOCK = 200  # bad /clock messages (a multiple of CHUNK) sent before they must be counted
N_TRAJECTORIES = 4  # at most N // CLOCK_BLOCK: one with each /clock block
HOUR_NS = 3_600 * 10**9
WALL_NS = 1_797_398_580_881_000_000  # a wall-clock stamp on a sim-time graph
WRONG_FRAMES = ["", "/odom", "map", "base_link ", "x" * 300]  # never a contract frame id
SIM, CONTROLLER, LOCALIZER = "platform_sim: command", "tracking_controller", "duct_localizer"
TAU_MAX_NM = 0.95
TIMEOUT_S = 120.0  # start-up (kernels compiled after a change) and traffic on 2 shared cores


def stamp(msg: Any, t_ns: int, rng: np.random.Generator, frame_id: str) -> Any:
    """Stamps ``msg`` with ``t_ns``, in ``frame_id`` or (one in four) a wrong frame."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = t_ns // 10**9, t_ns % 10**9
    msg.header.frame_id = str(rng.choice(WRONG_FRAMES)) if rng.uniform() < 0.25 else frame_id
    return msg


def bad_stamp(rng: np.random.Generator, now_ns: int) -> int:
    """Negative, an hour ahead, wall time on sim time, or two seconds old."""
    return int(rng.choice([-10**9, now_ns + HOUR_NS, WALL_NS, now_ns - 2 * 10**9]))


def bad_odometry(rng: np.random.Generator, now_ns: int) -> Any:
    """Non-finite or out of range somewhere (any stamp), or finite with a bad stamp."""
    from nav_msgs.msg import Odometry

    msg = Odometry(child_frame_id="base_link")
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = 0.05
    kind = rng.integers(3)
    if kind == 0:
        holder, name = [(msg.pose.pose.position, "x"), (msg.pose.pose.orientation, "w"),
                        (msg.twist.twist.linear, "x"), (msg.twist.twist.angular, "z")][
            rng.integers(4)]
        setattr(holder, name, float(rng.choice(BAD_FLOATS[:3])))
    elif kind == 1:  # beyond any robot's speed or yaw rate
        holder, name = ((msg.twist.twist.linear, "x") if rng.uniform() < 0.5
                        else (msg.twist.twist.angular, "z"))
        setattr(holder, name, float(rng.choice([1e308, -1e308, 50.0, -50.0])))
    t_ns = now_ns + 10**7 if kind < 2 else bad_stamp(rng, now_ns)
    return stamp(msg, t_ns, rng, "odom")


def bad_feedback(rng: np.random.Generator, now_ns: int) -> tuple[Any, str]:
    """A bad /localizer/odom sample and the controller's counter for it (its frames: ``map``
    and ``base_link``): one in four in a wrong header or child frame, else non-finite,
    impossible or finite with a negative stamp; every stamp one the plant never awaits
    (:func:`bad_stamp`). Not finite ones stamped ahead or back: after a stale-odometry timeout
    (a starved graph) the controller takes the next sample whatever its stamp
    (core/odometry_gate.py), so their verdict would depend on timing."""
    from nav_msgs.msg import Odometry

    msg = Odometry(child_frame_id="base_link")
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = 0.05
    msg.header.frame_id = "map"
    t_ns = bad_stamp(rng, now_ns)
    msg.header.stamp.sec, msg.header.stamp.nanosec = t_ns // 10**9, t_ns % 10**9
    kind = rng.integers(4)
    if kind == 0:
        wrong = str(rng.choice([f for f in [*WRONG_FRAMES, "odom"] if f != "map"]))
        if rng.uniform() < 0.5:
            msg.header.frame_id = wrong
        else:
            msg.child_frame_id = wrong
        return msg, "rejected_frame"
    if kind == 1:
        holder, name = [(msg.pose.pose.position, "y"), (msg.pose.pose.orientation, "z"),
                        (msg.twist.twist.linear, "x"), (msg.twist.twist.angular, "z")][
            rng.integers(4)]
        setattr(holder, name, float(rng.choice(BAD_FLOATS[:3])))
        return msg, "rejected_nonfinite"
    if kind == 2:  # beyond any robot's speed or yaw rate
        holder, name = ((msg.twist.twist.linear, "y") if rng.uniform() < 0.5
                        else (msg.twist.twist.angular, "z"))
        setattr(holder, name, float(rng.choice([1e308, -1e308, 50.0, -50.0])))
        return msg, "rejected_out_of_range"
    t_ns = int(rng.choice([-10**9, -1]))
    msg.header.stamp.sec, msg.header.stamp.nanosec = t_ns // 10**9, t_ns % 10**9
    return msg, "rejected_stale"


def bad_imu(rng: np.random.Generator, now_ns: int) -> Any:
    """A rate that is non-finite or beyond a gyro's range, or a negative or future stamp."""
    from sensor_msgs.msg import Imu

    msg = Imu()
    msg.orientation.w = 1.0
    if rng.uniform() < 0.5:
        msg.angular_velocity.z = float(rng.choice([*BAD_FLOATS[:5], 50.0]))
        return stamp(msg, now_ns + 10**7, rng, "imu_link")
    msg.angular_velocity.z = 0.01
    return stamp(msg, bad_stamp(rng, now_ns), rng, "imu_link")


def bad_range(name: str) -> Any:
    """Ranger ``name``'s messages: any reading, good or not, stamped negative, in the future or
    two seconds late."""
    from sensor_msgs.msg import Range

    def make(rng: np.random.Generator, now_ns: int) -> Any:
        msg = Range()
        msg.range = float(rng.choice([*BAD_FLOATS, 0.235, 0.0]))
        msg.min_range, msg.max_range = float(rng.choice([0.02, math.nan])), 4.0
        return stamp(msg, bad_stamp(rng, now_ns), rng, f"ultrasonic_{name}_link")
    return make


def bad_arm(rng: np.random.Generator, now_ns: int) -> Any:
    """A non-finite or impossible field (angle, rate, force), or a negative or future stamp."""
    from ductbot_msgs.msg import BrushState

    msg = BrushState()
    msg.arm_angle_rad, msg.arm_rate_radps, msg.normal_force_n = 0.1, 0.0, 30.0
    if rng.uniform() < 0.5:
        field = str(rng.choice(["arm_angle_rad", "arm_rate_radps", "normal_force_n"]))
        setattr(msg, field, float(rng.choice([*BAD_FLOATS[:5], -1.0 if field ==
                                              "normal_force_n" else 1e4])))
        return stamp(msg, now_ns, rng, "base_link")
    return stamp(msg, int(rng.choice([-10**9, now_ns + HOUR_NS, WALL_NS])), rng, "base_link")


def bad_status(rng: np.random.Generator, now_ns: int) -> Any:
    """A simulator-named status whose progress value is no number, not finite or far ahead
    (``finished`` ones: test_forged_finish.py)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    value = str(rng.choice(["abc", "", "nan", "-inf", "1e308", "3600", "-1"]))
    status = DiagnosticStatus(name=str(rng.choice(["platform_sim", "platform_sim: hostile"])),
                              level=DiagnosticStatus.OK, message="x" * int(rng.integers(300)),
                              values=[KeyValue(key="sim_time_s", value=value)])
    return stamp(DiagnosticArray(status=[status]), bad_stamp(rng, now_ns), rng, "")


def bad_clock(rng: np.random.Generator, now_ns: int) -> Any:
    """A /clock that is negative, goes back two seconds, jumps an hour or is wall time."""
    from rosgraph_msgs.msg import Clock

    t_ns = bad_stamp(rng, now_ns)
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = t_ns // 10**9, t_ns % 10**9
    return msg


def bad_trajectories(good: Any) -> list[Any]:
    """Copies of the real trajectory, each broken in one way."""
    broken = []
    for spec, period, samples, sec in (("not: [valid", None, None, None),
                                       ("[1, 2]", None, None, None),
                                       (None, math.nan, None, None),
                                       (None, None, [], -5)):
        msg = copy.deepcopy(good)
        msg.spec_yaml = spec if spec is not None else msg.spec_yaml
        msg.sample_period_s = period if period is not None else msg.sample_period_s
        msg.samples = samples if samples is not None else msg.samples
        msg.header.stamp.sec = sec if sec is not None else msg.header.stamp.sec
        broken.append(msg)
    assert len(broken) == N_TRAJECTORIES
    return broken


def rejected(values: dict[str, str], keys: tuple[str, ...]) -> int:
    return sum(int(values.get(k, 0)) for k in keys)


SIM_KEYS = ("rejected_frame", "rejected_foreign", "rejected_future", "rejected_nonfinite",
            "rejected_out_of_range", "rejected_replayed", "rejected_stale")
# the localizer's frame count covers all its inputs: its counters are checked as one sum
LOC_KEYS = ("rejected_frame", "rejected_nonfinite", "rejected_stale", "rejected_future",
            "rejected_out_of_range", "rejected_imu", "rejected_range_stamps")
CTL_ARM_KEYS = ("rejected_frame", "arm_rejected")  # its odometry is /localizer/odom
CTL_FEEDBACK_KEYS = ("rejected_frame", "rejected_nonfinite", "rejected_out_of_range",
                     "rejected_stale")
ANSWERED_WITH_ZERO = ("rejected_nonfinite", "rejected_out_of_range")  # odometry_gate.py
CLOCK_KEYS = ("clock_negative", "clock_backwards", "clock_jumps")
REFERENCE = "reference_publisher"


def test_bad_content_on_every_subscribed_topic_is_counted_and_never_applied(
        ros_env: dict[str, str], ros_domain: int, processes: ProcessGroup, ros_node: Any,
        tmp_path: Path) -> None:
    import ductbot_control.ros.topics as topics
    from ductbot_control.ros.qos import message_class, qos_for

    probe = SimProbe(ros_node, [SIM, CONTROLLER, LOCALIZER, REFERENCE])
    trajectories: list[Any] = []
    ros_node.create_subscription(message_class(topics.REFERENCE_TRAJECTORY.type_name),
                                 topics.REFERENCE_TRAJECTORY.name, trajectories.append,
                                 qos_for(topics.REFERENCE_TRAJECTORY))
    run_dir = tmp_path / "run"
    run = processes.start("ductbot run", [
        sys.executable, "-m", "ductbot_bringup.cli", "run", "default", "--duration", "300",
        "--domain-id", str(ros_domain), "--out", str(run_dir), "--quiet"], ros_env,
        log_path=tmp_path / "run.log")
    rangers = [topics.ultrasonic(name) for name in topics.RANGER_NAMES]
    floods = [(topics.WHEEL_TORQUES, lambda rng, now: bad_command(rng, now)),
              (topics.ODOM, bad_odometry),
              (topics.IMU, bad_imu), (topics.BRUSH_STATE, bad_arm),
              *((topics.ultrasonic(n), bad_range(n)) for n in topics.RANGER_NAMES),
              (topics.DIAGNOSTICS, bad_status)]
    pubs = {t.name: ros_node.create_publisher(message_class(t.type_name), t.name, qos_for(t))
            for t in [*(t for t, _ in floods), topics.REFERENCE_TRAJECTORY, topics.CLOCK,
                      topics.LOCALIZER_ODOM]}
    # every subscriber of each topic matched (its node and the recorder; the trajectory's and
    # /diagnostics' also ours), the graph stepping
    ours = (topics.REFERENCE_TRAJECTORY.name, topics.DIAGNOSTICS.name, topics.CLOCK.name)
    assert spin_until(ros_node, lambda: probe.clock_ns > 3e9 and trajectories and all(
        p.get_subscription_count() >= 2 + (t in ours) for t, p in pubs.items()), TIMEOUT_S), \
        (tmp_path / "run.log").read_text()
    rng = np.random.default_rng(14)

    def flood(topics_and_makers: list[tuple[Any, Any]], n: int = N) -> None:
        for _ in range(n // CHUNK):
            stepped_ns = probe.clock_ns
            assert spin_until(ros_node, lambda t=stepped_ns: probe.clock_ns > t, TIMEOUT_S)
            for topic, make in topics_and_makers:
                for _ in range(CHUNK):
                    pubs[topic.name].publish(make(rng, probe.clock_ns))
        for topic, _ in topics_and_makers:
            assert pubs[topic.name].wait_for_all_acked(Duration(seconds=30)), topic.name
    flood(floods)

    def latest(name: str) -> dict[str, str]:
        return probe.statuses[name][-1] if probe.statuses[name] else {}

    def counted() -> bool:
        sim, ctl, loc = latest(SIM), latest(CONTROLLER), latest(LOCALIZER)
        return (rejected(sim, SIM_KEYS) >= N and rejected(ctl, CTL_ARM_KEYS) >= N
                and rejected(loc, LOC_KEYS) >= N * (2 + len(rangers)))
    spin_until(ros_node, counted, TIMEOUT_S)
    sim, ctl, loc = latest(SIM), latest(CONTROLLER), latest(LOCALIZER)
    # exactly once each: the graph's own traffic is never rejected
    # but the controller's late answer to a step the plant already ran with zero torque (a
    # lockstep miss: the graph starved on a loaded machine), stale, one per miss
    assert rejected(sim, SIM_KEYS) == N + int(sim["lockstep_misses"]), sim
    assert rejected(ctl, CTL_ARM_KEYS) == N, ctl
    assert rejected(loc, LOC_KEYS) == N * (2 + len(rangers)), {k: loc[k] for k in LOC_KEYS}
    # the simulator has the run's key: unsigned commands are foreign before their frame is
    # looked at (its frame check: test_random_bad_input.py, no key)
    assert int(ctl["rejected_frame"]) > 0 and int(loc["rejected_frame"]) > 0, (ctl, loc)
    assert int(loc["steps"]) > 0 and ctl["answered"] != "0"
    # then the controller's feedback, on its own (into the critical path of every step)
    before = {k: int(ctl[k]) for k in (*CTL_FEEDBACK_KEYS, "stale_odom_events")}
    sent: dict[str, int] = dict.fromkeys(CTL_FEEDBACK_KEYS, 0)

    def bad_feedback_counted(rng: np.random.Generator, now_ns: int) -> Any:
        msg, counter = bad_feedback(rng, now_ns)
        sent[counter] += 1
        return msg
    flood([(topics.LOCALIZER_ODOM, bad_feedback_counted)])
    answered = sum(sent[k] for k in ANSWERED_WITH_ZERO)
    assert all(sent.values()), sent  # every kind among them

    def feedback_counted() -> bool:
        ctl, sim = latest(CONTROLLER), latest(SIM)
        return (sum(int(ctl[k]) - before[k] for k in CTL_FEEDBACK_KEYS) >= N
                and rejected(sim, SIM_KEYS) >= N + answered)
    spin_until(ros_node, feedback_counted, TIMEOUT_S)
    ctl, sim = latest(CONTROLLER), latest(SIM)
    assert {k: int(ctl[k]) - before[k] for k in CTL_FEEDBACK_KEYS} == sent, (sent, ctl)
    # each zero answer: a command at a stamp the plant does not await, rejected there; so is
    # the zero command of a stale-odometry timeout (stamped just after the last answered one)
    stale_events = int(ctl["stale_odom_events"]) - before["stale_odom_events"]
    assert rejected(sim, SIM_KEYS) == N + answered + stale_events + int(
        sim["lockstep_misses"]), (answered, stale_events, sim)
    # then /clock, on its own (one more flood at once would starve the 2-core graph)
    # in blocks, each counted before the next: the reference publisher also takes the graph's
    # own /clock, and a reader more than its history depth (1000) behind loses the oldest
    # unread ones (a CI run on a loaded machine counted 925 of one unpaced flood); with the
    # first blocks, one bad trajectory each, counted by the controller before the next one
    # (depth 1: one at a time; each wait is for both nodes' 1 Hz /diagnostics at once)
    broken = bad_trajectories(trajectories[0])
    for k, sent in enumerate(range(CLOCK_BLOCK, N + 1, CLOCK_BLOCK), start=1):
        if k <= N_TRAJECTORIES:
            pubs[topics.REFERENCE_TRAJECTORY.name].publish(broken[k - 1])
        flood([(topics.CLOCK, bad_clock)], CLOCK_BLOCK)
        assert spin_until(ros_node, lambda s=sent: rejected(latest(REFERENCE), CLOCK_KEYS) >= s,
                          TIMEOUT_S), latest(REFERENCE)
        assert spin_until(ros_node, lambda k=k: rejected(latest(CONTROLLER), (
            "rejected_trajectories",)) >= min(k, N_TRAJECTORIES), TIMEOUT_S), latest(CONTROLLER)
    assert rejected(latest(CONTROLLER), ("rejected_trajectories",)) == N_TRAJECTORIES, \
        latest(CONTROLLER)
    ref = latest(REFERENCE)
    assert rejected(ref, CLOCK_KEYS) == N and ref["clock_restarts"] == "0", ref
    assert any(int(s["clock_publishers"]) >= 2 for s in probe.statuses[REFERENCE])
    assert probe.applied and all(math.isfinite(a) and abs(a) <= TAU_MAX_NM
                                 for pair in probe.applied for a in pair)
    assert run.poll() is None, (tmp_path / "run.log").read_text()  # no node died
    assert processes.stop(run, grace_s=30.0) == 130, (tmp_path / "run.log").read_text()
    supervision = json.loads((run_dir / "supervision.json").read_text())
    assert supervision["forged_statuses"] == N, supervision  # none tagged with the run's key
    counts: dict[str, int] = {}
    log_times: list[int] = []
    with AnyReader([run_dir / "bag"], default_typestore=ductbot_typestore()) as reader:
        for conn, log_ns, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            log_times.append(log_ns)
    # one timeline: the metadata span is the log times' span, on sim time (no hour, no wall)
    info = yaml.safe_load((run_dir / "bag" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(log_times)
    assert abs(info["duration"]["nanoseconds"] - (max(log_times) - min(log_times))) <= 10**9
    assert 0 <= min(log_times) and max(log_times) <= probe.clock_ns + 60 * 10**9
    for topic in [*(t for t, _ in floods), topics.LOCALIZER_ODOM]:
        assert counts[topic.name] >= N, (topic.name, counts)
    assert counts[topics.REFERENCE_TRAJECTORY.name] >= 1 + N_TRAJECTORIES
