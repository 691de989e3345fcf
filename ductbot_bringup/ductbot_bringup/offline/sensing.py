"""A scenario's sensors and localizer for the closed loop (ROS-free): rows, state, noise.

``feedback: wheel_odometry | localizer`` elements of the batched closed loop (and the graph's
``platform_sim`` / ``duct_localizer`` nodes, through ``graph.node_params``) are built from the
same :class:`SensorConfig`: the driver models with the scenario's ``sensors`` section
(``ultrasonic_*`` noise, dropout and range, the injected ranger fault), the localizer's
defaults, the ranger layout as the localizer knows it (:func:`ranger_mounts`). The noise is
drawn from the scenario's own sensor stream (``sensors.driver_noise(seed)``), the same the
simulator node draws period by period, so an offline element equals a graph run and a single
run equals the same scenario inside any batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ductbot_bringup.offline.closed_loop import Sensing
from ductbot_bringup.offline.scenario import Scenario
from ductbot_control.core import localizer_kernels
from ductbot_control.core.duct_map import DuctMap
from ductbot_control.core.localizer import (
    LocalizerParams,
    RangerMount,
    initial_localizer_state,
    localizer_row,
)
from ductbot_control.core.params import PlatformParams
from ductbot_sim.core.duct import UltrasonicSensor
from ductbot_sim.core.sensors import (
    EncoderParams,
    GyroParams,
    RangerParams,
    driver_noise,
    initial_sensor_state,
    ranger_layout,
    sensor_row,
    wall_array,
)

__all__ = ["SensorConfig", "ranger_mounts", "scenario_sensing", "sensor_config"]


@dataclass(frozen=True)
class SensorConfig:
    """Driver models and localizer of a sensed run (defaults: docs/sensing.md)."""

    encoder: EncoderParams = field(default_factory=EncoderParams)
    gyro: GyroParams = field(default_factory=GyroParams)
    rangers: RangerParams = field(default_factory=RangerParams)
    localizer: LocalizerParams = field(default_factory=LocalizerParams)


# The localizer's odometry calibration by plant fidelity: true / encoder distance on a straight
# at the operating speed (docs/sensing.md, "The encoder scale"). The rigid plant does not slip,
# so its encoders measure the distance travelled; the slip plant's over-read it by 2.3 %
# (LocalizerParams' 0.977, calibrated on `default`). A real robot's is measured on the robot.
ENCODER_SCALE_0 = {"rigid": 1.0, "slip": LocalizerParams().encoder_scale_0}


def sensor_config(scenario: Scenario) -> SensorConfig:
    """The default driver models with the scenario's ``sensors`` noise, dropout, range and
    ranger fault, and the localizer calibrated for the scenario's plant fidelity."""
    s = scenario.sensors
    localizer = LocalizerParams(encoder_scale_0=ENCODER_SCALE_0[scenario.plant.fidelity])
    return SensorConfig(localizer=localizer, rangers=RangerParams(
        noise_std_m=s.ultrasonic_noise_std_m, dropout_prob=s.ultrasonic_dropout_prob,
        max_range_m=s.ultrasonic_max_range_m, fault=s.ranger_fault,
        fault_ranger=s.ranger_fault_ranger, fault_value_m=s.ranger_fault_value_m,
        fault_start_s=s.ranger_fault_start_s, fault_duration_s=s.ranger_fault_duration_s))


def ranger_mounts(sensors: tuple[UltrasonicSensor, ...]) -> tuple[RangerMount, ...]:
    """The localizer's view of the simulator's ranger layout (same mounts, cone, noise)."""
    return tuple(RangerMount(s.name, s.x_m, s.y_m, s.yaw_rad, s.fov_rad, s.n_rays,
                             max(s.noise_std_m, 1e-4)) for s in sensors)


def scenario_sensing(scenario: Scenario, n_steps: int | None = None,
                     platform: PlatformParams | None = None,
                     duct_map: DuctMap | None = None) -> Sensing | None:
    """The closed loop's :class:`Sensing` of ``scenario`` (None for ``feedback: truth``) over
    ``n_steps`` periods (default: the scenario's); ``platform`` and ``duct_map``: the
    scenario's, if already built (default: built here)."""
    if scenario.feedback == "truth":
        return None
    n = scenario.n_steps if n_steps is None else n_steps
    cfg = sensor_config(scenario)
    platform = platform or scenario.build_platform_params()
    p0 = scenario.initial_pose
    pose = (p0.x_m, p0.y_m, p0.yaw_rad)
    srow = sensor_row(cfg.encoder, cfg.gyro, cfg.rangers, platform, scenario.dt_s)
    duct_map = duct_map or scenario.build_duct_map()
    mounts = ranger_mounts(ranger_layout(cfg.rangers, platform))
    if duct_map is None:  # wheel odometry without a duct: no localizer runs alongside
        lrow, table = np.zeros(localizer_kernels.N_LOCALIZER_ROW), np.zeros((1, 4))
        x, P = np.zeros(6), np.zeros((6, 6))
        ls = np.zeros(localizer_kernels.N_LOCALIZER_STATE)
    else:
        lrow, table = localizer_row(cfg.localizer, mounts, duct_map), duct_map.table
        x, P, ls = initial_localizer_state(lrow, duct_map, pose)
    return Sensing(scenario.feedback, srow, initial_sensor_state(srow, pose),
                   wall_array(scenario.build_duct(duct_map)), lrow, np.array(table), x, P, ls,
                   driver_noise(scenario.seed).draw(n))
