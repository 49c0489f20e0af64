"""One writer per run directory: an OS file lock held for the whole run or resume.

The lock is `flock` on `<run dir>/.dembond.lock` (Linux and macOS). The kernel releases it when the
holder exits, however it exits (SIGKILL included), so a stale lock never blocks a resume. The file
holds the holder's PID and command line, for the message a refused second writer prints. The file
itself stays in place: unlinking a lock file lets a waiting opener lock an orphaned inode while a
newcomer locks a fresh one, and both would think they own the directory.

The checkpoints live in the run directory, so this lock also guards them: one lock per run
directory is one lock per checkpoint.
"""

from __future__ import annotations

import fcntl
import json
import os
import sys
from pathlib import Path

LOCK_NAME = ".dembond.lock"


class RunLockedError(Exception):
    """Another process holds the run directory (CLI exit code 2)."""


def _holder(path: Path) -> str:
    try:
        info = json.loads(path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        info = {}
    pid, command = info.get("pid"), info.get("command")
    if pid is None:
        return "another process"
    return f"process {pid} ({command})" if command else f"process {pid}"


class RunLock:
    """Context manager: take the lock of `run_dir` (creating the directory) or raise RunLockedError.

    Never waits: a directory in use is refused at once. Taking it again in the same process (a
    nested start_run/resume_run on the same directory) is refused too, as flock locks belong to
    open files, not processes."""

    def __init__(self, run_dir: str | os.PathLike, command: str | None = None):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_NAME
        self.command = command if command is not None else " ".join(sys.argv)
        self._fd: int | None = None

    def acquire(self) -> "RunLock":
        self.run_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise RunLockedError(f"run directory {self.run_dir} is in use by {_holder(self.path)}; "
                                 f"wait for it to finish or stop it first") from None
        except BaseException:
            os.close(fd)
            raise
        record = json.dumps({"pid": os.getpid(), "command": self.command}).encode("utf-8")
        try:  # who holds it is a courtesy for the refused writer's message, not worth failing over
            os.ftruncate(fd, 0)
            os.pwrite(fd, record, 0)
        except OSError:
            pass
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)  # closing the last descriptor drops the lock

    def __enter__(self) -> "RunLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
