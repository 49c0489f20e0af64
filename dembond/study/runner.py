"""One case, run in-process by whichever worker holds it: start the engine on the case's deck, or
resume it from its checkpoint, on one thread. The same function serves every backend (a process
pool, a dask worker, a Slurm array task through `python -m dembond.study.runner STUDY_DIR INDEX`).

Nothing here imports numba at module load: a worker sets NUMBA_NUM_THREADS=1 before the engine
first imports it, so the workers and their threads do not oversubscribe the cores."""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

FINISHED = ("finished", "stopped")  # run_info.json statuses of a complete run


def run_status(run_dir: Path) -> str | None:
    """The run directory's run_info.json status, None when it has none."""
    path = Path(run_dir) / "run_info.json"
    try:
        return json.loads(path.read_text(encoding="utf-8")).get("status")
    except (OSError, ValueError):
        return None


def init_worker() -> None:
    """A pool worker: one numba thread; Ctrl-C reaches the running case (which checkpoints and
    returns) but not an idle worker (which would die with a traceback)."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _outcome(status, run_dir, started, resumed=False, error=None) -> dict:
    return {"status": status, "run_status": run_status(run_dir), "resumed": resumed, "error": error,
            "wall_time_s": time.monotonic() - started}


def run_case(deck_path: str, run_dir: str) -> dict:
    """In a worker: run_here on one numba thread (unless this worker's numba is already set up)."""
    if "numba" not in sys.modules:
        os.environ["NUMBA_NUM_THREADS"] = "1"
    return run_here(deck_path, run_dir)


def run_here(deck_path: str, run_dir: str) -> dict:
    """Run one case to its end in this process, on one thread; returns {status: finished|failed|
    interrupted, run_status, resumed, error, wall_time_s}. A finished run is left alone, an
    unfinished one (killed, interrupted) is resumed from its checkpoint, a failed one (unstable) or
    one never checkpointed starts afresh."""
    from ..deck import load_deck, resolved_yaml
    from ..engine.run import Interrupted, resume_run, start_run
    from ..io.provenance import make_provenance
    from ..io.rundir import prepare_run_dir

    started, run_dir = time.monotonic(), Path(run_dir)
    status = run_status(run_dir)
    if status in FINISHED:
        return _outcome("finished", run_dir, started)
    checkpoint = run_dir / "checkpoint.h5"
    resumed = status in ("running", "interrupted") and checkpoint.is_file()
    try:
        if resumed:
            resume_run(checkpoint, quiet=True, threads=1)
        else:
            deck = load_deck(deck_path)
            text = Path(deck_path).read_text(encoding="utf-8")
            resolved = resolved_yaml(deck)
            argv = ["dembond-study-case", str(deck_path)]
            start_run(deck, text, resolved, run_dir, quiet=True, threads=1,  # prepared under the run lock
                      prepare=lambda: prepare_run_dir(run_dir, text, resolved, make_provenance(text, deck.seed, argv),
                                                      overwrite=True))
    except Interrupted:
        return _outcome("interrupted", run_dir, started, resumed)
    except Exception as err:  # noqa: BLE001 - unstable, invalid or crashed: that case's failure, in the manifest
        return _outcome("failed", run_dir, started, resumed, f"{type(err).__name__}: {err}")
    return _outcome("finished", run_dir, started, resumed)


def main(argv=None) -> int:
    """`python -m dembond.study.runner STUDY_DIR INDEX`: run case INDEX of the study (a Slurm array
    task). Writes only that case's run directory; the next `dembond sweep` records it."""
    from .manifest import read_manifest

    study_dir, index = (argv or sys.argv[1:])[:2]
    manifest = read_manifest(Path(study_dir))
    if manifest is None:
        print(f"error: {study_dir} holds no study (no manifest.json)", file=sys.stderr)
        return 2
    case = manifest["cases"][int(index)]
    outcome = run_case(str(Path(study_dir) / case["deck"]), str(Path(study_dir) / case["run_dir"]))
    print(f"case {case['id']}: {outcome['status']}" + (f": {outcome['error']}" if outcome["error"] else ""))
    return 0 if outcome["status"] == "finished" else 1


if __name__ == "__main__":
    sys.exit(main())
