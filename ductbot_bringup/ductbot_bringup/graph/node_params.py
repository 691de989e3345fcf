"""Scenario -> ROS parameters of each node, so the graph runs exactly what `ductbot simulate` runs.

The core objects are built from the scenario with the same builders the offline runner uses
(platform set + overrides, brush, merged gains, duct walls) and handed to the nodes as flat,
dotted parameters in ROS params files (``--ros-args --params-file``). ROS-free.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ductbot_bringup.offline.scenario import Scenario
from ductbot_bringup.offline.sensing import SensorConfig, sensor_config
from ductbot_control.core.frames import MAP_FRAME
from ductbot_control.core.nested import flatten
from ductbot_control.ros.topics import LOCALIZER_ODOM, ODOM
from ductbot_sim.core.sensors import ranger_layout

TIME_MODES = ("lockstep", "realtime")
# Integer parameters; every other number is a double (a YAML "40" must not become an int
# parameter that the node declared as a double).
INTEGER_PARAMETERS = ("seed", "required_subscribers.odom", "required_subscribers.outputs",
                      "required_subscribers.clock", "required_subscribers.diagnostics",
                      "required_subscribers.torques", "required_subscribers.errors",
                      "required_subscribers.state", "required_subscribers.estimate",
                      "rangers.n_per_side", "rangers.n_rays", "localizer.stuck_count",
                      "localizer.fault_count", "localizer.recover_count")


def _flatten(config: dict[str, Any]) -> dict[str, Any]:
    """Flat parameters with the types the nodes declare: lists of doubles, and doubles for
    every number but the :data:`INTEGER_PARAMETERS`."""
    flat = {}
    for name, value in flatten(config).items():
        if isinstance(value, list):
            value = [float(v) for v in value]
        elif isinstance(value, int) and not isinstance(value, bool):
            value = value if name in INTEGER_PARAMETERS else float(value)
        flat[name] = value
    return flat


LOCKSTEP_ODOM_TIMEOUT_S = 5.0  # = platform_sim's lockstep_timeout_s default


def node_parameters(scenario: Scenario, time_mode: str, recording: bool,
                    external_plant: bool = False, watchers: int = 1,
                    command_key_file: Path | None = None,
                    sensing: SensorConfig | None = None) -> dict[str, dict[str, Any]]:
    """``{node_name: {dotted.parameter: value}}`` for the graph running ``scenario``.

    ``watchers``: subscribers of /diagnostics outside the graph (the bringup's own probe).
    ``command_key_file``: the run's command key, handed to the controller (it signs) and the
    simulator (it verifies) by path only (docs/security.md).
    ``sensing``: the driver models (default: the scenario's; a robot file's: graph/robot.py).
    """
    key_file = str(command_key_file) if command_key_file is not None else ""
    if time_mode not in TIME_MODES:
        raise ValueError(f"time_mode must be one of {TIME_MODES}, got {time_mode!r}")
    recorders = 1 if recording else 0
    platform = dataclasses.asdict(scenario.build_platform_params())
    duct = scenario.build_duct()
    sensors = dataclasses.asdict(scenario.sensors)
    sensing = sensing or sensor_config(scenario)
    sim: dict[str, Any] = {
        "use_sim_time": False,  # the simulator owns /clock
        "time_mode": time_mode,
        "control_rate_hz": scenario.control_rate_hz,
        "physics_rate_hz": scenario.physics_rate_hz,
        "seed": scenario.seed,
        "duration_s": scenario.duration_s,
        # one commander: only the tracking controller's /wheel_torques (docs/security.md)
        "commander_node": "/tracking_controller",
        "command_key_file": key_file,
        "required_subscribers": {
            "odom": 1 + recorders, "outputs": recorders,
            # the recorder, and the reference publisher (its /clock trigger)
            "clock": recorders + 1,
            "diagnostics": recorders + watchers},
        "plant": {"fidelity": scenario.plant.fidelity, "icr_x_m": scenario.plant.icr_x_m},
        "initial_pose": dataclasses.asdict(scenario.initial_pose),
        "platform": platform,
        "brush": dataclasses.asdict(scenario.build_brush_params()),
        "duct": {"enabled": duct is not None,
                 "width_m": duct.width_m if duct is not None else scenario.duct.width_m,
                 "walls_xy": (np.asarray(duct.walls_m).ravel().tolist() if duct is not None
                              else [0.0, 0.0, 1.0, 0.0])},
        "sensors": sensors,
        # driver-like outputs (wheel odometry, /imu, rangers) unless the feedback is the truth
        "outputs": "truth" if scenario.feedback == "truth" else "driver",
        "encoder": dataclasses.asdict(sensing.encoder),
        "gyro": dataclasses.asdict(sensing.gyro),
        "rangers": dataclasses.asdict(sensing.rangers),
    }
    controller = {
        "use_sim_time": False,  # it runs on its odometry's stamps (no /clock wake-ups)
        "command_key_file": key_file,
        "controller": scenario.controller.type,
        "icr_x_mode": scenario.controller.icr_x_mode,
        "icr_x_m": scenario.controller.icr_x_m,
        "control_rate_hz": scenario.control_rate_hz,
        # lockstep: the plant waits for each answer, so a pause of the graph on a loaded machine
        # is not a lost driver; the odometry watchdog waits as long as the plant's gate does
        **({"odom_timeout_s": LOCKSTEP_ODOM_TIMEOUT_S} if time_mode == "lockstep" else {}),
        "required_subscribers": {"torques": 1 + recorders, "errors": recorders},
        # the controller's nominal model (controller.nominal_model: the set without overrides)
        "platform": dataclasses.asdict(scenario.build_controller_params()),
        "gains": scenario.build_controller_gains(),
        "feedback_topic": (LOCALIZER_ODOM.name if scenario.feedback == "localizer"
                           else ODOM.name),
        # the localizer's estimate is in map (docs/interfaces.md, "Frame ids")
        **({"frame_ids": {"feedback": MAP_FRAME}} if scenario.feedback == "localizer" else {}),
    }
    # With the simulator (lockstep or realtime) the reference runs on its /clock messages:
    # t = 0 is sim time 0 and every step gets its /reference/state. Next to a real driver:
    # a wall-clock timer, t = 0 when the reference publisher starts.
    reference = {
        "use_sim_time": False,
        "state_trigger": "timer" if external_plant else "clock",
        "required_subscribers": {"state": recorders},
        "spec_yaml": yaml.safe_dump(reference_spec(scenario, external_plant),
                                    default_flow_style=True).strip(),
        "duration_s": scenario.duration_s,
        "sample_period_s": 0.1,
        "publish_rate_hz": scenario.control_rate_hz,
    }
    nodes = {"reference_publisher": reference, "tracking_controller": controller}
    if scenario.feedback == "localizer":
        nodes["duct_localizer"] = localizer_parameters(scenario, sensing, recorders)
    if not external_plant:
        nodes["platform_sim"] = sim
    return {name: _flatten(params) for name, params in nodes.items()}


def reference_spec(scenario: Scenario, external_plant: bool) -> dict[str, Any]:
    """The spec the reference publisher gets. With the simulator: the scenario's, anchored at
    the initial pose if ``start: at_robot`` (as ``ductbot simulate`` runs it). Next to a
    driver: ``start: at_robot`` unless the scenario says otherwise, left for the controller to
    anchor at the first odometry it answers (core/reference_anchor.py)."""
    if not external_plant:
        return scenario.reference_spec()
    return {"start": "at_robot", **scenario.to_dict()["reference"]}


def localizer_parameters(scenario: Scenario, sensing: SensorConfig, recorders: int
                         ) -> dict[str, Any]:
    """The duct_localizer's parameters: the scenario's duct map, the simulator's ranger layout
    and the start pose (the wheel odometry's origin)."""
    duct_map = scenario.build_duct_map()
    assert duct_map is not None  # the scenario refuses feedback: localizer without a duct
    layout = ranger_layout(sensing.rangers, scenario.build_platform_params())
    return {
        "use_sim_time": False,  # it runs on its inputs' stamps
        "control_rate_hz": scenario.control_rate_hz,
        "rangers": {"names": ",".join(s.name for s in layout),
                    "mounts_xyyaw": [v for s in layout for v in (s.x_m, s.y_m, s.yaw_rad)],
                    "fov_rad": layout[0].fov_rad, "n_rays": layout[0].n_rays,
                    "noise_std_m": max(layout[0].noise_std_m, 1e-4)},
        "duct_map": {"centreline_xy": duct_map.centreline_m.ravel().tolist(),
                     "width_m": duct_map.width_m},
        "initial_pose": dataclasses.asdict(scenario.initial_pose),
        "required_subscribers": {"estimate": 1 + recorders},
        "localizer": dataclasses.asdict(sensing.localizer),
    }


def write_params_files(params: dict[str, dict[str, Any]], directory: Path) -> dict[str, Path]:
    """One ROS params file per node (``node: ros__parameters: {...}``)."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = {}
    for node, flat in params.items():
        path = directory / f"{node}.yaml"
        path.write_text(yaml.safe_dump({node: {"ros__parameters": flat}}, sort_keys=True))
        paths[node] = path
    return paths
