"""The scenario arguments of the offline verbs (simulate, sweep, tune): SCENARIO, --set, --grid."""

from __future__ import annotations

import argparse


def add_scenario_arguments(p: argparse.ArgumentParser, scenarios_help: str, set_help: str,
                           grid_help: str | None = None) -> None:
    """``SCENARIO...`` (``args.scenarios``), ``--set KEY=VALUE`` (``args.overrides``) and, if
    ``grid_help`` is given, ``--grid KEY=V1,V2,...`` (``args.grid``), each repeatable; the help
    texts say what they mean for the verb."""
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help=scenarios_help)
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help=set_help)
    if grid_help is not None:
        p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                       help=grid_help)
