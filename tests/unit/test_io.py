"""dembond.io: exact round trips, atomic replacement and resume truncation of every writer."""

import json
import os
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from dembond.io import (CheckpointError, EventWriter, ResultsWriter, RunDirExistsError,
                        TimeseriesWriter, atomic_path, make_provenance, prepare_run_dir,
                        read_checkpoint, read_events, read_frames, read_timeseries,
                        write_checkpoint)
from dembond.io import checkpoint as checkpoint_module


def _awkward_floats(rng, shape):
    # Values whose short decimal forms would not round-trip: full-precision randoms and extremes.
    values = rng.standard_normal(shape) * 10.0 ** rng.integers(-300, 300, size=shape)
    values.flat[:4] = [np.nextafter(1.0, 2.0), 5e-324, -0.0, np.pi]
    return values


# --- atomic writes and checkpoints -------------------------------------------------------------

def test_checkpoint_round_trip_is_bit_exact(tmp_path):
    rng = np.random.default_rng(1)
    arrays = {
        "particles/position": _awkward_floats(rng, (50, 3)),
        "walls/position": rng.random((2, 3)),
        "bonds/i": np.arange(7, dtype=np.int64),
        "contacts/history": rng.random((0, 3)),
        "flags": np.array([True, False]),
    }
    attrs = {"step": 123456789012, "time": 0.1 + 0.2, "deck": "name: x\n", "bonded": True}
    path = tmp_path / "checkpoint.h5"
    write_checkpoint(path, arrays, attrs)
    got_arrays, got_attrs = read_checkpoint(path)

    assert set(got_arrays) == set(arrays)
    for name, array in arrays.items():
        assert got_arrays[name].dtype == array.dtype
        assert got_arrays[name].shape == array.shape
        assert got_arrays[name].tobytes() == array.tobytes()
    assert got_attrs == attrs
    assert [type(got_attrs[k]) for k in attrs] == [int, float, str, bool]


def test_checkpoint_survives_a_failed_rewrite(tmp_path, monkeypatch):
    path = tmp_path / "checkpoint.h5"
    write_checkpoint(path, {"x": np.arange(3.0)}, {"step": 1})

    original_file = h5py.File

    def file_killed_mid_write(name, mode="r", *args, **kwargs):
        f = original_file(name, mode, *args, **kwargs)
        if mode == "w":  # half the new checkpoint is on disk when the writer dies
            f.create_dataset("partial", data=np.zeros(10))
            f.close()
            raise RuntimeError("killed mid-write")
        return f

    monkeypatch.setattr(checkpoint_module.h5py, "File", file_killed_mid_write)
    with pytest.raises(RuntimeError, match="killed mid-write"):
        write_checkpoint(path, {"x": np.arange(5.0)}, {"step": 2})
    monkeypatch.undo()

    arrays, attrs = read_checkpoint(path)
    assert attrs == {"step": 1}
    np.testing.assert_array_equal(arrays["x"], np.arange(3.0))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.h5"]


def test_atomic_path_replaces_only_on_success(tmp_path):
    path = tmp_path / "f.txt"
    path.write_text("old")
    with pytest.raises(ValueError):
        with atomic_path(path) as tmp:
            assert tmp.parent == tmp_path and tmp.name == f".f.txt.tmp-{os.getpid()}"
            tmp.write_text("new")
            raise ValueError
    assert path.read_text() == "old"
    with atomic_path(path) as tmp:
        tmp.write_text("new")
    assert path.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


def test_read_checkpoint_rejects_missing_and_foreign_files(tmp_path):
    with pytest.raises(CheckpointError, match="does not exist"):
        read_checkpoint(tmp_path / "nope.h5")
    (tmp_path / "text.h5").write_text("not hdf5")
    with pytest.raises(CheckpointError, match="not a readable HDF5"):
        read_checkpoint(tmp_path / "text.h5")
    with h5py.File(tmp_path / "other.h5", "w") as f:
        f["x"] = 1
    with pytest.raises(CheckpointError, match="not a dembond checkpoint"):
        read_checkpoint(tmp_path / "other.h5")


# --- CSV writers -------------------------------------------------------------------------------

COLUMNS = ["time", "step", "kinetic_energy"]


