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
from ductbot_control.core.nested import flatten

TIME_MODES = ("lockstep", "realtime")
# Integer parameters; every other number is a double (a YAML "40" must not become an int
# parameter that the node declared as a double).
INTEGER_PARAMETERS = ("seed", "required_subscribers.odom", "required_subscribers.outputs",
                      "required_subscribers.clock", "required_subscribers.diagnostics",
                      "required_subscribers.torques", "required_subscribers.errors",
                      "required_subscribers.state")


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


def node_parameters(scenario: Scenario, time_mode: str, recording: bool,
                    external_plant: bool = False, watchers: int = 1,
                    ) -> dict[str, dict[str, Any]]:
    """``{node_name: {dotted.parameter: value}}`` for the graph running ``scenario``.

    ``watchers``: subscribers of /diagnostics outside the graph (the bringup's own probe).
    """
    if time_mode not in TIME_MODES:
        raise ValueError(f"time_mode must be one of {TIME_MODES}, got {time_mode!r}")
    recorders = 1 if recording else 0
    platform = dataclasses.asdict(scenario.build_platform_params())
    duct = scenario.build_duct()
    sensors = dataclasses.asdict(scenario.sensors)
    sim: dict[str, Any] = {
        "use_sim_time": False,  # the simulator owns /clock
        "time_mode": time_mode,
        "control_rate_hz": scenario.control_rate_hz,
        "physics_rate_hz": scenario.physics_rate_hz,
        "seed": scenario.seed,
        "duration_s": scenario.duration_s,
        # one commander: only the tracking controller's /wheel_torques (docs/security.md)
        "commander_node": "/tracking_controller",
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
    }
    controller = {
        "use_sim_time": False,  # it runs on its odometry's stamps (no /clock wake-ups)
        "controller": scenario.controller.type,
        "icr_x_mode": scenario.controller.icr_x_mode,
        "icr_x_m": scenario.controller.icr_x_m,
        "control_rate_hz": scenario.control_rate_hz,
        "required_subscribers": {"torques": 1 + recorders, "errors": recorders},
        "platform": platform,
        "gains": scenario.build_controller_gains(),
    }
    # With the simulator (lockstep or realtime) the reference runs on its /clock messages:
    # t = 0 is sim time 0 and every step gets its /reference/state. Next to a real driver:
    # a wall-clock timer, t = 0 when the reference publisher starts.
    reference = {
        "use_sim_time": False,
        "state_trigger": "timer" if external_plant else "clock",
        "required_subscribers": {"state": recorders},
        "spec_yaml": yaml.safe_dump(dict(scenario.to_dict()["reference"]),
                                    default_flow_style=True).strip(),
        "duration_s": scenario.duration_s,
        "sample_period_s": 0.1,
        "publish_rate_hz": scenario.control_rate_hz,
    }
    nodes = {"reference_publisher": reference, "tracking_controller": controller}
    if not external_plant:
        nodes["platform_sim"] = sim
    return {name: _flatten(params) for name, params in nodes.items()}


def write_params_files(params: dict[str, dict[str, Any]], directory: Path) -> dict[str, Path]:
    """One ROS params file per node (``node: ros__parameters: {...}``)."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = {}
    for node, flat in params.items():
        path = directory / f"{node}.yaml"
        path.write_text(yaml.safe_dump({node: {"ros__parameters": flat}}, sort_keys=True))
        paths[node] = path
    return paths
