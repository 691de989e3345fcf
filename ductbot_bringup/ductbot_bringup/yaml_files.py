"""Reading a YAML mapping from a file: the one place that turns a bad file into one line.

Every input file a verb reads (scenario, robot description, report thresholds, tuning
search space) goes through :func:`read_yaml_mapping`, so an unreadable file, a file that is not
YAML and a file that is not a mapping each give one ``ValueError`` line naming the file (exit
code 2 through ``errors.guarded``), never a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml_mapping(path: str | Path, what: str) -> dict[str, Any]:
    """The top-level mapping of the YAML file ``path`` (an empty file: ``{}``).

    Parameters
    ----------
    path
        The file to read.
    what
        The caller's prefix of every error line, naming the file as its users know it, e.g.
        ``f"robot file {path}"``.

    Returns
    -------
    dict
        The file's mapping as ``yaml.safe_load`` parses it.

    Raises
    ------
    ValueError
        One line, ``"<what>: cannot read (<reason>)"``, ``"<what>: not YAML (line L, column C:
        <problem>)"`` or ``"<what>: must be a mapping, got <type>"``.
    """
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{what}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{what}: not YAML (not UTF-8 text)") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{what}: not YAML ({_problem(exc)})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{what}: must be a mapping, got {type(data).__name__}")
    return data


def _problem(exc: yaml.YAMLError) -> str:
    """Where and what the parser's error is, on one line (its message spans several)."""
    mark, problem = getattr(exc, "problem_mark", None), getattr(exc, "problem", None)
    if mark is not None and problem:
        return f"line {mark.line + 1}, column {mark.column + 1}: {problem}"
    return str(exc).splitlines()[0]