def test_timeseries_floats_round_trip_exactly(tmp_path):
    values = _awkward_floats(np.random.default_rng(2), 40)
    with TimeseriesWriter(tmp_path / "ts.csv", COLUMNS) as w:
        for k, v in enumerate(values):
            w.write([k * 1e-7, np.int64(k), v])
    got = read_timeseries(tmp_path / "ts.csv")
    assert got["kinetic_energy"].tobytes() == values.tobytes()
    assert got["step"].dtype == np.int64
    assert (tmp_path / "ts.csv").read_text().splitlines()[2].split(",")[1] == "1"


def test_timeseries_resume_drops_rows_after_the_checkpoint(tmp_path):
    path = tmp_path / "ts.csv"
    w = TimeseriesWriter(path, COLUMNS)
    for step in range(0, 60, 10):
        w.write([step * 0.1, step, float(step)])
    w.close()
    with open(path, "a") as f:
        f.write("6.0,60,6")  # the killed run's half-written last line

    w = TimeseriesWriter(path, COLUMNS, resume_step=30)
    w.write([4.0, 40, -1.0])
    w.close()
    got = read_timeseries(path)
    np.testing.assert_array_equal(got["step"], [0, 10, 20, 30, 40])
    assert got["kinetic_energy"][-1] == -1.0


def test_timeseries_resume_refuses_a_different_header(tmp_path):
    TimeseriesWriter(tmp_path / "ts.csv", COLUMNS).close()
    with pytest.raises(ValueError, match="header"):
        TimeseriesWriter(tmp_path / "ts.csv", COLUMNS + ["extra"], resume_step=0)
    with pytest.raises(ValueError, match="time, step"):
        TimeseriesWriter(tmp_path / "other.csv", ["step", "time"])


def test_events_header_only_and_resume(tmp_path):
    path = tmp_path / "bonds_broken.csv"
    EventWriter(path).close()
    assert path.read_text() == "time,step,bond,i,j,mode,x,y,z,sigma,tau\n"

    w = EventWriter(path, resume_step=0)
    w.write(1e-6, 5, 3, 1, 2, "tensile", (0.1, 0.2, 0.3), 2.5e8, 1e7)
    w.write(2e-6, 9, 4, 2, 7, "shear", (0.0, 0.0, 0.0), 1e6, 3e8)
    w.close()
    w = EventWriter(path, resume_step=5)
    w.write(3e-6, 12, 6, 0, 1, "lost", (1.0, 1.0, 1.0), 0.0, 0.0)
    with pytest.raises(ValueError, match="mode"):
        w.write(3e-6, 12, 6, 0, 1, "melted", (1.0, 1.0, 1.0), 0.0, 0.0)
    w.close()
    got = read_events(path)
    np.testing.assert_array_equal(got["bond"], [3, 6])
    assert list(got["mode"]) == ["tensile", "lost"]
    assert got["sigma"][0] == 2.5e8


# --- results.h5 --------------------------------------------------------------------------------

N, M = 5, 3
OBSERVABLES = ["bonds_intact", "kinetic_energy"]


def _results(path, resume_step=None):
    return ResultsWriter(path, ids=np.arange(N), radius=np.full(N, 1e-3), observables=OBSERVABLES,
                         bond_i=np.array([0, 1, 2]), bond_j=np.array([1, 2, 3]),
                         resume_step=resume_step)


def _frame(writer, step):
    value = np.full((N, 3), float(step))
    writer.write_frame(step, step * 1e-6, value, value + 0.5, value - 0.5,
                       bond_state=np.array([0, 1, step % 4], dtype=np.int8))


