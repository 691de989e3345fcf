"""Bag files: which paths are rosbag2 bags, truncation checks, opening them with rosbags.

ROS-free. A bag is a rosbag2 directory (``metadata.yaml`` and its ``.mcap`` / ``.db3`` files),
a single ``.mcap`` or a ``.db3``. Every failure is one :class:`BagError` naming the path: no
such path, not a bag, a truncated bag (an MCAP file without its footer, a directory without
``metadata.yaml``: the recorder was killed) or a damaged record, the last two suggesting
``ductbot recover``. Used by the reader (bag -> series), the player and ``ductbot recover``.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"


class BagError(ValueError):
    """A path that is not a readable bag, a truncated bag, or a bag missing required topics."""


def _tail(path: Path, n: int) -> bytes:
    with path.open("rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(0, size - n))
        return fh.read()


def _head(path: Path, n: int) -> bytes:
    with path.open("rb") as fh:
        return fh.read(n)


def check_mcap_file(path: Path) -> None:
    """Raise BagError if ``path`` is not an MCAP file or has no footer (writer killed)."""
    if _head(path, len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise BagError(f"{path}: not a bag (no MCAP magic)")
    if path.stat().st_size < 2 * len(MCAP_MAGIC) or _tail(path, len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise BagError(
            f"{path}: truncated bag (no MCAP footer; was the recorder killed?); "
            f"run `ductbot recover {path}`")


def resolve_bag(path: str | Path) -> Path:
    """The path to hand to ``AnyReader`` for ``path``: a rosbag2 dir, an ``.mcap`` or ``.db3``.

    Raises BagError for a missing path, a path that is not a bag, and a truncated bag (an MCAP
    file without footer, or a directory of ``.mcap`` / ``.db3`` files without
    ``metadata.yaml``), suggesting ``ductbot recover``.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.is_file():
        if path.suffix == ".mcap" or _head(path, len(MCAP_MAGIC)) == MCAP_MAGIC:
            check_mcap_file(path)
            return path
        if _head(path, len(SQLITE_MAGIC)) == SQLITE_MAGIC:
            return path
        raise BagError(f"{path}: not a bag (expected a rosbag2 directory, .mcap or .db3 file)")
    mcaps = sorted(path.glob("*.mcap"))
    if not (path / "metadata.yaml").is_file():
        if mcaps or any(path.glob("*.db3")):
            raise BagError(
                f"{path}: truncated bag (no metadata.yaml; was the recorder killed?); "
                f"run `ductbot recover {path}`")
        raise BagError(f"{path}: not a bag (no metadata.yaml in the directory)")
    for mcap in mcaps:
        check_mcap_file(mcap)
    return path


def open_reader(path: Path) -> Any:
    """An opened rosbags ``AnyReader`` of the bag ``path`` (as :func:`resolve_bag` gives it);
    BagError if rosbags cannot read it. The caller closes it."""
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.rosbag2 import ReaderError

    reader = AnyReader([path])
    try:
        reader.open()
    except (AnyReaderError, ReaderError, OSError, KeyError, ValueError) as exc:
        raise BagError(f"{path}: cannot read bag: {exc}") from exc
    return reader


def bag_messages(reader: Any, bag: Path, connections: Sequence[Any]) -> Iterator[Any]:
    """``reader.messages(connections=...)``; a damaged record (rosbags and the mcap reader
    raise assorted errors: OverflowError, struct.error, ReaderError, ...) becomes one
    BagError naming the bag and suggesting ``ductbot recover``."""
    try:
        yield from reader.messages(connections=connections)
    except Exception as exc:
        raise BagError(
            f"{bag}: damaged bag ({type(exc).__name__}: {exc}); run `ductbot recover {bag}`"
        ) from exc



def flushed_messages(mcap_file: Path | None) -> int:
    """Messages already on disk in an MCAP file that may still be written (no footer yet);
    0 for None or a path that is not a file."""
    from mcap.stream_reader import StreamReader

    if mcap_file is None or not mcap_file.is_file():
        return 0
    count = 0
    with mcap_file.open("rb") as fh:
        try:
            for record in StreamReader(fh, skip_magic=False).records:
                count += type(record).__name__ == "Message"
        except Exception:  # the file ends mid-record (no footer yet): count what came before
            pass
    return count
