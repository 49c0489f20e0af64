"""dembond bench: the table's arithmetic, the command line, and one real measurement.

Throughput is never asserted (a benchmark, not a test); what is checked is that the harness
measures what it says: the per-round pairing of ratios, the split of compile/setup/stepping time,
and that particle-steps per second = particles x timed steps / stepping time.
"""

import csv
import json
import subprocess
import sys

import pytest

from dembond.bench.harness import summarize


def _row(scene, code, rnd, rate, variant="-", threads=2):
    return {"scene": scene, "code": code, "variant": variant, "threads": threads, "round": rnd,
            "particles": 100, "bonds": 0, "steps": 10, "particle_steps_per_s": rate}


def test_ratios_pair_runs_of_the_same_round():
    """dembond/peer per round: 2/1, 3/1.5 and 10/2 -> median 2.0 (the medians of the rates would
    give 3/1.5 = 2.0 too, but a ratio of medians would hide a round-by-round pairing error, so the
    third round is skewed: 10/2 = 5 must not become the median). Specialised/general likewise."""
    rows = [_row("s", "dembond", 1, 2.0, "specialised"), _row("s", "lammps", 1, 1.0),
            _row("s", "dembond", 2, 3.0, "specialised"), _row("s", "lammps", 2, 1.5),
            _row("s", "dembond", 3, 10.0, "specialised"), _row("s", "lammps", 3, 2.0),
            _row("s", "dembond", 1, 1.0, "general"), _row("s", "dembond", 2, 1.0, "general"),
            _row("s", "dembond", 3, 4.0, "general"), _row("s", "lammps", 1, 100.0, threads=1)]
    rows += [_row("s", "dembond", r, v, "without gravity skip") for r, v in ((1, 1.0), (2, 2.0), (3, 5.0))]
    table = {(t["code"], t["variant"], t["threads"]): t for t in summarize(rows)}
    line = table[("dembond", "specialised", 2)]
    assert line["ratio_to_peer"] == {"lammps": pytest.approx(2.0)}
    assert line["ratio_to_peer_by_round"] == {"lammps": [pytest.approx(2.0), pytest.approx(2.0), pytest.approx(5.0)]}
    assert line["speedup_vs_general"] == pytest.approx(2.5)  # 2/1, 3/1, 10/4
    assert line["speedup_by_skip"] == {"gravity": pytest.approx(2.0)}  # 2/1, 3/2, 10/5
    assert line["particle_steps_per_s"] == 3.0 and line["runs"] == 3
    assert (line["min_particle_steps_per_s"], line["max_particle_steps_per_s"]) == (2.0, 10.0)


def _bench(*args):
    return subprocess.run([sys.executable, "-m", "dembond.cli", "bench", *args], capture_output=True, text=True)


def test_bad_arguments_exit_2():
    assert _bench("--threads", "two").returncode == 2
    result = _bench("no-such-scene")
    assert result.returncode == 2 and "--list" in result.stderr
    listing = _bench("--list")
    assert listing.returncode == 0 and "block-64k" in listing.stdout and "pack-50k" in listing.stdout


def test_one_measurement_writes_the_table(tmp_path):
    result = _bench("free-flight", "--threads", "1", "--rounds", "1", "-o", str(tmp_path))
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / "bench.json").read_text())
    run = data["runs"][0]
    assert run["particles"] == 10000 and run["steps"] == 10000 and run["threads"] == 1
    assert run["particle_steps_per_s"] == pytest.approx(1e4 * 1e4 / run["stepping_s"], rel=1e-12)
    assert min(run["compile_s"], run["setup_s"], run["stepping_s"]) > 0
    # friction 0.5 as in S1: history and spins are kept
    assert run["kernels"] == "no rolling-torques, no applied-loads, no walls"
    assert run["threading_layer"] == "omp", "the worker must start numba's threads after dembond.kernels set OMP first"
    assert data["machine"]["cores"] >= 1 and data["machine"]["cpu"]
    rows = list(csv.DictReader((tmp_path / "bench.csv").open()))
    assert rows[0]["scene"] == "free-flight-10k" and float(rows[0]["particle_steps_per_s"]) > 0


def test_compile_times_count_each_compilation_once():
    """Nested compilations (outer compiling inner) are charged to the innermost only, so the
    families add up to no more than the wall time of the whole compilation."""
    import time

    from numba import njit

    from dembond.bench.compiletime import CompileTimes, family_of
    from dembond.kernels.vector import cross

    @njit
    def inner(x):
        return x + 1.0

    @njit
    def outer(x):
        return inner(x) * 2.0

    with CompileTimes() as times:
        start = time.perf_counter()
        outer(1.0)
        total = time.perf_counter() - start
    assert 0.0 < sum(times.by_family.values()) <= total
    assert set(times.by_family) == {"numba"}  # defined outside dembond/kernels
    assert family_of(cross) == "vector"
