"""The whole node graph through `ductbot run` (bringup): real processes, real DDS on loopback.

`default` is the README's main command: its controller runs on the duct localizer (the
scenario's ``feedback: localizer``), so the true pose is on /sim/truth/odom; the other
feedback modes are in test_sensing_graph.py."""

from __future__ import annotations

import json
import math
import re
import signal
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader

from ductbot_bringup.bags.bag_files import flushed_messages
from ductbot_bringup.bags.recorder import report_path
from ductbot_bringup.bags.typestore import ductbot_typestore
from ductbot_bringup.graph.processes import ProcessGroup, wait_until
from ductbot_bringup.offline.runner import run_scenario
from ductbot_bringup.offline.scenario import load_scenario
from ductbot_control.ros.topics import graph_topics

DURATION_S = 3.0
TAU_MAX_NM = 0.95
TOPICS = graph_topics("localizer")  # `default`'s feedback
TRUTH = "/sim/truth/odom"
SEVERAL_PUBLISHERS = {"/diagnostics": None, "/duct/markers": None}  # before_first: not measured
RANGERS = ("/ultrasonic/front_left", "/ultrasonic/rear_left", "/ultrasonic/front_right",
           "/ultrasonic/rear_right")


def bringup_argv(out: Path, domain_id: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "ductbot_bringup.graph.bringup", "default", "--out", str(out),
            "--domain-id", str(domain_id), "--quiet", *extra]


def run_bringup(processes: ProcessGroup, env: dict[str, str], out: Path, *extra: str,
                timeout_s: float = 180.0) -> tuple[int, str]:
    log = out.parent / f"{out.name}.log"
    proc = processes.start("bringup", bringup_argv(out, int(env["ROS_DOMAIN_ID"]), *extra),
                           env, log_path=log)
    code = proc.popen.wait(timeout=timeout_s)
    proc.close_log()
    return code, log.read_text()


def read_bag(bag: Path) -> dict[str, list[tuple[int, Any]]]:
    by_topic: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([bag], default_typestore=ductbot_typestore()) as reader:
        for conn, t_ns, raw in reader.messages():
            message = reader.deserialize(raw, conn.msgtype)
            by_topic.setdefault(conn.topic, []).append((t_ns, message))
    return by_topic


