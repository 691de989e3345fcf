"""The pure parts of the template motor driver (ROS-free): the command gate and a motor model.

:class:`CommandGate` is the safety state machine every driver needs (docs/interfaces.md, "The
motor-driver contract"): it rejects and counts non-finite, over-limit, stale and future-stamped
commands, and its watchdog holds zero torque until the first valid command and whenever none
came for ``command_timeout_s``. Keep it when you port the template to your hardware.

:class:`MotorModel` stands in for the hardware: two motors (left drives wheels 1 and 4, right
wheels 2 and 3 through the belts) with rotor + reflected platform inertia, viscous and Coulomb
friction, and wheel odometry. Replace it with your motor controller and encoders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class GateConfig:
    tau_max_nm: float = 0.95         # torque limit per side [N*m]
    command_timeout_s: float = 0.2   # watchdog: zero torque after no valid command for [s]

    def __post_init__(self) -> None:
        for name in ("tau_max_nm", "command_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass
class CommandGate:
    """Validation and watchdog of /wheel_torques, on the driver's clock (times in s).

    A command is valid when both torques are finite and within ``tau_max_nm``, and its stamp
    (the odometry stamp it answers) is within ``command_timeout_s`` of the driver's time, on
    either side: an older one is stale, a newer one answers no odometry the driver published
    (a clock error) and is rejected too.
    """

    config: GateConfig
    started_s: float
    counts: dict[str, int] = field(default_factory=lambda: {
        "accepted": 0, "rejected_nonfinite": 0, "rejected_out_of_range": 0,
        "rejected_stale": 0, "rejected_future": 0, "watchdog_trips": 0})
    last_valid_nm: tuple[float, float] | None = None
    last_valid_s: float | None = None
    watchdog_active: bool = False

    def offer(self, left_nm: float, right_nm: float, stamp_s: float, now_s: float) -> str | None:
        """Takes a command received at ``now_s``; returns the rejection counter or None."""
        reason = None
        if not (math.isfinite(left_nm) and math.isfinite(right_nm)):
            reason = "rejected_nonfinite"
        elif max(abs(left_nm), abs(right_nm)) > self.config.tau_max_nm:
            reason = "rejected_out_of_range"
        elif now_s - stamp_s > self.config.command_timeout_s:
            reason = "rejected_stale"
        elif stamp_s - now_s > self.config.command_timeout_s:
            reason = "rejected_future"
        if reason is not None:
            self.counts[reason] += 1
            return reason
        self.counts["accepted"] += 1
        self.last_valid_nm, self.last_valid_s = (left_nm, right_nm), now_s
        return None

    def torque(self, now_s: float) -> tuple[float, float]:
        """The torque to apply at ``now_s``: the newest valid command, zero before the first
        and while the watchdog is active (no valid command for ``command_timeout_s``, counted
        from ``started_s`` until the first one)."""
        since = self.last_valid_s if self.last_valid_s is not None else self.started_s
        timed_out = now_s - since > self.config.command_timeout_s
        if timed_out and not self.watchdog_active:
            self.counts["watchdog_trips"] += 1
        self.watchdog_active = timed_out
        if timed_out or self.last_valid_nm is None:
            return (0.0, 0.0)
        return self.last_valid_nm


@dataclass(frozen=True)
class MotorParams:
    """Defaults: the paper's 7.8 kg platform (Table 1), friction chosen, not measured."""

    wheel_radius_m: float = 0.05     # r [m]
    track_m: float = 0.23            # distance between left and right wheels w [m]
    inertia_kgm2: float = 0.012      # per side: rotor + belt + m r^2 / 4 of the body [kg*m^2]
    viscous_nms: float = 0.005       # viscous friction per side [N*m*s/rad]
    coulomb_nm: float = 0.06         # Coulomb friction per side [N*m]
    coulomb_speed_radps: float = 0.1  # tanh smoothing of the Coulomb friction [rad/s]

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass
class MotorModel:
    """Two motor sides and the odometry integrated from their speeds.

    .. math::

        J \\dot\\omega_s = \\tau_s - b \\omega_s - c \\tanh(\\omega_s / \\omega_c), \\quad
        v_x = r (\\omega_L + \\omega_R) / 2, \\quad \\omega = r (\\omega_R - \\omega_L) / w

    (semi-implicit Euler at the driver's period; v_y = 0: the model does not slip).
    """

    params: MotorParams
    omega_radps: list[float] = field(default_factory=lambda: [0.0, 0.0])  # left, right
    theta_rad: list[float] = field(default_factory=lambda: [0.0, 0.0])
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0

    def step(self, torque_nm: tuple[float, float], dt_s: float) -> None:
        p = self.params
        for s in (0, 1):
            w = self.omega_radps[s]
            friction = p.viscous_nms * w + p.coulomb_nm * math.tanh(w / p.coulomb_speed_radps)
            self.omega_radps[s] = w + dt_s * (torque_nm[s] - friction) / p.inertia_kgm2
            self.theta_rad[s] += dt_s * self.omega_radps[s]
        v_x, omega = self.body_velocity()
        self.yaw_rad += dt_s * omega
        self.x_m += dt_s * v_x * math.cos(self.yaw_rad)
        self.y_m += dt_s * v_x * math.sin(self.yaw_rad)

    def body_velocity(self) -> tuple[float, float]:
        """(v_x [m/s], omega [rad/s]) from the wheel speeds."""
        r, (left, right) = self.params.wheel_radius_m, self.omega_radps
        return 0.5 * r * (left + right), r * (right - left) / self.params.track_m