def test_results_layout_matches_deck_md(tmp_path):
    path = tmp_path / "results.h5"
    w = _results(path)
    for step in (0, 10, 20):
        w.write_observables(step, step * 1e-6, [M, 0.1 * step])
        if step != 10:
            _frame(w, step)
    w.close()

    with h5py.File(path, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        assert f["h5md/creator"].attrs["name"] == "dembond"
        assert f["particles/all/radius"].shape == (N,)
        assert f["particles/all/id"].shape == (N,)
        for field in ("position", "velocity", "angular_velocity"):
            g = f[f"particles/all/{field}"]
            assert g["value"].shape == (2, N, 3)
            assert list(g["step"][()]) == [0, 20]
            assert g["time"].shape == (2,)
        assert f["bonds/i"].shape == f["bonds/j"].shape == (M,)
        assert f["bonds/state/value"].shape == (2, M) and f["bonds/state/value"].dtype == np.int8
        for column in OBSERVABLES:
            assert list(f[f"observables/{column}/step"][()]) == [0, 10, 20]
            assert f[f"observables/{column}/value"].shape == (3,)
    frames = read_frames(path)
    np.testing.assert_array_equal(frames["velocity"][1], np.full((N, 3), 20.5))
    np.testing.assert_array_equal(frames["observables"]["kinetic_energy"]["value"], [0.0, 1.0, 2.0])


def test_results_without_bonds_or_with_zero_bonds(tmp_path):
    plain = ResultsWriter(tmp_path / "a.h5", ids=np.arange(N), radius=np.ones(N), observables=[])
    plain.write_frame(0, 0.0, np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3)))
    plain.close()
    assert "bonds" not in read_frames(tmp_path / "a.h5")

    empty = ResultsWriter(tmp_path / "b.h5", ids=np.arange(N), radius=np.ones(N), observables=[],
                          bond_i=np.array([], int), bond_j=np.array([], int))
    empty.write_frame(0, 0.0, np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3)),
                      bond_state=np.array([], np.int8))
    empty.close()
    assert read_frames(tmp_path / "b.h5")["bond_state"].shape == (1, 0)


def test_results_resume_truncates_every_series(tmp_path):
    path = tmp_path / "results.h5"
    w = _results(path)
    for step in (0, 10, 20, 30):
        _frame(w, step)
        w.write_observables(step, step * 1e-6, [M, float(step)])
    w.flush()  # the killed run got as far as step 30; its checkpoint was at 20

    w = _results(path, resume_step=20)
    _frame(w, 40)
    w.write_observables(40, 4e-5, [M, 40.0])
    w.close()
    frames = read_frames(path)
    assert list(frames["step"]) == [0, 10, 20, 40]
    assert list(frames["bond_state_step"]) == [0, 10, 20, 40]
    assert frames["position"].shape == (4, N, 3)
    assert frames["position"][3, 0, 0] == 40.0
    assert list(frames["observables"]["kinetic_energy"]["value"]) == [0.0, 10.0, 20.0, 40.0]


def test_results_resume_ignores_unwritten_step_entries(tmp_path):
    path = tmp_path / "results.h5"
    w = _results(path)
    _frame(w, 0)
    with h5py.File(path, "a") as f:  # a kill right after growing `step`, before writing it
        f["particles/all/position/step"].resize(2, axis=0)
    _results(path, resume_step=100).close()
    assert list(read_frames(path)["step"]) == [0]


def test_xdmf_references_existing_datasets(tmp_path):
    path = tmp_path / "results.h5"
    w = _results(path)
    for step in (0, 10):
        _frame(w, step)
    w.close()

    root = ET.parse(tmp_path / "results.xdmf").getroot()
    assert root.tag == "Xdmf" and root.get("Version") == "3.0"
    collection = root.find("Domain/Grid")
    assert collection.get("CollectionType") == "Temporal"
    grids = collection.findall("Grid")
    assert [float(g.find("Time").get("Value")) for g in grids] == [0.0, 10 * 1e-6]
    with h5py.File(path, "r") as f:
        for k, grid in enumerate(grids):
            assert grid.find("Topology").get("TopologyType") == "Polyvertex"
            assert grid.find("Topology").get("NumberOfElements") == str(N)
            names = {a.get("Name") for a in grid.findall("Attribute")}
            assert names == {"radius", "id", "velocity", "angular_velocity"}
            for item in grid.iter("DataItem"):
                assert item.get("Format") == "HDF" and item.get("ItemType") is None  # no HyperSlab items
                file_name, dataset = item.text.split(":", 1)
                assert file_name == "results.h5"
                dims = tuple(int(d) for d in item.get("Dimensions").split())
                if "|" in dataset:  # one frame: file:/dataset|start:stride:count:dimensions
                    dataset, subset = dataset.split("|")
                    start, stride, count, whole = ([int(x) for x in part.split()] for part in subset.split(":"))
                    assert (start, stride, count) == ([k, 0, 0], [1, 1, 1], [1, N, 3])
                    assert f[dataset].shape == tuple(whole) and dims == (N, 3)
                else:
                    assert f[dataset].shape == dims


# --- run directory and provenance --------------------------------------------------------------

