"""Handing the C heap's free pages back to the system (glibc ``malloc_trim``).

glibc keeps the pages of freed heap memory mapped (only the top of the heap is returned, past
128 KiB), so a process's resident memory (RSS) stays at the high-water mark of its transient
peaks although that memory is free and reused. The recorder's peaks are the closed MCAP chunks
(each chunk's buffer and its copy, 1-3 MB, every flush) and a backlog's samples once taken:
over a 1 h run its RSS rose by their high-water mark (issue 11). ``malloc_trim(0)`` releases
every free page of every arena (0.2-0.9 ms measured for a 70 MB heap).
"""

from __future__ import annotations

import ctypes

# None with another C library (musl, macOS): then nothing is released
_MALLOC_TRIM = getattr(ctypes.CDLL(None), "malloc_trim", None)


def release_free_heap() -> bool:
    """Returns the free pages of the C heap to the system; False if the C library cannot."""
    if _MALLOC_TRIM is None:
        return False
    _MALLOC_TRIM(0)
    return True
