"""The ``ductbot run`` command line: its arguments, the scenario they select, the run directory.

ROS-free; graph/bringup.py runs what these describe.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

from ductbot_bringup.graph.network import NETWORKS
from ductbot_bringup.graph.processes import stop_stale
from ductbot_bringup.graph.robot import Robot, load_robot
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
    p.add_argument("--network", choices=NETWORKS, default=None,
                   help="allow discovery beyond this computer (ROS_AUTOMATIC_DISCOVERY_RANGE, "
                        "default SUBNET; ROS_STATIC_PEERS): trusted = a network you control, "
                        "secured = SROS2 enforced (docs/security.md); without it: LOCALHOST")
    p.add_argument("--command-key", type=Path, default=None, metavar="FILE",
                   help="command key file (0600): the key a --plant external driver holds; with "
                        "the simulator the root of each run's own key (docs/security.md)")
    p.add_argument("--robot", type=Path, default=None, metavar="FILE",
                   help="robot description YAML: the controller's nominal model and the "
                        "driver's limits (docs/robot.md)")
    p.add_argument("--out", type=Path, default=None, help="run directory (default runs/...)")
    p.add_argument("--quiet", action="store_true", help="no progress line")


def scenario_from_args(args: argparse.Namespace) -> tuple[Scenario, Robot | None]:
    """The scenario with the ``--robot`` platform (as ``plant.overrides``), then the options;
    and the robot (None without ``--robot``)."""
    robot = load_robot(args.robot) if getattr(args, "robot", None) is not None else None
    overrides = (robot.overrides() if robot is not None else []) + list(args.overrides)
    if args.controller:
        overrides.append(f"controller.type={args.controller}")
    if args.brush_force is not None:
        overrides.append(f"brush.F_p_n={args.brush_force}")
    if args.duration is not None:
        overrides.append(f"duration_s={args.duration}")
    scenario = load_scenario(args.scenario, overrides)
    if robot is not None and scenario.controller.nominal_model:
        raise ValueError("--robot gives the controller its nominal model; "
                         "controller.nominal_model: true would drop it")
    if robot is not None:
        robot.sensing(scenario)  # refused now, not once the run directory exists
    return scenario, robot


def exit_code(failure: str | None, interrupted: bool, codes: dict[str, int],
              log: Callable[[str], Path]) -> int:
    """The run's exit code, with its last line: 1 failed, 130 interrupted, 1 a node that did
    not stop cleanly, else 0."""
    if failure is not None:
        print(f"ductbot run: FAILED: {failure}", file=sys.stderr)
        return 1
    if interrupted:
        print("ductbot run: interrupted; the bag was finalised", file=sys.stderr)
        return 130
    bad = {name: code for name, code in codes.items() if code != 0}
    if bad:
        logs = ", ".join(f"{n} (code {c}, log {log(n)})" for n, c in bad.items())
        print(f"ductbot run: FAILED: node(s) did not stop cleanly: {logs}", file=sys.stderr)
        return 1
    return 0
