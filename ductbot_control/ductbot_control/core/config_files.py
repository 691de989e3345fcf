"""Where a ductbot package's ``config/`` files are: the source tree, else the installed share/."""

from __future__ import annotations

import importlib.util
from pathlib import Path


def config_path(package: str, name: str) -> Path:
    """``<package>/config/<name>`` (a file or a folder).

    The source tree's copy when the package is imported from it (also through colcon's symlink
    install), else ``share/<package>/config/<name>`` from the ament index; if neither exists,
    the source-tree path (so the caller's error names a real location).
    """
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise ValueError(f"package {package!r} is not importable")
    source = Path(spec.origin).resolve().parents[1] / "config" / name
    if source.exists():
        return source
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return source
    try:
        installed = Path(get_package_share_directory(package)) / "config" / name
    except (PackageNotFoundError, LookupError, ValueError):
        return source
    return installed if installed.exists() else source
