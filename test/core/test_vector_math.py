"""The arithmetic tanh and max3 of the lane kernels against numpy and the built-in max."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_control.core.jit import kernel
from ductbot_control.core.vector_math import max3, tanh


@kernel
def _tanh_all(xs, out):
    for i in range(xs.shape[0]):
        out[i] = tanh(xs[i])


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 0.1, 1.0, 5.0, 30.0])
def test_tanh_is_within_9_ulp_of_numpy(scale: float) -> None:
    xs = np.random.default_rng(0).normal(0.0, scale, 200_000)
    out = np.empty_like(xs)
    _tanh_all(xs, out)
    exact = np.tanh(xs)
    ulp = np.abs(out - exact) / np.spacing(np.abs(exact))
    assert ulp.max() <= 9.0
    assert np.max(np.abs(out - exact) / np.abs(exact)) <= 1.3e-15


def test_tanh_special_values() -> None:
    xs = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 19.5, -25.0, 1e-300])
    out = np.empty_like(xs)
    _tanh_all(xs, out)
    assert out[0] == 0.0 and math.copysign(1.0, out[0]) == 1.0
    assert out[1] == 0.0 and math.copysign(1.0, out[1]) == -1.0
    assert list(out[2:4]) == [1.0, -1.0]
    assert math.isnan(out[4])
    assert list(out[5:7]) == [1.0, -1.0]
    assert out[7] == 1e-300


@pytest.mark.parametrize("args", [(1.0, 2.0, 3.0), (3.0, 2.0, 1.0), (2.0, 3.0, 1.0),
                                  (1.0, 1.0, 1.0), (-1.0, -5.0, 0.0)])
def test_max3_is_the_built_in_max(args: tuple[float, float, float]) -> None:
    assert max3(*args) == max(args)


def test_max3_keeps_a_leading_nan_like_the_built_in() -> None:
    assert math.isnan(max3(math.nan, 1.0, 0.5)) and math.isnan(max(math.nan, 1.0, 0.5))
