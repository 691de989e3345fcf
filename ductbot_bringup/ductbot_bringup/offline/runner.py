"""Offline runner (no ROS): one control period per iteration, batched over scenarios.

Each iteration k (t_k = k dt, dt = 1 / control_rate_hz) does what docs/architecture.md
"One control period" prescribes, for all scenarios of a batch at once (arrays ``(B,)``):

1. observe the plant at t_k: odometry = true pose and body velocities;
2. ``controller.compute(odometry, reference(t_k), dt)`` -> requested torque;
3. ``plant.step`` holds the torque over the period (``physics_rate / control_rate`` RK4
   substeps) with the period's r_n drawn from the scenario's own generator.

Row k of the series holds the observation at t_k and the torque computed from it. The truth
(``plant.observe``: applied torque, slip, ICR, brush) and the duct sensing (ultrasonic ranges,
wall contact) do not feed back into the loop, so they are evaluated after it from the recorded
states in one vectorised call each; the ultrasonic noise is drawn per scenario from its own
sensor generator as one ``(n, 2)`` block (statistically the same as per-period draws).

Each scenario draws r_n and sensor noise from its own seeded generators (``Scenario.rngs``), so
a scenario gives the same series alone and inside a batch (up to float rounding: one platform
runs on Python floats, a batch on numpy arrays). ``run_batch`` stacks scenarios with equal
``batch_key`` (all but seed and initial pose equal: the core takes its parameters as scalars)
into ONE vectorised call and runs the other groups one after another. Without a duct the
``range_*`` and ``wall_contact`` columns are left out.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ductbot_bringup.offline.scenario import Scenario
from ductbot_bringup.offline.series import COLUMN_NAMES
from ductbot_control.core.controller import ControllerInput
from ductbot_control.core.references import ReferenceSample
from ductbot_sim.core.duct import footprint_contact, ranges
from ductbot_sim.core.plant import PlantInputs, PlantState, initial_state, observe, step

Progress = Callable[[int, int], None]
_CONTROLLER_COLUMNS = ("e_x_m", "e_y_m", "e_yaw_rad", "e_v_r_mps", "e_v_c_mps", "e_omega_c_radps",
                       "sat_L", "sat_R", "icr_x_used_m")


@dataclass(frozen=True)
class RunResult:
    """One finished scenario: its series (columns of ``series.COLUMNS``) and batch timing."""

    scenario: Scenario
    series: dict[str, np.ndarray]
    wall_time_s: float  # wall time of the whole batch this scenario ran in
    batch_size: int


_PER_SCENARIO_KEYS = ("name", "description", "seed", "initial_pose")


def batch_key(scenario: Scenario) -> str:
    """Scenarios with equal keys share one vectorised run. The core takes platform, brush,
    controller, duct and sensor parameters as scalars, so only the seed and the initial pose
    vary inside a batch (same duration, rates, fidelity, reference, controller type, ...)."""
    d = scenario.to_dict()
    return repr({k: v for k, v in d.items() if k not in _PER_SCENARIO_KEYS})


def run_scenario(scenario: Scenario, progress: Progress | None = None) -> RunResult:
    """Run one scenario (see module docstring)."""
    return _run_group([scenario], progress, 0, scenario.n_steps)[0]


def run_batch(scenarios: Sequence[Scenario], progress: Progress | None = None) -> list[RunResult]:
    """Run scenarios, one vectorised call per ``batch_key`` group; results in input order."""
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault(batch_key(s), []).append(i)
    total = sum(scenarios[idx[0]].n_steps for idx in groups.values())
    results: list[RunResult | None] = [None] * len(scenarios)
    done = 0
    for idx in groups.values():
        group = [scenarios[i] for i in idx]
        for i, r in zip(idx, _run_group(group, progress, done, total), strict=True):
            results[i] = r
        done += group[0].n_steps
    return [r for r in results if r is not None]


def _stack(values: Sequence[Any], single: bool) -> np.ndarray:
    """(n, B) from B arrays of length n; (n,) for a single scenario (scalar fast path)."""
    arr = np.stack([np.asarray(v, dtype=float) for v in values], axis=-1)
    return arr[..., 0] if single else arr


def _run_group(
    scenarios: Sequence[Scenario], progress: Progress | None, done: int, total: int
) -> list[RunResult]:
    start = time.perf_counter()
    s0 = scenarios[0]
    single = len(scenarios) == 1
    n, dt = s0.n_steps, s0.dt_s
    t_grid = np.arange(n) * dt
    platform = s0.build_platform_params()
    params = s0.build_plant_params(platform)
    controller = s0.build_controller(platform)
    rngs = [s.rngs() for s in scenarios]
    # Eq. (13)'s r_n, one per period: the brush generator's whole stream drawn up front
    r_n_all = _stack([r[0].uniform(0.0, 1.0, size=n) for r in rngs], single)
    duct = s0.build_duct()
    sensors = s0.build_sensors(platform)

    samples = [s.build_reference().sample(t_grid) for s in scenarios]
    ref_fields = ("x_m", "y_m", "yaw_rad", "v_mps", "omega_radps", "v_dot_mps2",
                  "omega_dot_radps2")
    ref = {f: _stack([getattr(smp, f) for smp in samples], single) for f in ref_fields}

    pose = [(s.initial_pose.x_m, s.initial_pose.y_m, s.initial_pose.yaw_rad) for s in scenarios]
    x0, y0, yaw0 = (_stack([p[j] for p in pose], single) for j in range(3))
    state: PlantState = initial_state(x0, y0, yaw0, params=params)

    shape = (n,) if single else (n, len(scenarios))
    hist = {f.name: np.empty(shape) for f in fields(PlantState)}
    rec = {name: np.empty(shape) for name in _CONTROLLER_COLUMNS}
    tau_req_hist = np.empty((*shape, 2))
    for k in range(n):
        ref_k = ReferenceSample(t_s=t_grid[k], **{f: v[k] for f, v in ref.items()})
        for name, values in hist.items():
            values[k] = getattr(state, name)
        odom = ControllerInput(state.x_m, state.y_m, state.yaw_rad, state.v_x_mps,
                               state.v_y_mps, state.omega_radps)
        _, diag = controller.compute(odom, ref_k, dt)
        tau_req = diag.tau_requested_nm
        tau_req_hist[k] = tau_req
        rec["e_x_m"][k], rec["e_y_m"][k], rec["e_yaw_rad"][k] = (
            diag.e_x_m, diag.e_y_m, diag.e_yaw_rad)
        rec["e_v_r_mps"][k] = diag.e_v_r_mps
        rec["e_v_c_mps"][k], rec["e_omega_c_radps"][k] = (
            diag.v_c_error[..., 0], diag.v_c_error[..., 1])
        rec["sat_L"][k], rec["sat_R"][k] = diag.saturated[..., 0], diag.saturated[..., 1]
        rec["icr_x_used_m"][k] = diag.icr_x_m
        state = step(state, PlantInputs(tau_cmd_nm=tau_req, r_n=r_n_all[k]), dt, params, rngs[0][0])
        if progress is not None:
            progress(done + k + 1, total)

    # Truth and sensors are pure functions of the recorded states: one vectorised call each.
    states = PlantState(**hist)
    truth = observe(states, PlantInputs(tau_cmd_nm=tau_req_hist), params)
    out: dict[str, np.ndarray] = {
        "t_s": np.broadcast_to(t_grid.reshape((n,) + (1,) * (len(shape) - 1)), shape),
        "x_m": hist["x_m"], "y_m": hist["y_m"], "yaw_rad": hist["yaw_rad"],
        "v_x_mps": hist["v_x_mps"], "v_y_mps": hist["v_y_mps"],
        "omega_radps": hist["omega_radps"],
        "omega_L_radps": hist["omega_L_radps"], "omega_R_radps": hist["omega_R_radps"],
        "x_r_m": ref["x_m"], "y_r_m": ref["y_m"], "yaw_r_rad": ref["yaw_rad"],
        "v_r_mps": ref["v_mps"], "omega_r_radps": ref["omega_radps"],
        "e_omega_r_radps": ref["omega_radps"] - hist["omega_radps"],
        "tau_req_L_nm": tau_req_hist[..., 0], "tau_req_R_nm": tau_req_hist[..., 1],
        "tau_L_nm": truth.tau_applied_nm[..., 0], "tau_R_nm": truth.tau_applied_nm[..., 1],
        "slip_1": truth.slip_ratio[..., 0], "slip_2": truth.slip_ratio[..., 1],
        "slip_3": truth.slip_ratio[..., 2], "slip_4": truth.slip_ratio[..., 3],
        "icr_x_m": truth.icr_x_m, "icr_y_m": truth.icr_y_m,
        "F_s_n": truth.brush.F_s_n, "theta_rad": truth.brush.theta_rad,
        **rec,
    }
    if duct is not None:
        poses = states.pose  # (n, [B,] 3)
        out["wall_contact"] = footprint_contact(duct, poses, platform).astype(float)
        # sensor noise: each scenario's own generator, so batch == single
        per = [ranges(duct, poses if single else poses[:, b], sensors, r[1])
               for b, r in enumerate(rngs)]
        r_all = per[0] if single else np.stack(per, axis=1)
        out["range_L_m"], out["range_R_m"] = r_all[..., 0], r_all[..., 1]
    wall = time.perf_counter() - start
    results = []
    for b, s in enumerate(scenarios):
        series = {name: np.array(v if single else v[:, b], dtype=float)
                  for name in COLUMN_NAMES if (v := out.get(name)) is not None}
        results.append(RunResult(scenario=s, series=series, wall_time_s=wall,
                                 batch_size=len(scenarios)))
    return results
