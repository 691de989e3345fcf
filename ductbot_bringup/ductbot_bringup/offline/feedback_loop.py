"""Closed loop on the feedback a real robot has (no ROS): truth, wheel odometry or localizer.

One platform, one control period per iteration (as the offline runner), but the controller is
fed what ``feedback`` names:

``truth``           the true CM pose and body velocities (the paper's assumption);
``wheel_odometry``  the driver's dead reckoning (``ductbot_sim.core.sensors.WheelOdometry``:
                    encoders, v_y = 0, yaw rate over w * wheel_separation_multiplier);
``localizer``       the duct EKF (``ductbot_control.core.localizer``) on encoder speed, gyro
                    and the side rangers.

Every iteration k: the drivers sample the plant at t_k (``SensorSuite``), the localizer
fuses the range readings of step k-1 (at its state of t_{k-1}, so exactly in time) and
predicts to t_k, the controller answers the selected feedback, the plant holds the torque
over the period. The one-period delay of the readings is what makes the graph deterministic:
the localizer node fuses a step's readings on the next /odom, a whole lockstep round trip
after they were published, so they have arrived (docs/sensing.md). The series hold the truth
(every metric is computed from it), the estimate the controller had, and the ranges.
A ``fault`` callback may rewrite the ranger readings (tests and the study's fault cases).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ductbot_bringup.offline.scenario import FEEDBACKS, Scenario
from ductbot_control.core.controller import ControllerInput
from ductbot_control.core.duct_map import DuctMap
from ductbot_control.core.localizer import DuctLocalizer, LocalizerParams, RangerMount
from ductbot_sim.core.duct import UltrasonicSensor, footprint_contact
from ductbot_sim.core.plant import PlantInputs, step
from ductbot_sim.core.sensors import (
    EncoderParams,
    GyroParams,
    RangerParams,
    SensorSuite,
)

# fault(k, t_s, readings) -> readings: rewrites the (index, range) list of step k
Fault = Callable[[int, float, list[tuple[int, float]]], list[tuple[int, float]]]


@dataclass(frozen=True)
class SensorConfig:
    """Driver models of a feedback run (defaults: docs/sensing.md)."""

    encoder: EncoderParams = field(default_factory=EncoderParams)
    gyro: GyroParams = field(default_factory=GyroParams)
    rangers: RangerParams = field(default_factory=RangerParams)
    localizer: LocalizerParams = field(default_factory=LocalizerParams)


def sensor_config(scenario: Scenario) -> SensorConfig:
    """The default driver models with the scenario's ``sensors`` noise, dropout and range."""
    s = scenario.sensors
    return SensorConfig(rangers=RangerParams(noise_std_m=s.ultrasonic_noise_std_m,
                                             dropout_prob=s.ultrasonic_dropout_prob,
                                             max_range_m=s.ultrasonic_max_range_m))


def ranger_mounts(sensors: tuple[UltrasonicSensor, ...]) -> tuple[RangerMount, ...]:
    """The localizer's view of the simulator's ranger layout (same mounts, cone, noise)."""
    return tuple(RangerMount(s.name, s.x_m, s.y_m, s.yaw_rad, s.fov_rad, s.n_rays,
                             max(s.noise_std_m, 1e-4)) for s in sensors)


