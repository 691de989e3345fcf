"""Offline runner (no ROS): scenarios through the one compiled closed loop, batched.

Each scenario becomes one element of ``closed_loop.closed_loop`` (its rows: plant, controller,
reference, initial state, and the r_n series drawn up front from the scenario's own brush
generator, ``Scenario.rngs``), so platform, brush, gains, controller type, fidelity, reference,
physics rate, seed and initial pose may all differ inside one batch. ``run_batch`` groups
scenarios by ``batch_key`` (duration and control rate: the loop's shared period count and
period) and runs each group as one parallel batch.

Row k of the series holds the observation at t_k and the torque computed from it. The truth
(``plant.observe``: applied torque, slip, ICR, brush) and the duct sensing (ultrasonic ranges,
wall contact) do not feed back into the loop, so they are evaluated after it from the recorded
states; the ultrasonic noise is drawn per scenario from its own sensor generator as one
``(n, 2)`` block (statistically the same as per-period draws). A scenario gives the same series
alone and inside any batch. Without a duct the ``range_*`` and ``wall_contact`` columns are
left out; ``with_ranges=False`` leaves out a truth-feedback run's ``range_*`` columns alone (no
metric reads them, and the ray casting costs as much as the loop in a long bent duct: sweeps
and tuning skip it; a sensed run keeps the readings its loop ran on).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ductbot_bringup.offline.closed_loop import (
    RS_RANGE,
    RS_STATUS,
    RS_STD_Y_D,
    RS_Y_D,
    Record,
    closed_loop,
    duct_frames,
)
from ductbot_bringup.offline.scenario import Scenario
from ductbot_bringup.offline.sensing import scenario_sensing, sensor_config
from ductbot_bringup.offline.series import COLUMN_NAMES
from ductbot_control.core.backstepping import tracking_error, wrap_angle
from ductbot_control.core.control_law import (
    D_E_V_R,
    D_E_X,
    D_E_Y,
    D_E_YAW,
    D_ICR_X,
    D_SAT_L,
    D_SAT_R,
    D_TAU_REQ_L,
    D_TAU_REQ_R,
    D_VC_ERR_W,
    D_VC_ERR_X,
)
from ductbot_control.core.duct_map import DuctMap
from ductbot_control.core.references import SAMPLE_FIELDS
from ductbot_sim.core.duct import Duct, footprint_contact, ranges
from ductbot_sim.core.plant import PlantInputs, PlantParams, PlantState, initial_state, observe
from ductbot_sim.core.sensors import ranger_layout

Progress = Callable[[int, int], None]
_DIAG_COLUMNS = {"e_x_m": D_E_X, "e_y_m": D_E_Y, "e_yaw_rad": D_E_YAW, "e_v_r_mps": D_E_V_R,
                 "e_v_c_mps": D_VC_ERR_X, "e_omega_c_radps": D_VC_ERR_W, "sat_L": D_SAT_L,
                 "sat_R": D_SAT_R, "icr_x_used_m": D_ICR_X, "tau_req_L_nm": D_TAU_REQ_L,
                 "tau_req_R_nm": D_TAU_REQ_R}
_REF_COLUMNS = {"x_r_m": "x_m", "y_r_m": "y_m", "yaw_r_rad": "yaw_rad", "v_r_mps": "v_mps",
                "omega_r_radps": "omega_radps"}


@dataclass(frozen=True)
class RunResult:
    """One finished scenario: its series (columns of ``series.COLUMNS``) and batch timing."""

    scenario: Scenario
    series: dict[str, np.ndarray]
    wall_time_s: float  # wall time of the whole batch this scenario ran in
    batch_size: int


def batch_key(scenario: Scenario) -> tuple[int, float]:
    """Scenarios with equal keys share one parallel batch: the loop shares the number of
    control periods and the control period; every other parameter may differ."""
    return scenario.n_steps, scenario.dt_s


def run_scenario(scenario: Scenario, progress: Progress | None = None) -> RunResult:
    """Run one scenario (see module docstring)."""
    return _run_group([scenario], progress, 0, scenario.n_steps)[0]


def run_batch(scenarios: Sequence[Scenario], progress: Progress | None = None,
              with_ranges: bool = True) -> list[RunResult]:
    """Run scenarios, one parallel batch per ``batch_key`` group; results in input order.
    ``with_ranges=False``: no post-hoc ``range_*`` columns (module docstring)."""
    groups: dict[tuple[int, float], list[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault(batch_key(s), []).append(i)
    total = sum(scenarios[idx[0]].n_steps for idx in groups.values())
    results: list[RunResult | None] = [None] * len(scenarios)
    done = 0
    for idx in groups.values():
        group = [scenarios[i] for i in idx]
        for i, r in zip(idx, _run_group(group, progress, done, total, with_ranges), strict=True):
            results[i] = r
        done += group[0].n_steps
    return [r for r in results if r is not None]


@dataclass(frozen=True)
class _Parts:
    """What a scenario's element and series need, built once per run."""

    plant: PlantParams
    duct_map: DuctMap | None
    duct: Duct | None


