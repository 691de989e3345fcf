"""bags.heap.release_free_heap (the recorder calls it at each flush): freed C-heap memory that
glibc keeps resident goes back to the system; and bench graph's memory sampling."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from ductbot_bringup.bags.heap import release_free_heap
from ductbot_bringup.bench.graph import _growth_pct, _memory_mb

# In a fresh interpreter: 64 MB of 1 KiB bytes objects (malloc, not pymalloc), every 64th kept so
# the free space is inside the heap (glibc returns only the top on its own), the rest freed.
_FRAGMENT = """
import sys
from ductbot_bringup.bags.heap import release_free_heap
def anon_kib():
    for line in open("/proc/self/status"):
        if line.startswith("RssAnon:"):
            return int(line.split()[1])
blocks = [bytes(1024) + bytes([i % 256]) for i in range(65536)]
kept = blocks[::64]
del blocks
before = anon_kib()
released = release_free_heap()
print(before, anon_kib(), released)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc heap, /proc")
def test_freed_heap_memory_inside_the_heap_leaves_the_resident_set() -> None:
    out = subprocess.run([sys.executable, "-c", _FRAGMENT], capture_output=True, text=True,
                         check=True, timeout=60).stdout.split()
    before_kib, after_kib, released = int(out[0]), int(out[1]), out[2] == "True"
    if not released:
        pytest.skip("the C library has no malloc_trim")
    assert before_kib - after_kib > 32 * 1024, out  # most of the 63 MB freed


def test_release_free_heap_is_harmless_to_live_objects() -> None:
    data = [bytes([i % 256]) * 2048 for i in range(1000)]
    release_free_heap()
    assert all(d == bytes([i % 256]) * 2048 for i, d in enumerate(data))


def test_memory_of_a_live_process_and_of_none() -> None:
    memory = _memory_mb(os.getpid())
    assert memory is not None
    rss_mb, peak_mb = memory
    assert 0.0 < rss_mb <= peak_mb
    done = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    assert _memory_mb(int(done.stdout)) is None  # gone (a reused pid is astronomically unlikely)


def test_growth_is_per_node_and_skips_nodes_without_an_end() -> None:
    assert _growth_pct({"a": 100.0, "b": 50.0}, {"a": 104.0}) == pytest.approx({"a": 4.0})
