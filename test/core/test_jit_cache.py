"""The kernel cache is keyed by every kernel module's source (numba alone keys an entry by the
defining file's time, so a changed callee inlined from another module would load stale code)."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ductbot_control.core import jit


def test_the_cache_folder_is_named_by_the_hash_of_all_kernel_sources() -> None:
    names = {f.name for f in jit.KERNEL_SOURCES}
    assert {"controller.py", "plant.py", "brush.py", "closed_loop.py", "jit.py"} <= names
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in jit.KERNEL_SOURCES)).hexdigest()
    assert jit.cache_dir().name == f"src-{digest[:16]}"


def test_numba_imported_first_still_caches_in_the_keyed_folder(tmp_path: Path) -> None:
    code = ("import numba\nimport ductbot_control.core.jit as jit\n"
            "print(numba.config.CACHE_DIR)\nprint(jit.cache_dir())")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[0] == out[1] and Path(out[0]).parent == tmp_path
    assert Path(out[0]).name.startswith("src-")
    # a child inheriting the keyed folder hashes under the same base, not below it
    env["NUMBA_CACHE_DIR"] = out[0]
    again = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True).stdout.split()
    assert again == out


def test_the_compile_stamp_reads_its_sources_once_per_process(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    src = tmp_path / "kernel_module.py"
    src.write_text("x = 1\n")
    first = jit._stamp([str(src)])

    def unreadable(self: Path) -> bytes:
        raise OSError(f"{self} read again")

    monkeypatch.setattr(Path, "read_bytes", unreadable)
    assert jit._stamp([str(src)]) == first
