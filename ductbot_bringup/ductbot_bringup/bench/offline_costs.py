"""Where a closed-loop element's time goes: per-component costs [ns per scenario-second].

``ductbot bench offline`` records one element of the scenario once (``closed_loop`` with its
sensing), then replays that recording through each component's kernels in compiled loops (the
same kernels the loop calls, on the same inputs, in the same process). Every figure is CPU time
of the calling thread (``time.thread_time``; the loops run with one numba thread, which OpenMP
runs on the caller), best of ``REPEATS``: on a shared machine the other processes' load
stretches wall time, hardly CPU time. A period's cost times the control rate is the cost per
scenario-second. Rows (:data:`COMPONENTS`):

- ``plant_rk4``: ``plant_kernels.block_period`` minus the brush loads: 4 slip right-hand sides
  per substep (``rhs_lanes``), the RK4 stages and sum, wheel angles, the yaw's cos/sin/atan2;
- ``plant_brush_loads``: ``loads_lanes`` once per substep (Eqs. (10)-(14), SIMD over the lanes);
- ``sensors``: ``sensor_kernels.sensor_period`` without the rangers (encoders, odometry, gyro);
- ``ray_casting``: the rangers that fire (the cone's rays against the walls, noise, REP 117);
- ``localizer_update``: the EKF's range updates (``localizer_update`` of each reading: the
  predicted range and its central-difference Jacobian, gates, Joseph update);
- ``localizer_predict``: ``localizer_predict`` (map curvature, F P F^T + Q);
- ``localizer_outputs``: the rest of ``closed_loop.sense_period`` (status, stds, feedback pose);
- ``controller``: ``reference_sample``, the measured arm state (``brush_components``) and
  ``control_law.control_period``;
- ``loop_rest``: the whole loop (``measured_loop``) minus every row above: recording the rows,
  copying torques, the calls between kernels.

Columns: ``single`` one element alone (one lane: the scalar path), ``batch`` one element of a
block of 8 lanes (the plant rows per element: a block's period / 8; the loop: 8 copies).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from ductbot_bringup.offline.closed_loop import (
    FEEDBACK_CODES,
    Record,
    Sensing,
    closed_loop,
    sense_period,
)
from ductbot_control.core.arm_feedforward import (
    ARM_F_S,
    ARM_THETA,
    ARM_THETA_DOT,
    ARM_VALID,
    N_ARM,
)
from ductbot_control.core.control_law import (
    D_TAU_REQ_L,
    D_TAU_REQ_R,
    N_DIAG,
    control_period,
    initial_controller_state,
)
from ductbot_control.core.jit import kernel
from ductbot_control.core.localizer_kernels import localizer_predict, localizer_update
from ductbot_control.core.references import N_SAMPLE, reference_sample
from ductbot_sim.core.brush import brush_components
from ductbot_sim.core.plant import PlantParams, initial_state, plant_row
from ductbot_sim.core.plant_kernels import (
    LANES,
    N_STATE,
    W_LOADS,
    W_RN,
    W_T0,
    X_RN,
    X_T,
    X_THL,
    X_THR,
    X_VX,
    X_VY,
    X_W,
    X_X,
    X_Y,
    X_YAW,
    block_period,
    lane_workspace,
    loads_lanes,
)
from ductbot_sim.core.sensor_kernels import (
    MAX_RANGERS,
    SS_DUE,
    SS_GYRO,
    SS_READING,
    SS_V,
    sensor_period,
)

__all__ = ["COMPONENTS", "REPEATS", "component_costs"]

Array = NDArray[np.float64]
REPEATS = 3
COMPONENTS = ("plant_rk4", "plant_brush_loads", "sensors", "ray_casting",
              "localizer_update", "localizer_predict", "localizer_outputs", "controller",
              "loop_rest")


@kernel
def _plant_replay(prows, rec_x, tau, r_n, n_sub, n_lanes):
    """``block_period`` of every recorded period, the recorded state and torque in each of
    ``n_lanes`` lanes; a checksum."""
    members = np.arange(LANES)
    par, ys = lane_workspace(prows, members, n_lanes)
    xs = np.empty((LANES, N_STATE))
    tau_k = np.empty((LANES, 2))
    r_k = np.empty(LANES)
    acc = 0.0
    for k in range(rec_x.shape[0]):
        for j in range(n_lanes):
            xs[j] = rec_x[k]
            tau_k[j, 0], tau_k[j, 1] = tau[k, 0], tau[k, 1]
            r_k[j] = r_n[k]
        block_period(prows, members, n_lanes, par, ys, xs, tau_k, r_k, n_sub)
        acc += xs[0, X_X]
    return acc


@kernel
def _brush_replay(prows, rec_x, r_n, n_sub, n_lanes):
    """``loads_lanes`` of every substep of the recording in each of ``n_lanes`` lanes; a
    checksum."""
    par, _ = lane_workspace(prows, np.arange(LANES), n_lanes)
    acc = 0.0
    for k in range(rec_x.shape[0]):
        for j in range(n_lanes):
            par[W_T0 * LANES + j], par[W_RN * LANES + j] = rec_x[k, X_T], r_n[k]
        for i in range(n_sub):
            loads_lanes(par, i, n_lanes)
            acc += par[W_LOADS * LANES]
    return acc


@kernel
def _sensing_replay(stage, feedback, srow, lrow, walls, table, rec_x, ss0, lx0, lP0, ls0,
                    noise, dt_s):
    """The sensors (and localizer) of every recorded period, cumulative in ``sense_period``'s
    order: ``stage`` 0 ``sensor_period`` alone, 1 and the prediction, 2 and the range updates
    (the filter as in the loop), 3 ``sense_period`` with the element's ``feedback`` code
    (and the outputs); a checksum."""
    ss, lx, lP, ls = ss0.copy(), lx0.copy(), lP0.copy(), ls0.copy()
    fb = np.empty(6)
    rec = np.empty(6 + MAX_RANGERS)
    acc = 0.0
    for k in range(rec_x.shape[0]):
        xs = rec_x[k]
        if stage == 3:
            sense_period(srow, lrow, walls, table, feedback, xs, ss, lx, lP, ls, noise[k], k,
                         dt_s, fb, rec)
            acc += fb[0]
            continue
        if stage == 2:
            for j in range(MAX_RANGERS):
                if ss[SS_DUE + j] != 0.0:
                    localizer_update(lrow, table, lx, lP, ls, j, ss[SS_READING + j])
        sensor_period(srow, ss, walls, xs[X_X], xs[X_Y], xs[X_YAW], xs[X_W], xs[X_THL],
                      xs[X_THR], noise[k])
        if stage >= 1 and k > 0:
            localizer_predict(lrow, table, lx, lP, ls, dt_s, ss[SS_V], ss[SS_GYRO])
        acc += ss[SS_GYRO] + lx[0]
    return acc


@kernel
def _controller_replay(prow, crow, rrow, cs0, rec_x, rec_fb, dt_s):
    """The reference sample, the measured arm state and ``control_period`` of every recorded
    period on the recorded feedback; a checksum."""
    cs = cs0.copy()
    ref = np.empty(N_SAMPLE)
    arm = np.empty(N_ARM)
    diag = np.empty(N_DIAG)
    acc = 0.0
    for k in range(rec_x.shape[0]):
        (ref[0], ref[1], ref[2], ref[3], ref[4], ref[5], ref[6]) = reference_sample(rrow,
                                                                                    k * dt_s)
        arm[ARM_VALID] = 1.0
        arm[ARM_THETA], arm[ARM_THETA_DOT], arm[ARM_F_S] = brush_components(
            prow, rec_x[k, X_T], rec_x[k, X_RN])[:3]
        f = rec_fb[k]
        control_period(crow, cs, f[0], f[1], f[2], f[3], f[4], f[5], ref, arm, dt_s, diag)
        acc += diag[0]
    return acc


def _best_s(fn: Callable[[], Any]) -> float:
    """Best CPU time of this thread over ``REPEATS`` calls after a warm-up call [s]."""
    fn()
    best = float("inf")
    for _ in range(REPEATS):
        start = time.thread_time()
        fn()
        best = min(best, time.thread_time() - start)
    return best


def component_costs(plant: PlantParams, controller: Any, reference: Any,
                    pose: tuple[float, float, float], r_n: Array, n_steps: int, dt_s: float,
                    sensing: Sensing | None) -> dict[str, dict[str, float]]:
    """The cost table of one element (module docstring): ``{"single": {component: ns per
    scenario-s, ..., "measured_loop": the loop it explains}, "batch": {...}}``; the rows of a
    column sum to its ``measured_loop``. ``controller`` as ``make_controller`` builds it,
    ``pose`` the initial (x_m, y_m, yaw_rad), ``r_n`` (n_steps,) Eq. (13)'s draws."""
    n_sub = round(dt_s / plant.physics_dt_s)
    r_n = np.ascontiguousarray(np.asarray(r_n, float).reshape(n_steps))

    def loop(n: int) -> Record:
        init = initial_state(np.full(n, pose[0]), np.full(n, pose[1]), np.full(n, pose[2]))
        return closed_loop([plant] * n, [controller] * n, [reference] * n, init,
                           np.tile(r_n, (n, 1)), n_steps, dt_s,
                           sensing=None if sensing is None else [sensing] * n)

    rec = loop(1)
    rec_x = np.ascontiguousarray(rec.x[0])
    tau = np.ascontiguousarray(rec.diag[0][:, [D_TAU_REQ_L, D_TAU_REQ_R]])
    prow = np.array(plant_row(plant))
    prows = np.tile(prow, (LANES, 1))
    scalar: dict[str, float] = {}
    if sensing is not None:
        s = sensing

        def replay(stage: int, walls: Array) -> float:
            return _best_s(lambda: _sensing_replay(
                stage, FEEDBACK_CODES[s.feedback], s.sensor_row, s.localizer_row, walls,
                s.table, rec_x, s.sensor_state, s.x, s.P, s.localizer_state, s.noise, dt_s))

        # no duct map (wheel odometry without a duct): no localizer runs, its rows are 0
        localizes = s.table.shape[0] > 1
        stages = [replay(stage, s.walls) if localizes or stage in (0, 3) else 0.0
                  for stage in range(4)]
        if not localizes:
            stages[1] = stages[2] = stages[0]
        scalar["sensors"] = replay(0, np.zeros((0, 2, 2)))
        scalar["ray_casting"] = stages[0] - scalar["sensors"]
        scalar["localizer_predict"] = stages[1] - stages[0]
        scalar["localizer_update"] = stages[2] - stages[1]
        scalar["localizer_outputs"] = stages[3] - stages[2]
        fb = np.ascontiguousarray(rec.fb[0])
    else:
        scalar.update(dict.fromkeys(COMPONENTS[2:7], 0.0))
        fb = np.ascontiguousarray(rec_x[:, [X_X, X_Y, X_YAW, X_VX, X_VY, X_W]])
    crow = np.asarray(controller.row)
    cs0 = initial_controller_state(1, controller.icr_estimator.config.initial_icr_x_m)[0]
    rrow = np.asarray(reference.row())
    scalar["controller"] = _best_s(lambda: _controller_replay(prow, crow, rrow, cs0, rec_x, fb,
                                                              dt_s))
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        out: dict[str, dict[str, float]] = {}
        for col, lanes in (("single", 1), ("batch", LANES)):
            plant_s = _best_s(partial(_plant_replay, prows, rec_x, tau, r_n, n_sub, lanes))
            plant_s /= lanes
            brush_s = _best_s(partial(_brush_replay, prows, rec_x, r_n, n_sub, lanes)) / lanes
            loop_s = _best_s(partial(loop, lanes)) / lanes
            row = {"plant_rk4": plant_s - brush_s, "plant_brush_loads": brush_s, **scalar}
            row["loop_rest"] = loop_s - sum(row.values())
            row["measured_loop"] = loop_s
            # s per run -> ns per scenario-second
            out[col] = {name: row[name] / (n_steps * dt_s) * 1e9
                        for name in (*COMPONENTS, "measured_loop")}
    finally:
        numba.set_num_threads(threads)
    return out
