"""An output that cannot be written ends the run with one clear line, exit 1 and run_info
"interrupted" with the reason; the last checkpoint stays whole and a resume, once the disk is
fixed, gives the results of a run that never failed (bit for bit).

The failures are injected into the writers (a full disk is ENOSPC from whichever write comes next:
results.h5, results.xdmf, timeseries.csv or the checkpoint), in this process through the CLI; the
reference run and the resumes are separate processes without the fault. A file-size limit
(RLIMIT_FSIZE, so EFBIG from the kernel itself) covers a real failing write.
"""

import errno
import json
import resource
import signal
import subprocess
import sys

import pytest
from click.testing import CliRunner

from dembond.cli import main
from dembond.io import checkpoint as checkpoint_module
from dembond.io import results as results_module
from dembond.io import timeseries as timeseries_module
from dembond.io.checkpoint import read_checkpoint
from run_scenes import assert_same_run, dembond, impact_deck

END = 3.0e-4


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("io-ref")
    result = dembond("run", impact_deck(tmp, "whole", end=END), "-q")
    assert result.returncode == 0, result.stderr
    return tmp / "whole"


def _disk_full(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def _fail_after_checkpoint(run_dir, function, after=3):
    """`function` wrapped: once the run has a checkpoint, its `after`-th call fails with ENOSPC (a
    plain function, so that it binds as a method too)."""
    calls = {"left": after}

    def failing(*args, **kwargs):
        if (run_dir / "checkpoint.h5").exists():
            calls["left"] -= 1
            if calls["left"] <= 0:
                _disk_full()
        return function(*args, **kwargs)

    return failing


def _inject(monkeypatch, where, run_dir):
    if where == "results.h5":
        monkeypatch.setattr(results_module.ResultsWriter, "write_frame",
                            _fail_after_checkpoint(run_dir, results_module.ResultsWriter.write_frame))
    elif where == "results.xdmf":
        monkeypatch.setattr(results_module, "atomic_write_text",
                            _fail_after_checkpoint(run_dir, results_module.atomic_write_text))
    elif where == "timeseries.csv":
        monkeypatch.setattr(timeseries_module.StepCsvWriter, "write_row",
                            _fail_after_checkpoint(run_dir, timeseries_module.StepCsvWriter.write_row, after=40))
    else:
        monkeypatch.setattr(checkpoint_module, "atomic_path",
                            _fail_after_checkpoint(run_dir, checkpoint_module.atomic_path, after=2))


@pytest.mark.parametrize("where", ["results.h5", "results.xdmf", "timeseries.csv", "checkpoint.h5"])
def test_disk_full_is_one_line_exit_1_and_resumes_exactly(tmp_path, monkeypatch, reference, where):
    deck = impact_deck(tmp_path, "whole", end=END)
    run_dir = tmp_path / "whole"
    _inject(monkeypatch, where, run_dir)
    result = CliRunner().invoke(main, ["run", str(deck), "-q"])
    monkeypatch.undo()

    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output and not isinstance(result.exception, OSError)
    errors = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, result.output
    assert "No space left on device" in errors[0]
    assert f"dembond resume {run_dir / 'checkpoint.h5'}" in errors[0]
    info = json.loads((run_dir / "run_info.json").read_text())
    assert info["status"] == "interrupted" and "No space left on device" in info["interrupt_reason"]
    read_checkpoint(run_dir / "checkpoint.h5")  # whole: verifies every checksum

    resumed = dembond("resume", run_dir / "checkpoint.h5", "-q")
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(reference, run_dir)


def _file_size_limit(limit):
    def apply():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit then fails with EFBIG
    return apply


def test_a_real_failing_write_before_the_first_checkpoint(tmp_path):
    """With every file limited to 20 kB the run cannot even make results.h5: one line, exit 1, and
    the run can be made again once the limit is gone."""
    deck = impact_deck(tmp_path, "limited", end=END)
    result = subprocess.run([sys.executable, "-m", "dembond.cli", "run", str(deck), "-q"], capture_output=True,
                            text=True, preexec_fn=_file_size_limit(20_000))
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr and "File too large" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    again = dembond("run", deck, "-q", "--overwrite")
    assert again.returncode == 0, again.stderr


@pytest.fixture
def small_disk(tmp_path):
    """A tmpfs mounted under tmp_path (skipped where mounting is not allowed); yields (path, resize)."""
    mount_point = tmp_path / "disk"
    mount_point.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(mount_point)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")

    def resize(nbytes, mode="rw"):
        subprocess.run(["mount", "-o", f"remount,{mode},size={nbytes // 1024}k", str(mount_point)], check=True)

    try:
        yield mount_point, resize
    finally:
        subprocess.run(["umount", "-l", str(mount_point)])


@pytest.mark.slow
def test_a_real_full_disk_mid_run_is_one_line_and_resumes_exactly(tmp_path, small_disk):
    """A settling bed on a tmpfs too small for its outputs: the run stops at the first write that
    does not fit (exit 1, one line, no traceback, no crash at exit), and once the disk is grown,
    resume gives the results of the run on an ample disk bit for bit."""
    from dembond.io.hdf5 import FREE_SPACE_MARGIN
    from run_scenes import slow_deck

    assert dembond("run", slow_deck(tmp_path, "ample"), "-q").returncode == 0
    needed = sum(p.stat().st_size for p in (tmp_path / "ample").iterdir())
    disk, resize = small_disk
    resize(FREE_SPACE_MARGIN + int(0.8 * needed))
    deck = slow_deck(tmp_path, "ample")
    deck.write_text(deck.read_text().replace(str(tmp_path / "ample"), str(disk / "ample")))
    result = dembond("run", deck, "-q")
    assert result.returncode == 1, result.stderr
    assert result.stderr.count("\n") == 1 and "No space left on device" in result.stderr, result.stderr
    info = json.loads((disk / "ample" / "run_info.json").read_text())
    assert info["status"] == "interrupted" and info["steps"] > 0, info
    resize(64 * 1024 * 1024)
    resumed = dembond("resume", disk / "ample" / "checkpoint.h5", "-q")
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(tmp_path / "ample", disk / "ample")


@pytest.mark.slow
def test_a_read_only_run_directory_is_one_line_and_resumes_once_writable(small_disk, reference):
    """The disk turns read-only between a run and its resume: resume exits 1 with one line (EROFS)
    and changes nothing; writable again, the resume completes to the uninterrupted results."""
    disk, resize = small_disk
    deck = impact_deck(disk, "whole", end=1.5e-4)
    assert dembond("run", deck, "-q").returncode == 0
    resize(64 * 1024 * 1024, mode="ro")
    refused = dembond("resume", disk / "whole" / "checkpoint.h5", "--until", END, "-q")
    assert refused.returncode == 1, refused.stderr
    assert "Read-only file system" in refused.stderr and "Traceback" not in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    resize(64 * 1024 * 1024, mode="rw")
    resumed = dembond("resume", disk / "whole" / "checkpoint.h5", "--until", END, "-q")
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(reference, disk / "whole")
