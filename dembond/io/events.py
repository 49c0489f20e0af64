"""bonds_broken.csv: one row per bond break or loss, with the same resume truncation as the time series."""

from __future__ import annotations

import os
from typing import Sequence

import numpy as np

from dembond.io.timeseries import StepCsvWriter, numeric_column, read_csv_columns

EVENT_COLUMNS = ["time", "step", "bond", "i", "j", "mode", "x", "y", "z", "sigma", "tau"]
EVENT_MODES = ("tensile", "shear", "lost")
_INTEGER_COLUMNS = {"step", "bond", "i", "j"}


class EventWriter(StepCsvWriter):
    def __init__(self, path: str | os.PathLike, resume_step: int | None = None):
        super().__init__(path, EVENT_COLUMNS, resume_step)

    def write(self, time: float, step: int, bond: int, i: int, j: int, mode: str,
              position: Sequence[float], sigma: float, tau: float) -> None:
        """Record one event; `position` is where the bond was (its midpoint) when it went."""
        if mode not in EVENT_MODES:
            raise ValueError(f"bond event mode must be one of {EVENT_MODES}, got {mode!r}")
        x, y, z = position
        self.write_row([float(time), int(step), int(bond), int(i), int(j), mode,
                        float(x), float(y), float(z), float(sigma), float(tau)])


def read_events(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Column name -> array (ints for step/bond/i/j, str for mode, float64 otherwise)."""
    columns = read_csv_columns(path)
    out = {}
    for name, fields in columns.items():
        if name == "mode":
            out[name] = np.array(fields, dtype=str)
        else:
            out[name] = numeric_column(path, name, fields, np.int64 if name in _INTEGER_COLUMNS else np.float64)
    return out
