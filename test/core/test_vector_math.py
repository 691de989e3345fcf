"""The arithmetic tanh, sincos, atan and max3 of the lane kernels against numpy and the
built-in max."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ductbot_control.core.jit import kernel
from ductbot_control.core.vector_math import atan, max3, sincos, tanh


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


@kernel
def _sincos_all(xs, s, c):
    for i in range(xs.shape[0]):
        s[i], c[i] = sincos(xs[i])


@kernel
def _atan_all(xs, out):
    for i in range(xs.shape[0]):
        out[i] = atan(xs[i])


def _ulp(got: np.ndarray, exact: np.ndarray) -> float:
    return float(np.max(np.abs(got - exact) / np.spacing(np.abs(exact))))


@pytest.mark.parametrize("scale", [1e-9, 1e-3, 0.5, 1.0, 3.0, 10.0, 200.0])
def test_sincos_is_within_1_ulp_of_numpy(scale: float) -> None:
    xs = np.random.default_rng(1).uniform(-scale, scale, 200_000)
    s, c = np.empty_like(xs), np.empty_like(xs)
    _sincos_all(xs, s, c)
    assert _ulp(s, np.sin(xs)) <= 1.0
    assert _ulp(c, np.cos(xs)) <= 1.0


def test_sincos_stays_within_2_ulp_to_1e4_rad() -> None:
    xs = np.random.default_rng(2).uniform(-1e4, 1e4, 200_000)
    s, c = np.empty_like(xs), np.empty_like(xs)
    _sincos_all(xs, s, c)
    assert _ulp(s, np.sin(xs)) <= 2.0 and _ulp(c, np.cos(xs)) <= 2.0


@pytest.mark.parametrize("x", [math.pi / 2, math.pi, 1.5 * math.pi, 100.0 * math.pi])
def test_sincos_is_exact_near_the_zeros(x: float) -> None:
    assert sincos(x) == (np.sin(x), np.cos(x))


def test_sincos_special_values() -> None:
    xs = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300, 1.7e6])
    s, c = np.empty_like(xs), np.empty_like(xs)
    _sincos_all(xs, s, c)
    assert s[0] == 0.0 and math.copysign(1.0, s[0]) == 1.0
    assert s[1] == 0.0 and math.copysign(1.0, s[1]) == -1.0
    assert list(c[:2]) == [1.0, 1.0]
    assert np.isnan(s[2:5]).all() and np.isnan(c[2:5]).all()
    assert s[5] == 1e-300 and c[5] == 1.0
    assert math.isnan(s[6]) and math.isnan(c[6])  # beyond the exact reduction: NaN


@pytest.mark.parametrize("scale", [1e-9, 0.3, 1.0, 2.0, 10.0, 1e3, 1e20])
def test_atan_is_within_1_ulp_of_numpy(scale: float) -> None:
    xs = np.random.default_rng(3).uniform(-scale, scale, 200_000)
    out = np.empty_like(xs)
    _atan_all(xs, out)
    assert _ulp(out, np.arctan(xs)) <= 1.0


def test_atan_special_values() -> None:
    xs = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300, 1.0, -1e300])
    out = np.empty_like(xs)
    _atan_all(xs, out)
    assert out[0] == 0.0 and math.copysign(1.0, out[0]) == 1.0
    assert out[1] == 0.0 and math.copysign(1.0, out[1]) == -1.0
    assert list(out[2:4]) == [math.pi / 2, -math.pi / 2]
    assert math.isnan(out[4])
    assert out[5] == 1e-300
    assert out[6] == math.pi / 4 and out[7] == -math.pi / 2
