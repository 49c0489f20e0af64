"""results.h5: frames and observables in an H5MD-style layout (DECK.md), plus a results.xdmf sidecar.

The HDF5 file is opened only for the moment of each append and closed again, so a SIGKILL between
writes always leaves a complete, closed file. Within an append `step` is extended last, and unwritten
`step` entries read as a huge fill value: on resume the `step` datasets alone decide what is kept.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import h5py
import numpy as np

from dembond import __version__
from dembond.io.atomic import atomic_write_text
from dembond.io.hdf5 import h5_file, require_free_space

PARTICLES = "particles/all"
FRAME_FIELDS = ("position", "velocity", "angular_velocity")
BOND_STATE = "bonds/state"
BOND_STATE_CODES = {"intact": 0, "tensile": 1, "shear": 2, "lost": 3}
_UNWRITTEN_STEP = np.iinfo(np.int64).max
# Chunks of about 64 KiB (at most 1024 frames): small files stay small, big frames one per chunk.
_CHUNK_BYTES = 1 << 16
_MAX_FRAMES_PER_CHUNK = 1024


def _frames_per_chunk(bytes_per_frame: int) -> int:
    return min(_MAX_FRAMES_PER_CHUNK, max(1, _CHUNK_BYTES // max(1, bytes_per_frame)))


def _require_series(f: h5py.File, group: str, frame_shape: tuple[int, ...], dtype) -> None:
    """Create `group/{step,time,value}` (value [frame, *frame_shape]) if missing."""
    if group in f:
        return
    g = f.create_group(group)
    series_chunk = (_frames_per_chunk(8),)
    g.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64,
                     chunks=series_chunk, fillvalue=_UNWRITTEN_STEP)
    g.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=series_chunk)
    bytes_per_frame = int(np.prod(frame_shape, dtype=np.int64)) * np.dtype(dtype).itemsize
    # HDF5 chunks need positive sizes, so an empty frame (no bonds) still gets a 1-wide chunk.
    chunk = (_frames_per_chunk(bytes_per_frame), *(max(1, n) for n in frame_shape))
    maxshape = (None, *(n if n > 0 else None for n in frame_shape))
    g.create_dataset("value", shape=(0, *frame_shape), maxshape=maxshape, dtype=dtype, chunks=chunk)


def _append(g: h5py.Group, steps: Sequence[int], times: Sequence[float], values: np.ndarray) -> None:
    n0, k = g["step"].shape[0], len(steps)
    for name, data in (("value", values), ("time", times), ("step", steps)):
        dataset = g[name]
        dataset.resize(n0 + k, axis=0)
        dataset[n0:n0 + k] = data


def _truncate(g: h5py.Group, resume_step: int) -> None:
    steps = g["step"][()]
    after = np.nonzero(steps > resume_step)[0]
    keep = int(after[0]) if after.size else steps.shape[0]
    for name in ("step", "time", "value"):
        g[name].resize(keep, axis=0)


def _series_groups(f: h5py.File) -> list[str]:
    found = []

    def visit(name: str, node) -> None:
        if isinstance(node, h5py.Group) and {"step", "time", "value"} <= set(node.keys()):
            found.append(name)

    f.visititems(visit)
    return found


class ResultsWriter:
    """results.h5 for one run; `observables` are the timeseries columns after time and step."""

    def __init__(self, path: str | os.PathLike, *, ids: np.ndarray, radius: np.ndarray,
                 observables: Sequence[str], bond_i: np.ndarray | None = None,
                 bond_j: np.ndarray | None = None, resume_step: int | None = None,
                 frame_resume_step: int | None = None):
        """resume_step: keep the observables up to this step; frame_resume_step (default the same):
        keep the frames up to this one."""
        self.path = Path(path)
        self.xdmf_path = self.path.with_suffix(".xdmf")
        self.n_particles = len(radius)
        self.observables = list(observables)
        clash = {"time", "step"} & set(self.observables)
        if clash:
            raise ValueError(f"observables are the columns after time and step; drop {sorted(clash)}")
        self.has_bonds = bond_i is not None
        self.n_bonds = len(bond_i) if self.has_bonds else 0
        self._pending: list[tuple[int, float, Sequence[float]]] = []
        if resume_step is None:
            self._create(np.asarray(ids), np.asarray(radius), bond_i, bond_j)
        else:
            self._resume(resume_step, resume_step if frame_resume_step is None else frame_resume_step)
        self._write_xdmf()

    def _create(self, ids, radius, bond_i, bond_j) -> None:
        require_free_space(self.path, 16 * self.n_particles)
        with h5_file(self.path, "w") as f:
            f.create_group("h5md").attrs["version"] = np.array([1, 1], dtype=np.int32)
            creator = f.create_group("h5md/creator")
            creator.attrs["name"] = "dembond"
            creator.attrs["version"] = __version__
            f.create_dataset(f"{PARTICLES}/id", data=ids.astype(np.int64))
            f.create_dataset(f"{PARTICLES}/radius", data=radius.astype(np.float64))
            if self.has_bonds:
                f.create_dataset("bonds/i", data=np.asarray(bond_i, dtype=np.int64))
                f.create_dataset("bonds/j", data=np.asarray(bond_j, dtype=np.int64))
            self._require_layout(f)

    def _require_layout(self, f: h5py.File) -> None:
        for field in FRAME_FIELDS:
            _require_series(f, f"{PARTICLES}/{field}", (self.n_particles, 3), np.float64)
        if self.has_bonds:
            _require_series(f, BOND_STATE, (self.n_bonds,), np.int8)
        for column in self.observables:
            _require_series(f, f"observables/{column}", (), np.float64)

    def _resume(self, resume_step: int, frame_resume_step: int) -> None:
        if not self.path.is_file():
            raise ValueError(f"{self.path} is missing")
        try:
            f = h5py.File(self.path, "a")
        except OSError as err:
            if getattr(err, "errno", None) is not None:
                raise
            raise ValueError(f"{self.path} is not a readable HDF5 file ({err})") from None
        f.close()
        with h5_file(self.path, "a") as f:
            if f"{PARTICLES}/radius" not in f:
                raise ValueError(f"{self.path} holds no {PARTICLES}/radius: not the results of this run")
            stored = f[f"{PARTICLES}/radius"].shape[0]
            if stored != self.n_particles:
                raise ValueError(f"cannot resume {self.path}: it holds {stored} particles, "
                                 f"the run has {self.n_particles}")
            if not self.has_bonds:  # bonds formed after the checkpoint resumed from: they form again
                if "bonds" in f:
                    del f["bonds"]
            for group in _series_groups(f):
                _truncate(f[group], resume_step if group.startswith("observables/") else frame_resume_step)
            self._require_layout(f)

    def add_bonds(self, bond_i: np.ndarray, bond_j: np.ndarray) -> None:
        """Bonds formed during the run (formation_time > 0): /bonds/{i,j} and, from the next frame
        on, /bonds/state."""
        self.has_bonds = True
        self.n_bonds = len(bond_i)
        require_free_space(self.path, 17 * self.n_bonds)
        with h5_file(self.path, "a") as f:
            f.create_dataset("bonds/i", data=np.asarray(bond_i, dtype=np.int64))
            f.create_dataset("bonds/j", data=np.asarray(bond_j, dtype=np.int64))
            self._require_layout(f)

    def add_static(self, datasets: dict) -> None:
        """Fixed datasets, name -> (array, attributes), each written once: those already in the file
        (a resumed run) are kept. Object arrays are stored as strings."""
        with h5py.File(self.path, "a") as f:
            for name, (data, attrs) in datasets.items():
                if name in f:
                    continue
                data = np.asarray(data)
                if data.dtype == object:
                    data = data.astype(h5py.string_dtype())
                f.create_dataset(name, data=data).attrs.update(attrs)

    def write_frame(self, step: int, time: float, position: np.ndarray, velocity: np.ndarray,
                    angular_velocity: np.ndarray, bond_state: np.ndarray | None = None,
                    extra: dict | None = None) -> None:
        """Append one snapshot (and any buffered observables); bond_state uses BOND_STATE_CODES.

        extra: more per-frame series, name -> value (engine/frames.py), each a `{step,time,value}`
        group made at its first frame: a run resumed from an older file starts them late, and readers
        match frames by step (analysis/frames.py)."""
        if self.has_bonds and bond_state is None:
            raise ValueError("this run has bonds: write_frame needs bond_state")
        require_free_space(self.path, 72 * self.n_particles + self.n_bonds)
        with h5_file(self.path, "a") as f:
            for field, data in zip(FRAME_FIELDS, (position, velocity, angular_velocity)):
                _append(f[f"{PARTICLES}/{field}"], [step], [time],
                        np.asarray(data, dtype=np.float64)[None])
            if self.has_bonds:
                _append(f[BOND_STATE], [step], [time], np.asarray(bond_state, dtype=np.int8)[None])
            for name, data in (extra or {}).items():
                data = np.asarray(data)
                _require_series(f, name, data.shape, data.dtype)
                _append(f[name], [step], [time], data[None])
            self._append_pending(f)

    def write_observables(self, step: int, time: float, values: Sequence[float]) -> None:
        """Buffer one sample (same order as `observables`); it reaches the file at the next flush."""
        if len(values) != len(self.observables):
            raise ValueError(f"got {len(values)} observable values for {len(self.observables)} columns")
        self._pending.append((int(step), float(time), [float(v) for v in values]))

    def _append_pending(self, f: h5py.File) -> None:
        if not self._pending:
            return
        steps = [s for s, _, _ in self._pending]
        times = [t for _, t, _ in self._pending]
        table = np.array([v for _, _, v in self._pending], dtype=np.float64)
        for k, column in enumerate(self.observables):
            _append(f[f"observables/{column}"], steps, times, table[:, k])
        self._pending.clear()

    def flush(self) -> None:
        """Put every buffered sample on disk, leave the file closed and bring results.xdmf up to date.

        The sidecar lists every frame, so it is rewritten here rather than per frame.
        """
        require_free_space(self.path, 8 * len(self._pending) * len(self.observables))
        with h5_file(self.path, "a") as f:
            self._append_pending(f)
            f.flush()
        self._write_xdmf()

    def close(self) -> None:
        self.flush()

    def _write_xdmf(self) -> None:
        with h5py.File(self.path, "r") as f:
            times = f[f"{PARTICLES}/position/time"][()]
        atomic_write_text(self.xdmf_path, xdmf_text(self.path.name, self.n_particles, times))


def _frame_item(h5_name: str, dataset: str, frame: int, n_frames: int, n: int) -> str:
    """Frame `frame` of a [frames, n, 3] dataset, in the HDF controller's own subset syntax
    (file:/dataset|start:stride:count:dimensions), which ParaView's default XDMF reader (Xdmf3ReaderS)
    reads; it skips a HyperSlab DataItem ("unrecognized array type") and shows no points."""
    return (f'<DataItem Dimensions="{n} 3" NumberType="Float" Precision="8" Format="HDF">'
            f'{h5_name}:/{dataset}|{frame} 0 0:1 1 1:1 {n} 3:{n_frames} {n} 3</DataItem>')


def xdmf_text(h5_name: str, n: int, times: np.ndarray) -> str:
    """XDMF 3: a temporal collection with one Polyvertex grid per frame, pointing into the h5 file."""
    n_frames = len(times)
    # One vertex cell per particle (without cells ParaView draws nothing): the ids are 0..N-1 in order.
    vertices = (f'<DataItem Dimensions="{n}" NumberType="Int" Precision="8" Format="HDF">'
                f'{h5_name}:/{PARTICLES}/id</DataItem>')
    grids = []
    for k, t in enumerate(times):
        vectors = "".join(
            f'<Attribute Name="{field}" AttributeType="Vector" Center="Node">'
            f'{_frame_item(h5_name, f"{PARTICLES}/{field}/value", k, n_frames, n)}</Attribute>'
            for field in FRAME_FIELDS[1:])
        grids.append(
            f'<Grid Name="frame_{k}" GridType="Uniform"><Time Value="{float(t)!r}"/>'
            f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}" NodesPerElement="1">{vertices}</Topology>'
            f'<Geometry GeometryType="XYZ">'
            f'{_frame_item(h5_name, f"{PARTICLES}/position/value", k, n_frames, n)}</Geometry>'
            f'<Attribute Name="radius" AttributeType="Scalar" Center="Node">'
            f'<DataItem Dimensions="{n}" NumberType="Float" Precision="8" Format="HDF">'
            f'{h5_name}:/{PARTICLES}/radius</DataItem></Attribute>'
            f'<Attribute Name="id" AttributeType="Scalar" Center="Node">'
            f'<DataItem Dimensions="{n}" NumberType="Int" Precision="8" Format="HDF">'
            f'{h5_name}:/{PARTICLES}/id</DataItem></Attribute>'
            f'{vectors}</Grid>')
    body = "\n".join(grids)
    return ('<?xml version="1.0" ?>\n<Xdmf Version="3.0">\n<Domain>\n'
            '<Grid Name="particles" GridType="Collection" CollectionType="Temporal">\n'
            f'{body}\n</Grid>\n</Domain>\n</Xdmf>\n')


def read_frames(path: str | os.PathLike) -> dict:
    """Everything in results.h5 as numpy arrays: frames keyed by field, observables nested."""
    with h5py.File(path, "r") as f:
        p = f[PARTICLES]
        out = {"step": p["position/step"][()], "time": p["position/time"][()],
               "id": p["id"][()], "radius": p["radius"][()]}
        for field in FRAME_FIELDS:
            out[field] = p[f"{field}/value"][()]
        if "bonds" in f:
            out["bond_i"], out["bond_j"] = f["bonds/i"][()], f["bonds/j"][()]
            out["bond_state"] = f[f"{BOND_STATE}/value"][()]
            out["bond_state_step"] = f[f"{BOND_STATE}/step"][()]
        out["observables"] = {
            name: {key: g[key][()] for key in ("step", "time", "value")}
            for name, g in f.get("observables", {}).items()}
    return out
