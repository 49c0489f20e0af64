"""timeseries.csv: one row per sample, appended as the run goes and truncated exactly on resume."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from dembond.io.atomic import atomic_path


def format_value(value) -> str:
    """Ints as ints, floats as repr so the text reads back to the very same float."""
    if isinstance(value, (bool, np.bool_)):
        return str(int(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    text = str(value)
    if "," in text or "\n" in text:
        raise ValueError(f"CSV value {text!r} may not contain a comma or newline")
    return text


def _complete_lines(path: Path) -> list[str]:
    # A killed writer can leave a last line without its newline: it is not a row.
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    return lines[:-1]


class StepCsvWriter:
    """A CSV file whose rows carry a `step` column; on resume rows after resume_step are dropped."""

    def __init__(self, path: str | os.PathLike, columns: Sequence[str],
                 resume_step: int | None = None):
        self.path = Path(path)
        self.columns = list(columns)
        self._step_index = self.columns.index("step")
        header = ",".join(self.columns)
        if resume_step is None:
            self._file = open(self.path, "w", encoding="utf-8")
            self._file.write(header + "\n")
        else:
            self._truncate(header, resume_step)
            self._file = open(self.path, "a", encoding="utf-8")

    def _truncate(self, header: str, resume_step: int) -> None:
        if not self.path.is_file():
            raise ValueError(f"{self.path} is missing")
        lines = _complete_lines(self.path)
        if not lines or lines[0] != header:
            found = lines[0] if lines else "(empty file)"
            raise ValueError(f"cannot resume {self.path}: its header {found!r} "
                             f"differs from the expected {header!r}")
        kept = []
        for number, line in enumerate(lines[1:], start=2):
            if not line:
                continue
            fields = line.split(",")
            try:
                step = int(fields[self._step_index])
                if len(fields) != len(self.columns):
                    raise ValueError
            except (ValueError, IndexError):
                raise ValueError(f"{self.path}:{number}: not a row of {len(self.columns)} values with an integer "
                                 f"step: {line[:60]!r}") from None
            if step <= resume_step:
                kept.append(line)
        with atomic_path(self.path) as tmp:
            with open(tmp, "w", encoding="utf-8") as f:
                f.write("\n".join([header, *kept]) + "\n")

    def write_row(self, values: Sequence) -> None:
        if len(values) != len(self.columns):
            raise ValueError(f"{self.path.name}: row has {len(values)} values "
                             f"for {len(self.columns)} columns")
        self._file.write(",".join(format_value(v) for v in values) + "\n")

    def flush(self) -> None:
        """Make every row written so far durable (called before each checkpoint)."""
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class TimeseriesWriter(StepCsvWriter):
    """timeseries.csv; `time` and `step` are always the first two columns."""

    def __init__(self, path: str | os.PathLike, columns: Sequence[str],
                 resume_step: int | None = None):
        if list(columns[:2]) != ["time", "step"]:
            raise ValueError(f"timeseries columns must start with time, step; got {list(columns[:2])}")
        super().__init__(path, columns, resume_step)

    def write(self, row: Sequence) -> None:
        self.write_row(row)


def read_csv_columns(path: str | os.PathLike) -> dict[str, list[str]]:
    """Column name -> raw text fields, ignoring an incomplete last line."""
    lines = _complete_lines(Path(path))
    if not lines:
        raise ValueError(f"{path} is empty (no header)")
    names = lines[0].split(",")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if line:
            row = line.split(",")
            if len(row) != len(names):
                raise ValueError(f"{path}:{number}: {len(row)} values for {len(names)} columns")
            rows.append(row)
    return {name: [row[k] for row in rows] for k, name in enumerate(names)}


def numeric_column(path, name: str, fields: list[str], dtype) -> np.ndarray:
    """A column's text fields as an array; a field that is no number is named by file and line."""
    try:
        return np.array(fields, dtype=dtype)
    except ValueError:
        for number, text in enumerate(fields, start=2):
            try:
                dtype(text)
            except ValueError:
                raise ValueError(f"{path}:{number}: column {name}: {text[:40]!r} is not a number") from None
        raise


def read_timeseries(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Column name -> float64 array (`step` as int64)."""
    columns = read_csv_columns(path)
    if "step" not in columns:
        raise ValueError(f"{path}: no step column")
    out = {name: numeric_column(path, name, fields, np.float64) for name, fields in columns.items()}
    out["step"] = numeric_column(path, "step", columns["step"], np.int64)
    return out
