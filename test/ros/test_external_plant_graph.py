"""`ductbot run --plant external` next to a driver: the domain, the wait, a lost driver.

Real processes over DDS on loopback with the fake driver (fake_driver.py, 50 Hz odometry):
the bringup honours an exported ROS_DOMAIN_ID and says so; with no driver it says what it
waits for and fails after --driver-timeout; a driver killed mid-run stops the graph, the bag
is finalised and the exit code is 1 with the cause named.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest
import yaml

from ductbot_bringup.cli import analyze as verb_analyze
from ductbot_bringup.graph.processes import ManagedProcess, ProcessGroup
from ductbot_control.ros.topics import WHEEL_TORQUES

from conftest import python_argv
from discovery import spin_until

HERE = Path(__file__).resolve().parent


def bringup(processes: ProcessGroup, env: dict[str, str], out: Path,
            *extra: str) -> ManagedProcess:
    # the fake drivers publish odometry only (no /imu, no rangers): feedback on the odometry
    argv = [sys.executable, "-m", "ductbot_bringup.graph.bringup", "default", "--out", str(out),
            "--plant", "external", "--set", "feedback=truth", *extra]
    return processes.start("bringup", argv, env, log_path=out.parent / f"{out.name}.log")


def finish(proc: ManagedProcess, timeout_s: float = 120.0) -> tuple[int, str]:
    code = proc.popen.wait(timeout=timeout_s)
    proc.close_log()
    assert proc.log_path is not None
    return code, proc.log_path.read_text()


def test_exported_domain_is_used_printed_and_written(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    domain = ros_env["ROS_DOMAIN_ID"]  # exported by the fixture; no --domain-id below
    processes.start("driver", python_argv(HERE / "fake_driver.py"), ros_env,
                    log_path=tmp_path / "driver.log")
    code, log = finish(bringup(processes, ros_env, tmp_path / "run", "--duration", "2"))
    assert code == 0, log
    assert f"ROS domain {domain} ($ROS_DOMAIN_ID)" in log
    assert f"export ROS_DOMAIN_ID={domain} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in log
    assert (f"waiting for a driver: /odom publisher and /wheel_torques subscriber on domain "
            f"{domain}") in log
    assert "wall time" in log and "sim time" not in log
    record = yaml.safe_load((tmp_path / "run" / "ros_domain.yaml").read_text())
    assert record["ros_domain_id"] == int(domain) and record["source"] == "$ROS_DOMAIN_ID"
    assert_anchored_at_the_robot_and_ended_with_the_path(tmp_path / "run")  # driver first


def assert_anchored_at_the_robot_and_ended_with_the_path(run: Path) -> None:
    """The recording starts at zero tracking error (reference.start: at_robot, the default
    next to a driver) and ends at the reference horizon, never past it."""
    from ductbot_bringup.bags.reader import read_bag

    recorded = read_bag(run / "bag")
    s = recorded.series
    assert recorded.reference_start == "anchored" and s["t_s"][0] == 0.0
    assert max(abs(s["e_x_m"][0]), abs(s["e_y_m"][0]), abs(s["e_yaw_rad"][0])) < 1e-9
    assert recorded.horizon_s is not None and s["t_s"][-1] <= recorded.horizon_s + 1e-6
    outcome = json.loads((run / "outcome.json").read_text())
    assert not outcome["cut_short"] and outcome["exit_code"] == 0, outcome


def test_a_driver_started_after_the_stack_is_tracked_from_its_first_command(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: object,
        tmp_path: Path) -> None:
    from rclpy.node import Node

    from ductbot_control.ros.topics import ODOM, REFERENCE_TRAJECTORY

    assert isinstance(ros_node, Node)
    proc = bringup(processes, ros_env, tmp_path / "run", "--duration", "3")
    # the stack is up (recorder on /odom, the reference published) before the driver starts
    assert spin_until(ros_node, lambda: ros_node.count_subscribers(ODOM.name) >= 1
                      and ros_node.count_publishers(REFERENCE_TRAJECTORY.name) >= 1, 90.0)
    processes.start("driver", python_argv(HERE / "fake_driver.py"), ros_env,
                    log_path=tmp_path / "driver.log")
    code, log = finish(proc)
    assert code == 0, log
    assert_anchored_at_the_robot_and_ended_with_the_path(tmp_path / "run")


def test_no_driver_fails_after_the_driver_timeout_saying_what_is_missing(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    started = time.monotonic()
    code, log = finish(bringup(processes, ros_env, tmp_path / "run", "--duration", "30",
                               "--driver-timeout", "3"))
    assert code == 1, log
    assert time.monotonic() - started < 30.0  # not the run's duration
    assert (f"FAILED: no driver on domain {ros_env['ROS_DOMAIN_ID']} within 3 s "
            "(no /odom publisher, no /wheel_torques subscriber)") in log


def test_killed_driver_stops_the_graph_and_exits_1_naming_the_cause(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: object,
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rclpy.node import Node

    from ductbot_control.ros.qos import message_class, qos_for

    assert isinstance(ros_node, Node)

    driver = processes.start("driver", python_argv(HERE / "fake_driver.py"), ros_env,
                             log_path=tmp_path / "driver.log")
    proc = bringup(processes, ros_env, tmp_path / "run", "--duration", "60")
    answers: list[object] = []
    ros_node.create_subscription(
        message_class(WHEEL_TORQUES.type_name), WHEEL_TORQUES.name, answers.append,
        qos_for(WHEEL_TORQUES))
    assert spin_until(ros_node, lambda: len(answers) >= 50, 90.0), "no answer from the controller"
    os.kill(driver.pid, signal.SIGKILL)
    killed = time.monotonic()
    code, log = finish(proc)
    assert code == 1, log
    assert "FAILED: driver lost: no /odom for" in log and "driver dead or silent" in log
    assert "driver dead or silent); stopping the graph" in log  # said at once, before the stop
    assert time.monotonic() - killed < 30.0  # liveness only (bench driver-lost times it)
    assert (tmp_path / "run" / "bag" / "metadata.yaml").is_file()  # finalised
    # the prompt stop: every node and the recorder exited cleanly (no SIGKILL escalation)
    codes = json.loads((tmp_path / "run" / "exit_codes.json").read_text())
    assert codes == {"tracking_controller": 0, "reference_publisher": 0, "recorder": 0}, codes
    assert json.loads((tmp_path / "run" / "stop_timeline.json").read_text())["prompt"] is True
    # cut short: the summary, outcome.json and `ductbot analyze` (exit 1) say how far it got
    outcome = json.loads((tmp_path / "run" / "outcome.json").read_text())
    assert outcome["cut_short"] and outcome["exit_code"] == 1 and outcome["planned_s"] == 60.0
    assert 0.5 < outcome["reached_s"] < 60.0 and outcome["cause"].startswith("driver lost")
    reached = f"{outcome['reached_s']:.1f}"
    assert f"run cut short at t = {reached} s of 60.0 s planned (driver lost" in log
    args = argparse.Namespace(inputs=[tmp_path / "run"], out=tmp_path / "report", format="md",
                              transient_s=10.0, settle_band_m=0.01, tau_max_nm=0.95,
                              sensor_offset_m=0.115, thresholds=None, layout=False)
    assert verb_analyze.run(args) == 1
    assert "run: run cut short at t = " in capsys.readouterr().err
    assert "Cut short (the time axis ends early): run: cut short at" in (
        tmp_path / "report" / "report.md").read_text()


def test_controller_reports_the_odometry_rate_and_ages_against_its_control_rate(
        ros_env: dict[str, str], processes: ProcessGroup, ros_node: object,
        tmp_path: Path) -> None:
    """The fake driver publishes at 50 Hz next to control_rate_hz 100: a WARN naming it."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from ductbot_control.ros.qos import qos_for
    from ductbot_control.ros.topics import DIAGNOSTICS

    assert isinstance(ros_node, Node)
    processes.start("driver", python_argv(HERE / "fake_driver.py"), ros_env,
                    log_path=tmp_path / "driver.log")
    proc = bringup(processes, ros_env, tmp_path / "run", "--duration", "30")
    reports: list[tuple[str, dict[str, str]]] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        reports.extend((s.message, {kv.key: kv.value for kv in s.values})
                       for s in msg.status if s.name == "tracking_controller")

    ros_node.create_subscription(DiagnosticArray, DIAGNOSTICS.name, on_diagnostics,
                                 qos_for(DIAGNOSTICS))
    assert spin_until(ros_node, lambda: any("odometry at" in m for m, _ in reports), 90.0), (
        reports[-3:])
    message, values = next((m, v) for m, v in reports if "odometry at" in m)
    # 50 Hz nominally; a loaded machine's timer only makes it slower
    assert 10.0 <= float(values["odom_rate_hz"]) <= 55.0 and values["control_rate_hz"] == "100"
    assert "control_rate_hz 100" in message
    assert 0.0 <= float(values["odom_age_p99_ms"]) < 200.0
    assert float(values["command_age_p99_ms"]) >= float(values["odom_age_p99_ms"]) - 1.0
    os.kill(proc.pid, signal.SIGINT)
    code, log = finish(proc)
    assert code == 130, log
    outcome = json.loads((tmp_path / "run" / "outcome.json").read_text())
    assert outcome["cut_short"] and outcome["cause"] == "interrupted", outcome
    assert outcome["exit_code"] == 130 and "run cut short at t = " in log


