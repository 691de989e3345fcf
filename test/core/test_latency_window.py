"""The simulator's latency window (ductbot_sim.latency_window): the percentiles of
numpy.percentile over the last ``capacity`` samples, whatever the fill or wrap."""

from __future__ import annotations

import numpy as np
import pytest

from ductbot_sim.latency_window import LatencyWindow

Q = [0.0, 50.0, 99.0, 100.0]


@pytest.mark.parametrize("n", [1, 2, 999, 1000, 1001, 2500, 10_000])
def test_percentiles_are_numpys_over_the_last_capacity_samples(n: int) -> None:
    samples_s = np.random.default_rng(n).exponential(1e-3, n)
    window = LatencyWindow(1000)
    for s in samples_s:
        window.append(float(s))
    kept_s = samples_s[-1000:]
    assert len(window) == kept_s.size
    np.testing.assert_array_equal(window.percentiles(Q), np.percentile(kept_s, Q))


def test_taking_percentiles_leaves_the_window_unchanged() -> None:
    window = LatencyWindow(10)
    samples_s = [5.0, 1.0, 4.0, 2.0, 3.0, 9.0, 0.5]
    for s in samples_s:
        window.append(s)
    first = window.percentiles([50.0])
    window.append(7.0)  # goes after the samples, not over the partitioned copy
    np.testing.assert_array_equal(first, np.percentile(samples_s, [50.0]))
    np.testing.assert_array_equal(window.percentiles([10.0, 50.0, 90.0]),
                                  np.percentile([*samples_s, 7.0], [10.0, 50.0, 90.0]))


def test_empty_window_and_bad_capacity_are_refused() -> None:
    window = LatencyWindow(3)
    assert len(window) == 0
    with pytest.raises(ValueError, match="no latency samples"):
        window.percentiles([50.0])
    with pytest.raises(ValueError, match="capacity"):
        LatencyWindow(0)
