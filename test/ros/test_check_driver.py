"""`ductbot check-driver` against live drivers: real processes over DDS on loopback.

It passes against the simulator (platform_sim, realtime) and the template driver, and fails,
naming the failed check, against three deliberately broken drivers (broken_drivers.py). The
driver is found by discovery (its /odom publisher) before check-driver starts; check-driver
itself waits for the first odometry and a matched /wheel_torques subscriber.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ductbot_bringup.graph.processes import ProcessGroup
from ductbot_control.ros.topics import ODOM

from conftest import python_argv
from discovery import wait_for_publishers

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
CHECK_TIMEOUT_S = 90.0   # it finishes on its own in about 15 s; generous on 2 shared cores


def executable(package: str, name: str) -> Path:
    return ROOT / "install" / package / "lib" / package / name


def check_driver(env: dict[str, str], *extra: str) -> tuple[int, str, str]:
    argv = [sys.executable, "-m", "ductbot_bringup.cli.main", "check-driver",
            "--domain-id", env["ROS_DOMAIN_ID"], *extra]
    done = subprocess.run(argv, env=env, capture_output=True, text=True,
                          timeout=CHECK_TIMEOUT_S)
    return done.returncode, done.stdout, done.stderr


def start_and_check(processes: ProcessGroup, env: dict[str, str], ros_node: object,
                    name: str, argv: list[str], log_dir: Path, *extra: str,
                    ) -> tuple[int, str, str]:
    driver = processes.start(name, argv, env, log_path=log_dir / f"{name}.log")
    assert wait_for_publishers(ros_node, ODOM.name, timeout_s=30.0), (  # type: ignore[arg-type]
        f"{name} published no /odom: {driver.log_path}")
    result = check_driver(env, *extra)
    assert driver.poll() is None, f"{name} died during the check (log {driver.log_path})"
    return result


def rows(table: str) -> dict[str, str]:
    """check name -> PASS / FAIL from the printed table."""
    out = {}
    for line in table.splitlines():
        for verdict in (" PASS ", " FAIL "):
            if verdict in line:
                out[line.split(verdict)[0].strip()] = verdict.strip()
    return out


@pytest.mark.parametrize("driver", ["platform_sim", "template_driver"])
def test_check_driver_passes_against_the_simulator_and_the_template(
        driver: str, processes: ProcessGroup, ros_env: dict[str, str], ros_node: object,
        tmp_path: Path) -> None:
    argv = [str(executable("ductbot_sim", driver))]
    if driver == "platform_sim":  # declares platform.tau_max_nm 0.95, command_timeout_s 0.2
        # (and encoder.ticks_per_rev); the template's commander_node default is the contract's
        argv += ["--ros-args", "-p", "time_mode:=realtime",
                 "-p", "commander_node:=/tracking_controller"]
        declared = "command_timeout_s 0.2, tau_max_nm 0.95, ticks_per_rev 4096"
    else:  # limits of its own, which check-driver reads from its parameters
        argv += ["--ros-args", "-p", "tau_max_nm:=0.8", "-p", "command_timeout_s:=0.3"]
        declared = "command_timeout_s 0.3, tau_max_nm 0.8"
    code, out, err = start_and_check(processes, ros_env, ros_node, driver, argv, tmp_path)
    verdicts = rows(out)
    assert code == 0, f"{out}\n{err}"
    assert len(verdicts) == 17 and set(verdicts.values()) == {"PASS"}, out
    assert verdicts["foreign command not applied"] == "PASS"
    assert "WHEELS WILL TURN" in err and "20 % of the limit" in err
    assert f"/{driver} declares {declared}; checking against command_timeout_s " in err, err


def test_check_driver_against_a_robot_file_fails_a_driver_with_another_torque_limit(
        processes: ProcessGroup, ros_env: dict[str, str], ros_node: object,
        tmp_path: Path) -> None:
    """The template started with 0.8 N*m and 0.3 s against a robot file of 0.95 N*m and 0.3 s:
    the torque row fails with both figures, the timeout row passes, and the encoder resolution
    (which the template does not declare) is not compared."""
    import yaml

    robot = tmp_path / "robot.yaml"
    robot.write_text(yaml.safe_dump({"platform": {"tau_max_nm": 0.95},
                                     "driver": {"command_timeout_s": 0.3},
                                     "encoders": {"ticks_per_rev": 1024}}))
    argv = [str(executable("ductbot_sim", "template_driver")), "--ros-args",
            "-p", "tau_max_nm:=0.8", "-p", "command_timeout_s:=0.3"]
    code, out, err = start_and_check(processes, ros_env, ros_node, "template_driver", argv,
                                     tmp_path, "--robot", str(robot))
    verdicts = rows(out)
    assert code == 1, f"{out}\n{err}"
    assert verdicts["torque limit is the robot file's"] == "FAIL", out
    row = next(line for line in out.splitlines() if line.startswith("torque limit"))
    assert "driver 0.8 N*m" in row and "robot file 0.95 N*m" in row, row
    assert verdicts["command timeout is the robot file's"] == "PASS", out
    assert not any(name.startswith("encoder resolution") for name in verdicts), out
    # the behaviour is checked against the limits the driver declares, as without --robot
    assert verdicts["over-limit command not applied"] == "PASS", out
    assert "torque limit is the robot file's" in err.splitlines()[-1]


@pytest.mark.parametrize(("fault", "named"), [
    ("applies_nan", "nonfinite command not applied"),
    ("no_watchdog", "watchdog zeroes torque"),
    ("future_stamps", "/odom stamps not in the future"),
])
def test_check_driver_fails_against_a_broken_driver_naming_the_failure(
        fault: str, named: str, processes: ProcessGroup, ros_env: dict[str, str],
        ros_node: object, tmp_path: Path) -> None:
    argv = python_argv(HERE / "broken_drivers.py", fault)
    code, out, err = start_and_check(processes, ros_env, ros_node, fault, argv, tmp_path)
    assert code == 1, f"{out}\n{err}"
    assert rows(out)[named] == "FAIL", out
    assert named in err.splitlines()[-1]  # the summary line names it


def test_with_a_command_key_the_template_applies_only_tagged_commands(
        processes: ProcessGroup, ros_env: dict[str, str], ros_node: object,
        tmp_path: Path) -> None:
    """docs/security.md: the template driver verifies tags with its key; check-driver tags
    its commands with the same key and every check passes; without the key nothing it sends
    is applied."""
    from ductbot_control.core.command_auth import new_key, write_key

    key_file = write_key(tmp_path / "secrets" / "command_key", new_key())
    argv = [str(executable("ductbot_sim", "template_driver")), "--ros-args",
            "-p", f"command_key_file:={key_file}"]
    code, out, err = start_and_check(processes, ros_env, ros_node, "template_driver", argv,
                                     tmp_path, "--command-key", str(key_file))
    command_rows = {name: verdict for name, verdict in rows(out).items()
                    if "command" in name or name.startswith(("watchdog", "recovers", "rejections"))}
    # (the /odom timing rows are the driver's, judged in the test above, and load-dependent)
    assert len(command_rows) == 11 and set(command_rows.values()) == {"PASS"}, \
        f"{code}\n{out}\n{err}"
    assert "tagged with the command key" in err
    code, out, err = check_driver(ros_env)  # untagged: refused, so no valid command applies
    assert code == 1 and rows(out)["valid command applied"] == "FAIL", out


def test_check_driver_without_a_driver_fails_saying_what_it_waited_for(
        ros_env: dict[str, str]) -> None:
    code, out, err = check_driver(ros_env, "--discovery-timeout", "2")
    assert code == 1
    assert f"no driver on domain {ros_env['ROS_DOMAIN_ID']}" in err and out == ""


@pytest.mark.parametrize("args", [["--tau-max", "nan"], ["--command-timeout", "-1"],
                                  ["--fraction", "0.9"], ["--odom-topic", "odom"],
                                  ["--domain-id", "999"], ["--commander", "tracking_controller"],
                                  ["--command-key", "/nonexistent/key"],
                                  ["--robot", "/nonexistent/robot.yaml"]])
def test_check_driver_refuses_bad_input_with_exit_2(args: list[str],
                                                    ros_env: dict[str, str]) -> None:
    code, out, err = check_driver(ros_env, *args)
    assert code == 2 and err.startswith("ductbot: error:") and "Traceback" not in err
