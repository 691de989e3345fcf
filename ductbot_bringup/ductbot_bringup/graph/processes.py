"""Child processes of ductbot: start with a ROS environment, stop in order, by PID.

Used by the bringup script and by the integration tests. ROS-free (no rclpy import).
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

LEASE_DIR = Path("/tmp/ductbot-ros-domains")


class DomainLease:
    """Exclusive use of one ROS_DOMAIN_ID on this machine, held by a file lock until released.

    Concurrent test runs and bringups each take a different domain, so their graphs never mix.
    """

    def __init__(self, first: int = 1, last: int = 101) -> None:
        LEASE_DIR.mkdir(parents=True, exist_ok=True)
        start = first + os.getpid() % (last - first + 1)  # spread concurrent callers
        for k in range(last - first + 1):
            domain_id = first + (start - first + k) % (last - first + 1)
            handle = open(LEASE_DIR / f"{domain_id}.lock", "w")  # noqa: SIM115
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            self.domain_id = domain_id
            self._handle: IO[str] | None = handle
            return
        raise RuntimeError(f"no free ROS_DOMAIN_ID in {first}..{last}")

    def release(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None


def ros_environment(domain_id: int, base: Mapping[str, str] | None = None,
                    log_dir: Path | None = None) -> dict[str, str]:
    """Environment for a ROS process: its own domain, discovery on loopback only."""
    if not 0 <= domain_id <= 101:
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..101, got {domain_id}")
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; would conflict
    env["PYTHONUNBUFFERED"] = "1"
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
    """Starts child processes and guarantees each is stopped, by PID, in reverse start order."""

    def __init__(self) -> None:
        self.processes: list[ManagedProcess] = []

    def start(self, name: str, argv: Sequence[str], env: Mapping[str, str],
              log_path: Path | None = None, cwd: Path | None = None) -> ManagedProcess:
        log_file = open(log_path, "wb") if log_path is not None else None  # noqa: SIM115
        popen = subprocess.Popen(
            list(argv), env=dict(env), cwd=cwd, stdin=subprocess.DEVNULL,
            stdout=log_file if log_file else subprocess.DEVNULL,
            stderr=subprocess.STDOUT if log_file else subprocess.DEVNULL,
            # Own session: a terminal's Ctrl-C reaches only the parent, which stops us in order.
            start_new_session=True,
        )
        proc = ManagedProcess(name, popen, log_path, log_file)
        self.processes.append(proc)
        return proc

    def first_dead(self) -> ManagedProcess | None:
        """The first process that has exited, if any."""
        return next((p for p in self.processes if p.poll() is not None), None)

    def stop(self, proc: ManagedProcess, grace_s: float = 5.0) -> int:
        """SIGINT, then SIGTERM after ``grace_s``, then SIGKILL; returns the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if proc.poll() is not None:
                break
            try:
                os.kill(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.popen.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                continue
        code = proc.popen.wait()
        proc.close_log()
        return code

    def stop_all(self, grace_s: float = 5.0) -> dict[str, int]:
        """Stops every process, last started first; returns name -> exit code."""
        codes: dict[str, int] = {}
        for proc in reversed(self.processes):
            codes[proc.name] = self.stop(proc, grace_s)
        return codes


def wait_until(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.02) -> bool:
    """Polls ``predicate`` until it is true or ``timeout_s`` passes (a deadline, not a sleep)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(poll_s)
    return bool(predicate())
