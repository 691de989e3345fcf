"""Numba set-up of the compiled core: one decorator, one cache, one compile message.

Every kernel of the core (``ductbot_control.core`` and ``ductbot_sim.core``, the closed loop in
``ductbot_bringup.offline.closed_loop``) is decorated with :func:`kernel` (``@njit(cache=True,
error_model="numpy")``: a float division by zero gives inf/NaN as in numpy instead of raising)
or :func:`parallel_kernel` (``parallel=True`` for the ``prange`` loops over a batch); the
pieces of a vectorised lane loop use :func:`inline_kernel` (``inline="always"``).

Cache: compiled machine code is written below ``~/.cache/ductbot/numba`` (or the user's
``NUMBA_CACHE_DIR``), in a folder named by a hash of every kernel module's source
(:data:`KERNEL_SOURCES`); this module sets ``NUMBA_CACHE_DIR`` to that folder before numba is
imported, so every process of a user (tests, ``ductbot simulate``, the nodes) finds the same
cache. Numba itself keys an entry only by the modification time of the file that defines the
function, not by the kernels it inlines from other modules: after an update that changes a
callee only (a ``git pull``, a merge), it would load stale machine code. The source hash makes
any change of any kernel module start a fresh cache.

Warm-up: the Python entry points the nodes use (``plant.initial_state``, ``Duct``, the
controllers of ``make_controller``) call :func:`warm_up` when they are built, so their kernels
are loaded from the cache (or compiled) at start-up, never on a node's first control period.
The offline closed loop (``ductbot_bringup.offline.closed_loop``, imported by no node) calls
:func:`skip_warm_ups` when it is imported: its own compiled loop needs none of them.

Compile message: :func:`announce_compile` prints one line to stderr the first time a process
finds no stamp for the current kernel sources in the cache ("compiling the ductbot core (once,
~20 s)..."); it is silent with ``NUMBA_DISABLE_JIT=1`` (the kernels then run as plain Python,
for tests and coverage).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar


def _kernel_sources() -> tuple[Path, ...]:
    """Every module file that defines or inlines kernels: the two cores and the closed loop
    (found without importing the packages)."""
    files: list[Path] = []
    for package, sub in (("ductbot_control", "core"), ("ductbot_sim", "core"),
                         ("ductbot_bringup", "offline")):
        spec = importlib.util.find_spec(package)
        if spec is not None and spec.origin is not None:
            files += sorted((Path(spec.origin).resolve().parent / sub).glob("*.py"))
    return tuple(files)


KERNEL_SOURCES = _kernel_sources()
_SOURCE_HASH = hashlib.sha256(b"".join(f.read_bytes() for f in KERNEL_SOURCES)).hexdigest()[:16]
_BASE = Path(os.environ.get("NUMBA_CACHE_DIR", Path.home() / ".cache" / "ductbot" / "numba"))
if _BASE.name.startswith("src-"):  # inherited from a parent process: hash under its base
    _BASE = _BASE.parent
os.environ["NUMBA_CACHE_DIR"] = str(_BASE / f"src-{_SOURCE_HASH}")

import numba  # noqa: E402  (after NUMBA_CACHE_DIR is set)

# numba reads NUMBA_CACHE_DIR when it is first imported; a process that imported it earlier
# (a script, a test) would otherwise cache next to the sources, keyed by file times only
numba.config.CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]  # type: ignore[attr-defined]

__all__ = ["JIT_DISABLED", "announce_compile", "cache_dir", "inline_kernel", "kernel",
           "parallel_kernel", "prange", "skip_warm_ups", "warm_up"]

F = TypeVar("F", bound=Callable[..., Any])
JIT_DISABLED = bool(numba.config.DISABLE_JIT)  # type: ignore[attr-defined]
prange = numba.prange


def kernel(fn: F) -> F:
    """``numba.njit(cache=True, error_model="numpy")``: a scalar or per-element kernel."""
    return numba.njit(cache=True, error_model="numpy")(fn)  # type: ignore[return-value]


def inline_kernel(fn: F) -> F:
    """:func:`kernel` inlined into its callers by numba (``inline="always"``): the pieces of a
    loop body over batch lanes that LLVM must see whole to vectorise it (docs/architecture.md
    "Lanes")."""
    return numba.njit(cache=True, error_model="numpy", inline="always")(fn)  # type: ignore


def parallel_kernel(fn: F) -> F:
    """``numba.njit(cache=True, error_model="numpy", parallel=True)``: a batch loop (prange)."""
    return numba.njit(cache=True, error_model="numpy", parallel=True)(fn)  # type: ignore


def cache_dir() -> Path:
    """Where numba writes the compiled kernels (``NUMBA_CACHE_DIR``)."""
    return Path(os.environ["NUMBA_CACHE_DIR"])


def _stamp(sources: Iterable[str]) -> str:
    h = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
    for src in sorted(sources):
        h.update(Path(src).read_bytes())
    return h.hexdigest()[:16]


_announced: set[str] = set()


def announce_compile(
    sources: Iterable[str], what: str = "the ductbot core", estimate_s: float = 20.0
) -> Callable[[], None]:
    """Print the one-line compile message if the cache holds no build of ``sources`` (module
    files) yet (``estimate_s``: the cold compile time measured on a 2-core machine); returns the
    function to call once the compiled call has returned (it writes the stamp). Nothing is
    printed with the JIT disabled or after the first call in a process."""
    sources = list(sources)
    stamp = _stamp(sources)
    path = cache_dir() / f"ductbot-{stamp}.stamp"
    if JIT_DISABLED or stamp in _announced or path.is_file():
        _announced.add(stamp)
        return lambda: None
    _announced.add(stamp)
    print(f"compiling {what} (once, ~{estimate_s:.0f} s; cached in {cache_dir()})...",
          file=sys.stderr, flush=True)

    def done() -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(stamp + "\n")
        except OSError:  # a read-only home: the message shows again next time, nothing breaks
            pass

    return done


_warmed: set[str] = set()
_warm_ups_skipped = False


def skip_warm_ups() -> None:
    """Make :func:`warm_up` a no-op in this process: for processes that run the offline closed
    loop, whose compiled ``loop_batch`` carries its own copies of every kernel it calls, so the
    nodes' start-up warm-ups would only load kernels it never calls (~0.1-0.2 s CPU per
    process, measured). A kernel called later from Python still loads on its first call."""
    global _warm_ups_skipped
    _warm_ups_skipped = True


def warm_up(
    name: str, sources: Iterable[str], run: Callable[[], Any], estimate_s: float
) -> None:
    """Once per process: ``run()`` (the kernels of ``sources`` called on tiny inputs of the
    real argument types) under the compile message of :func:`announce_compile` (nothing after
    :func:`skip_warm_ups`)."""
    if name in _warmed or _warm_ups_skipped:
        return
    _warmed.add(name)
    done = announce_compile(sources, f"the ductbot {name} kernels", estimate_s)
    run()
    done()