def _parts(scenario: Scenario) -> _Parts:
    platform = scenario.build_platform_params()
    duct_map = scenario.build_duct_map()
    return _Parts(scenario.build_plant_params(platform), duct_map,
                  scenario.build_duct(duct_map) if duct_map is not None else None)


def _run_group(
    scenarios: Sequence[Scenario], progress: Progress | None, done: int, total: int,
    with_ranges: bool = True,
) -> list[RunResult]:
    start = time.perf_counter()
    s0 = scenarios[0]
    n, dt = s0.n_steps, s0.dt_s
    parts = [_parts(s) for s in scenarios]
    plants = [p.plant for p in parts]
    controllers = [s.build_controller(p.platform) for s, p in zip(scenarios, plants, strict=True)]
    rngs = [s.rngs() for s in scenarios]
    # Eq. (13)'s r_n, one per period: each brush generator's stream drawn up front
    r_n = np.stack([r[0].uniform(0.0, 1.0, size=n) for r in rngs])
    pose = np.array([(s.initial_pose.x_m, s.initial_pose.y_m, s.initial_pose.yaw_rad)
                     for s in scenarios])
    initial = initial_state(pose[:, 0], pose[:, 1], pose[:, 2])
    chunk_progress = None if progress is None else (lambda k, _n: progress(done + k, total))
    sensing = [scenario_sensing(s, platform=p.plant.platform, duct_map=p.duct_map)
               for s, p in zip(scenarios, parts, strict=True)]
    rec = closed_loop(plants, controllers, [s.build_reference() for s in scenarios], initial,
                      r_n, n, dt, chunk_progress, sensing)
    t_grid = np.arange(n) * dt
    # the localizer runs' duct-frame truth and map-frame estimate: one parallel compiled call
    located = {b: p.duct_map for b, p in enumerate(parts)
               if rec.sensed[b] >= 0 and p.duct_map is not None}
    truth, est = duct_frames(rec, list(located), list(located.values())) if located \
        else (np.empty((0, n, 3)), np.empty((0, n, 3)))
    frames = {b: (truth[i], est[i]) for i, b in enumerate(located)}
    results = []
    for b, s in enumerate(scenarios):
        results.append(_series(s, parts[b], rec, b, t_grid, rngs[b][1] if with_ranges else None,
                               frames.get(b)))
    wall = time.perf_counter() - start
    return [RunResult(scenario=s, series=series, wall_time_s=wall, batch_size=len(scenarios))
            for s, series in zip(scenarios, results, strict=True)]


