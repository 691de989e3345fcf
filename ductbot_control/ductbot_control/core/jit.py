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

Warm-up: each kernel module registers its warm-up (:func:`register_warm_up`); the Python entry
points the nodes use (``plant.initial_state``, ``Duct``, the controllers of ``make_controller``)
call :func:`warm_up` when they are built, so their kernels are loaded from the cache (or
compiled) at start-up, never on a node's first control period. :func:`warm_up_all` runs every
registered one: ``ductbot run`` and scripts/setup.sh do, before any node starts
(``ductbot_bringup.graph.kernels``), so no node compiles inside the bringup's stall timeout.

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
           "parallel_kernel", "prange", "register_warm_up", "warm_up", "warm_up_all"]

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


_stamps: dict[tuple[str, ...], str] = {}


def _stamp(sources: Iterable[str]) -> str:
    """Hash of numba's and Python's versions and the sources' bytes, once per process and set
    of sources (the cache folder, :data:`KERNEL_SOURCES`' hash, is fixed at import too; a run
    re-reading ~20 files cost ~1.4 ms CPU of a 70 ms single run)."""
    key = tuple(sorted(sources))
    if key not in _stamps:
        h = hashlib.sha256(f"{numba.__version__} {sys.version}".encode())
        for src in key:
            h.update(Path(src).read_bytes())
        _stamps[key] = h.hexdigest()[:16]
    return _stamps[key]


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


_registry: dict[str, tuple[list[str], Callable[[], Any], float]] = {}


def register_warm_up(
    name: str, sources: Iterable[str], run: Callable[[], Any], estimate_s: float
) -> None:
    """Declare the warm-up ``name``: ``run()`` calls the kernels of ``sources`` (module files) on
    tiny inputs of the real argument types; ``estimate_s`` is its cold compile time."""
    _registry[name] = (list(sources), run, estimate_s)


def warm_up(name: str) -> None:
    """Once per process: the registered warm-up ``name`` under the compile message of
    :func:`announce_compile`."""
    if name in _warmed:
        return
    _run_warm_up(name)


def warm_up_all() -> list[str]:
    """Every registered warm-up not yet run in this process, e.g. before a graph starts nodes
    that would otherwise compile while its stall timeout runs; returns the names."""
    names = [name for name in _registry if name not in _warmed]
    for name in names:
        _run_warm_up(name)
    return names


def _run_warm_up(name: str) -> None:
    sources, run, estimate_s = _registry[name]
    _warmed.add(name)
    done = announce_compile(sources, f"the ductbot {name} kernels", estimate_s)
    run()
    done()
