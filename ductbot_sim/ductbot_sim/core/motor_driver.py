"""The motor model of the template driver (ROS-free); its safety state machines are the
simulator's (:mod:`ductbot_sim.core.command_gate`: CommandChecker, Watchdog).

:class:`MotorModel` stands in for the hardware: two motors (left drives wheels 1 and 4, right
wheels 2 and 3 through the belts) with rotor + reflected platform inertia, viscous and Coulomb
friction, and wheel odometry. Replace it with your motor controller and encoders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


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
