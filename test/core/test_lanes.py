"""SIMD lanes of the plant: an element's result does not depend on the lanes beside it.

``plant_kernels.block_period`` integrates up to LANES slip elements together; the vectorised
loop body and its scalar remainder must do the same IEEE operations per lane. A batch larger
than a block, whose elements all differ, is compared bit for bit with single runs and with the
same batch reversed (other lanes, other remainder); the brush loads of a block of lanes are
compared with the scalar kernel."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.testing import assert_array_equal

from ductbot_bringup.offline.runner import run_batch, run_scenario
from ductbot_bringup.offline.scenario import Scenario, load_scenario
from ductbot_sim.core.brush import BrushParams
from ductbot_sim.core.plant import PlantParams, plant_row
from ductbot_sim.core.plant_kernels import (
    K_PHYSICS_DT,
    LANES,
    W_LOADS,
    W_RN,
    W_T0,
    lane_blocks,
    lane_workspace,
    loads_lanes,
    substep_loads,
)


def _slip_batch(n: int) -> list[Scenario]:
    return [load_scenario("default", ["duration_s=0.5", f"name=l{i}", f"seed={i}",
                                      f"plant.overrides.m_kg={8.0 + 0.25 * i}",
                                      f"brush.F_p_n={20.0 + i}",
                                      f"initial_pose.yaw_rad={0.02 * i}"]) for i in range(n)]


def test_lane_blocks_group_by_fidelity_and_substeps_in_batch_order() -> None:
    members, n_lanes, n_sub = lane_blocks([1.0] * 10 + [0.0, 1.0], [10] * 11 + [5])
    assert n_lanes.tolist() == [LANES, 10 - LANES, 1, 1]
    assert members[0].tolist() == list(range(LANES))
    assert members[1, :2].tolist() == [LANES, LANES + 1]
    assert members[2, 0] == 10 and members[3, 0] == 11
    assert n_sub.tolist() == [10, 10, 10, 5]


def test_full_and_partial_blocks_equal_single_runs_bit_for_bit() -> None:
    scenarios = _slip_batch(LANES + 3)
    batch = run_batch(scenarios)
    backward = run_batch(scenarios[::-1])[::-1]
    for s, r, rb in zip(scenarios, batch, backward, strict=True):
        single = run_scenario(s).series
        for name in single:
            assert_array_equal(r.series[name], single[name], err_msg=f"{s.name}: {name}")
            assert_array_equal(rb.series[name], single[name], err_msg=f"{s.name}: {name}")
    assert len({float(r.series["y_m"][-1]) for r in batch}) == len(scenarios)
    assert np.ptp(batch[0].series["x_m"]) > 0.0


def test_brush_loads_in_lanes_equal_the_scalar_kernel_bit_for_bit() -> None:
    rng = np.random.default_rng(1)
    plants = [replace(PlantParams(), brush=BrushParams(
        F_p_n=rng.uniform(20.0, 40.0), arm_period_s=rng.uniform(1.0, 2.0), enabled=i != 3))
        for i in range(LANES)]
    prows = np.stack([plant_row(p) for p in plants])
    par, _ = lane_workspace(prows, np.arange(LANES), LANES)
    par[W_T0 * LANES:(W_T0 + 1) * LANES] = rng.uniform(0.0, 100.0, LANES)
    par[W_RN * LANES:(W_RN + 1) * LANES] = rng.uniform(0.0, 1.0, LANES)
    for n_lanes in (LANES, 5, 1):
        par[W_LOADS * LANES:(W_LOADS + 7) * LANES] = np.nan
        loads_lanes(par, 3, n_lanes)
        for j in range(n_lanes):
            t_s = par[W_T0 * LANES + j] + prows[j, K_PHYSICS_DT] * 3
            scalar = substep_loads(prows[j], t_s, par[W_RN * LANES + j])
            assert_array_equal(par[(W_LOADS + np.arange(7)) * LANES + j], scalar)
