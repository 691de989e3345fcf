"""``ductbot run --robot FILE``: the robot's own description. ROS-free.

A YAML mapping (every field documented, with units and how to measure it, in docs/robot.md)::

    name: my-robot                # free text, printed and kept in RUN/robot.yaml
    platform:                     # PlatformParams fields (docs/model.md); omitted: the default
      m_kg: 16.0                  #   set's value
      tau_max_nm: 0.95
    driver:
      command_timeout_s: 0.2      # the driver's watchdog and stale bound [s]
    encoders:                     # EncoderParams fields (the driver's wheel odometry)
      ticks_per_rev: 4096
      wheel_separation_multiplier: 1.0
    sensors:                      # the ultrasonic rangers (docs/sensing.md)
      rate_hz: 20.0               #   one model for every ranger: rate, cone, range, noise
      fov_rad: 0.2618
      n_rays: 5
      min_range_m: 0.02
      max_range_m: 4.0
      noise_std_m: 0.003
      rangers:                    #   the layout; omitted: two per side at the body sides
        - {name: front_left, x_m: 0.1, y_m: 0.115, yaw_rad: 1.5708}

``platform`` becomes ``plant.overrides`` of the scenario and ``sensors.noise_std_m`` /
``max_range_m`` its ``sensors.ultrasonic_noise_std_m`` / ``ultrasonic_max_range_m`` (before
the ``--set`` overrides, which win): the controller's nominal model and, with the simulator,
the simulated plant, through the same path as every other platform value
(graph/node_params.py). ``encoders`` and the rest of ``sensors`` replace fields of the
scenario's driver models (:meth:`Robot.sensing`, the ``SensorConfig`` node_params builds the
simulator's ``encoder.*`` / ``rangers.*`` and the localizer's ``rangers.*`` parameters from).
``platform.tau_max_nm`` and ``driver.command_timeout_s`` are the limits the driver side gets:
platform_sim's parameters with the simulator; next to a driver, ``RUN/params/driver.yaml``
with the template driver's parameter names (``tau_max_nm``, ``command_timeout_s``, and
``ticks_per_rev`` if the file gives it) to start it with. Refused (ValueError, exit 2, one
line): unknown keys, values that are not finite numbers or outside their models' ranges, a
timeout <= 0, ranger names the graph does not know or given twice, rangers outside the
robot's footprint, and ``controller.nominal_model: true`` (it would drop the robot from the
controller's model).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ductbot_bringup.offline.scenario import Scenario
from ductbot_bringup.offline.scenario_schema import SensorsSection
from ductbot_bringup.offline.sensing import SensorConfig, sensor_config
from ductbot_bringup.yaml_files import read_yaml_mapping
from ductbot_control.core.params import PlatformParams, load_platform_params
from ductbot_control.ros.topics import RANGER_LAYOUT_NAMES
from ductbot_sim.core.sensors import EncoderParams, RangerParams, ranger_layout

DEFAULT_COMMAND_TIMEOUT_S = 0.2  # the contract's (docs/interfaces.md)
PLATFORM_FIELDS = tuple(f.name for f in dataclasses.fields(PlatformParams))
ENCODER_FIELDS = tuple(f.name for f in dataclasses.fields(EncoderParams))
# sensors: RangerParams fields of the one ranger model, and the scenario keys of the two the
# scenario already has (so that --set still wins over the robot file)
RANGER_FIELDS = ("rate_hz", "fov_rad", "n_rays", "min_range_m")
SCENARIO_SENSOR_KEYS = {"noise_std_m": "sensors.ultrasonic_noise_std_m",
                        "max_range_m": "sensors.ultrasonic_max_range_m"}
MOUNT_FIELDS = ("name", "x_m", "y_m", "yaw_rad")
FOOTPRINT_TOLERANCE_M = 1e-9  # a mount exactly on the footprint's edge is inside


@dataclass(frozen=True)
class Robot:
    """A validated robot description (see the module doc)."""

    name: str
    platform: dict[str, float]
    command_timeout_s: float
    encoder: dict[str, float]  # EncoderParams fields given
    rangers: dict[str, Any]  # RangerParams fields given (the layout: names, mounts_xyyaw)
    scenario_sensors: dict[str, float]  # scenario keys (SCENARIO_SENSOR_KEYS) given

    def overrides(self) -> list[str]:
        """The ``--set`` overrides that give the scenario this robot's platform and rangers'
        noise and range."""
        return ([f"plant.overrides.{key}={value!r}" for key, value in self.platform.items()]
                + [f"{key}={value!r}" for key, value in self.scenario_sensors.items()])

    def sensing(self, scenario: Scenario) -> SensorConfig:
        """The scenario's driver models with this robot's encoders and ranger layout
        (ValueError if the scenario's ranger fault names a ranger the robot lacks, or its
        ranger range limits contradict the robot's)."""
        base = sensor_config(scenario)
        try:
            rangers = dataclasses.replace(base.rangers, **self.rangers)
            ranger_layout(rangers, scenario.build_platform_params())
        except ValueError as exc:
            raise ValueError(f"robot file and scenario: rangers: {exc}") from None
        return dataclasses.replace(base, encoder=dataclasses.replace(base.encoder,
                                                                      **self.encoder),
                                   rangers=rangers)

    def tau_max_nm(self) -> float:
        """The robot's torque limit: the file's, else the default platform set's [N*m]."""
        return load_platform_params(overrides=self.platform).tau_max_nm

    def driver_parameters(self, tau_max_nm: float) -> dict[str, float]:
        """The limits a driver is offered (the template driver's parameter names)."""
        limits = {"tau_max_nm": float(tau_max_nm), "command_timeout_s": self.command_timeout_s}
        if "ticks_per_rev" in self.encoder:
            limits["ticks_per_rev"] = self.encoder["ticks_per_rev"]
        return limits


def _known(where: str, mapping: Mapping[str, Any], known: tuple[str, ...]) -> None:
    unknown = sorted(set(map(str, mapping)) - set(known))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown} (known: {', '.join(known)})")


