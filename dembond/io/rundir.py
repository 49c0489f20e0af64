"""The run directory: refuse to clobber a previous run unless asked, then write the deck records.

Called with the directory's lock held (io/lock.py, engine/run.py start_run), so the check for an
earlier run and the removal of its outputs cannot race another writer."""

from __future__ import annotations

import json
import os
from pathlib import Path

from dembond.io.atomic import atomic_write_text

# Every file a dembond run writes; --overwrite removes exactly these and never anything else.
RUN_OUTPUTS = ("deck.yaml", "resolved.yaml", "provenance.json", "run_info.json", "checkpoint.h5",
               "checkpoint.prev.h5", "results.h5", "results.xdmf", "timeseries.csv", "bonds_broken.csv",
               "summary.json", "summary.csv")
# The ParaView files (analysis/export.py): the collections and their frames, not the folder, where a
# user may keep a ParaView state file.
PARAVIEW_OUTPUTS = ("paraview/*.pvd", "paraview/*/frame_*.vtp")
# Their presence means the directory holds a run someone may want to resume.
_RUN_MARKERS = ("deck.yaml", "checkpoint.h5", "checkpoint.prev.h5", "results.h5", "timeseries.csv")


class RunDirExistsError(Exception):
    """The output directory already holds a run and overwriting was not requested."""


def _remove_previous_outputs(run_dir: Path) -> None:
    for name in RUN_OUTPUTS:
        (run_dir / name).unlink(missing_ok=True)
        # Temp files a killed atomic write left behind (see dembond.io.atomic).
        for leftover in run_dir.glob(f".{name}.tmp-*"):
            leftover.unlink(missing_ok=True)
    for pattern in PARAVIEW_OUTPUTS:
        for path in run_dir.glob(pattern):
            path.unlink(missing_ok=True)


def prepare_run_dir(out_dir: str | os.PathLike, deck_text: str, resolved_text: str,
                    provenance: dict, overwrite: bool) -> Path:
    run_dir = Path(out_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    if any((run_dir / name).exists() for name in _RUN_MARKERS):
        if not overwrite:
            raise RunDirExistsError(
                f"run directory {run_dir} already exists; use --overwrite to replace it or "
                f"'dembond resume {run_dir / 'checkpoint.h5'}' to continue it")
    if overwrite:
        _remove_previous_outputs(run_dir)
    atomic_write_text(run_dir / "deck.yaml", deck_text)
    atomic_write_text(run_dir / "resolved.yaml", resolved_text)
    atomic_write_text(run_dir / "provenance.json", json.dumps(provenance, indent=2) + "\n")
    return run_dir
