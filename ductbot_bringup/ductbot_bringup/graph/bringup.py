"""`ductbot run` / `ros2 run ductbot_bringup bringup`: the node graph of one scenario, recorded.

Starts the recorder, reference_publisher, tracking_controller and (unless ``--plant external``)
platform_sim as separate processes, each resolved like ``ros2 run`` does (ament index prefix +
``lib/<pkg>/<exe>``), on a private ROS_DOMAIN_ID with LOCALHOST discovery; waits for readiness
by discovery; shows sim-time progress; after ``--duration`` sim seconds stops the nodes in
order (SIGINT, escalating after a grace period) and the recorder last, so the bag is finalised;
then prints the metrics computed from the bag. A node that dies stops the run: the others are
stopped, the bag is finalised, and the message names the node and its log.

Exit codes (ductbot_bringup.errors): 0 everything ran and stopped cleanly; 1 a node failed or
stalled (the message names it, its log and its last error line); 2 bad input, refused before
anything is created; 130 interrupted (the bag is still finalised). The nodes die with the
supervisor (ductbot_bringup.graph.processes), the leased domain stays taken while any of them
lives, and a run restarted on the same ``--out`` first stops the stale nodes listed in its
``pids.json``. In a realtime run the nodes on the odometry -> command path (simulator,
localizer, controller) run at SCHED_FIFO ``REALTIME_PRIORITY`` unless
``DUCTBOT_SCHED_FIFO_PRIORITY`` is set (0: normal scheduling); never in lockstep, whose chain
runs flat out (ductbot_control.ros.scheduling).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import yaml

from ductbot_bringup.errors import RunFailed, exit_with, guarded, request_prompt_exit
from ductbot_bringup.graph import external as driver_side
from ductbot_bringup.graph import run_key
from ductbot_bringup.graph.kernels import warm_node_kernels
from ductbot_bringup.graph.network import NetworkChoice, choose_network
from ductbot_bringup.graph.node_params import node_parameters, write_params_files
from ductbot_bringup.graph.probe import Probe
from ductbot_bringup.graph.processes import (
    DomainLease,
    ManagedProcess,
    ProcessGroup,
    ros_environment,
    write_pids,
)
from ductbot_bringup.graph.robot import Robot, offer_driver_limits
from ductbot_bringup.graph.run_args import (
    add_arguments,
    exit_code,
    run_directory,
    scenario_from_args,
)
from ductbot_bringup.graph.summary import preload, print_summary
from ductbot_bringup.offline.scenario import Scenario
from ductbot_bringup.reports.foxglove import write_layout
from ductbot_bringup.reports.outcome import Outcome, write_outcome
from ductbot_control.core.command_auth import read_key
from ductbot_control.ros.parameters import node_defaults
from ductbot_control.ros.scheduling import PRIORITY_ENV, REALTIME_PRIORITY, requested_priority
from ductbot_control.ros.topics import ODOM, WHEEL_TORQUES, graph_topics

NODES = (("ductbot_control", "reference_publisher"), ("ductbot_control", "tracking_controller"),
         ("ductbot_control", "duct_localizer"), ("ductbot_sim", "platform_sim"))
# realtime runs: these wake once per hop of every step, at SCHED_FIFO (ros/scheduling.py)
REALTIME_NODES = ("platform_sim", "duct_localizer", "tracking_controller")
STALL_TIMEOUT_S = 30.0  # no sim-time progress for this long (wall) -> the run failed


def executable(package: str, name: str) -> Path:
    """``<prefix>/lib/<package>/<name>`` from the ament index, as ``ros2 run`` resolves it."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(package))
    except PackageNotFoundError as exc:
        raise FileNotFoundError(f"package {package!r} not found in AMENT_PREFIX_PATH "
                                "(run scripts/setup.sh, or source install/setup.bash)") from exc
    path = prefix / "lib" / package / name
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"executable {path} missing: rebuild with scripts/setup.sh")
    return path


