"""Soak: a bonded cluster thrown at a plate, SIGKILLed and resumed 200 times (DEMBOND_SOAK_CYCLES), ends
bit-identical to the uninterrupted run, with neither the processes' memory nor the files growing.

Each cycle waits for a new checkpoint and kills the run a random moment later (during the stepping,
the output writes or the next checkpoint write), then resumes it. Slow (about 4 s a cycle): it runs
only when the slow tests are selected (`pytest -m slow`).
"""

import json
import os
import random
import signal
import time

import pytest

from run_scenes import assert_same_run, dembond, start
from test_resume import _bonded_deck

CYCLES = int(os.environ.get("DEMBOND_SOAK_CYCLES", "200"))
STEPS = 12000


def _steps(run_dir):
    try:
        return json.loads((run_dir / "run_info.json").read_text())["steps"]
    except (OSError, ValueError, KeyError):
        return -1


def _rss_kib(pid):
    try:
        with open(f"/proc/{pid}/status") as status:
            return next(int(line.split()[1]) for line in status if line.startswith("VmRSS:"))
    except (OSError, StopIteration):
        return None


def _deck(tmp_path, name):
    path = _bonded_deck(tmp_path, name, STEPS)
    every = (STEPS // (CYCLES + 20)) * 1.0e-8  # more checkpoints than cycles: every cycle makes progress
    text = path.read_text()
    assert "checkpoint_every: 1e-05" in text
    path.write_text(text.replace("checkpoint_every: 1e-05", f"checkpoint_every: {every!r}"))
    return path


@pytest.mark.slow
def test_kill_and_resume_soak(tmp_path, request):
    if "slow" not in (request.config.getoption("markexpr") or "") or "not slow" in request.config.getoption(
            "markexpr"):
        pytest.skip("the soak runs only with -m slow")
    assert dembond("run", _deck(tmp_path, "reference"), "-q").returncode == 0
    reference = tmp_path / "reference"
    run_dir = tmp_path / "soak"
    rng = random.Random(25)
    proc = start("run", _deck(tmp_path, "soak"), "-q")
    memory, kills = [], 0
    for _ in range(CYCLES):
        seen = _steps(run_dir)
        deadline = time.monotonic() + 120
        while proc.poll() is None and _steps(run_dir) <= seen and time.monotonic() < deadline:
            time.sleep(0.01)
        if proc.poll() is not None:
            break
        time.sleep(rng.uniform(0.0, 0.3))
        memory.append(_rss_kib(proc.pid))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
        proc = start("resume", run_dir / "checkpoint.h5", "-q")
    assert proc.wait(timeout=600) == 0, proc.stderr.read()
    assert kills >= min(CYCLES, 10), f"only {kills} kills landed"

    assert_same_run(reference, run_dir)
    memory = [m for m in memory if m]
    early, late = max(memory[:10]), max(memory[-10:])
    assert late <= 1.2 * early + 20_000, f"resident memory grew from {early} to {late} KiB"
    for name in ("results.h5", "timeseries.csv", "bonds_broken.csv", "checkpoint.h5"):
        grown, alone = (run_dir / name).stat().st_size, (reference / name).stat().st_size
        assert grown <= 1.5 * alone + 65536, f"{name} grew to {grown} bytes against {alone} uninterrupted"
