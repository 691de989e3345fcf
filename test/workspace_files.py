"""Facts about the repository's own files, shared by the workspace and Docker tests."""

from __future__ import annotations

import configparser
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def setup_cfg(package: str) -> configparser.ConfigParser:
    """A package's setup.cfg (its setuptools metadata, data files and entry points)."""
    parser = configparser.ConfigParser(interpolation=None)
    parser.read(ROOT / package / "setup.cfg")
    return parser


def console_scripts(package: str) -> list[str]:
    """Executable names declared in a package's setup.cfg entry points."""
    lines = setup_cfg(package)["options.entry_points"]["console_scripts"].splitlines()
    return [line.split("=")[0].strip() for line in lines if line.strip()]


def installed_globs(package: str) -> list[str]:
    """The file patterns a package's setup.cfg installs as data files."""
    return [pattern.strip() for value in setup_cfg(package)["options.data_files"].values()
            for pattern in value.split(",") if pattern.strip()]
