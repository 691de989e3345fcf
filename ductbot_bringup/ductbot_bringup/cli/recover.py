"""``ductbot recover BAG [--out DIR]``.

For a recording whose writer was killed (no metadata.yaml; MCAP: no footer), MCAP or sqlite3:
copies every intact record (sqlite3: every committed row) into a new, finalised rosbag2 MCAP bag
with metadata.yaml (default ``<BAG>_recovered``) and reports how many messages were saved,
their time span and what was lost.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ductbot_bringup.bags.recover import recover
from ductbot_bringup.errors import guarded


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("recover", help="rescue the intact part of a killed recording",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", type=Path, metavar="BAG", help="bag directory, .mcap or .db3 file")
    p.add_argument("--out", type=Path, default=None,
                   help="output bag directory (default: BAG_recovered next to BAG)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Recover ``args.bag``; 0 on success, 2 (one line on stderr) on bad input."""

    def body() -> int:
        print(recover(args.bag, args.out).summary())
        return 0

    return guarded("ductbot", body)
