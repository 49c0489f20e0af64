"""Checkpoints prove their integrity: damage anywhere is refused, never read back as a wrong state.

The damage cases are those an adversarial user tried on a real run's checkpoint (the bond states
zeroed, 4 KB zeroed in the middle, 3 bytes of the velocities changed, a truncated file), which used to
resume with exit 0 and wrong results. The property pinned down: read_checkpoint either raises
CheckpointError or returns exactly the arrays and attributes that were written.
"""

import json

import h5py
import numpy as np
import pytest

from dembond.io.checkpoint import (CheckpointDamagedError, CheckpointError, previous_path, read_checkpoint,
                                   write_checkpoint)


def _state(seed=3, n=200, bonds=240):
    rng = np.random.default_rng(seed)
    return {
        "system/pos": rng.random((n, 3)),
        "system/vel": rng.standard_normal((n, 3)),
        "system/step": np.array([1234], np.int64),
        "system/bond_state": rng.integers(0, 4, bonds).astype(np.int8),
        "system/bond_fn": rng.standard_normal(bonds),
    }


ATTRS = {"deck_yaml": "name: x\n", "end_step": 5000, "timing": json.dumps({"wall_time_s": 1.5})}


def _offset(path, name):
    with h5py.File(path, "r") as f:
        return f[name].id.get_offset(), f[name].id.get_storage_size()


def _same_or_refused(path, arrays):
    """Damage must be refused, or (damage in unused bytes) leave the contents exactly as written."""
    try:
        got, attrs = read_checkpoint(path)
    except CheckpointError:
        return "refused"
    assert attrs == ATTRS and got.keys() == arrays.keys()
    for name in arrays:
        assert got[name].tobytes() == arrays[name].tobytes(), f"{name} read back wrong without an error"
    return "intact"


@pytest.fixture
def checkpoint(tmp_path):
    path = tmp_path / "checkpoint.h5"
    write_checkpoint(path, _state(), ATTRS)
    return path


def _damage(path, offset, data):
    with open(path, "r+b") as f:
        f.seek(offset)
        f.write(data)


def test_zeroed_bond_states_are_refused_naming_the_dataset(checkpoint):
    offset, size = _offset(checkpoint, "system/bond_state")
    _damage(checkpoint, offset, bytes(size))
    with pytest.raises(CheckpointDamagedError, match="system/bond_state fails its checksum"):
        read_checkpoint(checkpoint)


def test_three_changed_bytes_of_the_velocities_are_refused(checkpoint):
    offset, _ = _offset(checkpoint, "system/vel")
    _damage(checkpoint, offset + 1000, b"\x01\x02\x03")
    with pytest.raises(CheckpointDamagedError, match="system/vel"):
        read_checkpoint(checkpoint)


def test_changed_attributes_are_refused(checkpoint):
    with h5py.File(checkpoint, "a") as f:
        f.attrs["end_step"] = 6000
    with pytest.raises(CheckpointDamagedError, match="attributes"):
        read_checkpoint(checkpoint)


def test_a_deleted_dataset_is_refused(checkpoint):
    with h5py.File(checkpoint, "a") as f:
        del f["system/bond_fn"]
    with pytest.raises(CheckpointDamagedError, match="system/bond_fn is missing"):
        read_checkpoint(checkpoint)


@pytest.mark.parametrize("start_fraction", np.linspace(0.0, 0.95, 20))
def test_a_zeroed_4k_range_anywhere_is_refused_or_harmless(checkpoint, start_fraction):
    size = checkpoint.stat().st_size
    start = int(start_fraction * size)
    _damage(checkpoint, start, bytes(min(4096, size - start)))
    _same_or_refused(checkpoint, _state())


def test_flipped_bytes_anywhere_are_refused_or_harmless(checkpoint):
    rng = np.random.default_rng(7)
    original = checkpoint.read_bytes()
    outcomes = []
    for offset in rng.integers(0, len(original), 60):
        damaged = bytearray(original)
        damaged[offset] ^= 0xFF
        checkpoint.write_bytes(bytes(damaged))
        outcomes.append(_same_or_refused(checkpoint, _state()))
    assert "refused" in outcomes  # the data bytes are most of the file: many flips must be caught


@pytest.mark.parametrize("keep", [0, 100, 2048, 0.5, 0.99])
def test_a_truncated_checkpoint_is_refused(checkpoint, keep):
    data = checkpoint.read_bytes()
    checkpoint.write_bytes(data[:int(keep * len(data)) if isinstance(keep, float) else keep])
    with pytest.raises(CheckpointError):
        read_checkpoint(checkpoint)


def test_each_write_keeps_the_checkpoint_it_replaces(tmp_path):
    path = tmp_path / "checkpoint.h5"
    first, second, third = _state(1), _state(2), _state(3)
    write_checkpoint(path, first, ATTRS)
    assert not previous_path(path).exists()
    write_checkpoint(path, second, ATTRS)
    write_checkpoint(path, third, ATTRS)
    assert previous_path(path).name == "checkpoint.prev.h5"
    newest, _ = read_checkpoint(path)
    before, _ = read_checkpoint(previous_path(path))
    assert newest["system/pos"].tobytes() == third["system/pos"].tobytes()
    assert before["system/pos"].tobytes() == second["system/pos"].tobytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.h5", "checkpoint.prev.h5"]


def test_an_older_checkpoint_without_checksums_is_read_with_a_warning(tmp_path):
    path = tmp_path / "old.h5"
    with h5py.File(path, "w") as f:  # the layout of format 1
        f.attrs["format"] = "dembond-checkpoint-1"
        f.attrs["end_step"] = 10
        f.create_dataset("system/pos", data=np.ones((2, 3)))
    notes = []
    arrays, attrs = read_checkpoint(path, notes)
    assert attrs == {"end_step": 10} and arrays["system/pos"].shape == (2, 3)
    assert len(notes) == 1 and "without checksums" in notes[0]


def test_a_future_format_is_refused_with_a_clear_message(tmp_path):
    path = tmp_path / "new.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "dembond-checkpoint-9"
    with pytest.raises(CheckpointError, match="format 'dembond-checkpoint-9'.*does not read"):
        read_checkpoint(path)
