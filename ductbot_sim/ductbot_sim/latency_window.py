"""The simulator's latency window: the last ``capacity`` odometry-to-command latencies [s].

A preallocated ring buffer, so the window's memory is fixed from the first step: a
``collections.deque`` of Python floats grew by about 3 MB while it filled (32 bytes a sample)
and was copied into a new array for each percentile (issue 11: each node's RSS flat over an
hour). Both buffers are written once at construction (``np.full``, not ``np.zeros``, whose
pages the kernel maps only when first written), and :meth:`percentiles` partitions a copy in
the scratch buffer, so neither filling the window nor taking percentiles allocates more than
a few small arrays. The percentiles are those of ``numpy.percentile`` (method ``linear``) over
the samples in the window; their order does not matter.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt


class LatencyWindow:
    """The last ``capacity`` samples [s] and their percentiles.

    Parameters
    ----------
    capacity : int
        Samples kept (>= 1); older ones are overwritten.
    """

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self._samples_s: npt.NDArray[np.float64] = np.full(capacity, np.nan)
        self._scratch_s: npt.NDArray[np.float64] = np.full(capacity, np.nan)
        self._next = 0  # index the next sample goes to
        self._count = 0  # samples held (<= capacity)

    def __len__(self) -> int:
        return self._count

    def append(self, latency_s: float) -> None:
        """Adds one sample [s], overwriting the oldest once the window is full."""
        self._samples_s[self._next] = latency_s
        self._next = (self._next + 1) % self._samples_s.size
        self._count = min(self._count + 1, self._samples_s.size)

    def percentiles(self, q: Sequence[float]) -> npt.NDArray[np.float64]:
        """``numpy.percentile`` of the samples in the window at ``q`` [%] ([s]; needs one
        sample at least)."""
        if self._count == 0:
            raise ValueError("no latency samples yet")
        scratch = self._scratch_s[:self._count]
        np.copyto(scratch, self._samples_s[:self._count])
        return np.asarray(np.percentile(scratch, q, overwrite_input=True), dtype=np.float64)
