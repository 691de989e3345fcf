"""``ductbot run --robot FILE``: the robot description is validated (exit 2, one line), becomes
the controller's nominal model through the scenario, and its limits are offered to the driver."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ductbot_bringup.graph.node_params import node_parameters
from ductbot_bringup.graph.robot import load_robot, offer_driver_limits, parse_robot
from ductbot_bringup.graph.run_args import scenario_from_args

ROBOT = {"name": "heavy", "platform": {"m_kg": 16.0, "I_kgm2": 0.39, "tau_max_nm": 1.2},
         "driver": {"command_timeout_s": 0.3}}


def args_for(robot_file: Path, *sets: str) -> object:
    import argparse

    return argparse.Namespace(scenario="default", overrides=list(sets), controller=None,
                              brush_force=None, duration=None, robot=robot_file)


def test_the_robot_is_the_controllers_nominal_model_and_the_simulators_plant(
        tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(ROBOT))
    scenario, robot = scenario_from_args(args_for(path))  # type: ignore[arg-type]
    assert robot is not None and robot.name == "heavy" and robot.command_timeout_s == 0.3
    for external in (True, False):
        params = node_parameters(scenario, "realtime", True, external)
        controller = params["tracking_controller"]
        assert (controller["platform.m_kg"], controller["platform.I_kgm2"],
                controller["platform.tau_max_nm"]) == (16.0, 0.39, 1.2)
    assert node_parameters(scenario, "lockstep", True)["platform_sim"]["platform.m_kg"] == 16.0
    # --set wins over the robot file
    scenario, _ = scenario_from_args(args_for(path, "plant.overrides.m_kg=17"))  # type: ignore[arg-type]
    assert scenario.build_platform_params().m_kg == 17.0


def test_the_driver_is_offered_the_robots_limits(tmp_path: Path) -> None:
    robot = parse_robot(ROBOT)
    line = offer_driver_limits(robot, 1.2, tmp_path)
    written = yaml.safe_load((tmp_path / "driver.yaml").read_text())
    assert written == {"/**": {"ros__parameters": {"tau_max_nm": 1.2, "command_timeout_s": 0.3}}}
    assert f"--ros-args --params-file {tmp_path / 'driver.yaml'}" in line


@pytest.mark.parametrize("raw, message", [
    ({"platfrom": {}}, "unknown key(s) ['platfrom']"),
    ({"platform": {"mass_kg": 16}}, "platform: unknown key(s) ['mass_kg']"),
    ({"platform": {"m_kg": -1.0}}, "m_kg must be > 0"),
    ({"platform": {"m_kg": "heavy"}}, "platform.m_kg must be a finite number"),
    ({"platform": {"m_kg": float("nan")}}, "platform.m_kg must be a finite number"),
    ({"driver": {"command_timeout_s": 0}}, "command_timeout_s must be a finite number > 0"),
    ({"driver": {"watchdog": 1}}, "driver: unknown key(s) ['watchdog']"),
    ({"platform": [1, 2]}, "platform must be a mapping"),
    ([1, 2], "must be a YAML mapping"),
])
def test_a_bad_robot_description_is_refused_naming_the_key(raw: object, message: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_robot(raw)
    assert message in str(err.value)


def test_a_missing_or_unparsable_file_is_bad_input(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="^robot file .*absent.yaml: cannot read"):
        load_robot(tmp_path / "absent.yaml")
    (tmp_path / "bad.yaml").write_text("platform: {m_kg: [")
    with pytest.raises(ValueError, match="^robot file .*bad.yaml: not YAML [^\n]*$"):
        load_robot(tmp_path / "bad.yaml")


def test_robot_and_nominal_model_together_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(ROBOT))
    with pytest.raises(ValueError, match="controller.nominal_model: true would drop it"):
        scenario_from_args(args_for(path, "controller.nominal_model=true"))  # type: ignore[arg-type]


def test_ductbot_run_with_a_bad_robot_file_exits_2_with_one_line(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"platform": {"m_kg": 0.0}}))
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "ductbot_bringup.cli.main", "run", "--robot",
                           str(path), "--out", str(out)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ductbot: error: robot file") and \
        "m_kg must be > 0" in lines[0], proc.stderr
    assert not out.exists()  # refused before anything is created
