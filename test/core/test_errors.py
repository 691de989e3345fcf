"""The one catch-and-print of errors: one line, documented exit code, no traceback."""

from __future__ import annotations

import errno

import pytest
import yaml

from ductbot_bringup.errors import RunFailed, guarded


def raising(exc: BaseException) -> int:
    raise exc


@pytest.mark.parametrize("exc, code, line", [
    (ValueError("bad value"), 2, "prog: error: bad value"),
    (FileNotFoundError(errno.ENOENT, "No such file", "x.yaml"), 2,
     "prog: error: [Errno 2] No such file: 'x.yaml'"),
    (OSError(errno.ENOSPC, "No space left on device", "bag/x.mcap"), 1,
     "prog: error: [Errno 28] No space left on device: 'bag/x.mcap'"),
    (RunFailed("node 'recorder' exited with code 1"), 1,
     "prog: error: node 'recorder' exited with code 1"),
    (KeyboardInterrupt(), 130, "prog: interrupted"),
    (ValueError("first line\n    ^\nsecond line"), 2, "prog: error: first line; second line"),
    (yaml.YAMLError("while parsing\n  in x.yaml, line 1"), 2,
     "prog: error: while parsing; in x.yaml, line 1"),
])
def test_guarded_prints_one_line_and_returns_the_documented_code(
        exc: BaseException, code: int, line: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert guarded("prog", lambda: raising(exc)) == code
    assert capsys.readouterr().err == line + "\n"


def test_guarded_passes_the_exit_code_through_and_lets_bugs_surface() -> None:
    assert guarded("prog", lambda: 7) == 7
    with pytest.raises(ZeroDivisionError):
        guarded("prog", lambda: 1 // 0)
