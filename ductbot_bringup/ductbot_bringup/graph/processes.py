"""Child processes of ductbot: start with a ROS environment, stop in order, by PID.

Used by the bringup script and by the integration tests. ROS-free (no rclpy import).

No orphans: each child asks the kernel for a signal when its supervisor dies (``prctl``
``PR_SET_PDEATHSIG``, set between fork and exec): SIGTERM by default (the recorder finalises the
bag on it, and also watches its parent: ductbot_control.ros.supervisor), SIGKILL for the nodes
the bringup starts. A Python-level SIGTERM handler only runs when the main thread gets back to
the interpreter loop, and a node can hold it for seconds inside one callback (a first JIT compile
on a fresh clone: 2-10 s measured here under load; the CI run whose controller outlived its
supervisor by > 15 s was a fresh clone), so an orphaned node is killed by the kernel, not
asked. A domain lease handed to the children (``inherit_fds``) stays locked until the last of
them exits.
"""

from __future__ import annotations

import ctypes
import fcntl
import json
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from ductbot_control.ros.supervisor import SUPERVISOR_ENV

LEASE_DIR = Path("/tmp/ductbot-ros-domains")
# Fast DDS writer defaults (a 0.1 s heartbeat instead of 3 s: see the file) for every process
# started with ros_environment; the variable is the one Fast DDS 2.x (Jazzy) reads
FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")
FASTDDS_PROFILE_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
PR_SET_PDEATHSIG = 1  # linux/prctl.h
ESCALATION = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)  # orderly, prompt, forced


_last_leased: list[int] = []  # the domain this process leased last (empty: none yet)


class DomainLease:
    """Exclusive use of one ROS_DOMAIN_ID on this machine, held by a file lock until released.

    Concurrent test runs and bringups each take a different domain, so their graphs never mix.
    """

    def __init__(self, first: int = 1, last: int = 101) -> None:
        # spread concurrent callers (pid); a process's next lease starts after the domain it
        # leased last, so a domain just released is the last it hands out again and processes of
        # the previous lease that are still exiting never share a graph with the next one
        start = _last_leased[0] + 1 if _last_leased else first + os.getpid() % (last - first + 1)
        for k in range(last - first + 1):
            domain_id = first + (start - first + k) % (last - first + 1)
            handle = _locked(domain_id)
            if handle is None:
                continue
            self.domain_id = domain_id
            self._handle: IO[str] | None = handle
            _last_leased[:] = [domain_id]
            return
        raise RuntimeError(f"no free ROS_DOMAIN_ID in {first}..{last}")

    @classmethod
    def of(cls, domain_id: int) -> DomainLease | None:
        """The lease of one chosen domain (``--domain-id``) if no other process holds it, so
        automatic leases (other runs, tests) skip it while this one runs; None if it is held
        (by the caller's own lease, e.g. a test's, or by another ductbot process)."""
        check_domain_id(domain_id)
        handle = _locked(domain_id)
        if handle is None:
            return None
        lease = cls.__new__(cls)
        lease.domain_id, lease._handle = domain_id, handle
        return lease

    def fileno(self) -> int:
        """The locked file's descriptor: a child that inherits it holds the lease too (flock
        locks belong to the open file, shared across fork), so the domain stays taken while
        any such child lives, even after this process released it or died."""
        if self._handle is None:
            raise ValueError("lease already released")
        return self._handle.fileno()

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def _locked(domain_id: int) -> IO[str] | None:
    """The lock file of ``domain_id``, locked exclusively; None if another holder has it."""
    LEASE_DIR.mkdir(parents=True, exist_ok=True)
    handle = open(LEASE_DIR / f"{domain_id}.lock", "w")  # noqa: SIM115
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


def die_with_parent(parent_pid: int, death_signal: int = signal.SIGTERM) -> Callable[[], None]:
    """A ``preexec_fn``: ``death_signal`` to the child when its parent dies (and at once if the
    parent died before the request took effect). The C function is looked up here, in the
    parent: between fork and exec the child only calls it (no dlopen in a forked threaded
    process)."""
    prctl = ctypes.CDLL(None, use_errno=True).prctl

    def preexec() -> None:
        prctl(PR_SET_PDEATHSIG, death_signal, 0, 0, 0)
        if os.getppid() != parent_pid:
            os.kill(os.getpid(), death_signal)

    return preexec


def check_domain_id(domain_id: int) -> None:
    """ValueError unless ``domain_id`` is a usable ROS_DOMAIN_ID (0..101 on Linux)."""
    if not 0 <= domain_id <= 101:
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..101, got {domain_id}")


def ros_environment(domain_id: int, base: Mapping[str, str] | None = None,
                    log_dir: Path | None = None,
                    discovery_range: str = "LOCALHOST") -> dict[str, str]:
    """Environment for a ROS process: its own domain, discovery on loopback only (another
    ``discovery_range`` only as ``ductbot run --network`` chose it: graph/network.py), and
    the Fast DDS profile :data:`FASTDDS_PROFILE` unless the caller's environment names one."""
    check_domain_id(domain_id)
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    if discovery_range == "LOCALHOST":
        env.pop("ROS_STATIC_PEERS", None)  # peers reach beyond this computer
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; would conflict
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault(FASTDDS_PROFILE_ENV, str(FASTDDS_PROFILE))
    if log_dir is not None:
        env["ROS_LOG_DIR"] = str(log_dir)
    return env


