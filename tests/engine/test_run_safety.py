"""Nothing lost, nothing silently wrong: one writer per run directory, refused input leaves no trace,
a finished run is left alone, and a run in pieces equals the uninterrupted run row for row.

The concurrency cases reproduce what an adversarial user did (two `run` of one deck started
together, two `resume` of one checkpoint, `--overwrite` while a run writes): the second writer
must be refused at once with exit 2 naming the holder, and the first must finish with the
results it would have had alone.
"""

import json
import shutil
import signal

import numpy as np
import pytest

from dembond.io.results import read_frames
from dembond.io.timeseries import read_timeseries
from run_scenes import (assert_same_run, checkpointed, dembond, impact_deck, slow_deck, snapshot, start,
                        wait_for)


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("slow-ref")
    result = dembond("run", slow_deck(tmp, "alone"), "-q")
    assert result.returncode == 0, result.stderr
    return tmp / "alone"


def _refused_as_in_use(result, holder_pid):
    assert result.returncode == 2, result.stderr
    assert "is in use by process" in result.stderr and str(holder_pid) in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_second_run_of_a_deck_in_progress_is_refused_and_touches_nothing(tmp_path, slow_reference):
    deck = slow_deck(tmp_path, "alone")
    first = start("run", deck, "-q")
    wait_for(lambda: checkpointed(tmp_path / "alone"), first)
    _refused_as_in_use(dembond("run", deck, "-q"), first.pid)
    _refused_as_in_use(dembond("run", deck, "-q", "--overwrite"), first.pid)
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert_same_run(slow_reference, tmp_path / "alone")
    frames = read_frames(tmp_path / "alone" / "results.h5")
    np.testing.assert_array_equal(frames["id"], np.arange(len(frames["radius"])))
    assert np.all(frames["radius"] == 5.0e-4)


def test_second_resume_of_a_checkpoint_is_refused(tmp_path, slow_reference):
    deck = slow_deck(tmp_path, "alone")
    run = start("run", deck, "-q")
    wait_for(lambda: checkpointed(tmp_path / "alone"), run)
    run.send_signal(signal.SIGKILL)
    run.wait()
    checkpoint = tmp_path / "alone" / "checkpoint.h5"
    first = start("resume", checkpoint, "-q")
    wait_for(lambda: "resuming" in (tmp_path / "alone" / "run.log").read_text(), first, what="the resume")
    _refused_as_in_use(dembond("resume", checkpoint, "-q"), first.pid)
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert_same_run(slow_reference, tmp_path / "alone")


def test_a_deck_refused_by_the_engine_leaves_nothing_behind(tmp_path):
    deck = impact_deck(tmp_path, "too-coarse", end=1.0e-4, dt=1.0e-4)  # above the Rayleigh time
    result = dembond("run", deck, "-q")
    assert result.returncode == 2 and "time.dt" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "too-coarse").exists()
    fixed = impact_deck(tmp_path, "too-coarse", end=2.0e-5)
    assert dembond("run", fixed, "-q").returncode == 0


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("finished")
    assert dembond("run", impact_deck(tmp, "done", end=3.0e-5), "-q").returncode == 0
    return tmp / "done"


@pytest.fixture
def finished(tmp_path, finished_run):
    """A copy of a finished run (a run directory is self-contained: resume finds it by the checkpoint)."""
    shutil.copytree(finished_run, tmp_path / "done")
    return tmp_path / "done"


def test_resume_of_a_finished_run_says_so_and_changes_no_file(tmp_path, finished):
    before = snapshot(tmp_path / "done")
    result = dembond("resume", tmp_path / "done" / "checkpoint.h5")
    assert result.returncode == 0, result.stderr
    time_line = json.loads((tmp_path / "done" / "run_info.json").read_text())["time"]
    assert f"already finished at t = {time_line:.6g} s" in result.stdout
    assert "use --until T to extend it" in result.stdout
    assert snapshot(tmp_path / "done") == before


@pytest.mark.parametrize("until, reason", [(1.0e-5, "before the run's current time"), ("nan", "finite"),
                                           ("-1", "positive")])
def test_resume_until_in_the_past_or_not_a_time_is_refused(finished, until, reason):
    before = snapshot(finished)
    result = dembond("resume", finished / "checkpoint.h5", "--until", until)
    assert result.returncode == 2 and reason in result.stderr and "Traceback" not in result.stderr
    assert snapshot(finished) == before


