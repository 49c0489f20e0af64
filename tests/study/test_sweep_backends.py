"""A six-case sweep (3 bond stiffnesses x 2 packings of a small bonded UCS specimen) on the local
process pool, on a real dask.distributed LocalCluster (two worker processes on loopback) and through
a Slurm array task run here: the gathered tables are identical (a run's numbers depend on its deck
only, not on the worker or the thread count). A sweep killed midway (kill -9 of its whole process
group) and run again completes without re-running its finished cases and resumes the unfinished
ones from their checkpoints, ending with the same table."""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest
from click.testing import CliRunner

from dembond.cli import main
from dembond.study.stats import t_quantile
from studyfiles import six_case_sweep, write, BASE


def _invoke(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result


def _tables(directory):
    return (directory / "results.csv").read_text(), (directory / "cases.csv").read_text()


def _manifest(directory):
    return json.loads((directory / "manifest.json").read_text())


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The reference: the sweep on the local backend with two worker processes."""
    folder = tmp_path_factory.mktemp("local")
    result = _invoke("sweep", six_case_sweep(folder, folder / "study"), "--workers", "2")
    assert result.exit_code == 0, result.output
    return folder / "study"


def test_local_sweep_runs_every_case_once_and_gathers_mean_and_interval(local):
    cases = _manifest(local)["cases"]
    assert [(c["id"], c["status"], c["attempts"], c["seed"]) for c in cases] == [
        (f"{k:04d}", "finished", 1, 1 + k % 2) for k in range(6)]
    rows = list(csv.DictReader((local / "results.csv").open()))
    assert [float(r["bonds.normal_stiffness"]) for r in rows] == [1.5e13, 2.0e13, 3.0e13]
    for setting, row in enumerate(rows):
        values = [json.loads((local / "runs" / f"{2 * setting + k:04d}" / "summary.json").read_text())
                  ["protocol"]["youngs_modulus"] for k in (0, 1)]
        mean, std = sum(values) / 2, abs(values[0] - values[1]) / math.sqrt(2)
        half = t_quantile(0.95, 1) * std / math.sqrt(2)
        assert row["replicates"] == "2" and row["protocol.youngs_modulus.n"] == "2"
        assert float(row["protocol.youngs_modulus.mean"]) == pytest.approx(mean, rel=1e-12)
        assert float(row["protocol.youngs_modulus.ci_low"]) == pytest.approx(mean - half, rel=1e-9)
        assert float(row["protocol.youngs_modulus.ci_high"]) == pytest.approx(mean + half, rel=1e-9)
        assert values[0] != values[1], "the two seeds must pack different specimens"
    moduli = [float(r["protocol.youngs_modulus.mean"]) for r in rows]
    assert moduli[0] < moduli[1] < moduli[2], "a stiffer bond gives a stiffer specimen"


def test_dask_cluster_gives_the_identical_table(local, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        result = _invoke("sweep", six_case_sweep(tmp_path, tmp_path / "study"), "--backend", "dask",
                         "--scheduler", cluster.scheduler_address)
    assert result.exit_code == 0, result.output
    assert _tables(tmp_path / "study") == _tables(local)


def test_dask_without_scheduler_starts_its_own_local_cluster(local, tmp_path):
    """Setting 1 of the reference sweep (both seeds) as a two-row table, on the LocalCluster the
    backend starts: the same numbers as the reference's cases 0002 and 0003."""
    path = write(tmp_path, "sweep.yaml", f"""\
        base: {BASE}
        dir: {tmp_path / 'study'}
        design: {{kind: table, rows: [{{bonds.normal_stiffness: 2.0e13}}]}}
        replicates: {{seeds: [1, 2]}}
        collect: [protocol.youngs_modulus, protocol.peak_stress]
        """)
    result = _invoke("sweep", path, "--backend", "dask", "--workers", "2")
    assert result.exit_code == 0, result.output
    reference = list(csv.DictReader((local / "cases.csv").open()))[2:4]
    for row, ref in zip(csv.DictReader((tmp_path / "study" / "cases.csv").open()), reference):
        assert row["seed"] == ref["seed"]
        assert row["protocol.youngs_modulus"] == ref["protocol.youngs_modulus"]
        assert row["protocol.peak_stress"] == ref["protocol.peak_stress"]


def _run_state(directory, case):
    info = directory / case["run_dir"] / "run_info.json"
    try:
        return json.loads(info.read_text()).get("status")
    except (OSError, ValueError):
        return None


@pytest.mark.slow
def test_killed_sweep_resumes_without_rerunning_finished_cases(local, tmp_path):
    study = tmp_path / "study"
    path = six_case_sweep(tmp_path, study)
    process = subprocess.Popen([sys.executable, "-m", "dembond.cli", "sweep", str(path), "--workers", "2"],
                               start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    try:
        while True:  # until two cases are recorded finished and another is running with a checkpoint
            manifest = _manifest(study) if (study / "manifest.json").is_file() else {"cases": []}
            finished = [c for c in manifest["cases"] if c["status"] == "finished"]
            running = [c for c in manifest["cases"] if c["status"] != "finished" and _run_state(study, c) == "running"
                       and (study / c["run_dir"] / "checkpoint.h5").is_file()]
            if len(finished) >= 2 and running:
                break
            assert process.poll() is None, "the sweep ended before it could be killed midway"
            assert time.monotonic() < deadline, "the sweep did not get going"
            time.sleep(0.02)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    kept = {c["id"]: (study / c["run_dir"] / "run_info.json").stat().st_mtime_ns for c in finished}
    assert len(kept) < 6

    result = _invoke("sweep", path, "--workers", "2")
    assert result.exit_code == 0, result.output
    cases = {c["id"]: c for c in _manifest(study)["cases"]}
    for case_id, mtime in kept.items():
        assert cases[case_id]["attempts"] == 1, "a finished case was run again"
        assert (study / cases[case_id]["run_dir"] / "run_info.json").stat().st_mtime_ns == mtime
    assert any(c["resumed"] for c in cases.values()), result.output
    assert all(c["status"] == "finished" for c in cases.values())
    assert _tables(study) == _tables(local), "resumed runs must end with the uninterrupted numbers"


def test_slurm_array_task_runs_its_case_here(local, tmp_path):
    study = tmp_path / "study"
    path = six_case_sweep(tmp_path, study)
    result = _invoke("sweep", path, "--backend", "slurm", "--workers", "3")
    assert result.exit_code == 0, result.output
    script = study / "slurm" / "array.sbatch"
    assert "#SBATCH --array=0,1,2,3,4,5%3" in script.read_text()
    assert not (study / "runs").exists(), "the slurm backend runs nothing itself"

    task = subprocess.run(["bash", str(script)], env={**os.environ, "SLURM_ARRAY_TASK_ID": "3"},
                          capture_output=True, text=True)
    assert task.returncode == 0, task.stdout + task.stderr

    result = _invoke("sweep", path, "--backend", "slurm")
    assert result.exit_code == 0, result.output
    statuses = [c["status"] for c in _manifest(study)["cases"]]
    assert statuses == ["pending"] * 3 + ["finished"] + ["pending"] * 2
    assert "#SBATCH --array=0,1,2,4,5\n" in script.read_text()
    ours = (study / "cases.csv").read_text().splitlines()[4]
    assert ours == (local / "cases.csv").read_text().splitlines()[4]


def test_summarize_understands_a_sweep_directory(local):
    result = _invoke("summarize", local, "--plots")
    assert result.exit_code == 0, result.output
    assert "protocol.youngs_modulus (mean +- 95 %)" in result.output
    for quantity in ("protocol.youngs_modulus", "protocol.peak_stress"):
        png = local / "plots" / f"response_{quantity}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