@dataclass
class ManagedProcess:
    """One started child process and where its output goes."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path | None
    _log_file: IO[bytes] | None = field(default=None, repr=False)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self) -> int | None:
        return self.popen.poll()

    def close_log(self) -> None:
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None


class ProcessGroup:
    """Starts child processes and guarantees each is stopped, by PID, in reverse start order;
    each child dies with this process (its ``death_signal``, see the module docstring) and
    inherits ``inherit_fds`` (a :meth:`DomainLease.fileno`)."""

    def __init__(self, inherit_fds: Sequence[int] = ()) -> None:
        self.processes: list[ManagedProcess] = []
        self.inherit_fds = tuple(inherit_fds)

    def start(self, name: str, argv: Sequence[str], env: Mapping[str, str],
              log_path: Path | None = None, cwd: Path | None = None,
              death_signal: int = signal.SIGTERM) -> ManagedProcess:
        log_file = open(log_path, "wb") if log_path is not None else None  # noqa: SIM115
        child_env = {**env, SUPERVISOR_ENV: str(os.getpid())}
        popen = subprocess.Popen(
            list(argv), env=child_env, cwd=cwd, stdin=subprocess.DEVNULL,
            stdout=log_file if log_file else subprocess.DEVNULL,
            stderr=subprocess.STDOUT if log_file else subprocess.DEVNULL,
            # Own session: a terminal's Ctrl-C reaches only the parent, which stops us in order.
            start_new_session=True, pass_fds=self.inherit_fds,
            preexec_fn=die_with_parent(os.getpid(), death_signal),
        )
        proc = ManagedProcess(name, popen, log_path, log_file)
        self.processes.append(proc)
        return proc

    def first_dead(self) -> ManagedProcess | None:
        """The first process that has exited, if any."""
        return next((p for p in self.processes if p.poll() is not None), None)

    def stop(self, proc: ManagedProcess, grace_s: float = 5.0,
             first: signal.Signals = signal.SIGINT) -> int:
        """``first`` (SIGINT), then SIGTERM after ``grace_s``, then SIGKILL; returns the exit
        code."""
        return self.stop_together([proc], grace_s, first)[proc.name]

    def stop_together(self, procs: Sequence[ManagedProcess], grace_s: float = 5.0,
                      first: signal.Signals = signal.SIGINT) -> dict[str, int]:
        """:meth:`stop` of several processes at once: each escalation step is sent to every
        one still running, then awaited for ``grace_s`` in all; returns name -> exit code."""
        for sig in ESCALATION[ESCALATION.index(first):]:
            running = [p for p in procs if p.poll() is None]
            for proc in running:
                try:
                    os.kill(proc.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace_s
            for proc in running:
                try:
                    proc.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    continue
        codes = {}
        for proc in procs:
            codes[proc.name] = proc.popen.wait()
            proc.close_log()
        return codes

    def stop_all(self, grace_s: float = 5.0) -> dict[str, int]:
        """Stops every process, last started first; returns name -> exit code."""
        codes: dict[str, int] = {}
        for proc in reversed(self.processes):
            codes[proc.name] = self.stop(proc, grace_s)
        return codes


def write_pids(path: Path, processes: Sequence[ManagedProcess]) -> None:
    """``{name: pid}`` of the started processes, for a later :func:`stop_stale` (replaced
    atomically: a reader never sees a half-written file)."""
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps({p.name: p.pid for p in processes}, indent=2))
    tmp.replace(path)


def stop_stale(pids_file: Path, marker: str, grace_s: float = 5.0) -> list[str]:
    """Stops (SIGTERM, then SIGKILL after ``grace_s``) the processes named in ``pids_file``
    that still run with ``marker`` (the run directory) in their command line: the children
    of a supervisor that died without stopping them. Returns their names."""
    try:
        pids = json.loads(pids_file.read_text())
    except (OSError, ValueError):
        return []
    stale = {}
    for name, pid in pids.items() if isinstance(pids, dict) else ():
        try:
            cmdline = Path(f"/proc/{int(pid)}/cmdline").read_bytes().replace(b"\0", b" ")
        except (OSError, ValueError, TypeError):
            continue
        if marker.encode() in cmdline:
            stale[name] = int(pid)
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in stale.values():
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        if wait_until(lambda: all(process_gone(p) for p in stale.values()), grace_s):
            break
    return sorted(stale)


def process_gone(pid: int) -> bool:
    """The process ``pid`` has exited: no /proc entry, or a zombie waiting to be reaped."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    fields = stat.rsplit(")", 1)[-1].split()  # after the command name, which may hold ')'
    return bool(fields) and fields[0] == "Z"


def wait_for_exits(pids: Mapping[str, int], since_s: float, timeout_s: float,
                   poll_s: float = 0.005) -> tuple[dict[str, float], bool]:
    """Waits (at most ``timeout_s``) until every process of ``pids`` (name -> pid) exited
    (:func:`process_gone`). Returns each exited one's time after ``since_s`` (a
    ``time.monotonic()`` reading) [s, to the ms] and whether all exited."""
    times: dict[str, float] = {}

    def all_gone() -> bool:
        for name, pid in pids.items():
            if name not in times and process_gone(pid):
                times[name] = round(time.monotonic() - since_s, 3)
        return len(times) == len(pids)

    return times, wait_until(all_gone, timeout_s, poll_s)


def wait_until(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.02) -> bool:
    """Polls ``predicate`` until it is true or ``timeout_s`` passes (a deadline, not a sleep)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return bool(predicate())
