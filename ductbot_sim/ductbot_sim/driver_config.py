"""platform_sim's driver-output parameters (``outputs``, ``encoder.*``, ``gyro.*``,
``rangers.*``) and their validated :class:`DriverConfig` (ROS-message-free; the publishers are
in ductbot_sim.driver_outputs)."""

from __future__ import annotations

import dataclasses
from typing import Any

from ductbot_control.ros.parameters import build_section, dataclass_docs, flatten
from ductbot_sim.core.sensors import EncoderParams, GyroParams, RangerParams

OUTPUTS = ("truth", "driver")
DOCS = {"outputs": "truth (/odom = true pose) or driver (wheel odometry, /imu, rangers)",
        **dataclass_docs("encoder", EncoderParams), **dataclass_docs("gyro", GyroParams),
        **dataclass_docs("rangers", RangerParams)}


@dataclasses.dataclass(frozen=True)
class DriverConfig:
    """The driver models (``encoder.*``, ``gyro.*``, ``rangers.*`` parameters)."""

    encoder: EncoderParams
    gyro: GyroParams
    rangers: RangerParams


def default_parameters() -> dict[str, Any]:
    """``outputs`` and the sensor models' parameters with their dataclass defaults."""
    return {"outputs": "truth", **flatten({
        "encoder": dataclasses.asdict(EncoderParams()),
        "gyro": dataclasses.asdict(GyroParams()),
        "rangers": dataclasses.asdict(RangerParams())})}


def build_driver_config(c: dict[str, Any]) -> DriverConfig | None:
    """The driver models for ``outputs: driver``, None for ``truth``."""
    if c["outputs"] not in OUTPUTS:
        raise ValueError(f"outputs must be one of {OUTPUTS}, got {c['outputs']!r}")
    cfg = DriverConfig(build_section("encoder", EncoderParams, c["encoder"]),
                       build_section("gyro", GyroParams, c["gyro"]),
                       build_section("rangers", RangerParams, c["rangers"]))
    return cfg if c["outputs"] == "driver" else None
