"""checkpoint.h5: the complete engine state as named arrays plus scalar attributes.

Arrays are stored uncompressed with their exact dtype, so a resume reads back the very same bits.
Format 2 proves its integrity: the root attribute `checksums` maps every dataset to the SHA-256 of
its dtype, shape and bytes, and `meta_sha256` covers every other attribute (the checksums
included); a reader verifies both. Each write keeps the checkpoint it replaces as
`<stem>.prev<suffix>` (checkpoint.prev.h5), so a damaged newest checkpoint leaves an older one.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import h5py
import numpy as np

from dembond.io.atomic import atomic_path
from dembond.io.hdf5 import h5_file, require_free_space

FORMAT = "dembond-checkpoint-2"
UNVERIFIED_FORMATS = ("dembond-checkpoint-1",)  # older dembond: readable, without checksums
_RESERVED = ("format", "checksums", "meta_sha256")

Scalar = int | float | str | bool


class CheckpointError(Exception):
    """The file is missing, unreadable or not a dembond checkpoint."""


class CheckpointDamagedError(CheckpointError):
    """The file is a dembond checkpoint whose contents fail their checksums (or cannot be read)."""


def previous_path(path: str | os.PathLike) -> Path:
    """Where the checkpoint before `path` is kept: checkpoint.h5 -> checkpoint.prev.h5."""
    path = Path(path)
    return path.with_name(f"{path.stem}.prev{path.suffix}")


def array_checksum(array: np.ndarray) -> str:
    """SHA-256 of an array's dtype, shape and bytes (C order): equal iff the same bits."""
    array = np.ascontiguousarray(array)
    digest = hashlib.sha256(f"{array.dtype.str}{array.shape}".encode("ascii"))
    digest.update(memoryview(array).cast("B") if array.size else b"")
    return digest.hexdigest()


def _meta_checksum(attrs: dict) -> str:
    """SHA-256 of the attributes with their types (1, 1.0 and True hash differently)."""
    canonical = json.dumps({key: [type(value).__name__, value] for key, value in sorted(attrs.items())},
                           sort_keys=True, allow_nan=True)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


class NonFiniteStateError(ValueError):
    """A state array holds NaN or an infinity: the checkpoint was refused and nothing was written
    (a previous checkpoint at the same path is left as it was)."""

    def __init__(self, name: str, index: tuple, value: float):
        self.name, self.index, self.value = name, index, value
        super().__init__(f"checkpoint refused: {name}{list(index)} = {value!r} is not finite")


# Arrays (by the last component of their name) in which an infinity is a legitimate value: the
# strengths of unbreakable bonds (`normal_strength: .inf`), per bond and in the bonds' shared law
# (its other entries come from the deck, validated finite). NaN is refused everywhere.
MAY_BE_INFINITE = frozenset({"bond_sigma_max", "bond_tau_max", "bond_law"})


def check_finite(arrays: dict[str, np.ndarray], may_be_infinite=MAY_BE_INFINITE) -> None:
    """Raise NonFiniteStateError for the first floating-point array holding NaN or +-inf (an
    infinity is accepted in the arrays named in may_be_infinite)."""
    for name, array in arrays.items():
        array = np.asarray(array)
        if not np.issubdtype(array.dtype, np.inexact) or array.size == 0:
            continue
        ok = ~np.isnan(array) if name.rsplit("/", 1)[-1] in may_be_infinite else np.isfinite(array)
        if not ok.all():
            index = tuple(int(k) for k in np.unravel_index(int(np.argmin(ok)), array.shape))
            raise NonFiniteStateError(name, index, array[index].item())


def _to_python(value) -> Scalar:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray) and value.shape == ():
        return _to_python(value[()])
    return value