def run_feedback(scenario: Scenario, feedback: str | None = None,
                 sensors: SensorConfig | None = None,
                 fault: Fault | None = None, duration_s: float | None = None
                 ) -> dict[str, np.ndarray]:
    """Run ``scenario`` with the controller on ``feedback`` (default: the scenario's
    ``feedback`` key); returns the series (truth
    ``x_m, y_m, yaw_rad``, estimate ``x_est_m, y_est_m, yaw_est_rad``, reference, errors,
    ``wall_contact``; with a duct, the localizer's (it runs alongside in every mode)
    ``std_y_d_m``, ``status`` (0 OK, 1 WARN, 2 ERROR), duct-frame ``s_m``, ``s_est_m``,
    ``y_d_m``, ``y_d_est_m`` and its map-frame errors ``lateral_est_error_m`` (across the
    duct) and ``yaw_est_error_rad``)."""
    feedback = feedback or scenario.feedback
    if feedback not in FEEDBACKS:
        raise ValueError(f"feedback must be one of {FEEDBACKS}, got {feedback!r}")
    cfg = sensors or sensor_config(scenario)
    duct_map: DuctMap | None = scenario.build_duct_map()
    if feedback == "localizer" and duct_map is None:
        raise ValueError("feedback 'localizer' needs a duct (duct.enabled: true)")
    platform = scenario.build_platform_params()
    params = scenario.build_plant_params(platform)
    controller = scenario.build_controller(platform)
    reference = scenario.build_reference()
    brush_rng, sensor_rng = scenario.rngs()
    dt = scenario.dt_s
    n = scenario.n_steps if duration_s is None else max(1, round(duration_s / dt))
    r_n_all = brush_rng.uniform(0.0, 1.0, size=n)
    duct = scenario.build_duct()
    p0 = scenario.initial_pose
    pose0 = (p0.x_m, p0.y_m, p0.yaw_rad)
    state = scenario.build_initial_state(params)
    suite = SensorSuite(cfg.encoder, cfg.gyro, cfg.rangers, platform, duct, dt, pose0,
                        sensor_rng)
    loc = (DuctLocalizer(duct_map, ranger_mounts(suite.sensors), cfg.localizer, pose0)
           if duct_map is not None else None)
    names = ("t_s", "x_m", "y_m", "yaw_rad", "x_est_m", "y_est_m", "yaw_est_rad", "x_r_m",
             "y_r_m", "e_y_m", "e_yaw_rad", "std_y_d_m", "status", "y_d_m", "y_d_est_m",
             "s_m", "s_est_m", "lateral_est_error_m", "yaw_est_error_rad")
    out = {k: np.full(n, math.nan) for k in names}
    out["ranges_m"] = np.full((n, len(suite.sensors)), math.nan)
    poses = np.empty((n, 3))
    previous: list[tuple[int, float]] = []
    for k in range(n):
        t = k * dt
        x, y, yaw = float(state.x_m), float(state.y_m), float(state.yaw_rad)
        smp = suite.sample(x, y, yaw, float(state.omega_radps), float(state.theta_L_rad),
                           float(state.theta_R_rad))
        readings = fault(k, t, smp.ranges) if fault is not None else smp.ranges
        for i, r in readings:
            out["ranges_m"][k, i] = r
        if loc is not None:
            # the readings of step k-1 at the state of t_{k-1}, then the prediction to t_k
            for i, r in previous:
                loc.update_range(i, r)
            if k > 0:
                loc.predict(dt, smp.odometry[3], smp.gyro_radps)
            out["s_est_m"][k], out["y_d_est_m"][k] = loc.x[0], loc.x[1]
            out["std_y_d_m"][k] = math.sqrt(loc.P[1, 1])
            out["status"][k] = loc.status()[0]
            out["s_m"][k], out["y_d_m"][k], psi_d = loc.map.to_duct(x, y, yaw)
            # estimate errors in map: across the duct (normal at the true s) and in yaw
            x_e, y_e, yaw_e = loc.map_pose()
            th = yaw - psi_d  # tangent angle at the true s
            out["lateral_est_error_m"][k] = (-math.sin(th) * (x_e - x)
                                             + math.cos(th) * (y_e - y))
            out["yaw_est_error_rad"][k] = math.remainder(yaw_e - yaw, 2.0 * math.pi)
        previous = readings
        if feedback == "truth":
            fb = (x, y, yaw, float(state.v_x_mps), float(state.v_y_mps),
                  float(state.omega_radps))
        elif feedback == "wheel_odometry":
            ox, oy, oyaw, ov, ow = smp.odometry
            fb = (ox, oy, oyaw, ov, 0.0, ow)
        else:
            assert loc is not None
            fb = (*loc.map_pose(), *loc.twist())
        ref_k = reference.sample(t)
        _, diag = controller.compute(ControllerInput(*fb), ref_k, dt)
        out["t_s"][k], out["x_m"][k], out["y_m"][k], out["yaw_rad"][k] = t, x, y, yaw
        out["x_est_m"][k], out["y_est_m"][k], out["yaw_est_rad"][k] = fb[:3]
        out["x_r_m"][k], out["y_r_m"][k] = float(ref_k.x_m), float(ref_k.y_m)
        # true tracking error of Eq. (15) (the controller's own e_y is the estimate's)
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = float(ref_k.x_m) - x, float(ref_k.y_m) - y
        out["e_y_m"][k] = -s * dx + c * dy
        out["e_yaw_rad"][k] = math.remainder(float(ref_k.yaw_rad) - yaw, 2.0 * math.pi)
        poses[k] = (x, y, yaw)
        state = step(state, PlantInputs(tau_cmd_nm=np.asarray(diag.tau_requested_nm),
                                        r_n=r_n_all[k]), dt, params, brush_rng)
    out["wall_contact"] = (footprint_contact(duct, poses, platform).astype(float)
                           if duct is not None else np.zeros(n))
    return out