def test_a_driver_holding_the_given_command_key_applies_the_signed_commands(
        ros_env: dict[str, str], processes: ProcessGroup, tmp_path: Path) -> None:
    """--command-key FILE: the controller tags its commands with the key the driver holds
    (the template driver, command_key_file); the driver applies them and rejects none; the
    given key file is left in place (docs/security.md)."""
    from test_graph import read_bag

    from ductbot_control.core.command_auth import new_key, write_key

    key_file = write_key(tmp_path / "keys" / "robot_key", new_key())
    driver = HERE.parents[1] / "install" / "ductbot_sim" / "lib" / "ductbot_sim" / "template_driver"
    processes.start("driver", [str(driver), "--ros-args", "-p", f"command_key_file:={key_file}"],
                    ros_env, log_path=tmp_path / "driver.log")
    code, log = finish(bringup(processes, ros_env, tmp_path / "run", "--duration", "3",
                               "--command-key", str(key_file)))
    assert code == 0, log
    msgs = read_bag(tmp_path / "run" / "bag")
    commands = [m for _, m in msgs["/wheel_torques"]]
    assert commands and all(len(m.auth_tag) == 16 for m in commands)
    statuses = [{kv.key: kv.value for kv in s.values} for _, a in msgs["/diagnostics"]
                for s in a.status if s.name == "template_driver: command"]
    assert statuses, "the driver's status was recorded"
    last = statuses[-1]
    assert int(last["accepted"]) > 50, last
    assert (last["rejected_foreign"], last["rejected_replayed"]) == ("0", "0"), last
    assert key_file.exists()
    params = yaml.safe_load((tmp_path / "run" / "params" / "tracking_controller.yaml").read_text())
    assert params["tracking_controller"]["ros__parameters"]["command_key_file"] == str(key_file)
