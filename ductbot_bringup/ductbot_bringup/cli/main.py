"""The ``ductbot`` command line: ``python -m ductbot_bringup.cli.main VERB ...``.

Each verb is a module with ``add_parser(subparsers)`` (which sets ``run`` as the parser's default)
and ``run(args) -> int``; the verbs are registered in :data:`VERBS`. Errors are reported by
:func:`ductbot_bringup.errors.guarded`: one line ``ductbot: error: ...`` on stderr and the
documented exit code (2 bad input, 1 runtime failure, 130 interrupted), no traceback.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from types import ModuleType
from typing import NoReturn

from ductbot_bringup import studies
from ductbot_bringup.bench import offline as bench_offline
from ductbot_bringup.cli import (
    analyze,
    check_driver,
    recover,
    replay,
    security,
    simulate,
    sweep,
    tune,
)
from ductbot_bringup.errors import BAD_INPUT, exit_with, guarded
from ductbot_bringup.graph import bringup

VERBS: tuple[ModuleType, ...] = (simulate, bringup, analyze, replay, recover, studies,
                                 bench_offline, sweep, tune, check_driver, security)


class OneLineParser(argparse.ArgumentParser):
    """A usage error is one line too, ``ductbot: error: VERB: ... (ductbot VERB --help)``,
    exit 2 (argparse's own prints the usage block first); the verbs' sub-parsers inherit it."""

    def error(self, message: str) -> NoReturn:
        verb = self.prog.removeprefix("ductbot").strip()
        where = f"{verb}: " if verb else ""
        self.exit(BAD_INPUT, f"ductbot: error: {where}{message} ({self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with one subcommand per module in :data:`VERBS`."""
    parser = OneLineParser(
        prog="ductbot", description="ductbot: simulate, study and benchmark the duct robot"
    )
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for verb in VERBS:
        verb.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the verb, return the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else 2
    code: int = guarded("ductbot", lambda: args.run(args))
    return code


if __name__ == "__main__":
    exit_with(main())
