"""The ``ductbot`` command line: ``python -m ductbot_bringup.cli.main VERB ...``.

Each verb is a module with ``add_parser(subparsers)`` (which sets ``run`` as the parser's default)
and ``run(args) -> int``; the verbs are registered in :data:`VERBS`, by module name: only the
named verb's module is imported (a bad input is refused in well under a second, not after
every verb's libraries have loaded); ``--help`` and an unknown verb load them all. Errors are
reported by :func:`ductbot_bringup.errors.guarded`: one line ``ductbot: error: ...`` on stderr
and the documented exit code (2 bad input, 1 runtime failure, 130 interrupted), no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from ductbot_bringup.errors import BAD_INPUT, exit_with, guarded

VERBS: dict[str, str] = {  # verb -> its module, in the order of --help
    "simulate": "ductbot_bringup.cli.simulate", "run": "ductbot_bringup.graph.bringup",
    "analyze": "ductbot_bringup.cli.analyze", "replay": "ductbot_bringup.cli.replay",
    "recover": "ductbot_bringup.cli.recover", "study": "ductbot_bringup.studies",
    "bench": "ductbot_bringup.bench.offline", "sweep": "ductbot_bringup.cli.sweep",
    "tune": "ductbot_bringup.cli.tune", "check-driver": "ductbot_bringup.cli.check_driver",
    "security": "ductbot_bringup.cli.security",
}


class OneLineParser(argparse.ArgumentParser):
    """A usage error is one line too, ``ductbot: error: VERB: ... (ductbot VERB --help)``,
    exit 2 (argparse's own prints the usage block first); the verbs' sub-parsers inherit it."""

    def error(self, message: str) -> NoReturn:
        verb = self.prog.removeprefix("ductbot").strip()
        where = f"{verb}: " if verb else ""
        self.exit(BAD_INPUT, f"ductbot: error: {where}{message} ({self.prog} --help)\n")


def build_parser(verb: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser with the subcommand ``verb``, or (None or not a verb) one per
    module in :data:`VERBS`."""
    parser = OneLineParser(
        prog="ductbot", description="ductbot: simulate, study and benchmark the duct robot"
    )
    subparsers = parser.add_subparsers(dest="verb", metavar="VERB", required=True)
    for name in [verb] if verb in VERBS else list(VERBS):
        importlib.import_module(VERBS[name]).add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the verb, return the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv[0] if argv else None)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else 2
    code: int = guarded("ductbot", lambda: args.run(args))
    return code


if __name__ == "__main__":
    exit_with(main())