def test_run_dir_refuses_then_overwrites_only_its_own_files(tmp_path):
    out = tmp_path / "runs" / "x"
    prepare_run_dir(out, "deck: 1\n", "resolved: 1\n", {"seed": 3}, overwrite=False)
    assert (out / "deck.yaml").read_text() == "deck: 1\n"
    assert json.loads((out / "provenance.json").read_text()) == {"seed": 3}
    (out / "timeseries.csv").write_text("time,step\n")
    (out / "notes.txt").write_text("mine")
    (out / "paraview" / "bonds").mkdir(parents=True)
    for name in ("bonds.pvd", "bonds/frame_000000.vtp", "view.pvsm"):
        (out / "paraview" / name).write_text("x")

    with pytest.raises(RunDirExistsError) as error:
        prepare_run_dir(out, "deck: 2\n", "", {}, overwrite=False)
    assert str(error.value) == (
        f"run directory {out} already exists; use --overwrite to replace it or "
        f"'dembond resume {out}/checkpoint.h5' to continue it")

    prepare_run_dir(out, "deck: 2\n", "", {}, overwrite=True)
    assert (out / "deck.yaml").read_text() == "deck: 2\n"
    assert not (out / "timeseries.csv").exists()
    assert (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in (out / "paraview").rglob("*")) == ["bonds", "view.pvsm"]  # a user's state kept


def test_provenance_records_inputs_and_environment():
    p = make_provenance("name: x\n", 7, ["dembond", "run", "deck.yaml"])
    assert p["seed"] == 7 and p["argv"] == ["dembond", "run", "deck.yaml"]
    assert len(p["deck_sha256"]) == 64
    assert p["versions"]["numpy"] == np.__version__
    assert p["git_commit"] is None or len(p["git_commit"]) == 40
    json.dumps(p)


KILLED_WRITER = """
import sys
import numpy as np
from dembond.io import TimeseriesWriter, write_checkpoint
out = sys.argv[1]
ts = TimeseriesWriter(out + "/timeseries.csv", ["time", "step", "value"])
for step in range(1, 10**9):
    ts.write([step * 0.5, step, step / 3.0])
    if step % 50 == 0:  # the engine's protocol: flush every writer, then checkpoint
        ts.flush()
        write_checkpoint(out + "/checkpoint.h5", {"x": np.full(1000, step / 3.0)}, {"step": step})
        if step == 100:
            print("ready", flush=True)
"""


def test_sigkill_at_any_moment_loses_nothing_before_the_checkpoint(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    import dembond

    repo_root = os.path.dirname(os.path.dirname(dembond.__file__))
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(tmp_path)],
                            stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": repo_root})
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()

    arrays, attrs = read_checkpoint(tmp_path / "checkpoint.h5")
    step = attrs["step"]
    assert arrays["x"][0] == step / 3.0
    TimeseriesWriter(tmp_path / "timeseries.csv", ["time", "step", "value"],
                     resume_step=step).close()
    got = read_timeseries(tmp_path / "timeseries.csv")
    np.testing.assert_array_equal(got["step"], np.arange(1, step + 1))
    assert got["value"].tobytes() == (np.arange(1, step + 1) / 3.0).tobytes()


# --- the run lock ------------------------------------------------------------------------------

def test_run_lock_refuses_a_second_holder_naming_the_first(tmp_path):
    from dembond.io.lock import RunLock, RunLockedError

    run_dir = tmp_path / "runs" / "x"
    with RunLock(run_dir, command="dembond run x.yaml"):
        assert run_dir.is_dir()  # made by the lock, before anything else is written
        with pytest.raises(RunLockedError, match=rf"in use by process {os.getpid()} \(dembond run x\.yaml\)"):
            RunLock(run_dir, command="dembond resume").acquire()
    with RunLock(run_dir, command="dembond resume"):  # released on exit: the next writer gets it
        pass


def test_leftover_temp_files_are_removed(tmp_path):
    from dembond.io.atomic import remove_leftover_temps

    (tmp_path / ".checkpoint.h5.tmp-123").write_bytes(b"")
    (tmp_path / ".checkpoint.prev.h5.tmp-9").write_bytes(b"")
    (tmp_path / "checkpoint.h5").write_bytes(b"keep")
    removed = remove_leftover_temps(tmp_path)
    assert sorted(p.name for p in removed) == [".checkpoint.h5.tmp-123", ".checkpoint.prev.h5.tmp-9"]
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.h5"]