@pytest.mark.slow
def test_split_run_ending_off_the_sampling_grid_equals_the_uninterrupted_run(tmp_path):
    """The first piece ends between two samples (its end row is off the grid); the resumed run must
    drop that row and frame, or the split run has one row more than the uninterrupted one."""
    dt = 6.0e-7
    assert dembond("run", impact_deck(tmp_path, "whole", end=3.0e-4, dt=dt, sample_every=4 * dt), "-q"
                   ).returncode == 0
    t1 = 101 * dt  # step 101: neither a sample (every 4) nor a frame step
    assert dembond("run", impact_deck(tmp_path, "split", end=t1, dt=dt, sample_every=4 * dt), "-q").returncode == 0
    assert read_timeseries(tmp_path / "split" / "timeseries.csv")["step"][-1] == 101
    result = dembond("resume", tmp_path / "split" / "checkpoint.h5", "--until", 3.0e-4, "-q")
    assert result.returncode == 0, result.stderr
    assert_same_run(tmp_path / "whole", tmp_path / "split")


def test_allow_unstable_run_that_creates_energy_stops_with_exit_3(tmp_path):
    """A two-sphere impact at dt = 2e-5 s (1.5 x the Rayleigh time, 2 steps per contact) gains
    about 20 % of its energy from nothing; allow_unstable alone must not let it finish (exit 0)."""
    deck = impact_deck(tmp_path, "coarse", end=1.5e-4, dt=2.0e-5, sample_every=2.0e-5,
                       extra_time={"allow_unstable": True})
    result = dembond("run", deck, "-q")
    assert result.returncode == 3, result.stderr
    assert "energy balance drifted" in result.stderr and "time.max_energy_drift" in result.stderr
    info = json.loads((tmp_path / "coarse" / "run_info.json").read_text())
    assert info["status"] == "unstable"


def test_accepted_drift_runs_on_and_the_summary_flags_it(tmp_path):
    deck = impact_deck(tmp_path, "accepted", end=1.5e-4, dt=2.0e-5, sample_every=2.0e-5,
                       extra_time={"allow_unstable": True, "max_energy_drift": 0.5})
    result = dembond("run", deck, "-q")
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "accepted" / "summary.json").read_text())
    drift = summary["energy"]["balance_drift_relative"]
    assert 0.01 < drift < 0.5
    assert "energy balance drifted" in summary["energy"]["balance_warning"]


def test_a_stable_run_balances_within_the_flag(tmp_path):
    """The same impact with dt: auto (0.05 T_R): the ledger balances to well under 1 %, no flag."""
    assert dembond("run", impact_deck(tmp_path, "fine", end=1.5e-4), "-q").returncode == 0
    summary = json.loads((tmp_path / "fine" / "summary.json").read_text())
    assert summary["energy"]["balance_drift_relative"] < 0.01
    assert summary["energy"]["balance_warning"] is None


def test_output_dir_that_is_a_file_is_one_clear_line(tmp_path):
    (tmp_path / "blocker").write_text("")
    deck = impact_deck(tmp_path, "x", end=2.0e-5)
    deck.write_text(deck.read_text().replace(str(tmp_path / "x"), str(tmp_path / "blocker" / "x")))
    result = dembond("run", deck, "-q")
    assert result.returncode == 1, result.stderr
    assert "error: cannot write the run directory" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_end_below_the_automatic_time_step_is_refused_and_leaves_nothing(tmp_path):
    """dt: auto is 0.05 T_R = 6.5e-7 s here; an end of 1e-9 s would run one step past it."""
    result = dembond("run", impact_deck(tmp_path, "instant", end=1.0e-9), "-q")
    assert result.returncode == 2 and "shorter than one time step" in result.stderr, result.stderr
    assert "time.end" in result.stderr and not (tmp_path / "instant").exists()


def test_resume_completes_a_run_killed_after_its_last_checkpoint(tmp_path):
    """Killed between the final checkpoint and recording "finished": resume writes the records and
    keeps every row (the end's off-grid row included), repeating no step."""
    dt = 6.0e-7
    deck = impact_deck(tmp_path, "almost", end=101 * dt, dt=dt, sample_every=4 * dt)
    assert dembond("run", deck, "-q").returncode == 0
    run_dir = tmp_path / "almost"
    rows = (run_dir / "timeseries.csv").read_bytes()
    info = json.loads((run_dir / "run_info.json").read_text())
    (run_dir / "run_info.json").write_text(json.dumps(dict(info, status="running", steps=100)))
    (run_dir / "summary.json").unlink()
    result = dembond("resume", run_dir / "checkpoint.h5", "-q")
    assert result.returncode == 0 and "already finished" not in result.stdout, result.stdout + result.stderr
    assert (run_dir / "timeseries.csv").read_bytes() == rows
    assert json.loads((run_dir / "run_info.json").read_text())["status"] == "finished"
    assert (run_dir / "summary.json").is_file()
