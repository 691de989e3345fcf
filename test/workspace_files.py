"""Facts about the repository's own files, shared by the workspace and Docker tests."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def console_scripts(package: str) -> list[str]:
    """Executable names declared in a package's setup.py entry_points."""
    for node in ast.walk(ast.parse((ROOT / package / "setup.py").read_text())):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values, strict=True):
                if isinstance(key, ast.Constant) and key.value == "console_scripts":
                    assert isinstance(value, ast.List)
                    return [str(ast.literal_eval(e)).split("=")[0].strip() for e in value.elts]
    return []
