"""platform_sim's configuration: its ROS parameters (defaults, descriptions, read-only ones)
and the validated :class:`SimConfig` built from them (a bad value raises ValueError naming it)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ductbot_control.core.command_auth import CommandKey, read_key
from ductbot_control.core.frames import checked_frame
from ductbot_control.core.params import PlatformParams, load_platform_params
from ductbot_control.ros.parameters import (
    build_section,
    dataclass_docs,
    flatten,
    node_defaults,
)
from ductbot_sim import driver_config as drv
from ductbot_sim.core.brush import BrushParams
from ductbot_sim.core.commander import CommanderGuard
from ductbot_sim.core.duct import Duct
from ductbot_sim.core.plant import PlantParams

TIME_MODES = ("lockstep", "realtime")
READ_ONLY = ("time_mode", "command_key_file", "command_frame_id", "control_rate_hz",
             "physics_rate_hz", "seed",
             "initial_pose.x_m", "initial_pose.y_m", "initial_pose.yaw_rad", "plant.fidelity",
             *drv.default_parameters())
DOCS = {
    "time_mode": "lockstep (advance on each answered command) or realtime (wall-clock timer)",
    "control_rate_hz": "control (and publication) rate", "physics_rate_hz": "RK4 physics rate",
    "lockstep_timeout_s": "lockstep: wall time to wait for the answering command",
    "command_timeout_s": "realtime watchdog: zero torque after no valid command for; also "
                         "the stale bound: a command stamped this much before now is stale",
    "command_future_tolerance_s": "a command stamped more than this after now (the latest "
                                  "odometry stamp) is rejected as from the future",
    "seed": "seed of the brush r_n and sensor-noise generators",
    "command_key_file": "file holding the run's command key (0600, 64 hex digits): only "
                        "commands tagged with it are applied; empty: no tags checked "
                        "(docs/security.md)",
    "command_frame_id": "frame id a /wheel_torques must carry, else rejected_frame "
                        "(docs/interfaces.md)",
    "commander_node": "the one node whose /wheel_torques are applied (fully qualified, e.g. "
                      "/tracking_controller; empty: any publisher; docs/security.md)",
    "duration_s": "stop stepping at this sim time (0: never)",
    "required_subscribers.odom": "subscribers /odom must have before stepping starts",
    "required_subscribers.clock": "subscribers /clock must have before stepping starts "
                                  "(every node on sim time, the bringup, a recorder)",
    "required_subscribers.diagnostics": "subscribers /diagnostics must have before start",
    "required_subscribers.outputs": "subscribers every other output must have before start",
    "plant.fidelity": "rigid or slip", "plant.icr_x_m": "ICR_x of the rigid fidelity",
    "duct.walls_xy": "duct wall segments, flattened x0 y0 x1 y1 ... in odom [m]",
    **dataclass_docs("platform", PlatformParams), **dataclass_docs("brush", BrushParams),
    **drv.DOCS,
}


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Everything the node runs with, built (and validated) from its parameters."""

    time_mode: str
    dt_s: float
    period_ns: int
    lockstep_timeout_s: float
    command_timeout_s: float
    future_tolerance_s: float
    seed: int
    duration_s: float
    required_odom: int
    required_clock: int
    required_diagnostics: int
    required_outputs: int
    plant: PlantParams
    initial_pose: tuple[float, float, float]
    duct: Duct | None
    sensor_noise: tuple[float, float, float]
    commander_node: str
    command_key: CommandKey | None  # from command_key_file; its repr hides the bytes
    command_frame_id: str
    driver: drv.DriverConfig | None  # outputs: driver


def build_config(c: dict[str, Any]) -> SimConfig:
    if c["time_mode"] not in TIME_MODES:
        raise ValueError(f"time_mode must be one of {TIME_MODES}, got {c['time_mode']!r}")
    rate, physics = float(c["control_rate_hz"]), float(c["physics_rate_hz"])
    if not (0.0 < rate <= physics):
        raise ValueError(f"need 0 < control_rate_hz <= physics_rate_hz, got {rate}, {physics}")
    period_ns = round(1e9 / rate)
    for key in ("lockstep_timeout_s", "command_timeout_s"):
        if not c[key] > 0.0:
            raise ValueError(f"{key} must be > 0, got {c[key]!r}")
    if not c["command_future_tolerance_s"] >= 0.0:
        raise ValueError("command_future_tolerance_s must be >= 0, "
                         f"got {c['command_future_tolerance_s']!r}")
    if c["duration_s"] < 0.0:
        raise ValueError(f"duration_s must be >= 0, got {c['duration_s']!r}")
    platform = build_section("platform", PlatformParams, c["platform"])
    plant = PlantParams(platform=platform, brush=build_section("brush", BrushParams, c["brush"]),
                        fidelity=c["plant"]["fidelity"], icr_x_m=float(c["plant"]["icr_x_m"]),
                        physics_dt_s=1.0 / physics)
    duct = None
    if c["duct"]["enabled"]:
        walls = np.asarray(c["duct"]["walls_xy"], float)
        if walls.size == 0 or walls.size % 4:
            raise ValueError(f"duct.walls_xy needs 4 numbers per segment, got {walls.size}")
        duct = Duct(walls_m=walls.reshape(-1, 2, 2), width_m=float(c["duct"]["width_m"]))
    s = c["sensors"]
    for key in ("ultrasonic_noise_std_m", "ultrasonic_dropout_prob"):
        if not s[key] >= 0.0:
            raise ValueError(f"sensors.{key} must be >= 0, got {s[key]!r}")
    p = c["initial_pose"]
    CommanderGuard(str(c["commander_node"]))  # validates the name
    return SimConfig(
        time_mode=c["time_mode"], dt_s=period_ns * 1e-9, period_ns=period_ns,
        lockstep_timeout_s=float(c["lockstep_timeout_s"]),
        command_timeout_s=float(c["command_timeout_s"]),
        future_tolerance_s=float(c["command_future_tolerance_s"]), seed=int(c["seed"]),
        duration_s=float(c["duration_s"]), required_odom=int(c["required_subscribers"]["odom"]),
        required_clock=int(c["required_subscribers"]["clock"]),
        required_diagnostics=int(c["required_subscribers"]["diagnostics"]),
        required_outputs=int(c["required_subscribers"]["outputs"]), plant=plant,
        initial_pose=(float(p["x_m"]), float(p["y_m"]), float(p["yaw_rad"])), duct=duct,
        sensor_noise=(float(s["ultrasonic_noise_std_m"]), float(s["ultrasonic_dropout_prob"]),
                      float(s["ultrasonic_max_range_m"])),
        commander_node=str(c["commander_node"]),
        command_key=read_key(c["command_key_file"]) if c["command_key_file"] else None,
        command_frame_id=checked_frame("command_frame_id", c["command_frame_id"]),
        driver=drv.build_driver_config(c))


def default_parameters() -> dict[str, Any]:
    defaults = node_defaults("ductbot_sim", "platform_sim.yaml", "platform_sim")
    defaults.update(flatten({"platform": dataclasses.asdict(load_platform_params()),
                             "brush": dataclasses.asdict(BrushParams())}))
    defaults.update(drv.default_parameters())
    return defaults
