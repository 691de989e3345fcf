"""The workspace layout users and `ros2 run` rely on."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from workspace_files import console_scripts

ROOT = Path(__file__).resolve().parents[1]
PYTHON_PACKAGES = ("ductbot_control", "ductbot_sim", "ductbot_bringup")


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_every_declared_executable_is_in_the_ros2_run_layout(package: str) -> None:
    lib = ROOT / "install" / package / "lib" / package
    for exe in console_scripts(package):
        path = lib / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} missing or not executable"


@pytest.mark.parametrize("package", (*PYTHON_PACKAGES, "ductbot_msgs"))
def test_package_manifest_is_valid_format_3(package: str) -> None:
    from catkin_pkg.package import parse_package

    manifest = parse_package(str(ROOT / package / "package.xml"))
    assert manifest.package_format == 3
    assert manifest.name == package


def test_ros_free_core_imports_without_rclpy() -> None:
    core = sorted(
        ".".join(f.relative_to(ROOT / f.parts[len(ROOT.parts)]).with_suffix("").parts)
        for layer in ("ductbot_control/ductbot_control/core", "ductbot_sim/ductbot_sim/core",
                      "ductbot_bringup/ductbot_bringup/offline")
        for f in (ROOT / layer).glob("*.py") if f.name != "__init__.py")
    assert len(core) >= 10, core
    code = ("import sys\nsys.modules['rclpy'] = None\n"  # any rclpy import now raises
            + "".join(f"import {m}\n" for m in core))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(ROOT / p) for p in PYTHON_PACKAGES))
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_config_files_are_found_from_the_source_tree_without_ros() -> None:
    code = ("from ductbot_control.core.params import default_config_path\n"
            "from ductbot_control.core.controller import default_controller_config_path\n"
            "from ductbot_bringup.offline.scenario import scenario_dirs\n"
            "print(default_config_path(), default_controller_config_path(), *scenario_dirs())")
    env = {"PATH": "/usr/bin:/bin",
           "PYTHONPATH": os.pathsep.join(str(ROOT / p) for p in PYTHON_PACKAGES)}
    result = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [
        str(ROOT / "ductbot_control/config/platform.yaml"),
        str(ROOT / "ductbot_control/config/controller.yaml"),
        str(ROOT / "ductbot_bringup/config/scenarios")]
