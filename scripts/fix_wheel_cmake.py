"""Rewrite the wheel builder's hard-coded paths in the venv's exported CMake files.

The ros-jazzy-* wheels export CMake targets whose include paths point at the wheel builder's
interpreter (``/opt/python/cp311-cp311/...``); CMake then stops with "Imported target ... includes
non-existent path". This rewrites them to this interpreter's include directory and numpy's.
Idempotent: a second run changes nothing and says so.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILDER_PY_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILDER_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main() -> int:
    prefix = Path(sys.prefix)
    replacements = {
        BUILDER_PY_INCLUDE: sysconfig.get_paths()["include"],
        BUILDER_NUMPY_INCLUDE: numpy.get_include(),
    }
    changed = 0
    for cmake_file in (prefix / "share").rglob("*.cmake"):
        text = cmake_file.read_text(encoding="utf-8", errors="surrogateescape")
        new = text
        for old, replacement in replacements.items():
            new = new.replace(old, replacement)
        if new != text:
            cmake_file.write_text(new, encoding="utf-8", errors="surrogateescape")
            changed += 1
    print(f"fix_wheel_cmake: rewrote {changed} CMake file(s) under {prefix / 'share'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
