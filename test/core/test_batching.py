"""Batches over anything: results do not depend on batch size, order or thread count, nor on
whether the kernels came from a cold cache, a warm one or ran as plain Python."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from ductbot_bringup.offline.runner import run_batch, run_scenario
from ductbot_bringup.offline.scenario import Scenario, load_scenario
from ductbot_bringup.offline.sensing import scenario_sensing

SHORT = "duration_s=1.0"
# every kind of scenario parameter differs between these elements
VARIED = [
    ("default", ["seed=3", "initial_pose.yaw_rad=0.1"]),
    ("default", ["plant.fidelity=rigid", "controller.type=backstepping", "brush.F_p_n=10",
                 "controller.gains.k2=80"]),
    ("duct_bend", ["plant.overrides.m_kg=9.0", "plant.overrides.mu_y=0.4",
                   "controller.icr_x_mode=estimated", "physics_rate_hz=500"]),
    ("straight_no_brush", ["reference.speed_mps=0.08", "controller.gains.kd=[0.1, 5.0, 1.0]",
                           "sensors.ultrasonic_noise_std_m=0.01"]),
    ("paper_backstepping_40n", ["brush.arm_period_s=1.0", "brush.noise_fraction=0.2",
                                "reference.amplitude_m=0.1"]),
    # the sensed modes: sensors, their noise (seeded per run) and the localizer in the batch
    ("default", ["feedback=localizer", "seed=5", "sensors.ranger_fault=stuck",
                 "sensors.ranger_fault_ranger=front_right"]),
    ("duct_bend", ["feedback=localizer", "sensors.ultrasonic_dropout_prob=0.2"]),
    ("default", ["feedback=wheel_odometry", "duct.enabled=false"]),
    ("straight_no_brush", ["feedback=wheel_odometry", "seed=9"]),
]


def _varied() -> list[Scenario]:
    return [load_scenario(name, [SHORT, f"name=v{i}", *o]) for i, (name, o) in enumerate(VARIED)]


def _assert_same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert set(a) == set(b)
    for name in a:
        assert_array_equal(a[name], b[name], err_msg=name)


def test_one_batch_holds_every_kind_of_parameter_and_equals_single_runs() -> None:
    scenarios = _varied()
    batch = run_batch(scenarios)
    assert [r.batch_size for r in batch] == [len(scenarios)] * len(scenarios)
    for s, r in zip(scenarios, batch, strict=True):
        _assert_same(r.series, run_scenario(s).series)
    # the elements really differ, and the sensed ones ran on their estimate
    assert len({float(r.series["y_m"][-1]) for r in batch}) == len(scenarios)
    for s, r in zip(scenarios, batch, strict=True):
        assert ("x_est_m" in r.series) == (s.feedback != "truth")
        if s.feedback != "truth":
            assert np.all(np.isfinite(r.series["x_est_m"]))
            assert not np.array_equal(r.series["x_est_m"], r.series["x_m"])


def test_batch_order_does_not_matter() -> None:
    scenarios = _varied()
    forward = run_batch(scenarios)
    backward = run_batch(scenarios[::-1])[::-1]
    for a, b in zip(forward, backward, strict=True):
        _assert_same(a.series, b.series)


def test_thread_count_does_not_matter() -> None:
    scenarios = _varied() * 2
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = run_batch(scenarios)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = run_batch(scenarios)
    finally:
        numba.set_num_threads(before)
    for a, b in zip(one, two, strict=True):
        _assert_same(a.series, b.series)


_CHILD = """
import sys
import numpy as np
from ductbot_bringup.offline.runner import run_scenario
from ductbot_bringup.offline.scenario import load_scenario
series = run_scenario(load_scenario("default", ["duration_s=%s"])).series
np.savez(sys.argv[1], **series)
"""


def _child_series(tmp_path: Path, env: dict[str, str],
                  duration_s: float) -> tuple[dict[str, np.ndarray], str]:
    """The default scenario's series computed in a fresh process with ``env``, its stderr."""
    out = tmp_path / "child.npz"
    proc = subprocess.run([sys.executable, "-c", _CHILD % duration_s, str(out)],
                          env={**os.environ, **env}, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    with np.load(out) as data:
        return {name: data[name] for name in data.files}, proc.stderr


def test_cold_cache_gives_the_warm_cache_results(tmp_path: Path) -> None:
    warm = run_scenario(load_scenario("default", ["duration_s=0.5"])).series
    cold, stderr = _child_series(tmp_path, {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}, 0.5)
    assert "compiling the ductbot" in stderr  # the one-line message of a cold cache
    assert any((tmp_path / "cache").rglob("*.nbi"))  # and the cache was written there
    _assert_same(cold, warm)


@pytest.mark.parametrize("duration_s", [0.2])
def test_kernels_run_as_plain_python_with_the_jit_disabled(tmp_path: Path,
                                                           duration_s: float) -> None:
    compiled = run_scenario(load_scenario("default", [f"duration_s={duration_s}"])).series
    plain, stderr = _child_series(tmp_path, {"NUMBA_DISABLE_JIT": "1"}, duration_s)
    assert "compiling" not in stderr
    assert set(plain) == set(compiled)
    for name in compiled:  # libm and numpy may round tanh/atan differently in the last bit
        assert_allclose(plain[name], compiled[name], rtol=1e-12, atol=1e-12, err_msg=name)


def test_closed_loop_rejects_inconsistent_inputs() -> None:
    from ductbot_bringup.offline.closed_loop import closed_loop
    from ductbot_sim.core.plant import initial_state

    s = load_scenario("default", ["duration_s=0.1"])
    p = s.build_platform_params()
    plant, ctrl, ref = s.build_plant_params(p), s.build_controller(p), s.build_reference()
    two = initial_state(np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="reference and sensing entry per element"):
        closed_loop([plant], [ctrl], [ref], two, np.zeros((2, 10)), 10, 0.01)
    one = initial_state(0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="n_steps"):
        closed_loop([plant], [ctrl], [ref], one, np.zeros((1, 1)), 0, 0.01)
    with pytest.raises(ValueError, match="not a multiple of physics_dt_s"):
        closed_loop([plant], [ctrl], [ref], one, np.zeros((1, 10)), 10, 0.0015)
    # a sensing entry must name sensed feedback (its records are not NaN-filled: the loop
    # writes every row of a sensed element); the truth is no entry (None)
    sensing = scenario_sensing(load_scenario("default", ["duration_s=0.1",
                                                         "feedback=localizer"]))
    assert sensing is not None
    with pytest.raises(ValueError, match="sensing feedback must be"):
        closed_loop([plant], [ctrl], [ref], one, np.zeros((1, 10)), 10, 0.01,
                    sensing=[dataclasses.replace(sensing, feedback="truth")])


def test_the_cache_dir_applies_although_numba_was_imported_first() -> None:
    # this module imports numba before the core: jit.py must still point numba at its cache
    from ductbot_control.core import jit

    assert numba.config.CACHE_DIR == str(jit.cache_dir())
    assert os.environ["NUMBA_CACHE_DIR"] == str(jit.cache_dir())
