"""The ``ductbot run`` command line: its arguments, the scenario they select, the run directory.

ROS-free; graph/bringup.py runs what these describe.
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime
from pathlib import Path

from ductbot_bringup.graph.processes import stop_stale
from ductbot_bringup.offline.scenario import Scenario, load_scenario


def run_directory(scenario: Scenario, out: Path | None) -> Path:
    """The run directory to create (checked, not created). A directory left by a supervisor
    that died first has its stale nodes (``pids.json``) stopped; a non-empty one is refused."""
    if out is None:
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{stamp}-{scenario.name}-graph"
    if out.exists() and not out.is_dir():
        raise ValueError(f"output directory {out} exists and is not a directory")
    if out.is_dir():
        stale = stop_stale(out / "pids.json", str(out.resolve()))
        if stale:
            print(f"ductbot run: stopped stale node(s) of an earlier run in {out}: "
                  f"{', '.join(stale)}", file=sys.stderr)
        if any(out.iterdir()):
            raise ValueError(f"output directory {out} exists and is not empty")
    return out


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
