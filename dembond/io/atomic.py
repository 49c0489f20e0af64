"""Atomic file replacement: a reader (or a killed writer) only ever sees the old or the new file."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
from pathlib import Path
from typing import Iterator


def _fsync_dir(directory: Path) -> None:
    # The rename is only durable once the directory entry itself reaches the disk.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_file(path: str | os.PathLike) -> None:
    """Flush a closed file's contents to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def temp_path_for(path: str | os.PathLike) -> Path:
    """The temp name used while `path` is being replaced (same directory, so os.replace is atomic)."""
    path = Path(path)
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def _keep_as(path: Path, previous: Path) -> None:
    """Make `previous` the file `path` is now, atomically (a hard link, or a copy where the file
    system has none), so that at every moment both names hold a complete file."""
    tmp = temp_path_for(previous)
    try:
        try:
            os.link(path, tmp)
        except OSError as err:
            if err.errno not in (errno.EPERM, errno.EXDEV, errno.EOPNOTSUPP, errno.EMLINK):
                raise
            shutil.copy2(path, tmp)
            fsync_file(tmp)
        os.replace(tmp, previous)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, keep_previous: str | os.PathLike | None = None) -> Iterator[Path]:
    """Yield a temp path to write; on success it replaces `path`, on error it is removed.

    keep_previous: a name under which the file being replaced is kept (the one before it is
    dropped), for files whose last two versions matter (checkpoints)."""
    path = Path(path)
    tmp = temp_path_for(path)
    try:
        yield tmp
        fsync_file(tmp)
        if keep_previous is not None and path.is_file():
            _keep_as(path, Path(keep_previous))
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
    _fsync_dir(path.parent)


def remove_leftover_temps(directory: str | os.PathLike) -> list[Path]:
    """Delete the temp files killed writers left in `directory` (names from temp_path_for); only
    safe while no one else writes there (the run lock is held). Returns what was removed."""
    removed = []
    for leftover in Path(directory).glob(".*.tmp-*"):
        with contextlib.suppress(FileNotFoundError):
            leftover.unlink()
            removed.append(leftover)
    return removed


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))
