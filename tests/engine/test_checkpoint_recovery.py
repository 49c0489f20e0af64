"""A damaged checkpoint or output is refused with a message naming what failed (exit 2), and
`resume --previous` continues from the checkpoint before it to the very results of an undamaged run.
"""

import h5py
import pytest

from run_scenes import assert_same_run, dembond, impact_deck

END = 3.0e-4
FIRST_PIECE = 1.5e-4


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("recovery-ref")
    result = dembond("run", impact_deck(tmp, "whole", end=END), "-q")
    assert result.returncode == 0, result.stderr
    return tmp / "whole"


@pytest.fixture
def first_piece(tmp_path):
    """The run to FIRST_PIECE, to be extended with resume --until END."""
    result = dembond("run", impact_deck(tmp_path, "whole", end=FIRST_PIECE), "-q")
    assert result.returncode == 0, result.stderr
    return tmp_path / "whole"


def _zero_velocities(checkpoint):
    with h5py.File(checkpoint, "r") as f:
        offset = f["system/vel"].id.get_offset()
    with open(checkpoint, "r+b") as f:
        f.seek(offset)
        f.write(bytes(24))


def test_damaged_checkpoint_is_refused_and_previous_resumes_exactly(first_piece, reference):
    checkpoint = first_piece / "checkpoint.h5"
    _zero_velocities(checkpoint)
    refused = dembond("resume", checkpoint, "--until", END, "-q")
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert "system/vel fails its checksum" in refused.stderr
    assert "checkpoint.prev.h5" in refused.stderr and "--previous" in refused.stderr

    (first_piece / ".checkpoint.h5.tmp-99999").write_bytes(b"")  # what a writer killed mid-write leaves
    result = dembond("resume", checkpoint, "--until", END, "--previous", "-q")
    assert result.returncode == 0, result.stderr
    assert_same_run(reference, first_piece)
    assert not list(first_piece.glob(".*.tmp-*")), "the killed writer's temp file must be cleaned up"


def test_previous_without_one_is_a_clear_error(tmp_path):
    assert dembond("run", impact_deck(tmp_path, "once", end=1.0e-5, checkpoint_every=1.0e-5), "-q").returncode == 0
    (tmp_path / "once" / "checkpoint.prev.h5").unlink(missing_ok=True)
    result = dembond("resume", tmp_path / "once" / "checkpoint.h5", "--previous", "--until", 2.0e-5)
    assert result.returncode == 2 and "no previous checkpoint" in result.stderr


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / "timeseries.csv").unlink(), "timeseries.csv is missing"),
    (lambda d: (d / "bonds_broken.csv").write_text((d / "bonds_broken.csv").read_text() + "junk,line\n"),
     "bonds_broken.csv:2: not a row"),
    (lambda d: (d / "results.h5").write_bytes(b"\0" * 4096), "results.h5"),
])
def test_a_damaged_output_is_refused_by_resume(first_piece, damage, message):
    damage(first_piece)
    result = dembond("resume", first_piece / "checkpoint.h5", "--until", END, "-q")
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr


def test_summarize_names_the_bad_line(first_piece):
    path = first_piece / "timeseries.csv"
    lines = path.read_text().splitlines()
    lines[3] = lines[3].replace(lines[3].split(",")[2], "oops", 1)
    path.write_text("\n".join(lines) + "\n")
    result = dembond("summarize", first_piece)
    assert result.returncode == 2 and "timeseries.csv:4" in result.stderr and "Traceback" not in result.stderr
