"""ParaView files of a run, made from its directory (docs/visualisation.md).

RUN/paraview/<kind>.pvd is a time collection over RUN/paraview/<kind>/frame_<k>.vtp, k the frame's
index in results.h5, for the kinds
- particles: one vertex per particle with its fields (analysis/frames.py RunFrames.particles);
- bonds: one line per intact bond between its particles' centres, with its loads and stresses;
- cracks: one vertex per break or loss up to the frame, where it happened (bonds_broken.csv);
- walls: each wall's surface (analysis/wall_surfaces.py) with its index, force and moment.
The run writes them at each checkpoint (output.paraview); `dembond export` writes them again.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dembond.analysis.frames import NoFrames, RunFrames
from dembond.analysis.wall_surfaces import drawing_box, wall_surface
from dembond.io.vtk import write_collection, write_polydata

PARAVIEW_DIR = "paraview"
PARTICLE_FIELDS = ("id", "radius", "velocity", "angular_velocity", "force", "torque", "displacement", "material",
                   "group", "contacts", "bonds", "damage", "fragment")


def frame_file(kind: str, k: int) -> str:
    return f"{kind}/frame_{k:06d}.vtp"


def kinds_of(frames: RunFrames) -> tuple[str, ...]:
    """The kinds a run has: no bonds or cracks without bonds, no walls without walls."""
    kinds = ["particles"]
    if frames.has_bonds:
        kinds += ["bonds", "cracks"]
    if frames.walls:
        kinds.append("walls")
    return tuple(kinds)


def _walls_polydata(walls: list[dict], box) -> tuple[np.ndarray, np.ndarray, dict]:
    points, triangles, owner = [], [], []
    placed = [w for w in walls if w["position"] is not None]
    for wall in placed:
        p, t = wall_surface(wall, wall["position"], box)
        triangles.append(t + sum(len(q) for q in points))
        points.append(p)
        owner.append(np.full(len(t), len(owner)))
    if not placed:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), {}
    owner = np.concatenate(owner)
    data = {"wall": np.array([w["index"] for w in placed], np.int32)[owner]}
    for name in ("force", "moment"):
        if all(w[name] is not None for w in placed):
            data[name] = np.array([w[name] for w in placed], np.float64)[owner]
    return np.concatenate(points), np.concatenate(triangles), data


def write_frame_files(frames: RunFrames, k: int, out_dir: Path, kinds) -> None:
    p = frames.particles(k)
    position = p["position"]
    n = position.shape[0]
    write_polydata(out_dir / frame_file("particles", k), position, ("Verts", np.arange(n)[:, None]),
                   point_data={name: p[name] for name in PARTICLE_FIELDS if name in p})
    if "bonds" in kinds:
        bonds = frames.bonds(k, position) or {"i": np.zeros(0, np.int64), "j": np.zeros(0, np.int64)}
        write_polydata(out_dir / frame_file("bonds", k), position, ("Lines", np.stack([bonds["i"], bonds["j"]], 1)),
                       cell_data={name: v for name, v in bonds.items() if name not in ("i", "j")})
    if "cracks" in kinds:
        cracks = frames.cracks(k)
        write_polydata(out_dir / frame_file("cracks", k), cracks["position"],
                       ("Verts", np.arange(cracks["position"].shape[0])[:, None]),
                       point_data={name: v for name, v in cracks.items() if name != "position"})
    if "walls" in kinds:
        points, triangles, data = _walls_polydata(frames.wall_state(k), drawing_box(position, p["radius"]))
        write_polydata(out_dir / frame_file("walls", k), points, ("Polys", triangles), cell_data=data)


def _write_collections(frames: RunFrames, out_dir: Path, kinds, listed) -> list[Path]:
    """One .pvd per kind over the listed frames that have that kind's file."""
    return [write_collection(out_dir / f"{kind}.pvd",
                             [(frames.times[k], frame_file(kind, k)) for k in listed
                              if (out_dir / frame_file(kind, k)).is_file()])
            for kind in kinds]


def _prepare(out_dir: Path, kinds) -> None:
    for kind in kinds:
        (out_dir / kind).mkdir(parents=True, exist_ok=True)


def export_run(run_dir, out_dir=None, frames: slice = slice(None), echo=None) -> list[Path]:
    """Write the ParaView files of the selected frames (a slice of results.h5's frames) into out_dir
    (default RUN/paraview); the collections list exactly those frames. Returns the .pvd paths."""
    run_dir = Path(run_dir)
    out_dir = Path(out_dir) if out_dir is not None else run_dir / PARAVIEW_DIR
    with RunFrames(run_dir) as run:
        chosen = range(len(run))[frames]
        if not chosen:
            raise NoFrames(f"{run_dir / 'results.h5'} has {len(run)} frames and none selected"
                           + ("" if len(run) else " (output.frames_every 0 writes none)"))
        kinds = kinds_of(run)
        _prepare(out_dir, kinds)
        for k in chosen:
            write_frame_files(run, k, out_dir, kinds)
            if echo is not None:
                echo(f"frame {k} (t = {run.times[k]:.6g} s)")
        return _write_collections(run, out_dir, kinds, chosen)


def export_new_frames(run_dir, after_step: int) -> list[Path]:
    """During a run: the files of the frames after `after_step`, and collections over every frame
    whose files exist (a run resumed from before the ParaView files were written lists only its own)."""
    run_dir = Path(run_dir)
    out_dir = run_dir / PARAVIEW_DIR
    with RunFrames(run_dir) as run:
        kinds = kinds_of(run)
        _prepare(out_dir, kinds)
        for k in np.flatnonzero(run.steps > after_step):
            write_frame_files(run, int(k), out_dir, kinds)
        return _write_collections(run, out_dir, kinds, range(len(run)))
