"""``ductbot replay BAG [--rate R] [--loop] [--topics T ...] [--clock] [--wait-for-subscribers S]``
``[--min-subscribers N]``.

Republishes a bag's messages onto their topics with their recorded QoS and timing (publishing
``/clock`` from the log time with ``--clock``), so Foxglove, RViz or a controller node can consume
a recorded run without ros2cli. The player is ``ductbot_bringup.bags.replay`` (rclpy, imported only
when the verb runs).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The player's options (shared by ``ductbot replay`` and ``python -m ...replay``)."""
    p.add_argument("bag", type=Path, metavar="BAG", help="bag directory, .mcap or .db3")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--loop", action="store_true", help="repeat until interrupted")
    p.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                   help="replay only these topics (default: all)")
    p.add_argument("--clock", action="store_true",
                   help="publish /clock from the log time (leaves out a recorded /clock)")
    p.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                   help="wait up to S s until every topic has --min-subscribers before playing")
    p.add_argument("--min-subscribers", type=int, default=1, metavar="N",
                   help="subscribers per topic --wait-for-subscribers waits for (default 1)")


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("replay", help="republish a bag on its topics",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Play ``args.bag``; 0 on success, 2 (one line on stderr) on bad input."""
    from ductbot_bringup.bags.replay import replay

    return replay(args)
