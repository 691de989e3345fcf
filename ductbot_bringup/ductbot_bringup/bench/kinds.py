"""What every benchmark shares: its ``--json`` flag and its result as one JSON object or text."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def kind_parser(kinds: Any, name: str, help_text: str, doc: str | None,
             run: Callable[[argparse.Namespace], int]) -> argparse.ArgumentParser:
    """The parser of ``ductbot bench NAME`` (``doc``: its description) with ``--json``; ``run``
    runs it. The caller adds the kind's own arguments."""
    q: argparse.ArgumentParser = kinds.add_parser(
        name, help=help_text, description=doc,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_json_flag(q)
    q.set_defaults(run=run)
    return q


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """``--json``: print the result as one JSON object instead of text."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def print_result(result: Mapping[str, Any], as_json: bool,
                 describe: Callable[[Mapping[str, Any]], Iterable[str]]) -> None:
    """``result`` as one JSON line, or the text lines ``describe(result)``."""
    if as_json:
        print(json.dumps(result), flush=True)
        return
    for line in describe(result):
        print(line, flush=True)
