"""Platform parameters of the skid-steered duct-cleaning robot (paper Table 1 + named extras).

Symbols (paper Table 1 / Eqs. (1)-(2), (10)):
    L     platform length (front-to-rear wheel base) [m]
    a     CM to front wheel axle [m]; the rear axle is at L - a behind the CM
    w     distance between left and right wheels [m]; t = w / 2 half track
    r     wheel radius [m]
    I     yaw moment of inertia about the CM [kg m^2]
    m     overall mass, arm and brush included [kg]
    mu_x  longitudinal friction coefficient: peak traction coefficient of the slip law
    mu_y  lateral (sideways skidding) friction coefficient
    T_max motor torque limit [N m]; tau = 2 r F_xi (each motor drives two belt-coupled wheels)

Extras the paper leaves out are named with units (see docs/model.md for the reasoning):
``c_rr`` rolling resistance, ``C_s`` slip stiffness, smoothing velocities, the wheel-side
inertia and the brush-arm geometry of Eq. (10) (``l_arm_m``, ``m_b_kg``, ``m_1_kg``, ``r_b_m``).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ductbot_control.core.config_files import config_path

__all__ = ["N_PLATFORM", "PlatformParams", "default_config_path", "load_platform_params",
           "platform_row"]

_POSITIVE = (
    "L_m", "a_m", "w_m", "r_m", "I_kgm2", "m_kg", "mu_x", "mu_y", "tau_max_nm", "g_mps2",
    "C_s", "v_slip_reg_mps", "v_sx_mps", "v_sy_mps", "J_side_kgm2", "l_arm_m", "r_b_m",
)
_NON_NEGATIVE = ("c_rr", "m_b_kg", "m_1_kg")


@dataclass(frozen=True)
class PlatformParams:
    """Physical parameters of the platform (Table 1 defaults, extras not in the paper)."""

    L_m: float = 0.3  # platform length L, front to rear axle [m] (Table 1)
    a_m: float = 0.15  # CM to front axle a [m] (Table 1)
    w_m: float = 0.23  # distance between left and right wheels w [m] (Table 1)
    r_m: float = 0.05  # wheel radius r [m] (Table 1)
    I_kgm2: float = 0.19  # yaw moment of inertia I about the CM [kg m^2] (Table 1)
    m_kg: float = 7.823  # overall mass m, arm and brush included [kg] (Table 1)
    mu_x: float = 0.5  # peak traction coefficient of the slip law [-] (Table 1: 0.5)
    # Table 1 prints 0.1; 0.3 lets the wheels hold the brush's lateral push and still leaves a
    # yaw-moment margin at the torque limit (docs/model.md, "Traction margin").
    mu_y: float = 0.3  # lateral friction coefficient [-] (Table 1: 0.1, see docs/model.md)
    tau_max_nm: float = 0.95  # motor torque limit T_max per side [N m] (Table 1)
    g_mps2: float = 9.81  # gravitational acceleration g [m/s^2]
    # Not in the paper:
    c_rr: float = 0.025  # rolling-resistance coefficient of a rolling wheel [-]
    C_s: float = 5.0  # slip stiffness dF_x/d(lambda) / F_z at lambda = 0 [-]
    v_slip_reg_mps: float = 0.2  # slip-ratio denominator floor |r omega| >= this [m/s]
    v_sx_mps: float = 0.005  # smoothing velocity of the rolling-resistance sign [m/s]
    v_sy_mps: float = 0.005  # smoothing velocity of the lateral-friction sign [m/s]
    J_side_kgm2: float = 2.5e-3  # two wheels + reflected rotor/gear inertia, per side [kg m^2]
    l_arm_m: float = 0.25  # upper-arm length l, joint to brush [m]
    m_b_kg: float = 0.5  # brush mass m_b [kg] (part of m_kg)
    m_1_kg: float = 0.6  # upper-arm mass m_1 [kg] (part of m_kg)
    r_b_m: float = 0.12  # brush lever arm "r" of Eq. (10): joint height above the contacts [m]
    x_joint_m: float = 0.0  # arm joint longitudinal position rel. to the nominal CM [m]

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"{field.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{field.name} must be finite, got {value!r}")
            object.__setattr__(self, field.name, float(value))
        for name in _POSITIVE:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in _NON_NEGATIVE:
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0.0 < self.a_m < self.L_m:
            raise ValueError(f"a_m must satisfy 0 < a_m < L_m={self.L_m}, got {self.a_m!r}")
        if self.m_b_kg + self.m_1_kg >= self.m_kg:
            raise ValueError(
                f"m_b_kg + m_1_kg must be < m_kg={self.m_kg}, got {self.m_b_kg + self.m_1_kg!r}"
            )

    @property
    def t_m(self) -> float:
        """Half track t = w / 2 [m]."""
        return 0.5 * self.w_m

    @property
    def weight_n(self) -> float:
        """Weight m g [N]."""
        return self.m_kg * self.g_mps2

    @property
    def static_wheel_loads_n(self) -> np.ndarray:
        """Per-wheel normal loads [N], order 1 FL, 2 FR, 3 RR, 4 RL: Eq. (10) with F_s = 0.

        Front wheels carry (L - a)/L of each side's m g / 2, rear wheels a/L (lever rule).
        The arm's gravity moment is excluded (arm vertical, theta = 90 deg): the brush model
        adds it (ductbot_sim.core.brush).
        """
        front = 0.5 * self.weight_n * (self.L_m - self.a_m) / self.L_m
        rear = 0.5 * self.weight_n * self.a_m / self.L_m
        return np.array([front, front, rear, rear])

    @property
    def traction_limit_n(self) -> float:
        """Friction bound of the total traction mu_x m g [N] (no brush load)."""
        return self.mu_x * self.weight_n

    @property
    def motor_traction_limit_n(self) -> float:
        """Total traction at the torque limit, 2 T_max / r [N] (two motors, tau = 2 r F_xi)."""
        return 2.0 * self.tau_max_nm / self.r_m

    @property
    def rolling_resistance_n(self) -> float:
        """Total rolling resistance c_rr m g of the platform in straight motion [N]."""
        return self.c_rr * self.weight_n

    @property
    def max_yaw_moment_nm(self) -> float:
        """Largest traction yaw moment t (F_R - F_L) with F_L = -F_R at the torque limit [N m]."""
        return self.t_m * self.motor_traction_limit_n

    @property
    def turning_resistance_moment_nm(self) -> float:
        """Coulomb lateral-friction moment resisting a turn about the CM, sum mu_y F_zi |x_i|."""
        f = self.static_wheel_loads_n
        return self.mu_y * (self.a_m * (f[0] + f[1]) + (self.L_m - self.a_m) * (f[2] + f[3]))


# Kernel row of a PlatformParams (``platform_row``): one float64 per field in field order; the
# kernels index it with these constants (numba folds module-level ints into the machine code).
(P_L, P_a, P_w, P_r, P_I, P_m, P_mu_x, P_mu_y, P_tau_max, P_g, P_c_rr, P_C_s, P_v_slip_reg,
 P_v_sx, P_v_sy, P_J_side, P_l_arm, P_m_b, P_m_1, P_r_b, P_x_joint) = range(21)
N_PLATFORM = 21
assert len(dataclasses.fields(PlatformParams)) == N_PLATFORM


def platform_row(params: PlatformParams) -> np.ndarray:
    """The parameters as the kernels take them: (N_PLATFORM,) float64 in field order."""
    return np.array([getattr(params, f.name) for f in dataclasses.fields(params)], float)


@functools.lru_cache(maxsize=32)
def _parsed(path: str, mtime_ns: int, size: int) -> Any:
    with open(path, encoding="utf-8") as handle:
        return yaml.safe_load(handle)


def read_yaml(path: str | Path) -> Any:
    """``yaml.safe_load`` of a file, parsed once per content version (path, mtime, size) and
    returned as a fresh copy: scenario validation reads the same configuration many times."""
    st = os.stat(path)
    return copy.deepcopy(_parsed(str(path), st.st_mtime_ns, st.st_size))


def default_config_path() -> Path:
    """The package's config/platform.yaml (source tree, else installed)."""
    return config_path("ductbot_control", "platform.yaml")


def load_platform_params(
    path: str | Path | None = None,
    set_name: str = "default",
    overrides: Mapping[str, float] | None = None,
) -> PlatformParams:
    """Load a parameter set from YAML (dataclass defaults, then the set, then ``overrides``).

    Unknown keys in the set or in ``overrides`` raise ValueError naming them.
    """
    config = Path(path) if path is not None else default_config_path()
    data = read_yaml(config) or {}
    if not isinstance(data, dict) or set_name not in data:
        names = sorted(data) if isinstance(data, dict) else []
        raise ValueError(f"set_name {set_name!r} not in {config} (sets: {names})")
    values = dict(data[set_name] or {})
    values.update(overrides or {})
    known = {f.name for f in dataclasses.fields(PlatformParams)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown platform parameter(s) {unknown} in set {set_name!r}")
    return PlatformParams(**values)
