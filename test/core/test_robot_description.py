"""``ductbot run --robot FILE``: the robot description is validated (exit 2, one line), becomes
the controller's nominal model through the scenario, its encoders and ranger layout reach the
simulator and the localizer, and its limits are offered to the driver."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ductbot_bringup.graph.node_params import node_parameters
from ductbot_bringup.graph.robot import load_robot, offer_driver_limits, parse_robot
from ductbot_bringup.graph.run_args import scenario_from_args
from ductbot_bringup.offline.sensing import sensor_config
from ductbot_sim.core.sensors import RangerParams, ranger_layout

ROBOT = {"name": "heavy", "platform": {"m_kg": 16.0, "I_kgm2": 0.39, "tau_max_nm": 1.2},
         "driver": {"command_timeout_s": 0.3}}
LAYOUT = [{"name": "front_left", "x_m": 0.12, "y_m": 0.1, "yaw_rad": 1.4},
          {"name": "rear_right", "x_m": -0.14, "y_m": -0.115, "yaw_rad": -1.6},
          {"name": "left", "x_m": 0.0, "y_m": 0.115, "yaw_rad": 1.5707963267948966}]
SENSED = {**ROBOT, "encoders": {"ticks_per_rev": 1024, "wheel_separation_multiplier": 1.2},
          "sensors": {"rate_hz": 25.0, "fov_rad": 0.3, "n_rays": 3, "min_range_m": 0.05,
                      "max_range_m": 1.5, "noise_std_m": 0.004, "rangers": LAYOUT}}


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


def test_the_encoders_and_rangers_reach_the_simulator_and_the_localizer(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(SENSED))
    scenario, robot = scenario_from_args(args_for(path))  # type: ignore[arg-type]
    assert robot is not None
    # noise and range through the scenario's own keys (a --set still wins)
    assert (scenario.sensors.ultrasonic_noise_std_m, scenario.sensors.ultrasonic_max_range_m) \
        == (0.004, 1.5)
    params = node_parameters(scenario, "lockstep", True, sensing=robot.sensing(scenario))
    sim, loc = params["platform_sim"], params["duct_localizer"]
    assert (sim["encoder.ticks_per_rev"], sim["encoder.wheel_separation_multiplier"]) \
        == (1024.0, 1.2)
    mounts = [v for m in LAYOUT for v in (m["x_m"], m["y_m"], m["yaw_rad"])]
    assert sim["rangers.names"] == loc["rangers.names"] == "front_left,rear_right,left"
    assert sim["rangers.mounts_xyyaw"] == loc["rangers.mounts_xyyaw"] == mounts
    assert (sim["rangers.fov_rad"], sim["rangers.n_rays"], sim["rangers.min_range_m"],
            sim["rangers.max_range_m"], sim["rangers.noise_std_m"], sim["rangers.rate_hz"]) \
        == (0.3, 3, 0.05, 1.5, 0.004, 25.0)
    assert isinstance(sim["rangers.n_rays"], int) and isinstance(loc["rangers.n_rays"], int)
    assert (loc["rangers.fov_rad"], loc["rangers.n_rays"], loc["rangers.noise_std_m"]) \
        == (0.3, 3, 0.004)
    # the simulator builds its sensors from those parameters as the node does
    rebuilt = RangerParams(**{k.split(".", 1)[1]: v for k, v in sim.items()
                              if k.startswith("rangers.")})
    sensors = ranger_layout(rebuilt, scenario.build_platform_params())
    assert [(s.name, s.x_m, s.y_m, s.yaw_rad, s.n_rays) for s in sensors] == \
        [(m["name"], m["x_m"], m["y_m"], m["yaw_rad"], 3) for m in LAYOUT]
    # without a robot file: the scenario's (default) layout and encoders
    plain = node_parameters(scenario, "lockstep", True)["platform_sim"]
    assert plain["encoder.ticks_per_rev"] == 4096.0 and plain["rangers.names"] == ""
    assert sensor_config(scenario).rangers == RangerParams(
        noise_std_m=0.004, max_range_m=1.5, dropout_prob=0.0)


def test_the_driver_is_offered_the_encoder_resolution_when_given(tmp_path: Path) -> None:
    offer_driver_limits(parse_robot(SENSED), 1.2, tmp_path)
    written = yaml.safe_load((tmp_path / "driver.yaml").read_text())
    assert written["/**"]["ros__parameters"]["ticks_per_rev"] == 1024.0


def _with_sensors(**changes: object) -> dict[str, object]:
    return {"sensors": {**SENSED["sensors"], **changes}}  # type: ignore[dict-item]


@pytest.mark.parametrize("raw, message", [
    ({"encoders": {"ticks": 1024}}, "encoders: unknown key(s) ['ticks']"),
    ({"encoders": {"ticks_per_rev": 0}}, "encoders.ticks_per_rev must be > 0"),
    ({"encoders": {"ticks_per_rev": float("inf")}}, "encoders.ticks_per_rev must be a finite"),
    ({"sensors": {"cone_deg": 15}}, "sensors: unknown key(s) ['cone_deg']"),
    (_with_sensors(n_rays=2.5), "sensors.n_rays must be an integer"),
    (_with_sensors(n_rays=12), "n_rays must be an integer in [1, 9]"),
    (_with_sensors(fov_rad=4.0), "fov_rad must be in [0, pi)"),
    (_with_sensors(min_range_m=2.0), "need 0 <= min_range_m < max_range_m"),
    (_with_sensors(noise_std_m=float("nan")), "sensors.noise_std_m must be a finite number"),
    (_with_sensors(rangers=[]), "sensors.rangers must be a non-empty list"),
    (_with_sensors(rangers=[LAYOUT[0], LAYOUT[0]]), "duplicate ranger name 'front_left'"),
    (_with_sensors(rangers=[{**LAYOUT[0], "name": "sonar_1"}]), "name must be one of"),
    (_with_sensors(rangers=[{**LAYOUT[0], "z_m": 0.1}]), "unknown key(s) ['z_m']"),
    (_with_sensors(rangers=[{"name": "left", "x_m": 0.0}]), "missing ['y_m', 'yaw_rad']"),
    (_with_sensors(rangers=[{**LAYOUT[0], "y_m": 0.2}]), "front_left at x 0.12 m, y 0.2 m is "
                                                          "outside the robot"),
    (_with_sensors(rangers=[{**LAYOUT[0], "x_m": -0.16}]), "is outside the robot"),
    (_with_sensors(rangers=[{**LAYOUT[0], "x_m": float("nan")}]), "rangers[0].x_m must be a"),
    (_with_sensors(rangers=LAYOUT + [{**LAYOUT[0], "name": n} for n in
                                     ("front_right", "rear_left")]), "1 to 4 distinct names"),
    ({"encoders": [1]}, "encoders must be a mapping"),
])
def test_a_bad_encoder_or_sensor_section_is_refused_naming_the_key(raw: object,
                                                                   message: str) -> None:
    with pytest.raises(ValueError) as err:
        parse_robot(raw)
    assert message in str(err.value)


def test_a_scenario_fault_on_a_ranger_the_robot_lacks_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(SENSED))
    with pytest.raises(ValueError, match="robot file and scenario: rangers: fault_ranger"):
        scenario_from_args(args_for(path, "sensors.ranger_fault=dead",  # type: ignore[arg-type]
                                    "sensors.ranger_fault_ranger=rear_left"))


def test_range_limits_contradicting_the_scenarios_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"sensors": {"min_range_m": 1.0}}))  # < the default 4 m
    with pytest.raises(ValueError, match="robot file and scenario: rangers: need 0 <= "
                                         "min_range_m < max_range_m"):
        scenario_from_args(args_for(path, "sensors.ultrasonic_max_range_m=0.5"))  # type: ignore[arg-type]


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
    (tmp_path / "empty.yaml").write_text("# nothing yet\n")
    with pytest.raises(ValueError, match="^robot file .*empty.yaml: empty "):
        load_robot(tmp_path / "empty.yaml")


def test_robot_and_nominal_model_together_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(ROBOT))
    with pytest.raises(ValueError, match="controller.nominal_model: true would drop it"):
        scenario_from_args(args_for(path, "controller.nominal_model=true"))  # type: ignore[arg-type]


@pytest.mark.parametrize("raw, message", [
    ({"platform": {"m_kg": 0.0}}, "m_kg must be > 0"),
    (_with_sensors(rangers=[LAYOUT[1], LAYOUT[1]]), "duplicate ranger name 'rear_right'"),
])
def test_ductbot_run_with_a_bad_robot_file_exits_2_with_one_line(
        tmp_path: Path, raw: object, message: str) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(raw))
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "ductbot_bringup.cli.main", "run", "--robot",
                           str(path), "--out", str(out)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ductbot: error: robot file") and \
        message in lines[0], proc.stderr
    assert not out.exists()  # refused before anything is created