def _series(scenario: Scenario, parts: _Parts, rec: Record, b: int, t_grid: np.ndarray,
            sensor_rng: np.random.Generator | None,
            frame: tuple[np.ndarray, np.ndarray] | None) -> dict[str, np.ndarray]:
    """Element b's series: recorded loop rows, then truth and sensing from its states (no
    post-hoc ranges without ``sensor_rng``; ``frame``: a localizer run's duct-frame truth
    and map-frame estimate, ``closed_loop.duct_frames``). The records are transposed once
    per element (rows of one quantity, contiguous), so a column is a view of its element's
    block, not a copy, and the series keeps no other element's records alive."""
    params = parts.plant
    x, diag, ref_rows = (np.ascontiguousarray(a[b].T) for a in (rec.x, rec.diag, rec.ref))
    states = PlantState(*x)
    ref = dict(zip(SAMPLE_FIELDS, ref_rows, strict=True))
    truth = observe(states, PlantInputs(tau_cmd_nm=np.stack(
        [diag[D_TAU_REQ_L], diag[D_TAU_REQ_R]], axis=-1)), params)
    out: dict[str, np.ndarray] = {
        "t_s": t_grid, "x_m": states.x_m, "y_m": states.y_m, "yaw_rad": states.yaw_rad,
        "v_x_mps": states.v_x_mps, "v_y_mps": states.v_y_mps, "omega_radps": states.omega_radps,
        "omega_L_radps": states.omega_L_radps, "omega_R_radps": states.omega_R_radps,
        **{col: ref[name] for col, name in _REF_COLUMNS.items()},
        "e_omega_r_radps": ref["omega_radps"] - states.omega_radps,
        **{col: diag[j] for col, j in _DIAG_COLUMNS.items()},
        "tau_L_nm": truth.tau_applied_nm[:, 0], "tau_R_nm": truth.tau_applied_nm[:, 1],
        "slip_1": truth.slip_ratio[:, 0], "slip_2": truth.slip_ratio[:, 1],
        "slip_3": truth.slip_ratio[:, 2], "slip_4": truth.slip_ratio[:, 3],
        "icr_x_m": truth.icr_x_m, "icr_y_m": truth.icr_y_m,
        "F_s_n": truth.brush.F_s_n, "theta_rad": truth.brush.theta_rad,
    }
    duct = parts.duct
    if duct is not None:
        poses = states.pose  # (n, 3)
        out["wall_contact"] = footprint_contact(duct, poses, params.platform).astype(float)
        if scenario.feedback == "truth" and sensor_rng is not None:  # the left/right pair
            # sensor noise: the scenario's own generator, so batch == single
            r = ranges(duct, poses, scenario.build_sensors(params.platform), sensor_rng)
            out["range_left_m"], out["range_right_m"] = r[:, 0], r[:, 1]
    if rec.sensed[b] >= 0:
        out.update(_sensed_columns(scenario, parts, rec, b, out, frame))
    # np.asarray: the float columns above are already the element's own arrays (no copy)
    return {name: np.asarray(v, dtype=float) for name in COLUMN_NAMES
            if (v := out.get(name)) is not None}


def _sensed_columns(scenario: Scenario, parts: _Parts, rec: Record, b: int,
                    out: dict[str, np.ndarray],
                    frame: tuple[np.ndarray, np.ndarray] | None) -> dict[str, np.ndarray]:
    """A sensed element's columns: the true Eq. (16) errors (the controller's own are of its
    feedback), the pose it ran on, the rangers' readings and, with a duct map (``frame``:
    the true pose in the duct frame, the localizer's estimate in the map frame), the
    localizer's estimate against the truth."""
    fb, sense = (np.ascontiguousarray(a[rec.sensed[b]].T) for a in (rec.fb, rec.sense))
    e_x, e_y, e_yaw = tracking_error(out["x_m"], out["y_m"], out["yaw_rad"], out["x_r_m"],
                                     out["y_r_m"], out["yaw_r_rad"])
    cols = {"e_x_m": e_x, "e_y_m": e_y, "e_yaw_rad": e_yaw, "x_est_m": fb[0],
            "y_est_m": fb[1], "yaw_est_rad": fb[2]}
    layout = ranger_layout(sensor_config(scenario).rangers, parts.plant.platform)
    for j, sensor in enumerate(layout):
        cols[f"range_{sensor.name}_m"] = sense[RS_RANGE + j]
    if frame is not None:
        truth, est = frame
        # the localizer's map-frame error: across the duct (normal at the true s), in yaw
        theta = out["yaw_rad"] - truth[:, 2]
        lateral = (-np.sin(theta) * (est[:, 0] - out["x_m"])
                   + np.cos(theta) * (est[:, 1] - out["y_m"]))
        cols.update({"y_d_m": truth[:, 1].copy(), "y_d_est_m": sense[RS_Y_D],
                     "std_y_d_m": sense[RS_STD_Y_D], "localizer_status": sense[RS_STATUS],
                     "lateral_est_error_m": lateral,
                     "yaw_est_error_rad": wrap_angle(est[:, 2] - out["yaw_rad"])})
    return cols