@pytest.fixture(scope="module")
def lockstep_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One short lockstep run of the default scenario, shared by the checks below."""
    from ductbot_bringup.graph.processes import DomainLease, ros_environment

    lease = DomainLease()
    group = ProcessGroup()
    try:
        out = tmp_path_factory.mktemp("graph") / "run"
        env = ros_environment(lease.domain_id)
        code, log = run_bringup(group, env, out, "--duration", str(DURATION_S))
    finally:
        group.stop_all()
        lease.release()
    return {"code": code, "log": log, "out": out, "bag": out / "bag"}


def test_lockstep_run_exits_cleanly_with_a_summary(lockstep_run: dict[str, Any]) -> None:
    assert lockstep_run["code"] == 0, lockstep_run["log"]
    assert "peak|e_y|" in lockstep_run["log"]  # the summary table of the recorded run
    assert json.loads((lockstep_run["out"] / "exit_codes.json").read_text()) == {
        "platform_sim": 0, "tracking_controller": 0, "reference_publisher": 0, "recorder": 0,
        "duct_localizer": 0}


def test_bag_holds_every_topic_with_sane_values(lockstep_run: dict[str, Any]) -> None:
    bag = lockstep_run["bag"]
    msgs = read_bag(bag)
    assert set(msgs) == {t.name for t in TOPICS}
    steps = round(DURATION_S * 100)
    # every per-step stream holds exactly one message per step (k = 0..steps): nothing lost
    for topic in ("/clock", "/odom", "/joint_states", "/imu", TRUTH, "/localizer/odom",
                  "/brush/state", "/sim/truth", "/controller/tracking_error"):
        assert len(msgs[topic]) == steps + 1, topic
    for topic in RANGERS:  # 20 Hz each, staggered
        assert abs(len(msgs[topic]) - (steps + 1) / 5) <= 1, topic
    # the reference publisher runs on /clock in lockstep: one sample per step, none skipped
    reference_stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                        for _, m in msgs["/reference/state"]]
    assert reference_stamps == [k * 10_000_000 for k in range(steps + 1)]
    # one command answers each odometry sample; after the plant stopped, the controller's
    # stale-odometry watchdog may add zero-torque commands
    odom_stamps = {t for t, _ in msgs["/localizer/odom"]}
    answers = [m for t, m in msgs["/wheel_torques"] if t in odom_stamps]
    assert len(answers) == steps + 1
    assert all(m.left_nm == m.right_nm == 0.0
               for t, m in msgs["/wheel_torques"] if t not in odom_stamps)
    report = json.loads(report_path(bag).read_text())
    assert report["lost_total"] == 0
    assert report["log_time_replaced"] == {}  # every message logged at its own stamp
    # and nothing was published before the recorder's first message; /diagnostics and
    # /duct/markers (the simulator's walls, the localizer's map) have several publishers: not
    # measured
    assert report["before_first"] == {**{t: 0 for t in msgs}, **SEVERAL_PUBLISHERS}
    stamps = [t for t, _ in msgs["/odom"]]
    assert stamps == [k * 10_000_000 for k in range(steps + 1)]
    for _, m in msgs["/wheel_torques"]:
        assert abs(m.left_nm) <= TAU_MAX_NM and abs(m.right_nm) <= TAU_MAX_NM
    for _, m in msgs["/sim/truth"]:
        assert abs(m.left_applied_nm) <= TAU_MAX_NM and abs(m.right_applied_nm) <= TAU_MAX_NM
    for topic in RANGERS:
        for _, m in msgs[topic]:
            assert math.isinf(m.range) or m.min_range <= m.range <= m.max_range
    xs = np.array([m.pose.pose.position.x for _, m in msgs[TRUTH]])
    assert xs[-1] > xs[0]  # the platform drove forward along the duct
    assert msgs["/reference/trajectory"][0][1].samples
    with open(next(bag.glob("*.mcap")), "rb") as f:
        assert sum(1 for _ in read_ros2_messages(f)) == sum(len(v) for v in msgs.values())


def test_commands_are_signed_with_a_run_key_handed_by_path_and_removed_after(
        lockstep_run: dict[str, Any]) -> None:
    """docs/security.md: every recorded command carries a tag and a counter 1, 2, 3, ...; the
    parameters name only the key's file; the key is gone once the run ended; the plant
    rejected nothing as foreign or replayed."""
    import yaml

    out = lockstep_run["out"]
    commands = [m for _, m in read_bag(lockstep_run["bag"])["/wheel_torques"]]
    assert [int(m.auth_counter) for m in commands] == list(range(1, len(commands) + 1))
    assert all(len(m.auth_tag) == 16 for m in commands)
    key_file = out / "secrets" / "command_key"
    for node in ("platform_sim", "tracking_controller"):
        params = yaml.safe_load((out / "params" / f"{node}.yaml").read_text())
        assert params[node]["ros__parameters"]["command_key_file"] == str(key_file)
    assert (out / "secrets").is_dir() and not key_file.exists()
    sim_log = (out / "logs" / "platform_sim.log").read_text()
    assert "'rejected_foreign': 0, 'rejected_replayed': 0" in sim_log, sim_log[-2000:]
    # the key as it is written (64 hex digits) is in no log, params or run file left (the
    # bag's content hashes have that form too: the bag only holds tags by construction)
    hex_key = re.compile(rb"[0-9a-fA-F]{64}")
    assert not [p for p in out.rglob("*") if p.is_file() and "bag" not in p.parts
                and hex_key.search(p.read_bytes())]


def test_bag_metadata_has_one_timeline_and_every_topic(lockstep_run: dict[str, Any]) -> None:
    """starting_time = first log time, duration = the recorded span (sim time, the latched
    /duct/markers included), every recorded topic listed, ros_distro jazzy."""
    import yaml

    bag = lockstep_run["bag"]
    times = [t for msgs in read_bag(bag).values() for t, _ in msgs]
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(times)
    assert info["duration"]["nanoseconds"] == max(times) - min(times)
    assert abs(info["duration"]["nanoseconds"] * 1e-9 - DURATION_S) < 1.0
    assert info["ros_distro"] == "jazzy"
    assert {t["topic_metadata"]["name"] for t in info["topics_with_message_count"]} == {
        t.name for t in TOPICS}


def test_graph_matches_the_offline_simulator(lockstep_run: dict[str, Any]) -> None:
    """Same scenario through `ductbot simulate` and through the lockstep graph."""
    offline = run_scenario(load_scenario("default", [f"duration_s={DURATION_S}"])).series
    odom = read_bag(lockstep_run["bag"])[TRUTH]
    n = len(offline["t_s"])
    x = np.array([m.pose.pose.position.x for _, m in odom[:n]])
    y = np.array([m.pose.pose.position.y for _, m in odom[:n]])
    np.testing.assert_allclose(x, offline["x_m"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(y, offline["y_m"], rtol=0, atol=1e-6)
    tau = np.array([m.left_nm for _, m in read_bag(lockstep_run["bag"])["/wheel_torques"][:n]])
    # the commands answering odometry 0..n-1 come first (log time = the odometry stamp)
    np.testing.assert_allclose(tau, offline["tau_L_nm"], rtol=0, atol=1e-6)


def test_the_controller_feeds_forward_the_arm_state_of_every_odometry_sample(
        lockstep_run: dict[str, Any]) -> None:
    """The product's arm-state feed-forward gets the /brush/state sample of each odometry's
    stamp in lockstep (none answered without it), as the offline loop does."""
    values: dict[str, str] = {}
    for _, msg in read_bag(lockstep_run["bag"])["/diagnostics"]:
        for status in msg.status:
            if status.name == "tracking_controller":
                values = {kv.key: kv.value for kv in status.values}
    assert values["arm_feedforward"] == "loads"
    assert int(values["arm_used"]) == int(values["answered"]) > 0
    assert values["arm_missing"] == "0" and values["arm_rejected"] == "0"


WRONG_MASS = ("--set", "plant.overrides.m_kg=11.7345", "--set", "controller.nominal_model=true")


def test_graph_controller_keeps_the_nominal_model_of_a_wrong_model_scenario(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    """controller.nominal_model reaches the node: a plant 50 % heavier than the controller's
    model runs through the graph exactly as through `ductbot simulate` (which builds the
    controller on the nominal mass), and differs from the run whose model knows the mass."""
    code, log = run_bringup(processes, ros_env, tmp_path / "run", "--duration",
                            str(DURATION_S), *WRONG_MASS)
    assert code == 0, log
    overrides = [f"duration_s={DURATION_S}", *WRONG_MASS[1::2]]
    offline = run_scenario(load_scenario("default", overrides)).series
    knows_mass = run_scenario(load_scenario("default", overrides[:-1])).series
    n = len(offline["t_s"])
    report = json.loads(report_path(tmp_path / "run" / "bag").read_text())
    assert report["log_time_replaced"] == {}  # the bag's order is the stamps' order
    bag = read_bag(tmp_path / "run" / "bag")
    tau = np.array([m.left_nm for _, m in bag["/wheel_torques"][:n]])
    np.testing.assert_allclose(tau, offline["tau_L_nm"], rtol=0, atol=1e-6)
    assert np.max(np.abs(tau - knows_mass["tau_L_nm"])) > 1e-3  # the mass matters to the torque
    y = np.array([m.pose.pose.position.y for _, m in bag[TRUTH][:n]])
    np.testing.assert_allclose(y, offline["y_m"], rtol=0, atol=1e-6)


def test_bag_series_equal_the_offline_series(lockstep_run: dict[str, Any]) -> None:
    """The analyser's bag -> series conversion gives the offline runner's columns, so both
    feed the one metrics definition the same numbers."""
    from ductbot_bringup.bags.reader import read_bag as read_bag_series

    offline = run_scenario(load_scenario("default", [f"duration_s={DURATION_S}"])).series
    recorded = read_bag_series(lockstep_run["bag"]).series
    n = len(offline["t_s"])
    for column in ("t_s", "x_m", "yaw_rad", "v_x_mps", "x_r_m", "y_r_m", "v_r_mps", "e_x_m",
                   "e_y_m", "e_yaw_rad", "e_v_c_mps", "tau_req_L_nm", "tau_R_nm", "slip_1",
                   "icr_x_m", "F_s_n", "theta_rad"):
        # icr_x = -v_y / omega runs to tens of metres where the path's yaw rate crosses zero
        # (a CI run: 46.711321 m offline, 1.1e-6 m more in the bag): relative there
        rtol = 1e-7 if column == "icr_x_m" else 0.0
        np.testing.assert_allclose(recorded[column][:n], offline[column], rtol=rtol, atol=1e-6,
                                   err_msg=column)


def test_two_lockstep_runs_are_identical(
        lockstep_run: dict[str, Any], ros_env: dict[str, str], processes: ProcessGroup,
        tmp_path: Path) -> None:
    code, log = run_bringup(processes, ros_env, tmp_path / "again", "--duration",
                            str(DURATION_S), "--no-record")
    assert code == 0, log
    # The second run was not recorded: compare what a second recorded run gives instead.
    code, log = run_bringup(processes, ros_env, tmp_path / "third", "--duration",
                            str(DURATION_S))
    assert code == 0, log
    first = [m for _, m in read_bag(lockstep_run["bag"])["/odom"]]
    third = [m for _, m in read_bag(tmp_path / "third" / "bag")["/odom"]]
    assert len(first) == len(third)
    for a, b in zip(first, third, strict=True):
        assert (a.pose.pose.position.x, a.pose.pose.position.y, a.twist.twist.angular.z) == (
            b.pose.pose.position.x, b.pose.pose.position.y, b.twist.twist.angular.z)


def test_sigint_of_bringup_leaves_a_finalised_bag(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = processes.start("bringup", bringup_argv(out, int(ros_env["ROS_DOMAIN_ID"]),
                                                   "--duration", "600"),
                           ros_env, log_path=tmp_path / "bringup.log")
    # mid-run = the recorder has already flushed odometry to disk
    mcap_file = out / "bag" / "bag.mcap"
    assert wait_until(lambda: flushed_messages(mcap_file) > 1000, 90.0), (
        (tmp_path / "bringup.log").read_text())
    proc.popen.send_signal(signal.SIGINT)
    assert proc.popen.wait(timeout=60) == 130
    assert (out / "bag" / "metadata.yaml").is_file()
    assert len(read_bag(out / "bag")["/odom"]) > 0


def test_a_crashing_node_fails_the_run_and_names_it(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    out = tmp_path / "run"
    log = tmp_path / "bringup.log"
    proc = processes.start("bringup", bringup_argv(out, int(ros_env["ROS_DOMAIN_ID"]),
                                                   "--duration", "600"), ros_env, log_path=log)
    mcap_file = out / "bag" / "bag.mcap"
    assert wait_until(lambda: flushed_messages(mcap_file) > 1000, 90.0), log.read_text()
    pid = json.loads((out / "pids.json").read_text())["tracking_controller"]
    import os

    os.kill(pid, signal.SIGKILL)
    assert proc.popen.wait(timeout=60) == 1
    text = log.read_text()
    assert "tracking_controller" in text and "tracking_controller.log" in text
    assert (out / "bag" / "metadata.yaml").is_file()
    assert len(read_bag(out / "bag")["/odom"]) > 0


def test_realtime_run_records_every_step_from_the_first(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    """realtime: the simulator steps on a wall-clock timer, but only once the graph is matched,
    so the bag starts at step 0; the reference runs on the simulator's /clock."""
    code, log = run_bringup(processes, ros_env, tmp_path / "run", "--time-mode", "realtime",
                            "--duration", str(DURATION_S))
    assert code == 0, log
    msgs = read_bag(tmp_path / "run" / "bag")
    steps = round(DURATION_S * 100)
    every_step = [k * 10_000_000 for k in range(steps + 1)]
    assert [t for t, _ in msgs["/odom"]] == every_step
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            for _, m in msgs["/reference/state"]] == every_step
    # the controller answers the odometry in order; only the last samples may still be in
    # flight when the graph is stopped
    answered = [t for t, _ in msgs["/controller/tracking_error"]]
    assert answered == every_step[:len(answered)] and len(answered) >= 0.95 * len(every_step)
    report = json.loads(report_path(tmp_path / "run" / "bag").read_text())
    assert report["lost_total"] == 0
    assert report["before_first"] == {**{t: 0 for t in msgs}, **SEVERAL_PUBLISHERS}


