"""The one closed loop of the offline tools: plant, reference and controller kernels, compiled.

Per control period k of element b (t_k = k dt), :func:`loop_block` does what
docs/architecture.md "One control period" prescribes (1-3: :func:`control_step`, one element at
a time):

1. record the plant state at t_k;
2. the feedback: the true pose and body velocity (``feedback`` truth), or what the sensors give
   (:func:`sense_period`: the driver's wheel odometry, or the duct localizer on encoders, gyro
   and rangers; docs/sensing.md), exactly as the simulator and ``duct_localizer`` nodes do;
3. sample the reference at t_k and run ``control_law.control_period`` on the feedback ->
   requested torque; the measured arm state it gets is the brush's θ, θ̇ and F_s at t_k
   (``brush.brush_components`` at the state's time and last r_n, what /brush/state reports);
4. ``plant_kernels.block_period`` holds the torque (saturated) over the period's substeps, with
   the period's r_n (Eq. (13)) taken from the element's pre-drawn row; it integrates a block's
   elements together (SIMD lanes, see ``plant_kernels``).

Every element carries its own rows (plant: platform, brush, fidelity, ICR_x, physics step;
controller: nominal platform, type, gains, ICR_x mode; reference: type and parameters; initial
state; r_n series), so anything may differ inside one batch; only the number of periods and the
control period are shared. ``plant_kernels.lane_blocks`` groups the elements into blocks of up
to ``plant_kernels.LANES`` of one fidelity and one number of substeps; :func:`loop_batch` runs
the blocks in parallel (``prange``). Each element touches only its own rows and each lane does
the same operations wherever it sits, so the result does not depend on the batch's size, order
or thread count. Random numbers never come from inside the kernel: the caller draws each element's
r_n series and sensor noise from that element's own generators before the loop.

Recorded per period (``Record``): the state row (``plant_kernels.X_*``), the reference sample
(``references.SAMPLE_FIELDS``) and the controller's diagnostics row (``control_law.D_*``); for a
sensed element also the feedback it ran on and the sensing record (``RS_*``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ductbot_control.core import (
    arm_feedforward,
    backstepping,
    control_law,
    duct_map,
    icr_estimator,
    jit,
    localizer_kernels,
    model,
    pd_backstepping,
    range_model,
    references,
    vector_math,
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
from ductbot_control.core.controller import TrackingController
from ductbot_control.core.jit import kernel, parallel_kernel, prange
from ductbot_control.core.localizer_kernels import (
    STATUS_LEVEL,
    localizer_feedback,
    localizer_predict,
    localizer_status,
    localizer_update,
)
from ductbot_control.core.references import N_SAMPLE, Reference, reference_sample
from ductbot_sim.core import brush, duct, plant, plant_kernels, sensor_kernels
from ductbot_sim.core.brush import brush_components
from ductbot_sim.core.plant import PlantParams, PlantState, plant_row, state_array
from ductbot_sim.core.plant_kernels import (
    K_FIDELITY,
    LANES,
    N_STATE,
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
    lane_blocks,
    lane_workspace,
)
from ductbot_sim.core.sensor_kernels import (
    MAX_RANGERS,
    N_NOISE,
    SS_DUE,
    SS_GYRO,
    SS_OMEGA,
    SS_READING,
    SS_V,
    SS_X,
    SS_Y,
    SS_YAW,
    sensor_period,
)

__all__ = ["FEEDBACK_CODES", "RS_PSI_D", "RS_RANGE", "RS_S", "RS_STATUS", "RS_STD_PSI_D",
           "RS_STD_Y_D", "RS_Y_D", "Record", "Sensing", "closed_loop", "control_step",
           "duct_frame_batch", "duct_frames", "loop_batch", "loop_block", "sense_period"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
# every module whose kernels the loop compiles (the compile message's cache stamp)
_KERNEL_MODULES = (arm_feedforward, backstepping, control_law, duct_map, icr_estimator, jit,
                   localizer_kernels, model, pd_backstepping, range_model, references,
                   vector_math, brush, duct, plant, plant_kernels, sensor_kernels)
FEEDBACK_CODES = {"truth": 0, "wheel_odometry": 1, "localizer": 2}
# sensing record of a sensed element: the localizer's estimate, stds, status; the readings
RS_S, RS_Y_D, RS_PSI_D, RS_STD_Y_D, RS_STD_PSI_D, RS_STATUS = range(6)
RS_RANGE = 6  # MAX_RANGERS readings (NaN where the ranger did not fire)
N_SENSE = RS_RANGE + MAX_RANGERS


@kernel
def sense_period(srow, lrow, walls, table, feedback, xs, ss, lx, lP, ls, noise, k, dt_s, fb,
                 rec_sense):
    """The sensors and the localizer of one element at step k, and the feedback ``fb`` (6,)
    the controller gets (``feedback`` 1: wheel odometry, 2: localizer; docs/sensing.md).

    The localizer (with a duct map: ``table`` of more than one row) first fuses the range
    readings of step k - 1 at its state of t_{k-1} (in ranger order), then the sensors sample
    the plant at t_k and the filter predicts to t_k on the encoder speed and gyro rate: what
    the ``duct_localizer`` node does on the /odom of step k. Recorded in ``rec_sense``
    (``RS_*``): the localizer's s, y_d, psi_d, their stds, its status level, the readings.
    """
    localize = table.shape[0] > 1
    if localize:
        for j in range(MAX_RANGERS):
            if ss[SS_DUE + j] != 0.0:
                localizer_update(lrow, table, lx, lP, ls, j, ss[SS_READING + j])
    sensor_period(srow, ss, walls, xs[X_X], xs[X_Y], xs[X_YAW], xs[X_W], xs[X_THL],
                  xs[X_THR], noise)
    if localize:
        if k > 0:
            localizer_predict(lrow, table, lx, lP, ls, dt_s, ss[SS_V], ss[SS_GYRO])
        rec_sense[RS_S], rec_sense[RS_Y_D], rec_sense[RS_PSI_D] = lx[0], lx[1], lx[2]
        rec_sense[RS_STD_Y_D] = math.sqrt(max(lP[1, 1], 0.0))
        rec_sense[RS_STD_PSI_D] = math.sqrt(max(lP[2, 2], 0.0))
        rec_sense[RS_STATUS] = STATUS_LEVEL[localizer_status(lrow, lx, lP, ls)]
    else:
        for i in range(RS_RANGE):
            rec_sense[i] = math.nan
    for j in range(MAX_RANGERS):
        rec_sense[RS_RANGE + j] = ss[SS_READING + j]
    if feedback == 2:
        fb[0], fb[1], fb[2], fb[3], fb[4], fb[5] = localizer_feedback(lrow, table, lx, ls)
    else:  # the driver's wheel odometry: no lateral velocity
        fb[0], fb[1], fb[2] = ss[SS_X], ss[SS_Y], ss[SS_YAW]
        fb[3], fb[4], fb[5] = ss[SS_V], 0.0, ss[SS_OMEGA]


@kernel
def control_step(prow, crow, rrow, srow, lrow, walls, table, feedback, xs, cs, ss, lx, lP, ls,
                 noise, k, dt_s, rec_x, rec_ref, rec_d, rec_fb, rec_sense, ref, fb, arm):
    """Steps 1-3 of period k of one element (module docstring); state rows advance in place.

    Parameters
    ----------
    prow, crow, rrow : 1-D float64
        Plant (its brush gives the measured arm state), controller and reference rows.
    srow, lrow : 1-D float64
        Sensor and localizer rows (``sensors.sensor_row``, ``localizer.localizer_row``).
    walls, table : (n_w, 2, 2), (n_t, 4) float64
        Duct walls and duct-map table (``DuctMap.table``; one row: no localizer).
    feedback : int
        0 truth, 1 wheel odometry, 2 localizer (0: no sensor runs, the rows after ``ls``
        that only sensing uses are not touched).
    xs : (N_STATE,) float64
        Plant state row at t_k.
    cs : (control_law.N_CS,) float64
        Controller state row.
    ss, lx, lP, ls : float64 rows
        Sensor state, localizer state (6,), covariance (6, 6) and localizer row state.
    noise : (n, N_NOISE) float64
        The sensors' pre-drawn noise of every period.
    k : int
        Period; t_k = k dt_s [s].
    rec_x, rec_ref, rec_d, rec_fb, rec_sense : (n, N_STATE / N_SAMPLE / N_DIAG / 6 / N_SENSE)
        Records (row k written); fb, sense: the feedback the controller had and the sensing
        record (``RS_*``) of a sensed element.
    ref, fb, arm : (N_SAMPLE,), (6,), (N_ARM,) float64
        Scratch.
    """
    t = k * dt_s
    for i in range(N_STATE):
        rec_x[k, i] = xs[i]
    (ref[0], ref[1], ref[2], ref[3], ref[4], ref[5], ref[6]) = reference_sample(rrow, t)
    for i in range(N_SAMPLE):
        rec_ref[k, i] = ref[i]
    if feedback == 0:
        fb[0], fb[1], fb[2] = xs[X_X], xs[X_Y], xs[X_YAW]
        fb[3], fb[4], fb[5] = xs[X_VX], xs[X_VY], xs[X_W]
    else:
        sense_period(srow, lrow, walls, table, feedback, xs, ss, lx, lP, ls, noise[k], k,
                     dt_s, fb, rec_sense[k])
        for i in range(6):
            rec_fb[k, i] = fb[i]
    arm[ARM_VALID] = 1.0  # the arm encoder and motor current: exact, as /brush/state
    arm[ARM_THETA], arm[ARM_THETA_DOT], arm[ARM_F_S] = brush_components(prow, xs[X_T],
                                                                        xs[X_RN])[:3]
    control_period(crow, cs, fb[0], fb[1], fb[2], fb[3], fb[4], fb[5], ref, arm, dt_s,
                   rec_d[k])


@kernel
def loop_block(prows, crows, rrows, srows, lrows, walls, n_walls, tables, n_table, sensed,
               feedback, xs, cs, ss, lx, lP, ls, r_n, noise, members, n_lanes, k0, k1, dt_s,
               n_sub, rec_x, rec_ref, rec_d, rec_fb, rec_sense):
    """Periods k0 <= k < k1 of the block of elements ``members[:n_lanes]`` (one fidelity, one
    ``n_sub``): :func:`control_step` per element, then ``block_period`` for the block. Arrays
    as :func:`loop_batch`'s; ``r_n`` (B, n) Eq. (13)'s draw of every period."""
    par, ys = lane_workspace(prows, members, n_lanes)
    ref = np.empty(N_SAMPLE)
    fb = np.empty(6)
    arm = np.empty(N_ARM)
    tau = np.empty((LANES, 2))
    r_n_k = np.empty(LANES)
    for k in range(k0, k1):
        for i in range(n_lanes):
            b = members[i]
            j = max(sensed[b], 0)
            control_step(prows[b], crows[b], rrows[b], srows[b], lrows[b],
                         walls[j, :n_walls[b]], tables[j, :n_table[b]], feedback[b], xs[b],
                         cs[b], ss[b], lx[b], lP[b], ls[b], noise[j], k, dt_s, rec_x[b],
                         rec_ref[b], rec_d[b], rec_fb[j], rec_sense[j], ref, fb, arm)
            tau[i, 0], tau[i, 1] = rec_d[b, k, D_TAU_REQ_L], rec_d[b, k, D_TAU_REQ_R]
            r_n_k[i] = r_n[b, k]
        block_period(prows, members, n_lanes, par, ys, xs, tau, r_n_k, n_sub)


@parallel_kernel
def loop_batch(prows, crows, rrows, srows, lrows, walls, n_walls, tables, n_table, sensed,
               feedback, xs, cs, ss, lx, lP, ls, r_n, noise, members, n_lanes, k0, k1, dt_s,
               n_sub, rec_x, rec_ref, rec_d, rec_fb, rec_sense):
    """:func:`loop_block` for every block i (``members[i]``, ``n_lanes[i]``, ``n_sub[i]``), in
    parallel (rows indexed [b]; the sensing arrays ``walls``, ``tables``, ``noise``,
    ``rec_fb``, ``rec_sense`` by ``sensed[b]``, the element's index among the sensed ones)."""
    for i in prange(members.shape[0]):
        loop_block(prows, crows, rrows, srows, lrows, walls, n_walls, tables, n_table, sensed,
                   feedback, xs, cs, ss, lx, lP, ls, r_n, noise, members[i], n_lanes[i], k0, k1,
                   dt_s, n_sub[i], rec_x, rec_ref, rec_d, rec_fb, rec_sense)


@parallel_kernel
def duct_frame_batch(tables, n_table, step_m, x, members, sense, truth, est):
    """The duct-frame views of a batch's localizer runs, elements in parallel: ``truth[i]``
    the recorded states ``x[members[i]]`` in the duct frame (``duct_map.map_to_frenet_rows``),
    ``est[i]`` the localizer's (s, y_d, psi_d) of ``sense[i]`` in the map frame
    (``frenet_to_map_rows``), on the map ``tables[i, :n_table[i]]`` of step ``step_m[i]``
    [m]. Each element reads and writes its own rows: the same result in any batch."""
    for i in prange(members.shape[0]):
        table = tables[i, :n_table[i]]
        truth[i] = duct_map.map_to_frenet_rows(table, step_m[i], x[members[i], :, X_X:X_YAW + 1])
        est[i] = duct_map.frenet_to_map_rows(table, step_m[i], sense[i, :, RS_S:RS_PSI_D + 1])


@dataclass(frozen=True)
class Sensing:
    """The sensors and localizer of one element whose controller does not run on the truth
    (built by ``offline.sensing.scenario_sensing``): ``feedback`` (``FEEDBACK_CODES`` key),
    the sensor row and initial state, the duct walls (n, 2, 2), the localizer row, the map
    table (n, 4) (one row of zeros: no localizer), the localizer's initial x, P and state
    row, and the noise of every period (n_steps, N_NOISE)."""

    feedback: str
    sensor_row: Array
    sensor_state: Array
    walls: Array
    localizer_row: Array
    table: Array
    x: Array
    P: Array
    localizer_state: Array
    noise: Array


@dataclass(frozen=True)
class Record:
    """What :func:`closed_loop` recorded, one row per control period: ``x`` (B, n, N_STATE)
    plant state rows at t_k, ``ref`` (B, n, N_SAMPLE) reference samples, ``diag``
    (B, n, N_DIAG) controller diagnostics; ``final`` (B, N_STATE) the state at t_n. Sensed
    elements (``sensed[b]`` >= 0, their index in the next two): ``fb`` (., n, 6) the
    feedback the controller had (x, y, yaw, v_x, v_y, omega), ``sense`` (., n, N_SENSE) the
    sensing record (``RS_*``)."""

    x: Array
    ref: Array
    diag: Array
    final: Array
    sensed: NDArray[np.int64]
    fb: Array
    sense: Array

    def state(self, b: int) -> PlantState:
        """Element b's recorded states as a PlantState of batch shape (n,)."""
        x = self.x[b]
        names = PlantState.__dataclass_fields__
        return PlantState(**{name: x[:, j].copy() for j, name in enumerate(names)})


def _padded(rows: Sequence[Array]) -> Array:
    """(B, max length, ...) with zeros after each shorter row (reference rows, wall and map
    tables differ in length)."""
    shape = (len(rows), max(len(r) for r in rows), *np.shape(rows[0])[1:])
    out = np.zeros(shape)
    for b, r in enumerate(rows):
        out[b, :len(r)] = r
    return out


def duct_frames(rec: Record, members: Sequence[int], maps: Sequence[duct_map.DuctMap]
                ) -> tuple[Array, Array]:
    """:func:`duct_frame_batch` of the sensed elements ``members`` of ``rec`` on their duct
    ``maps``: (truth, est), each (len(members), n, 3)."""
    n = rec.x.shape[1]
    truth, est = np.empty((len(members), n, 3)), np.empty((len(members), n, 3))
    idx = np.array(members, dtype=np.int64)
    duct_frame_batch(_padded([m.table for m in maps]),
                     np.array([len(m.table) for m in maps], dtype=np.int64),
                     np.array([m.step_m for m in maps], dtype=float), rec.x, idx,
                     np.ascontiguousarray(rec.sense[rec.sensed[idx]]), truth, est)
    return truth, est


def _sensing_arrays(sensing: Sequence[Sensing | None], n_steps: int) -> dict[str, NDArray[Any]]:
    """The batch's sensing arguments of :func:`loop_batch` (one dummy row if none is sensed)."""
    n_el = len(sensing)
    sensed_list = [s for s in sensing if s is not None]
    index = np.full(n_el, -1, dtype=np.int64)
    index[[b for b, s in enumerate(sensing) if s is not None]] = np.arange(len(sensed_list))
    dummy = Sensing("truth", np.zeros(sensor_kernels.N_SENSOR_ROW),
                    np.zeros(sensor_kernels.N_SENSOR_STATE), np.zeros((0, 2, 2)),
                    np.zeros(localizer_kernels.N_LOCALIZER_ROW), np.zeros((1, 4)),
                    np.zeros(6), np.zeros((6, 6)), np.zeros(localizer_kernels.N_LOCALIZER_STATE),
                    np.zeros((1, N_NOISE)))
    full = [s or dummy for s in sensing]
    for s in sensed_list:
        if s.feedback not in ("wheel_odometry", "localizer"):
            raise ValueError(f"sensing feedback must be wheel_odometry or localizer (None: the "
                             f"truth), got {s.feedback!r}")
        if s.noise.shape != (n_steps, N_NOISE):
            raise ValueError(f"sensing noise must be ({n_steps}, {N_NOISE}), got {s.noise.shape}")
    some = sensed_list or [dummy]
    m = 1 if not sensed_list else n_steps
    # a sensed element writes every row of its records (control_step): no NaN fill needed

    def record(shape: tuple[int, ...]) -> Array:
        return np.empty(shape) if sensed_list else np.full(shape, np.nan)

    return {
        "srows": np.stack([s.sensor_row for s in full]),
        "lrows": np.stack([s.localizer_row for s in full]),
        "walls": _padded([s.walls for s in some]) if any(len(s.walls) for s in some)
        else np.zeros((len(some), 0, 2, 2)),
        "n_walls": np.array([len(s.walls) for s in full], dtype=np.int64),
        "tables": _padded([s.table for s in some]),
        "n_table": np.array([len(s.table) for s in full], dtype=np.int64),
        "sensed": index,
        "feedback": np.array([FEEDBACK_CODES[s.feedback] for s in full], dtype=np.int64),
        "ss": np.stack([s.sensor_state for s in full]),
        "lx": np.stack([s.x for s in full]),
        "lP": np.stack([s.P for s in full]),
        "ls": np.stack([s.localizer_state for s in full]),
        "noise": np.stack([s.noise for s in some]),
        "rec_fb": record((len(some), m, 6)),
        "rec_sense": record((len(some), m, N_SENSE)),
    }


def closed_loop(
    plants: Sequence[PlantParams],
    controllers: Sequence[TrackingController],
    refs: Sequence[Reference],
    initial: PlantState,
    r_n: Array,
    n_steps: int,
    dt_s: float,
    progress: Progress | None = None,
    sensing: Sequence[Sensing | None] | None = None,
    lanes: int = LANES,
) -> Record:
    """Run B elements for ``n_steps`` control periods of ``dt_s`` (module docstring).

    ``plants``, ``controllers`` and ``refs`` hold one entry per element (``controllers`` as
    ``make_controller`` builds them: their kernel rows and initial ICR_x are used, their state
    is not touched); ``initial`` has batch shape (B,) (or () for B = 1); ``r_n`` is (B, n_steps).
    ``sensing`` (default: none) gives each element whose controller runs on its sensors its
    :class:`Sensing` (None: the truth). ``progress(k, n_steps)`` is called after each chunk.
    ``lanes`` (1..LANES) caps the block width: 1 runs every element on the scalar path (the
    benchmark's baseline; the results are the same).
    """
    xs = state_array(initial)
    n_el = xs.shape[0]
    sensing = [None] * n_el if sensing is None else list(sensing)
    if not (len(plants) == len(controllers) == len(refs) == len(sensing) == n_el):
        raise ValueError(f"need one plant, controller, reference and sensing entry per element "
                         f"({n_el}), got {len(plants)}, {len(controllers)}, {len(refs)}, "
                         f"{len(sensing)}")
    if not (math.isfinite(dt_s) and dt_s > 0.0) or n_steps < 1:
        raise ValueError(f"need dt_s > 0 and n_steps >= 1, got {dt_s!r}, {n_steps!r}")
    r_n = np.ascontiguousarray(np.broadcast_to(np.asarray(r_n, float), (n_el, n_steps)))
    n_sub = np.array([round(dt_s / p.physics_dt_s) for p in plants], dtype=np.int64)
    for p, n in zip(plants, n_sub, strict=True):
        if n < 1 or abs(n * p.physics_dt_s - dt_s) > 1e-9 * dt_s:
            raise ValueError(f"dt_s={dt_s} is not a multiple of physics_dt_s={p.physics_dt_s}")
    sa = _sensing_arrays(sensing, n_steps)
    prows = np.stack([plant_row(p) for p in plants])
    members, n_lanes, block_n_sub = lane_blocks(prows[:, K_FIDELITY], n_sub, lanes)
    crows = np.stack([c.row for c in controllers])  # type: ignore[attr-defined]
    rrows = _padded([r.row() for r in refs])
    cs = initial_controller_state(n_el, [c.icr_estimator.config.initial_icr_x_m
                                         for c in controllers])
    rec_x = np.empty((n_el, n_steps, N_STATE))
    rec_ref = np.empty((n_el, n_steps, N_SAMPLE))
    rec_d = np.empty((n_el, n_steps, N_DIAG))
    done = jit.announce_compile([*(str(m.__file__) for m in _KERNEL_MODULES), __file__],
                                "the ductbot closed loop", 15.0)
    chunk = n_steps if progress is None else max(1, n_steps // 20)
    for k0 in range(0, n_steps, chunk):
        k1 = min(n_steps, k0 + chunk)
        loop_batch(prows, crows, rrows, sa["srows"], sa["lrows"], sa["walls"], sa["n_walls"],
                   sa["tables"], sa["n_table"], sa["sensed"], sa["feedback"], xs, cs, sa["ss"],
                   sa["lx"], sa["lP"], sa["ls"], r_n, sa["noise"], members, n_lanes, k0, k1,
                   float(dt_s), block_n_sub, rec_x, rec_ref, rec_d, sa["rec_fb"],
                   sa["rec_sense"])
        done()
        if progress is not None:
            progress(k1, n_steps)
    return Record(x=rec_x, ref=rec_ref, diag=rec_d, final=xs, sensed=sa["sensed"],
                  fb=sa["rec_fb"], sense=sa["rec_sense"])