@dataclass
class GraphRun:
    """One run directory: scenario, params files, per-node logs, the bag."""

    scenario: Scenario
    directory: Path
    time_mode: str
    external_plant: bool
    record: bool
    command_key: Path | None = None  # --command-key (graph/run_key.py)
    robot: Robot | None = None  # --robot: the nominal model (in the scenario) and the limits

    @property
    def bag(self) -> Path:
        return self.directory / "bag"

    def log(self, name: str) -> Path:
        return self.directory / "logs" / f"{name}.log"


def node_environment(env: Mapping[str, str], name: str, time_mode: str) -> dict[str, str]:
    """``env`` for process ``name``: ``DUCTBOT_SCHED_FIFO_PRIORITY`` defaults to
    ``REALTIME_PRIORITY`` for the REALTIME_NODES of a realtime run (a value already set is kept:
    0 turns it off) and is removed for every other process and in lockstep."""
    child = dict(env)
    if time_mode == "realtime" and name in REALTIME_NODES:
        child.setdefault(PRIORITY_ENV, str(REALTIME_PRIORITY))
    else:
        child.pop(PRIORITY_ENV, None)
    return child


def last_error_line(log: Path | None) -> str:
    """The last line of a node's log that reports an error (else its last line), or ''."""
    try:
        lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines()
                 if ln.strip()] if log is not None else []
    except OSError:
        return ""
    errors = [ln for ln in lines if "error" in ln.lower()]
    return (errors or lines or [""])[-1]