def _number(where: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or (positive and not value > 0.0):
        raise ValueError(f"{where} must be a finite number{' > 0' if positive else ''}, "
                         f"got {value!r}")
    return float(value)


def _mapping(where: str, value: Any) -> Mapping[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{where} must be a mapping, got {value!r}")
    return value


def _layout(source: str, raw: Any) -> dict[str, Any]:
    """``names`` and ``mounts_xyyaw`` (RangerParams) of the ``sensors.rangers`` list."""
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"{source}: sensors.rangers must be a non-empty list, got {raw!r}")
    names, mounts = [], []
    for i, mount in enumerate(raw):
        where = f"{source}: sensors.rangers[{i}]"
        mount = _mapping(where, mount)
        _known(where, mount, MOUNT_FIELDS)
        missing = [k for k in MOUNT_FIELDS if k not in mount]
        if missing:
            raise ValueError(f"{where}: missing {missing}")
        name = mount["name"]
        if name not in RANGER_LAYOUT_NAMES:  # the topics the recorder and the bag reader know
            raise ValueError(f"{where}: name must be one of {list(RANGER_LAYOUT_NAMES)}, "
                             f"got {name!r}")
        if name in names:
            raise ValueError(f"{source}: sensors.rangers: duplicate ranger name {name!r}")
        names.append(name)
        mounts += [_number(f"{where}.{k}", mount[k]) for k in MOUNT_FIELDS[1:]]
    return {"names": ",".join(names), "mounts_xyyaw": tuple(mounts)}


def _check_footprint(source: str, rangers: RangerParams, platform: PlatformParams) -> None:
    """Every ranger on the robot: x from the rear to the front axle (CM frame: a_m - L_m to
    a_m), |y| up to the wheel centre line t_m (the model's only outline of the body)."""
    x_rear, x_front, t = platform.a_m - platform.L_m, platform.a_m, platform.t_m
    tol = FOOTPRINT_TOLERANCE_M
    for s in ranger_layout(rangers, platform):
        if not (x_rear - tol <= s.x_m <= x_front + tol and abs(s.y_m) <= t + tol):
            raise ValueError(f"{source}: sensors.rangers: {s.name} at x {s.x_m:g} m, "
                             f"y {s.y_m:g} m is outside the robot (x in [{x_rear:g}, "
                             f"{x_front:g}] m, |y| <= {t:g} m)")


def parse_robot(raw: Any, source: str = "robot file") -> Robot:
    """A :class:`Robot` from the loaded YAML ``raw``; ValueError naming the bad key."""
    if not isinstance(raw, Mapping):
        raise ValueError(f"{source}: must be a YAML mapping, got {type(raw).__name__}")
    _known(source, raw, ("name", "platform", "driver", "encoders", "sensors"))
    platform_raw = _mapping(f"{source}: platform", raw.get("platform"))
    driver_raw = _mapping(f"{source}: driver", raw.get("driver"))
    encoders_raw = _mapping(f"{source}: encoders", raw.get("encoders"))
    sensors_raw = _mapping(f"{source}: sensors", raw.get("sensors"))
    _known(f"{source}: platform", platform_raw, PLATFORM_FIELDS)
    _known(f"{source}: driver", driver_raw, ("command_timeout_s",))
    _known(f"{source}: encoders", encoders_raw, ENCODER_FIELDS)
    _known(f"{source}: sensors", sensors_raw,
           (*RANGER_FIELDS, *SCENARIO_SENSOR_KEYS, "rangers"))
    platform = {str(k): _number(f"{source}: platform.{k}", v) for k, v in platform_raw.items()}
    try:  # the platform's own range and consistency checks, on the set it overrides
        params = load_platform_params(overrides=platform)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: platform: {exc}") from None
    timeout = _number(f"{source}: driver.command_timeout_s",
                      driver_raw.get("command_timeout_s", DEFAULT_COMMAND_TIMEOUT_S), positive=True)
    encoder = {str(k): _number(f"{source}: encoders.{k}", v) for k, v in encoders_raw.items()}
    try:
        EncoderParams(**encoder)
    except ValueError as exc:
        raise ValueError(f"{source}: encoders.{exc}") from None
    rangers: dict[str, Any] = {k: _number(f"{source}: sensors.{k}", sensors_raw[k])
                               for k in RANGER_FIELDS if k in sensors_raw}
    if "n_rays" in rangers:
        if not float(rangers["n_rays"]).is_integer():
            raise ValueError(f"{source}: sensors.n_rays must be an integer, "
                             f"got {sensors_raw['n_rays']!r}")
        rangers["n_rays"] = int(rangers["n_rays"])
    if "rangers" in sensors_raw:
        rangers.update(_layout(source, sensors_raw["rangers"]))
    scenario_sensors = {key: _number(f"{source}: sensors.{name}", sensors_raw[name])
                        for name, key in SCENARIO_SENSOR_KEYS.items() if name in sensors_raw}
    # the scenario schema's defaults where the file gives none (the robot is checked alone
    # here, and again with the run's scenario in Robot.sensing)
    defaults = SensorsSection()
    model: dict[str, Any] = {"noise_std_m": defaults.ultrasonic_noise_std_m,
                             "max_range_m": defaults.ultrasonic_max_range_m}
    model.update({name: scenario_sensors[key] for name, key in SCENARIO_SENSOR_KEYS.items()
                  if key in scenario_sensors})
    try:  # the simulator's ranger model: ranges, cone, ray count, layout
        layout_params = RangerParams(**rangers, **model)
        _check_footprint(source, layout_params, params)
    except ValueError as exc:
        message = str(exc)
        raise ValueError(message if message.startswith(source)
                         else f"{source}: sensors: {message}") from None
    return Robot(str(raw.get("name", "")), platform, timeout, encoder, rangers, scenario_sensors)


def load_robot(path: Path) -> Robot:
    """The robot description in ``path``; ValueError (exit 2) if it is unreadable or invalid."""
    source = f"robot file {path}"
    raw = read_yaml_mapping(path, source)
    if not raw:  # an empty file describes no robot: most likely the wrong file
        raise ValueError(f"{source}: empty (expected the sections name, platform, driver, "
                         "encoders, sensors)")
    return parse_robot(raw, source)


def offer_driver_limits(robot: Robot, tau_max_nm: float, params_dir: Path) -> str:
    """Next to a driver: ``params_dir/driver.yaml`` (the template driver's parameter names, for
    any node: ``/**``) and the line that says how to start a driver with it."""
    limits = robot.driver_parameters(tau_max_nm)
    path = params_dir / "driver.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": limits}}, sort_keys=True))
    return (f"driver limits of the robot: tau_max_nm {limits['tau_max_nm']:g} N*m, "
            f"command_timeout_s {limits['command_timeout_s']:g} s; start the driver with "
            f"--ros-args --params-file {path}")
