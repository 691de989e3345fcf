"""The one closed loop of the offline tools: plant, reference and controller kernels, compiled.

Per control period k of element b (t_k = k dt), :func:`loop_block` does what
docs/architecture.md "One control period" prescribes:

1. record the plant state at t_k (the odometry is the true pose and body velocity);
2. sample the reference at t_k and run ``control_law.control_period`` -> requested torque
   (1-2: :func:`control_step`, one element at a time);
3. ``plant_kernels.block_period`` holds the torque (saturated) over the period's substeps, with
   the period's r_n (Eq. (13)) taken from the element's pre-drawn row; it integrates the
   block's lanes together (SIMD, see ``plant_kernels``).

Every element carries its own rows (plant: platform, brush, fidelity, ICR_x, physics step;
controller: nominal platform, type, gains, ICR_x mode; reference: type and parameters; initial
state; r_n series), so anything may differ inside one batch; only the number of periods and the
control period are shared. :func:`lane_blocks` groups the elements into blocks of up to
``plant_kernels.LANES`` of one fidelity and one number of substeps; :func:`loop_batch` runs the
blocks in parallel (``prange``). Each element touches only its own rows and each lane does the
same operations wherever it sits, so the result does not depend on the batch's size, order or
thread count. Random numbers never come from inside the kernel: the caller draws each element's
r_n series from that element's own generator before the loop.

Recorded per period (``Record``): the state row (``plant_kernels.X_*``), the reference sample
(``references.SAMPLE_FIELDS``) and the controller's diagnostics row (``control_law.D_*``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ductbot_control.core import (
    backstepping,
    control_law,
    icr_estimator,
    jit,
    model,
    pd_backstepping,
    references,
    vector_math,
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
from ductbot_control.core.references import N_SAMPLE, Reference, reference_sample
from ductbot_sim.core import brush, plant, plant_kernels
from ductbot_sim.core.plant import PlantParams, PlantState, plant_row, state_array
from ductbot_sim.core.plant_kernels import (
    K_FIDELITY,
    LANES,
    N_STATE,
    X_VX,
    X_VY,
    X_W,
    X_X,
    X_Y,
    X_YAW,
    block_period,
    lane_workspace,
)

__all__ = ["Record", "closed_loop", "control_step", "lane_blocks", "loop_batch", "loop_block"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
# every module whose kernels the loop compiles (the compile message's cache stamp)
_KERNEL_MODULES = (backstepping, control_law, icr_estimator, jit, model, pd_backstepping,
                   references, vector_math, brush, plant, plant_kernels)
# loop_batch carries compiled copies of every kernel it calls: the nodes' start-up warm-ups
# (plant, controller, duct) would load kernels this process does not call (jit.skip_warm_ups)
jit.skip_warm_ups()


@kernel
def control_step(crow, rrow, xs, cs, k, dt_s, rec_x, rec_ref, rec_d, ref):
    """Steps 1-2 of period k of one element: record ``xs`` (N_STATE,), sample the reference
    (``rrow``) into ``ref`` (N_SAMPLE,) and run the controller (``crow``, state ``cs`` in place);
    rows k of ``rec_x``, ``rec_ref``, ``rec_d`` (n, N_STATE / N_SAMPLE / N_DIAG) are written."""
    t = k * dt_s
    for i in range(N_STATE):
        rec_x[k, i] = xs[i]
    (ref[0], ref[1], ref[2], ref[3], ref[4], ref[5], ref[6]) = reference_sample(rrow, t)
    for i in range(N_SAMPLE):
        rec_ref[k, i] = ref[i]
    control_period(crow, cs, xs[X_X], xs[X_Y], xs[X_YAW], xs[X_VX], xs[X_VY], xs[X_W], ref,
                   dt_s, rec_d[k])


@kernel
def loop_block(prows, crows, rrows, xs, cs, r_n, members, n_lanes, k0, k1, dt_s, n_sub, rec_x,
               rec_ref, rec_d):
    """Periods k0 <= k < k1 of the block of elements ``members[:n_lanes]`` (one fidelity, one
    ``n_sub``); their ``xs``, ``cs`` rows advance in place.

    Parameters
    ----------
    prows, crows, rrows : (B, ...) float64
        Plant, controller and reference rows of the batch.
    xs : (B, N_STATE) float64
        Plant state rows at t_k0.
    cs : (B, control_law.N_CS) float64
        Controller state rows.
    r_n : (B, n) float64
        Eq. (13)'s draw of every period.
    members : (LANES,) int64
        The block's element indices (the first n_lanes are used).
    k0, k1 : int
        Period range; t_k = k dt_s.
    dt_s : float
        Control period [s]; n_sub physics substeps each.
    rec_x, rec_ref, rec_d : (B, n, N_STATE), (B, n, N_SAMPLE), (B, n, N_DIAG) float64
        Records, row k of each member written.
    """
    par, ys = lane_workspace(prows, members, n_lanes)
    ref = np.empty(N_SAMPLE)
    tau = np.empty((LANES, 2))
    r_n_k = np.empty(LANES)
    for k in range(k0, k1):
        for j in range(n_lanes):
            b = members[j]
            control_step(crows[b], rrows[b], xs[b], cs[b], k, dt_s, rec_x[b], rec_ref[b],
                         rec_d[b], ref)
            tau[j, 0], tau[j, 1] = rec_d[b, k, D_TAU_REQ_L], rec_d[b, k, D_TAU_REQ_R]
            r_n_k[j] = r_n[b, k]
        block_period(prows, members, n_lanes, par, ys, xs, tau, r_n_k, n_sub)


@parallel_kernel
def loop_batch(prows, crows, rrows, xs, cs, r_n, members, n_lanes, k0, k1, dt_s, n_sub, rec_x,
               rec_ref, rec_d):
    """:func:`loop_block` for every block i (``members[i]``, ``n_lanes[i]``, ``n_sub[i]``), in
    parallel."""
    for i in prange(members.shape[0]):
        loop_block(prows, crows, rrows, xs, cs, r_n, members[i], n_lanes[i], k0, k1, dt_s,
                   n_sub[i], rec_x, rec_ref, rec_d)


def lane_blocks(fidelity: ArrayLike, n_sub: ArrayLike, width: int = LANES
                ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Blocks of at most ``width`` (<= LANES) elements of equal (fidelity, n_sub), in batch
    order within each group: (members (n_blocks, LANES), n_lanes (n_blocks,), n_sub
    (n_blocks,))."""
    if not 1 <= width <= LANES:
        raise ValueError(f"lane width must be in 1..{LANES}, got {width}")
    groups: dict[tuple[float, int], list[int]] = {}
    for b, (fid, n) in enumerate(zip(np.asarray(fidelity, float).tolist(),
                                     np.asarray(n_sub, int).tolist(), strict=True)):
        groups.setdefault((fid, n), []).append(b)
    blocks = [(key[1], idx[i:i + width]) for key, idx in groups.items()
              for i in range(0, len(idx), width)]
    members = np.zeros((len(blocks), LANES), dtype=np.int64)
    for i, (_, idx) in enumerate(blocks):
        members[i, :len(idx)] = idx
    return (members, np.array([len(idx) for _, idx in blocks], dtype=np.int64),
            np.array([n for n, _ in blocks], dtype=np.int64))