class Bringup:
    def __init__(self, run: GraphRun, domain_id: int, progress: bool = True,
                 lease: DomainLease | None = None, driver_timeout_s: float = 60.0,
                 network: NetworkChoice = driver_side.LOCAL_NETWORK) -> None:
        self.run = run
        self.driver_timeout_s = driver_timeout_s
        self.domain_id = domain_id
        self.progress = progress
        self.network = network
        # the children hold the lease too: the domain stays taken while any of them lives
        self.group = ProcessGroup(inherit_fds=(lease.fileno(),) if lease is not None else ())
        self.interrupted = False
        self.codes: dict[str, int] = {}
        self.stop_timeline: dict[str, float] = {}  # seconds from the stop's start
        (run.directory / "logs").mkdir(parents=True, exist_ok=True)
        self.env = ros_environment(domain_id, log_dir=run.directory / "ros_log",
                                   discovery_range=network.discovery_range)
        self.env["RCUTILS_COLORIZED_OUTPUT"] = "0"

    def _start(self, name: str, argv: list[str]) -> ManagedProcess:
        # if we die, the kernel kills the nodes, and asks the recorder to finalise (processes)
        death = signal.SIGTERM if name == "recorder" else signal.SIGKILL
        proc = self.group.start(name, argv, node_environment(self.env, name, self.run.time_mode),
                                self.run.log(name), death_signal=death)
        write_pids(self.run.directory / "pids.json", self.group.processes)
        return proc

    def _start_node(self, package: str, name: str, params_file: Path) -> ManagedProcess:
        argv = [str(executable(package, name)), "--ros-args", "--params-file", str(params_file),
                *self.network.ros_args(name)]
        return self._start(name, argv)

    def _check_alive(self) -> None:
        dead = self.group.first_dead()
        if dead is not None:
            line = last_error_line(dead.log_path)
            raise RunFailed(f"node {dead.name!r} exited with code {dead.poll()} "
                            f"(log: {dead.log_path})" + (f": {line}" if line else ""))

    def _wait(self, probe: Probe, what: str, condition: Any, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            self._check_alive()
            if self.interrupted:
                return
            if time.monotonic() > deadline:
                raise RunFailed(f"timed out after {timeout_s:.0f} s waiting for {what}")
            probe.spin(0.02)

    def _wait_for_driver(self, probe: Probe) -> None:
        """--plant external: a driver's /odom publisher and /wheel_torques subscriber."""
        print(driver_side.waiting_line(self.domain_id, self.driver_timeout_s), file=sys.stderr,
              flush=True)

        def counts() -> tuple[int, int]:
            return (probe.node.count_publishers(ODOM.name),
                    probe.node.count_subscribers(WHEEL_TORQUES.name))

        deadline = time.monotonic() + self.driver_timeout_s
        while not driver_side.driver_present(*counts(), self.run.record) and not self.interrupted:
            self._check_alive()
            if time.monotonic() > deadline:
                raise RunFailed(driver_side.no_driver_message(
                    self.domain_id, self.driver_timeout_s, *counts(), self.run.record))
            probe.spin(0.05)

    def execute(self) -> dict[str, int]:
        """Runs the graph to the end (or failure/interruption); returns exit codes by node."""
        run = self.run
        # by path only: the controller signs, the simulator (or the driver) verifies
        key_file = run_key.prepare(run.directory, run.command_key, run.external_plant)
        params = node_parameters(run.scenario, run.time_mode, run.record, run.external_plant,
                                 command_key_file=key_file,
                                 sensing=run.robot.sensing(run.scenario) if run.robot else None)
        if run.robot is not None and "platform_sim" in params:  # the simulator as its driver
            params["platform_sim"]["command_timeout_s"] = run.robot.command_timeout_s
        files = write_params_files(params, run.directory / "params")
        if run.robot is not None and run.external_plant:
            tau_max_nm = run.scenario.build_platform_params().tau_max_nm
            print(offer_driver_limits(run.robot, tau_max_nm, files["tracking_controller"].parent),
                  file=sys.stderr, flush=True)
        # the simulator tags its statuses with the key: only its own `finished` ends the run
        probe = Probe(self.domain_id, read_key(key_file)
                      if key_file is not None and not run.external_plant else None,
                      self.network.ros_args("ductbot_bringup"))
        self.probe = probe
        failed = True  # until the run ends normally (or is interrupted)
        try:
            if run.record:
                names = [t.name for t in graph_topics(run.scenario.feedback)]
                argv = [str(executable("ductbot_bringup", "recorder")), "--out", str(run.bag),
                        "--topics", *names]
                enclave = self.network.ros_args("recorder")
                argv += ["--ros-args", *enclave] if enclave else []
                self._start("recorder", argv)
                self._wait(probe, "the recorder's subscriptions", lambda: probe.subscribed(names),
                           60.0)
            for package, name in NODES:
                if name in files:
                    self._start_node(package, name, files[name])
            duration = run.scenario.duration_s
            anchoring = run.external_plant and driver_side.at_robot(params)
            watch = None
            if run.external_plant:
                self._wait_for_driver(probe)
                # The run starts when the controller is ready (it subscribes /odom last).
                odom_readers = 1 + (1 if run.record else 0)
                self._wait(probe, "the controller's /odom subscription",
                           lambda: probe.subscribed([ODOM.name], odom_readers), 60.0)
                watch = driver_side.OdometryWatch(
                    driver_side.odom_timeout_s(params["tracking_controller"], node_defaults(
                        "ductbot_control", "tracking_controller.yaml", "tracking_controller")),
                    first_timeout_s=10.0, started_s=time.monotonic())
                probe.watch_odometry(watch)
                if anchoring:
                    probe.watch_anchor()
            started = time.monotonic()
            last_print = 0.0
            while not self.interrupted:
                self._check_alive()
                probe.spin(0.05)
                probe.note_clock_publishers()
                now = time.monotonic()
                if watch is not None:
                    # no simulator: wall time, from the reference's t = 0 when it is anchored
                    origin = probe.anchored_s if anchoring else started
                    if origin is None and now - started > watch.first_timeout_s:
                        raise RunFailed(f"no answered odometry within {watch.first_timeout_s:g}"
                                        " s: the controller never anchored the reference (its "
                                        "/diagnostics count the rejected samples)")
                    started = started if origin is None else origin
                    done = origin is not None and now - origin >= duration
                    cause = watch.lost(now)
                    if cause is not None:
                        raise RunFailed(cause)
                else:
                    # the simulator says when it finished (its outputs acknowledged by then)
                    done = probe.plant_finished
                    if now - probe.last_progress > STALL_TIMEOUT_S:
                        raise RunFailed(f"no sim-time progress for {STALL_TIMEOUT_S:.0f} s "
                                        f"(logs in {run.directory / 'logs'})")
                if self.progress and (done or now - last_print > 2.0):
                    last_print = now
                    t = now - started if watch is not None else max(probe.sim_time_s, 0.0)
                    clock = "wall" if watch is not None else "sim"
                    line = (f"{clock} time {t:6.1f} / {duration:.1f} s "
                            f"({100 * t / duration:3.0f} %)")
                    if sys.stderr.isatty():
                        print(f"\r{line}", end="\n" if done else "", file=sys.stderr, flush=True)
                    else:
                        print(line, file=sys.stderr, flush=True)
                if done:
                    break
            failed = False
        except RunFailed as exc:
            print(f"ductbot run: {exc}; stopping the graph", file=sys.stderr, flush=True)
            raise
        finally:
            # the probe stays until the nodes flushed their last messages
            self.codes = self.stop(prompt=failed)
            probe.drain()  # what arrived while the nodes stopped (a rogue's statuses too)
            probe.close()
            run_key.discard(run.directory)
            self._report_forgeries(probe)
        return self.codes

    def _report_forgeries(self, probe: Probe) -> None:
        """Untagged simulator-named statuses (with a key) and a second /clock publisher: a
        WARN line each and ``supervision.json``."""
        counts = {"forged_statuses": probe.forged_statuses,
                  "forged_finished": probe.forged_finished,
                  "clock_publishers": probe.clock_publishers}
        if probe.forged_statuses:
            print(f"ductbot run: warning: ignored {probe.forged_statuses} platform_sim statuses "
                  f"on /diagnostics without the run key's tag ({probe.forged_finished} claimed "
                  "the run finished): another process publishes on the run's domain "
                  "(docs/security.md)", file=sys.stderr, flush=True)
        if probe.clock_publishers > 1:
            print(f"ductbot run: warning: /clock had {probe.clock_publishers} publishers (one "
                  "expected): another process publishes a clock on the run's domain; the "
                  "reference publisher took only a monotonic /clock without jumps, the control "
                  "loop does not run on /clock (docs/faults.md)", file=sys.stderr, flush=True)
        try:
            (self.run.directory / "supervision.json").write_text(json.dumps(counts, indent=2))
        except OSError as exc:
            print(f"ductbot run: warning: cannot write {self.run.directory / 'supervision.json'}"
                  f": {exc}", file=sys.stderr, flush=True)

    def stop(self, prompt: bool = False) -> dict[str, int]:
        """Stops the nodes, the recorder last (so the bag holds their last messages).

        Orderly (the end of a run, an interruption): SIGINT to one node at a time, plant,
        controller, reference, each flushing its last messages up to 2 s. Prompt (a failed
        run: a lost driver, a dead node, a stall): SIGTERM to every node at once (each flushes
        for at most 0.3 s: a dead driver never acknowledges), then the recorder with SIGTERM
        (it takes what arrived and finalises the bag).
        """
        started = time.monotonic()
        self.stop_timeline["stop_started_monotonic_s"] = started  # CLOCK_MONOTONIC: comparable
        order = ["platform_sim", "tracking_controller", "duct_localizer", "reference_publisher",
                 "recorder"]
        procs = sorted((p for p in self.group.processes if p.name in order),
                       key=lambda p: order.index(p.name))
        nodes = [p for p in procs if p.name != "recorder"]
        recorder = [p for p in procs if p.name == "recorder"]
        codes: dict[str, int] = {}
        if prompt:
            codes.update(self.group.stop_together(nodes, grace_s=5.0, first=signal.SIGTERM))
        else:
            for proc in nodes:
                codes[proc.name] = self.group.stop(proc, grace_s=10.0)
        self.stop_timeline["nodes_stopped_s"] = time.monotonic() - started
        codes.update(self.group.stop_together(recorder, grace_s=10.0,
                                              first=signal.SIGTERM if prompt else signal.SIGINT))
        self.stop_timeline["recorder_stopped_s"] = time.monotonic() - started
        return codes


def add_parser(subparsers: Any) -> None:
    p = subparsers.add_parser("run", help="run a scenario through the ROS 2 node graph",
                              description=__doc__.split("\n\n")[0])
    add_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    # The whole input is checked before anything is created (a refusal leaves nothing behind).
    scenario, robot = scenario_from_args(args)
    external = args.plant == "external"
    time_mode = "realtime" if external else args.time_mode
    if not (math.isfinite(args.driver_timeout) and args.driver_timeout > 0.0):
        raise ValueError(f"--driver-timeout must be > 0, got {args.driver_timeout!r}")
    chosen, source = driver_side.resolve_domain(args.domain_id, os.environ)
    network = choose_network(args.network, os.environ)
    key = run_key.checked(args.command_key)
    requested_priority(os.environ)  # an invalid DUCTBOT_SCHED_FIFO_PRIORITY: refused here
    for package, name in (*NODES, ("ductbot_bringup", "recorder")):
        executable(package, name)
    directory = run_directory(scenario, args.out)
    node_parameters(scenario, time_mode, not args.no_record, external)
    graph = GraphRun(scenario, directory, time_mode, external, not args.no_record, key, robot)
    warm_node_kernels()  # a cold cache compiles here, not inside the stall timeout
    lease: DomainLease | None
    if chosen is None:
        lease = DomainLease()
        domain_id = lease.domain_id
    else:  # leased too when free, so that automatic leases keep off it
        domain_id = int(chosen)
        lease = DomainLease.of(domain_id)
    try:
        directory.mkdir(parents=True, exist_ok=True)
        (directory / "scenario.yaml").write_text(
            yaml.safe_dump(scenario.to_dict(), sort_keys=False))
        print(driver_side.announce_domain(domain_id, source, directory, network),
              file=sys.stderr, flush=True)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = network.discovery_range  # the probe's
        bringup = Bringup(graph, domain_id, progress=not args.quiet, lease=lease,
                          driver_timeout_s=args.driver_timeout,
                          network=network)
    except OSError:
        shutil.rmtree(directory, ignore_errors=True)
        if lease is not None:
            lease.release()
        raise

    def on_signal(signum: int, frame: FrameType | None) -> None:
        bringup.interrupted = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    failure: str | None = None
    try:
        if graph.record:
            preload()
        codes = bringup.execute()
    except RunFailed as exc:
        failure = str(exc)
        codes = bringup.codes  # stopped promptly by execute()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if lease is not None:
            lease.release()
    print(f"run directory: {directory}", file=sys.stderr)
    cause = failure or ("interrupted" if bringup.interrupted else None)
    outcome = None
    try:
        (directory / "exit_codes.json").write_text(json.dumps(codes, indent=2))
        if graph.record:
            write_layout(directory, scenario.build_platform_params().tau_max_nm)  # next to the bag
    except OSError as exc:  # the run's own failure, if any, stays the reported cause
        failure = failure or f"cannot write the run's outputs in {directory}: {exc}"
    if graph.record:
        started = time.monotonic()
        outcome = print_summary(graph, cause)  # never raises
        bringup.stop_timeline["summary_s"] = time.monotonic() - started
    code = exit_code(failure, bringup.interrupted, codes, graph.log)
    try:
        (directory / "stop_timeline.json").write_text(json.dumps(
            {"prompt": failure is not None, **bringup.stop_timeline}, indent=2))
        write_outcome(directory, outcome or Outcome(float("nan"), scenario.duration_s, cause),
                      code)
    except OSError as exc:
        print(f"ductbot run: warning: cannot write the run's outcome in {directory}: {exc}",
              file=sys.stderr)
    if failure is not None:
        request_prompt_exit()
    return code


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of ``ros2 run ductbot_bringup bringup`` (same arguments as ``ductbot run``)."""
    from rclpy.utilities import remove_ros_args

    parser = argparse.ArgumentParser(prog="bringup", description=__doc__.split("\n\n")[0])
    add_arguments(parser)
    args = parser.parse_args(remove_ros_args(list(sys.argv[1:] if argv is None else argv)))
    exit_with(guarded("bringup", lambda: run(args)))


if __name__ == "__main__":
    main()
