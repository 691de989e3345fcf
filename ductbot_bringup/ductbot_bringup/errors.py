"""Exit codes and the one catch-and-print of errors for every ductbot entry point.

Used by the ``ductbot`` verbs (cli/), ``ros2 run ductbot_bringup bringup`` (graph/) and the
bag player (bags/replay.py): a failure is one line on stderr, ``PROG: error: ...``, and a
documented exit code, never a traceback (docs/interfaces.md, README "Exit codes"):

====  =====================================================================================
0     success
1     runtime failure: a node died or stalled, a disk filled up, an I/O error while writing
2     bad input: unknown names, bad values, unreadable or damaged input files, busy paths
130   interrupted (SIGINT / SIGTERM); whatever was recorded is finalised
====  =====================================================================================
"""

from __future__ import annotations

import errno
import sys
from collections.abc import Callable

import yaml

OK, RUNTIME_FAILURE, BAD_INPUT, INTERRUPTED = 0, 1, 2, 130
# I/O errors that are the machine's state, not the input's fault
RUNTIME_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS}


_PROMPT_EXIT = [False]  # set by a verb that ended a failed run with everything written


def request_prompt_exit() -> None:
    """The process may end without the interpreter's teardown (see :func:`exit_with`)."""
    _PROMPT_EXIT[0] = True


def exit_with(code: int) -> None:
    """The end of an entry point's ``__main__``: ``sys.exit(code)``, or, after
    :func:`request_prompt_exit`, ductbot_control.ros.supervisor.exit_promptly (a failed run's
    exit is not delayed by the teardown). In-process callers of the verbs never get here."""
    if _PROMPT_EXIT[0]:
        from ductbot_control.ros.supervisor import exit_promptly

        exit_promptly(code)
    sys.exit(code)


class RunFailed(RuntimeError):
    """A failure while running (not bad input): the message says what failed and where."""


def exit_code(exc: BaseException) -> int:
    """The documented exit code of an error that ended a verb."""
    if isinstance(exc, KeyboardInterrupt):
        return INTERRUPTED
    if isinstance(exc, RunFailed):
        return RUNTIME_FAILURE
    if isinstance(exc, OSError) and exc.errno in RUNTIME_ERRNOS:
        return RUNTIME_FAILURE
    return BAD_INPUT


def one_line(text: str) -> str:
    """``text`` on one line: its lines joined by "; " (a YAML error's position block, its
    caret line dropped)."""
    return "; ".join(part for line in text.splitlines() if (part := line.strip()) not in ("", "^"))


def report(prog: str, exc: BaseException) -> int:
    """Prints ``prog: error: exc`` (``prog: interrupted``) on one line on stderr; returns its
    exit code."""
    code = exit_code(exc)
    text = "interrupted" if code == INTERRUPTED else f"error: {one_line(str(exc))}"
    print(f"{prog}: {text}", file=sys.stderr)
    return code


def guarded(prog: str, body: Callable[[], int]) -> int:
    """``body()``'s exit code; a ValueError, OSError, YAML syntax error (bad input), RunFailed
    or interrupt raised by it is reported by :func:`report` instead of a traceback."""
    try:
        return body()
    except (ValueError, OSError, yaml.YAMLError, RunFailed, KeyboardInterrupt) as exc:
        return report(prog, exc)
