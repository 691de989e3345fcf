"""The arguments of ``ductbot run`` / ``ros2 run ductbot_bringup bringup`` (graph/bringup.py).

ROS-free: argparse definitions and the scenario they select.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ductbot_bringup.graph.network import NETWORKS
from ductbot_bringup.offline.scenario import Scenario, load_scenario


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", default="default",
                   help="scenario name or YAML file (default: default)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (repeatable)")
    p.add_argument("--controller", choices=("pd_backstepping", "backstepping"))
    p.add_argument("--brush-force", type=float, metavar="N", help="brush F_p [N]")
    p.add_argument("--duration", type=float, metavar="S", help="sim seconds to run")
    p.add_argument("--plant", choices=("sim", "external"), default="sim",
                   help="external: start no simulator (a motor-driver node takes its place)")
    p.add_argument("--time-mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--no-record", action="store_true", help="start no recorder")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID if exported, else a free one, "
                        "leased machine-wide); printed at start, in RUN/ros_domain.yaml")
    p.add_argument("--driver-timeout", type=float, default=60.0, metavar="S",
                   help="--plant external: wait this long for the driver (default 60)")
    p.add_argument("--network", choices=NETWORKS, default=None,
                   help="allow discovery beyond this computer (ROS_AUTOMATIC_DISCOVERY_RANGE, "
                        "default SUBNET; ROS_STATIC_PEERS): trusted = a network you control, "
                        "secured = SROS2 enforced (docs/security.md); without it: LOCALHOST")
    p.add_argument("--command-key", type=Path, default=None, metavar="FILE",
                   help="command key file (0600) instead of a fresh one per run (docs/security.md)")
    p.add_argument("--out", type=Path, default=None, help="run directory (default runs/...)")
    p.add_argument("--quiet", action="store_true", help="no progress line")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    overrides = list(args.overrides)
    if args.controller:
        overrides.append(f"controller.type={args.controller}")
    if args.brush_force is not None:
        overrides.append(f"brush.F_p_n={args.brush_force}")
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration}")
    return load_scenario(args.scenario, overrides)
