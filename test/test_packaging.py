"""Package metadata matches the code: installed globs exist, imported ROS packages are declared."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from workspace_files import installed_globs

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ductbot_control", "ductbot_sim", "ductbot_bringup")
# ROS interface packages (imported in code, to be exec_depend'ed in package.xml)
ROS_IMPORT = re.compile(r"^\s*(?:from|import) (\w+_msgs|builtin_interfaces|rcl_interfaces)\b",
                        re.MULTILINE)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_installed_glob_matches_a_file(package: str) -> None:
    patterns = installed_globs(package)
    assert patterns
    empty = [p for p in patterns if not list((ROOT / package).glob(p))]
    assert not empty, f"{package}/setup.cfg installs patterns that match nothing: {empty}"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_imported_ros_package_is_an_exec_depend(package: str) -> None:
    declared = set(re.findall(r"<(?:exec_)?depend>(\w+)</", (ROOT / package / "package.xml")
                              .read_text()))
    imported = {m for f in (ROOT / package / package).rglob("*.py")
                for m in ROS_IMPORT.findall(f.read_text())}
    assert imported - declared == set()
