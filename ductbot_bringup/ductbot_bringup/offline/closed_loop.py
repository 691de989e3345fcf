"""The one closed loop of the offline tools: plant, reference and controller kernels, compiled.

Per control period k of element b (t_k = k dt), :func:`loop_element` does what
docs/architecture.md "One control period" prescribes:

1. record the plant state at t_k (the odometry is the true pose and body velocity);
2. sample the reference at t_k and run ``control_law.control_period`` -> requested torque; the
   measured arm state it gets is the brush's θ, θ̇ and F_s at t_k (``brush.brush_components``
   at the state's time and last r_n, what /brush/state reports);
3. ``plant_kernels.plant_period`` holds the torque (saturated) over the period's substeps, with the
   period's r_n (Eq. (13)) taken from the element's pre-drawn row.

Every element carries its own rows (plant: platform, brush, fidelity, ICR_x, physics step;
controller: nominal platform, type, gains, ICR_x mode; reference: type and parameters; initial
state; r_n series), so anything may differ inside one batch; only the number of periods and the
control period are shared. :func:`loop_batch` runs the elements in parallel (``prange``): each
element touches only its own rows, so the result does not depend on the batch's size, order or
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
from numpy.typing import NDArray

from ductbot_control.core import (
    arm_feedforward,
    backstepping,
    control_law,
    icr_estimator,
    jit,
    model,
    pd_backstepping,
    references,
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
from ductbot_control.core.references import N_SAMPLE, Reference, reference_sample
from ductbot_sim.core import brush, plant, plant_kernels
from ductbot_sim.core.brush import brush_components
from ductbot_sim.core.plant import PlantParams, PlantState, plant_row, state_array
from ductbot_sim.core.plant_kernels import (
    N_STATE,
    N_Y,
    X_RN,
    X_T,
    X_VX,
    X_VY,
    X_W,
    X_X,
    X_Y,
    X_YAW,
    plant_period,
)

__all__ = ["Record", "closed_loop", "loop_batch", "loop_element"]

Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
# every module whose kernels the loop compiles (the compile message's cache stamp)
_KERNEL_MODULES = (arm_feedforward, backstepping, control_law, icr_estimator, jit, model,
                   pd_backstepping, references, brush, plant, plant_kernels)


@kernel
def loop_element(prow, crow, rrow, xs, cs, r_n, k0, k1, dt_s, n_sub, rec_x, rec_ref, rec_d,
                 work, ref, arm):
    """Periods k0 <= k < k1 of one element; ``xs``, ``cs`` (state rows) advance in place.

    Parameters
    ----------
    prow, crow, rrow : 1-D float64
        Plant, controller and reference rows of the element.
    xs : (N_STATE,) float64
        Plant state row at t_k0.
    cs : (control_law.N_CS,) float64
        Controller state row.
    r_n : (n,) float64
        Eq. (13)'s draw of every period.
    k0, k1 : int
        Period range; t_k = k dt_s.
    dt_s : float
        Control period [s]; n_sub physics substeps each.
    rec_x, rec_ref, rec_d : (n, N_STATE), (n, N_SAMPLE), (n, N_DIAG) float64
        Records, row k written.
    work, ref, arm : (6, N_Y), (N_SAMPLE,), (N_ARM,) float64
        Scratch.
    """
    for k in range(k0, k1):
        t = k * dt_s
        for i in range(N_STATE):
            rec_x[k, i] = xs[i]
        (ref[0], ref[1], ref[2], ref[3], ref[4], ref[5], ref[6]) = reference_sample(rrow, t)
        for i in range(N_SAMPLE):
            rec_ref[k, i] = ref[i]
        arm[ARM_VALID] = 1.0
        arm[ARM_THETA], arm[ARM_THETA_DOT], arm[ARM_F_S] = brush_components(prow, xs[X_T],
                                                                            xs[X_RN])[:3]
        control_period(crow, cs, xs[X_X], xs[X_Y], xs[X_YAW], xs[X_VX], xs[X_VY], xs[X_W], ref,
                       arm, dt_s, rec_d[k])
        plant_period(prow, xs, rec_d[k, D_TAU_REQ_L], rec_d[k, D_TAU_REQ_R], r_n[k], n_sub,
                     work)


@parallel_kernel
def loop_batch(prows, crows, rrows, xs, cs, r_n, k0, k1, dt_s, n_sub, rec_x, rec_ref, rec_d):
    """:func:`loop_element` for every element b of the batch (rows indexed [b]), in parallel."""
    for b in prange(xs.shape[0]):
        work = np.empty((6, N_Y))
        ref = np.empty(N_SAMPLE)
        arm = np.empty(N_ARM)
        loop_element(prows[b], crows[b], rrows[b], xs[b], cs[b], r_n[b], k0, k1, dt_s, n_sub[b],
                     rec_x[b], rec_ref[b], rec_d[b], work, ref, arm)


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
) -> Record:
    """Run B elements for ``n_steps`` control periods of ``dt_s`` (module docstring).

    ``plants``, ``controllers`` and ``refs`` hold one entry per element (``controllers`` as
    ``make_controller`` builds them: their kernel rows and initial ICR_x are used, their state
    is not touched); ``initial`` has batch shape (B,) (or () for B = 1); ``r_n`` is (B, n_steps).
    ``progress(k, n_steps)`` is called after each chunk of periods.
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
        loop_batch(prows, crows, rrows, xs, cs, r_n, k0, k1, float(dt_s), n_sub, rec_x, rec_ref,
                   rec_d)
        done()
        if progress is not None:
            progress(k1, n_steps)
    return Record(x=rec_x, ref=rec_ref, diag=rec_d, final=xs)

