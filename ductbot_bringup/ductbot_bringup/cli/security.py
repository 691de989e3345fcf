"""``ductbot security permissions --out DIR``: SROS2 policies from the topic contract.

Writes one access-control policy per node process (enclave ``/ductbot/<node>``) from the
topic contract (docs/interfaces.md, ``ductbot_control/ros/graph_contract.py``): only the
tracking controller may publish /wheel_torques, only the simulator or the driver /odom, and
so on. They take effect only on a ROS 2 install with DDS-Security (the ``ros:jazzy`` image:
``ros2 security create_permission``); the PyPI wheels cannot enforce them (docs/security.md).

Exit codes: 0 written; 2 bad input (the directory exists and is not empty).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ductbot_bringup.graph.permissions import write_policies


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("security", help="SROS2 policy files from the topic contract",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    permissions = actions.add_parser("permissions", help="write one SROS2 policy per node")
    permissions.add_argument("--out", type=Path, required=True, metavar="DIR",
                             help="new or empty directory for the <node>.policy.xml files")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    paths = write_policies(args.out)
    for path in paths:
        print(path)
    print(f"ductbot security: {len(paths)} policies in {args.out}; enforce them only with "
          "DDS-Security (ros2 security create_permission, docs/security.md): this install "
          "cannot", file=sys.stderr)
    return 0
