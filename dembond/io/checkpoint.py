"""checkpoint.h5: the complete engine state as named arrays plus scalar attributes.

Arrays are stored uncompressed with their exact dtype, so a resume reads back the very same bits.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

from dembond.io.atomic import atomic_path

FORMAT = "dembond-checkpoint-1"

Scalar = int | float | str | bool


class CheckpointError(Exception):
    """The file is missing, unreadable or not a dembond checkpoint."""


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
                     attrs: dict[str, Scalar]) -> None:
    """Write the state atomically: a kill mid-write leaves the previous checkpoint intact.

    A state with NaN or an infinity (check_finite) is refused with NonFiniteStateError before any
    file is touched, so the checkpoint on disk is always the last good state."""
    if "format" in attrs:
        raise ValueError("'format' is a reserved checkpoint attribute")
    check_finite(arrays)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            for key, value in attrs.items():
                if not isinstance(value, (bool, int, float, str, np.generic)):
                    raise TypeError(f"checkpoint attribute {key!r} must be a scalar, "
                                    f"got {type(value).__name__}")
                f.attrs[key] = value
            for name, array in arrays.items():
                f.create_dataset(name, data=np.asarray(array))


def read_checkpoint(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict[str, Scalar]]:
    """Return (arrays keyed by their full '/'-joined names, root attributes as python scalars)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise CheckpointError(f"{path} is not a readable HDF5 checkpoint ({exc})") from None
    with f:
        found = _to_python(f.attrs.get("format", ""))
        if found != FORMAT:
            raise CheckpointError(f"{path} is not a dembond checkpoint "
                                  f"(format {found!r}, expected {FORMAT!r})")
        attrs = {key: _to_python(value) for key, value in f.attrs.items() if key != "format"}
        arrays: dict[str, np.ndarray] = {}

        def collect(name: str, node) -> None:
            if isinstance(node, h5py.Dataset):
                arrays[name] = np.asarray(node[()])

        f.visititems(collect)
    return arrays, attrs