@dataclass(frozen=True)
class Record:
    """What :func:`closed_loop` recorded, one row per control period: ``x`` (B, n, N_STATE)
    plant state rows at t_k, ``ref`` (B, n, N_SAMPLE) reference samples, ``diag``
    (B, n, N_DIAG) controller diagnostics; ``final`` (B, N_STATE) the state at t_n."""

    x: Array
    ref: Array
    diag: Array
    final: Array

    def state(self, b: int) -> PlantState:
        """Element b's recorded states as a PlantState of batch shape (n,)."""
        x = self.x[b]
        names = PlantState.__dataclass_fields__
        return PlantState(**{name: x[:, j].copy() for j, name in enumerate(names)})


def _padded(rows: Sequence[Array]) -> Array:
    """(B, max length) with zeros after each shorter row (reference rows differ in length)."""
    out = np.zeros((len(rows), max(len(r) for r in rows)))
    for b, r in enumerate(rows):
        out[b, :len(r)] = r
    return out


def closed_loop(
    plants: Sequence[PlantParams],
    controllers: Sequence[TrackingController],
    refs: Sequence[Reference],
    initial: PlantState,
    r_n: Array,
    n_steps: int,
    dt_s: float,
    progress: Progress | None = None,
    lanes: int = LANES,
) -> Record:
    """Run B elements for ``n_steps`` control periods of ``dt_s`` (module docstring).

    ``plants``, ``controllers`` and ``refs`` hold one entry per element (``controllers`` as
    ``make_controller`` builds them: their kernel rows and initial ICR_x are used, their state
    is not touched); ``initial`` has batch shape (B,) (or () for B = 1); ``r_n`` is (B, n_steps).
    ``progress(k, n_steps)`` is called after each chunk of periods. ``lanes`` (1..LANES) caps
    the block width: 1 runs every element on the scalar path (the benchmark's baseline; the
    results are the same).
    """
    xs = state_array(initial)
    n_el = xs.shape[0]
    if not (len(plants) == len(controllers) == len(refs) == n_el):
        raise ValueError(f"need one plant, controller and reference per element ({n_el}), got "
                         f"{len(plants)}, {len(controllers)}, {len(refs)}")
    if not (math.isfinite(dt_s) and dt_s > 0.0) or n_steps < 1:
        raise ValueError(f"need dt_s > 0 and n_steps >= 1, got {dt_s!r}, {n_steps!r}")
    r_n = np.ascontiguousarray(np.broadcast_to(np.asarray(r_n, float), (n_el, n_steps)))
    n_sub = np.array([round(dt_s / p.physics_dt_s) for p in plants], dtype=np.int64)
    for p, n in zip(plants, n_sub, strict=True):
        if n < 1 or abs(n * p.physics_dt_s - dt_s) > 1e-9 * dt_s:
            raise ValueError(f"dt_s={dt_s} is not a multiple of physics_dt_s={p.physics_dt_s}")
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
        loop_batch(prows, crows, rrows, xs, cs, r_n, members, n_lanes, k0, k1, float(dt_s),
                   block_n_sub, rec_x, rec_ref, rec_d)
        done()
        if progress is not None:
            progress(k1, n_steps)
    return Record(x=rec_x, ref=rec_ref, diag=rec_d, final=xs)

