"""``ductbot check-driver [--domain-id N] [--command-timeout S] [--tau-max NM] [--robot FILE]``.

A conformance run against a live motor-driver node (docs/interfaces.md, "The motor-driver
contract"): sends valid commands of a small fraction of the torque limit and invalid ones
(non-finite, over the limit, stale, stamped in the future), valid ones from a foreign node
(the one-commander rule, docs/security.md), stops commanding to trip the watchdog, and
judges from the driver's own /odom, /joint_states and /diagnostics; prints a pass/fail table
with the measured figures. Takes about 16 s after the driver is found and leaves it commanded
to zero torque.

The limits checked against are the flags, else what the driver declares in its ROS parameters
(``tau_max_nm`` or ``platform.tau_max_nm``, ``command_timeout_s``: driver_check/declared.py),
else a robot file's (``--robot FILE``, docs/robot.md), else the contract's 0.95 N*m and 0.2 s.
With ``--robot`` the table has a row per limit comparing what the driver declares with the
robot file's (torque limit, command timeout, and the encoder resolution if the driver
declares one): a mismatch, or a limit not declared, fails with both figures.

Exit codes: 0 every check passed; 1 a check failed or no driver was found; 2 bad input;
130 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from pathlib import Path
from typing import Any

from ductbot_bringup.driver_check.checks import check_robot_file, evaluate, table
from ductbot_bringup.driver_check.runner import MIN_WINDOW_SAMPLES, OVER_LIMIT_FACTOR, Plan
from ductbot_bringup.graph.external import resolve_domain
from ductbot_bringup.graph.robot import Robot, load_robot
from ductbot_control.core.command_auth import read_key

CONTRACT_COMMAND_TIMEOUT_S = 0.2
CONTRACT_TAU_MAX_NM = 0.95


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("check-driver", help="check a live motor-driver node against "
                              "the contract", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID of the driver (default: $ROS_DOMAIN_ID, else 0)")
    p.add_argument("--command-timeout", type=float, default=None, metavar="S",
                   help="the driver's command_timeout_s (default: what the driver declares "
                        "in its parameters, else --robot's, else the contract's 0.2)")
    p.add_argument("--tau-max", type=float, default=None, metavar="NM",
                   help="the driver's torque limit per side [N*m] (default: what the driver "
                        "declares, tau_max_nm or platform.tau_max_nm, else --robot's, else "
                        "0.95)")
    p.add_argument("--robot", type=Path, default=None, metavar="FILE",
                   help="robot description YAML (docs/robot.md): check the limits the driver "
                        "declares against it, and use its limits where the driver declares "
                        "none")
    p.add_argument("--odom-topic", default="/odom", metavar="T", help="default /odom")
    p.add_argument("--rate-hz", type=float, default=None, metavar="HZ",
                   help="declared odometry rate to hold /odom to (default: only steadiness)")
    p.add_argument("--fraction", type=float, default=0.2,
                   help="valid commands as a fraction of --tau-max (default 0.2, at most 0.5)")
    p.add_argument("--commander", default="/tracking_controller", metavar="NODE",
                   help="the driver's commander_node: check-driver's own node takes this "
                        "name (default /tracking_controller)")
    p.add_argument("--command-key", type=Path, default=None, metavar="FILE",
                   help="the driver's command key file: tag every command with it "
                        "(docs/security.md)")
    p.add_argument("--discovery-timeout", type=float, default=15.0, metavar="S",
                   help="wait this long for the driver (default 15)")
    p.set_defaults(run=run)


def _or(flag: float | None, contract: float) -> float:
    return contract if flag is None else flag


def robot_limits(robot: Robot) -> dict[str, float]:
    """The limits of a robot file that a driver can declare (checks.ROBOT_FILE_LIMITS)."""
    limits = {"tau_max_nm": robot.tau_max_nm(), "command_timeout_s": robot.command_timeout_s}
    if "ticks_per_rev" in robot.encoder:
        limits["ticks_per_rev"] = robot.encoder["ticks_per_rev"]
    return limits


def domain_from(args: argparse.Namespace) -> int:
    """--domain-id, else $ROS_DOMAIN_ID, else 0 (the ROS default)."""
    domain, _ = resolve_domain(args.domain_id, os.environ)
    return 0 if domain is None else domain


def run(args: argparse.Namespace) -> int:
    from ductbot_bringup.driver_check.runner import Session

    domain = domain_from(args)
    robot = robot_limits(load_robot(args.robot)) if args.robot is not None else None
    flags = {"command_timeout_s": args.command_timeout, "tau_max_nm": args.tau_max}
    defaults = robot or {"command_timeout_s": CONTRACT_COMMAND_TIMEOUT_S,
                         "tau_max_nm": CONTRACT_TAU_MAX_NM}
    plan = Plan(command_timeout_s=_or(args.command_timeout, defaults["command_timeout_s"]),
                tau_max_nm=_or(args.tau_max, defaults["tau_max_nm"]), fraction=args.fraction,
                discovery_timeout_s=args.discovery_timeout, odom_topic=args.odom_topic,
                commander=args.commander)
    key = read_key(args.command_key) if args.command_key is not None else None
    if args.rate_hz is not None and not (math.isfinite(args.rate_hz) and args.rate_hz > 0):
        raise ValueError(f"--rate-hz must be finite and > 0, got {args.rate_hz!r}")
    print(f"check-driver: domain {domain}: waiting for a driver", file=sys.stderr, flush=True)
    session = Session(domain, plan, key)
    try:
        if not session.wait_for_driver():
            print(f"check-driver: FAILED: no driver on domain {domain}: no {plan.odom_topic} "
                  f"message and /wheel_torques subscriber within "
                  f"{plan.discovery_timeout_s:g} s", file=sys.stderr)
            return 1
        driver, declared = session.declared_limits()
        unflagged: dict[str, Any] = {k: v for k, v in declared.items()
                                     if k in flags and flags[k] is None}
        plan = dataclasses.replace(plan, **unflagged)
        session.use_plan(plan)
        print(f"check-driver: driver {driver or '?'} declares "
              + (", ".join(f"{k} {v:g}" for k, v in sorted(declared.items())) or "no limits")
              + f"; checking against command_timeout_s {plan.command_timeout_s:g} s, "
              f"tau_max {plan.tau_max_nm:g} N*m\n"
              "On a real robot the WHEELS WILL TURN: put it on blocks. Valid commands are "
              f"{100 * plan.fraction:.0f} % of the limit ({plan.valid_nm:.3g} N*m per side, "
              f"{plan.window_s:g} s at a time); over-limit commands ({OVER_LIMIT_FACTOR:g} x "
              "the limit) are sent briefly and must be rejected. Commands come from node "
              f"{plan.commander}" + (", tagged with the command key" if key else "") + ".",
              file=sys.stderr, flush=True)
        recording = session.run()
    except KeyboardInterrupt:
        session.finish()
        print("check-driver: interrupted; the driver was left commanded to zero torque",
              file=sys.stderr)
        return 130
    finally:
        session.close()
    results = evaluate(recording, args.rate_hz)
    if robot is not None:
        results += check_robot_file(declared, robot)
    print(table(results))
    if session.repeated:
        print(f"check-driver: {session.repeated} window(s) played again: fewer than "
              f"{MIN_WINDOW_SAMPLES} odometry samples or a pause in their arrival",
              file=sys.stderr)
    failed = [r.name for r in results if not r.passed]
    if failed:
        print(f"check-driver: FAILED {len(failed)} of {len(results)}: {'; '.join(failed)}",
              file=sys.stderr)
        return 1
    print(f"check-driver: all {len(results)} checks passed", file=sys.stderr)
    return 0