def write_checkpoint(path: str | os.PathLike, arrays: dict[str, np.ndarray],
                     attrs: dict[str, Scalar], keep_previous: bool = True) -> None:
    """Write the state atomically: a kill mid-write leaves the previous checkpoint intact.

    A state with NaN or an infinity (check_finite) is refused with NonFiniteStateError before any
    file is touched, so the checkpoint on disk is always the last good state. keep_previous: the
    replaced checkpoint becomes previous_path(path)."""
    reserved = set(_RESERVED) & set(attrs)
    if reserved:
        raise ValueError(f"{sorted(reserved)} are reserved checkpoint attributes")
    check_finite(arrays)
    for key, value in attrs.items():
        if not isinstance(value, (bool, int, float, str, np.generic)):
            raise TypeError(f"checkpoint attribute {key!r} must be a scalar, got {type(value).__name__}")
    arrays = {name: np.asarray(array) for name, array in arrays.items()}
    meta = {key: _to_python(value) for key, value in attrs.items()}
    meta["format"] = FORMAT
    meta["checksums"] = json.dumps({name: array_checksum(array) for name, array in arrays.items()},
                                   sort_keys=True)
    require_free_space(path, sum(array.nbytes for array in arrays.values()))
    with atomic_path(path, keep_previous=previous_path(path) if keep_previous else None) as tmp:
        with h5_file(tmp, "w") as f:
            for key, value in meta.items():
                f.attrs[key] = value
            f.attrs["meta_sha256"] = _meta_checksum(meta)
            for name, array in arrays.items():
                f.create_dataset(name, data=array)


def read_checkpoint(path: str | os.PathLike,
                    notes: list | None = None) -> tuple[dict[str, np.ndarray], dict[str, Scalar]]:
    """Return (arrays keyed by their full '/'-joined names, root attributes as python scalars).

    Raises CheckpointError for a missing or foreign file and CheckpointDamagedError (naming what
    failed) for a checkpoint whose contents do not match their checksums. A checkpoint of an
    older format without checksums is read, with a line saying so appended to `notes`."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise CheckpointError(f"{path} is not a readable HDF5 checkpoint ({exc})") from None
    try:
        with f:
            return _read_verified(f, path, notes)
    except CheckpointError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
        # HDF5 metadata or chunks damaged past what h5py can parse
        raise CheckpointDamagedError(f"checkpoint {path} is damaged: cannot read it ({exc})") from None


def _read_verified(f: h5py.File, path: Path, notes: list | None):
    meta = {key: _to_python(value) for key, value in f.attrs.items()}
    found = meta.get("format", "")
    verified = found == FORMAT
    if not verified and found not in UNVERIFIED_FORMATS:
        if isinstance(found, str) and found.startswith("dembond-checkpoint-"):
            raise CheckpointError(f"{path} is a checkpoint of format {found!r}, which this dembond does not "
                                  f"read (it reads {FORMAT!r}); resume it with the dembond version that wrote it")
        raise CheckpointError(f"{path} is not a dembond checkpoint (format {found!r}, expected {FORMAT!r})")
    checksums: dict = {}
    if verified:
        stored = meta.pop("meta_sha256", None)
        if stored != _meta_checksum(meta):
            raise CheckpointDamagedError(f"checkpoint {path} is damaged: its attributes (deck, step counters, "
                                         f"checksum table) fail their checksum")
        checksums = json.loads(meta["checksums"])
    elif notes is not None:
        notes.append(f"warning: {path} was written by an older dembond ({found}) without checksums: "
                     f"its integrity cannot be verified")
    attrs = {key: value for key, value in meta.items() if key not in _RESERVED}
    arrays: dict[str, np.ndarray] = {}

    def collect(name: str, node) -> None:
        if isinstance(node, h5py.Dataset):
            arrays[name] = np.asarray(node[()])

    f.visititems(collect)
    if verified:
        for name in sorted(set(checksums) | set(arrays)):
            if name not in arrays:
                raise CheckpointDamagedError(f"checkpoint {path} is damaged: dataset {name} is missing")
            if name not in checksums:
                raise CheckpointDamagedError(f"checkpoint {path} is damaged: dataset {name} has no checksum")
            if array_checksum(arrays[name]) != checksums[name]:
                raise CheckpointDamagedError(f"checkpoint {path} is damaged: dataset {name} fails its checksum")
    return arrays, attrs
