"""h5py files whose write failures are OSErrors like every other write's.

HDF5 reports a failed write (a full disk) as RuntimeError, often only when the file is closed;
raised as OSError(errno, message), it takes the engine's path for output failures (run stopped as
interrupted, one line, the resume command) instead of ending in a traceback. A file HDF5 failed to
flush also fails again, noisily, in every object's destructor and can crash the interpreter's exit,
so writers first make sure the disk has room (require_free_space): on a full disk the run stops
before HDF5 is asked to write.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
from typing import Iterator

import h5py

_ERRNO = re.compile(r"errno = (\d+)")
_MESSAGE = re.compile(r"error message = '([^']*)'")


def as_os_error(err: RuntimeError) -> OSError | None:
    """The OSError an HDF5 RuntimeError stands for, None when it names no system error. It is
    marked `hdf5_failed`: the library now holds a file it could not flush (see cli._exit_past_hdf5)."""
    text = " ".join(str(err).split())
    number, message = _ERRNO.search(text), _MESSAGE.search(text)
    if not (number and message):
        return None
    converted = OSError(int(number.group(1)), message.group(1))
    converted.hdf5_failed = True
    return converted


@contextlib.contextmanager
def h5_file(path: str | os.PathLike, mode: str) -> Iterator[h5py.File]:
    """h5py.File(path, mode) as a context; HDF5's failed system calls raised as OSError."""
    try:
        with h5py.File(path, mode) as f:
            yield f
    except RuntimeError as err:
        converted = as_os_error(err)
        if converted is None:
            raise
        raise converted from None


# Room an HDF5 append may need beyond its data: a new 64 KiB chunk for each series of results.h5
# (a few dozen), metadata and the B-tree nodes.
FREE_SPACE_MARGIN = 8 * 1024 * 1024


def require_free_space(path: str | os.PathLike, nbytes: int = 0) -> None:
    """Raise OSError(ENOSPC) when the file system holding `path` has less than nbytes +
    FREE_SPACE_MARGIN bytes free (for an unprivileged writer)."""
    directory = os.path.dirname(os.path.abspath(path))
    try:
        free = shutil.disk_usage(directory).free
    except OSError:
        return  # no answer: let the write itself tell
    if free < nbytes + FREE_SPACE_MARGIN:
        raise OSError(errno.ENOSPC, f"No space left on device (only {free:,} bytes free in {directory}, "
                                    f"a write to {os.path.basename(path)} needs about "
                                    f"{nbytes + FREE_SPACE_MARGIN:,})")
