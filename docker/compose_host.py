#!/usr/bin/env python3
"""Run the services of docker/compose.host.yaml with plain ``docker run`` (no docker compose).

Debian's docker.io has no compose plugin; this starts the same containers, in the order of their
``depends_on``, each with ``--network host`` (the only network mode the file may name), and
removes them again:

    docker/compose_host.py up [--domain-id N] [--project P] [--image IMAGE]
    docker/compose_host.py down [--project P]

Only what compose.host.yaml uses is understood (image, network_mode: host, ipc: host,
environment, depends_on, command, ``${VAR:-default}`` interpolation); anything else is an
error, so the file cannot silently mean more than this script does. Exit codes: 0 done,
1 docker failed, 2 bad arguments or a compose file this script does not understand (one line
on stderr).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

COMPOSE_FILE = Path(__file__).resolve().parent / "compose.host.yaml"
SERVICE_KEYS = {"image", "network_mode", "ipc", "environment", "depends_on", "command"}
VARIABLE_RE = re.compile(r"\$\{(\w+)(?::-([^}]*))?\}")


class ComposeError(ValueError):
    """The compose file uses something this runner does not implement."""


def interpolate(value: str, env: dict[str, str]) -> str:
    """``${VAR}`` / ``${VAR:-default}`` as compose expands them."""
    return VARIABLE_RE.sub(lambda m: env.get(m[1]) or (m[2] or ""), value)


def services_in_order(compose: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """The services, each after the ones it ``depends_on``; checked against what we implement."""
    if set(compose) - {"name", "services"} - {k for k in compose if k.startswith("x-")}:
        raise ComposeError(f"top-level keys {sorted(set(compose))}: only name and services")
    services: dict[str, dict[str, Any]] = compose["services"]
    for name, service in services.items():
        unknown = set(service) - SERVICE_KEYS
        if unknown:
            raise ComposeError(f"service {name}: unsupported keys {sorted(unknown)}")
        if service.get("network_mode") != "host":
            raise ComposeError(f"service {name}: network_mode must be host")
        if service.get("ipc", "host") != "host":
            raise ComposeError(f"service {name}: ipc must be host (or absent)")
    ordered: list[str] = []

    def visit(name: str, path: tuple[str, ...]) -> None:
        if name in path:
            raise ComposeError(f"depends_on cycle: {' -> '.join((*path, name))}")
        if name not in services:
            raise ComposeError(f"depends_on names an unknown service {name}")
        for dependency in services[name].get("depends_on", []):
            visit(dependency, (*path, name))
        if name not in ordered:
            ordered.append(name)

    for name in services:
        visit(name, ())
    return [(name, services[name]) for name in ordered]


def run_arguments(project: str, name: str, service: dict[str, Any],
                  env: dict[str, str]) -> list[str]:
    """``docker run`` argv of one service (detached, host network, removed when it exits)."""
    argv = ["docker", "run", "-d", "--rm", "--network", "host", "--name", f"{project}-{name}",
            "--label", f"org.ductbot.project={project}"]
    if service.get("ipc") == "host":
        argv += ["--ipc", "host"]
    for key, value in service.get("environment", {}).items():
        argv += ["-e", f"{key}={interpolate(str(value), env)}"]
    argv.append(interpolate(str(service["image"]), env))
    return argv + [interpolate(str(word), env) for word in service.get("command", [])]


def up(compose: dict[str, Any], project: str, env: dict[str, str]) -> int:
    for name, service in services_in_order(compose):
        result = subprocess.run(run_arguments(project, name, service, env),
                                capture_output=True, text=True)
        if result.returncode != 0:
            print(f"compose_host: {name}: {result.stderr.strip()}", file=sys.stderr)
            down(project)
            return 1
        print(f"{project}-{name}")
    return 0


def down(project: str) -> int:
    label = f"label=org.ductbot.project={project}"
    listed = subprocess.run(["docker", "ps", "-aq", "--filter", label],
                            capture_output=True, text=True)
    ids = listed.stdout.split()
    if listed.returncode != 0:
        print(f"compose_host: {listed.stderr.strip()}", file=sys.stderr)
        return 1
    if ids:
        subprocess.run(["docker", "stop", "-t", "10", *ids], capture_output=True)
        subprocess.run(["docker", "rm", "-f", *ids], capture_output=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="compose_host.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("action", choices=["up", "down"])
    parser.add_argument("--file", type=Path, default=COMPOSE_FILE)
    parser.add_argument("--project", default="ductbot-host", help="container name prefix")
    parser.add_argument("--domain-id", type=int, help="ROS_DOMAIN_ID (0..101) of every node")
    parser.add_argument("--image", help="image instead of ${DUCTBOT_IMAGE:-ductbot:pypi}")
    args = parser.parse_args(argv)
    if not re.fullmatch(r"[a-z0-9][a-z0-9_.-]*", args.project):
        parser.error(f"--project {args.project!r}: lower-case letters, digits, _ . - only")
    if args.action == "down":
        return down(args.project)
    env = dict(os.environ)
    if args.domain_id is not None:
        if not 0 <= args.domain_id <= 101:
            parser.error(f"--domain-id {args.domain_id}: must be in 0..101")
        env["ROS_DOMAIN_ID"] = str(args.domain_id)
    if args.image:
        env["DUCTBOT_IMAGE"] = args.image
    try:
        compose = yaml.safe_load(args.file.read_text())
        if not isinstance(compose, dict) or not isinstance(compose.get("services"), dict):
            raise ComposeError("no services mapping")
        return up(compose, args.project, env)
    except (OSError, yaml.YAMLError, ComposeError) as exc:
        print(f"compose_host: {args.file}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