def test_external_plant_runs_the_graph_against_a_driver_node(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    """--plant external: no simulator; a driver node meeting the contract gets commands."""
    from conftest import python_argv

    here = Path(__file__).resolve().parent
    processes.start("driver", python_argv(here / "fake_driver.py"), ros_env,
                    log_path=tmp_path / "driver.log")
    # the fake driver publishes odometry only (no /imu, no rangers): the controller runs on it
    code, log = run_bringup(processes, ros_env, tmp_path / "run", "--plant", "external",
                            "--duration", "3", "--set", "feedback=truth")
    assert code == 0, log
    assert not (tmp_path / "run" / "logs" / "platform_sim.log").exists()
    msgs = read_bag(tmp_path / "run" / "bag")
    assert "/sim/truth" not in msgs and "/clock" not in msgs
    odom_stamps = {t for t, _ in msgs["/odom"]}
    answers = [m for t, m in msgs["/wheel_torques"] if t in odom_stamps]
    assert len(answers) >= 50  # 3 s of 50 Hz odometry, the first ones before readiness
    assert all(abs(m.left_nm) <= TAU_MAX_NM and abs(m.right_nm) <= TAU_MAX_NM for m in answers)
    # reference.start: at_robot (the default next to a driver): t = 0 is the first odometry the
    # controller answered, on the wall clock the driver stamps with, and the reference starts
    # at the platform's pose there (sampled at absolute wall time, x_r would be 0.05 m/s *
    # 1.7e9 s away)
    start = msgs["/reference/trajectory"][-1][1].header.stamp
    start_ns = start.sec * 10**9 + start.nanosec
    answered_ns = [t for t, _ in msgs["/controller/tracking_error"]]
    assert min(answered_ns) == start_ns
    errors = [m for _, m in msgs["/controller/tracking_error"]]
    assert errors and all(abs(m.e_x_m) < 0.5 and abs(m.e_y_m) < 0.5 for m in errors)
    from ductbot_bringup.bags.reader import read_bag as read_bag_series
    t_s = read_bag_series(tmp_path / "run" / "bag").series["t_s"]
    assert t_s[0] == 0.0 and np.all(np.diff(t_s) > 0)  # seconds since t = 0
