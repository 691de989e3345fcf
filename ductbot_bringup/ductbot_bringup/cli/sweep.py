"""``ductbot sweep SCENARIO... [--set k=v] [--grid k=v1,v2] [--random k=DIST] [--runs N]
[--seed S] [--out DIR] [--scheduler ADDR] [--batch-size B]``.

A grid x Monte-Carlo design over any scenario key (DIST: ``uniform:LO:HI``, ``normal:MU:SIGMA``,
``int:LO:HI``, ``choice:A,B,...``), run on dask.distributed: an embedded LocalCluster, or the
cluster at ``--scheduler tcp://HOST:PORT``. Writes ``DIR/results.csv`` (one row per run, streamed;
schema in ``results.schema.json``), ``DIR/summary.json`` and ``DIR/plots/``. The same command
resumes an interrupted sweep. Exit codes: 0 done, 1 engine unreachable, 2 bad input,
130 interrupted (docs/sweeps.md).
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from pathlib import Path
from typing import Any

from ductbot_bringup.cli.scenario_arguments import add_scenario_arguments
from ductbot_bringup.studies.design import build_design
from ductbot_bringup.studies.sweep import execute, open_client

DEFAULT_BATCH = 32


def add_engine_arguments(p: argparse.ArgumentParser) -> None:
    """``--scheduler``, ``--workers``, ``--connect-timeout-s`` (shared with ``tune``)."""
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--workers", type=int, default=None,
                   help="embedded cluster's worker processes (default: cores)")
    p.add_argument("--connect-timeout-s", type=float, default=10.0,
                   help="give up on --scheduler after this long [s] (default 10)")


def check_engine_arguments(args: argparse.Namespace) -> None:
    """Reject a malformed ``--scheduler`` address (Dask's own parser and its transports), a
    non-positive ``--workers`` or ``--connect-timeout-s`` (ValueError: bad input, exit 2; a
    well-formed address that does not answer is a runtime failure, exit 1)."""
    if args.scheduler is not None:
        from distributed.comm.addressing import parse_address
        from distributed.comm.registry import backends

        try:
            protocol, _ = parse_address(args.scheduler, strict=True)
        except ValueError:
            protocol = None
        if protocol not in backends:
            known = ", ".join(sorted(backends))
            raise ValueError(f"--scheduler {args.scheduler!r}: not a Dask address "
                             f"(PROTOCOL://HOST:PORT, PROTOCOL one of {known})")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if not args.connect_timeout_s > 0.0:
        raise ValueError(f"--connect-timeout-s must be > 0, got {args.connect_timeout_s}")


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("sweep", help="grid / Monte-Carlo sweep on Dask",
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(p, "scenario file or shipped name",
                           "override a scenario key for every run (repeatable)",
                           "grid axis (repeatable; the product is swept)")
    p.add_argument("--random", action="append", default=[], metavar="KEY=DIST",
                   help="random key, DIST uniform:LO:HI | normal:MU:SIGMA | int:LO:HI | "
                        "choice:A,B,... (repeatable)")
    p.add_argument("--runs", type=int, default=1, help="Monte-Carlo draws per grid point")
    p.add_argument("--seed", type=int, default=0, help="seed of the design's draws")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default runs/sweep-<hash of the design>, so the "
                        "same command resumes)")
    add_engine_arguments(p)
    p.add_argument("--batch-size", type=int, default=DEFAULT_BATCH,
                   help="runs per Dask task (default %(default)s)")
    p.add_argument("--transient-s", type=float, default=10.0,
                   help="metrics skip this initial transient [s] (default 10)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.batch_size < 1:
        raise ValueError(f"--batch-size must be >= 1, got {args.batch_size}")
    check_engine_arguments(args)
    if not args.transient_s >= 0.0:
        raise ValueError(f"--transient-s must be >= 0, got {args.transient_s}")
    design = build_design(args.scenarios, args.overrides, args.grid, args.random, args.runs,
                          args.seed)
    ids = "".join(s.run_id for s in design.runs)
    out: Path = args.out or Path("runs") / f"sweep-{hashlib.sha256(ids.encode()).hexdigest()[:10]}"
    try:
        start = time.perf_counter()
        with open_client(args.scheduler, args.workers, args.connect_timeout_s) as client:
            summary = execute(design, out, client, args.batch_size, args.transient_s,
                              engine_start_s=time.perf_counter() - start)
    except KeyboardInterrupt:
        print(f"sweep interrupted: finished runs are in {out}; the same command resumes",
              file=sys.stderr)
        return 130
    print(f"sweep: {summary['runs']} runs ({summary['failed']} failed) of "
          f"{summary['planned']} in {summary['wall_s']:.1f} s (+ {summary['engine_start_s']:.1f} s "
          f"engine start); wrote {out}")
    return 0
