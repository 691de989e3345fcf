"""Handing the C heap's free pages back to the system (glibc ``malloc_trim``).

glibc keeps the pages of freed heap memory mapped (only the top of the heap goes back on its
own), so a process's resident memory (RSS) keeps the high-water mark of its transient peaks
although that memory is free. ``malloc_trim(0)`` releases every free page of every arena
(0.2-0.9 ms measured in a 70 MB ROS reader process). The recorder calls it at each flush for
the peaks of its own chunk cycle (rosbags' in-memory MCAP chunk, grown to 1 MB, and its copy
when written).

What it does not release (issue 11, measured): a backlog's samples stay in Fast DDS's history
pools (rmw_fastrtps's PREALLOCATED_WITH_REALLOC keeps them allocated for the next backlog),
which is what the recorder's RSS grows by when it lags (+4.7 to +8.3 MB over 600 sim s with
a 2 s stall every 20 s, three runs); beyond the C heap in use it grew 1.1 MB with the trim,
1.7 and 2.7 MB without.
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
