"""The core reproduces the golden series of the shipped scenarios (test/core/golden_cases.py).

Every column to 1e-9 (absolute, in its unit, or relative); the golden files were recorded with
the numpy/Python-float core before the compiled kernels replaced it.
"""

from __future__ import annotations

import pytest
from golden_cases import CASES, load_golden, scenario_of
from numpy.testing import assert_allclose

from ductbot_bringup.offline.runner import run_batch, run_scenario


@pytest.mark.parametrize("case", sorted(CASES))
def test_single_run_reproduces_the_golden_series(case: str) -> None:
    golden = load_golden(case)
    series = run_scenario(scenario_of(case)).series
    assert set(series) == set(golden)
    for name in golden:
        assert_allclose(series[name], golden[name], rtol=1e-9, atol=1e-9, err_msg=name)


def test_one_batch_of_every_case_reproduces_the_golden_series() -> None:
    results = run_batch([scenario_of(case) for case in sorted(CASES)])
    for case, result in zip(sorted(CASES), results, strict=True):
        golden = load_golden(case)
        for name in golden:
            assert_allclose(result.series[name], golden[name], rtol=1e-9, atol=1e-9,
                            err_msg=f"{case}: {name}")
