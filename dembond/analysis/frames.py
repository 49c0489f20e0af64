"""A run's frames read back from its directory, with the fields the pictures show.

results.h5 holds what the run recorded (engine/frames.py); this module derives the rest per frame:
displacement, each particle's intact bonds, damage and fragment, the bonds' stresses and
utilisation (MODEL.md section 4), and the crack points of bonds_broken.csv up to the frame. Every
series is matched to the frame by step, so a run resumed from an older results.h5 (whose newer
series start late) and a run whose bonds formed during the run read the same way: a field a frame
lacks is left out.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import h5py
import numpy as np
import yaml

from dembond.analysis.protocols import components
from dembond.io.events import read_events
from dembond.io.results import BOND_STATE_CODES, PARTICLES

RESULTS_FILE = "results.h5"
EVENTS_FILE = "bonds_broken.csv"
INTACT = BOND_STATE_CODES["intact"]


NO_EVENTS = {"step": np.zeros(0, np.int64), "bond": np.zeros(0, np.int64), "i": np.zeros(0, np.int64),
             "j": np.zeros(0, np.int64), "mode": np.zeros(0, str), "time": np.zeros(0), "x": np.zeros(0),
             "y": np.zeros(0), "z": np.zeros(0), "sigma": np.zeros(0), "tau": np.zeros(0)}


class NoFrames(Exception):
    """The run directory has no results.h5 or no frames in it."""


def fragment_ids(n: int, bond_i: np.ndarray, bond_j: np.ndarray) -> np.ndarray:
    """Fragment of each particle: the connected components of the given (intact) bonds, numbered
    by size, largest 0; equal sizes in the order of their smallest particle id."""
    labels = components(n, bond_i, bond_j)  # each component's smallest particle id
    sizes = np.bincount(labels, minlength=n)
    roots = np.unique(labels)
    rank = np.empty(n, np.int64)
    rank[roots[np.lexsort((roots, -sizes[roots]))]] = np.arange(roots.size)
    return rank[labels]


def damage(n: int, bond_i: np.ndarray, bond_j: np.ndarray, intact: np.ndarray) -> np.ndarray:
    """Fraction of each particle's bonds that are no longer intact (broken or lost); 0 without bonds."""
    formed = np.bincount(bond_i, minlength=n) + np.bincount(bond_j, minlength=n)
    gone = np.bincount(bond_i[~intact], minlength=n) + np.bincount(bond_j[~intact], minlength=n)
    return np.divide(gone, formed, out=np.zeros(n), where=formed > 0)


def bond_stresses(normal_force, shear_force, twisting_moment, bending_moment, radius):
    """(sigma, tau) of MODEL.md section 4: sigma = -F_n/A + 2|M_b| R_B/J, tau = |F_s|/A + |M_n| R_B/J,
    with A = pi R_B^2 and J = pi R_B^4 / 2."""
    area = math.pi * radius ** 2
    polar = 0.5 * area * radius ** 2
    sigma = -normal_force / area + 2.0 * np.linalg.norm(bending_moment, axis=1) * radius / polar
    tau = np.linalg.norm(shear_force, axis=1) / area + np.abs(twisting_moment) * radius / polar
    return sigma, tau


def _resolved(run_dir: Path) -> dict:
    path = run_dir / "resolved.yaml"
    return (yaml.safe_load(path.read_text(encoding="utf-8")) or {}) if path.is_file() else {}


def _resolved_walls(resolved: dict) -> list[dict]:
    """Wall shapes from resolved.yaml, for a results.h5 written before it recorded them."""
    walls = resolved.get("walls") or []
    shapes = []
    for w in walls:
        for shape, axis_key in (("plane", "normal"), ("sphere", None), ("cylinder", "axis")):
            if w.get(shape):
                g = w[shape]
                shapes.append(dict(name=w["name"], shape=shape, axis=np.asarray(g.get(axis_key, (0, 0, 0)), float),
                                   radius=float(g.get("radius", 0.0)), length=float(g.get("length", 0.0))))
    return shapes


class RunFrames:
    """Frames of one run directory; use as a context manager (it keeps results.h5 open)."""

    def __init__(self, run_dir):
        self.run_dir = Path(run_dir)
        path = self.run_dir / RESULTS_FILE
        if not path.is_file():
            raise NoFrames(f"{self.run_dir} has no {RESULTS_FILE}")
        self.f = h5py.File(path, "r")
        self._steps = {}  # series name -> its steps, read once
        p = self.f[PARTICLES]
        self.steps = p["position/step"][()]
        self.times = p["position/time"][()]
        self.radius = p["radius"][()]
        self.ids = p["id"][()]
        self.n = self.radius.shape[0]
        self.static = {name: p[name][()] for name in ("material", "group") if name in p}
        self.names = {name: json.loads(p[name].attrs["names"]) for name in self.static}
        self.bond_i = self.f["bonds/i"][()] if "bonds/i" in self.f else None
        self.bond_j = self.f["bonds/j"][()] if "bonds/j" in self.f else None
        self.bond_static = {name: self.f[f"bonds/{name}"][()] for name in ("radius", "normal_strength",
                                                                           "shear_strength")
                            if f"bonds/{name}" in self.f}
        resolved = _resolved(self.run_dir)
        self.has_bonds = self.bond_i is not None or resolved.get("bonds") is not None  # or will have
        self.walls = self._wall_shapes(resolved)
        self._origin = self._at(f"{PARTICLES}/position", 0)
        events_path = self.run_dir / EVENTS_FILE
        self.events = read_events(events_path) if events_path.is_file() else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self.f.close()

    def __len__(self):
        return int(self.steps.shape[0])

    def _wall_shapes(self, resolved: dict) -> list[dict]:
        if "walls/shape" not in self.f:
            return _resolved_walls(resolved)
        g = self.f["walls"]
        return [dict(name=name, shape=shape, axis=axis, radius=float(radius), length=float(length))
                for name, shape, axis, radius, length in zip(g["name"].asstr()[()], g["shape"].asstr()[()],
                                                             g["axis"][()], g["radius"][()], g["length"][()])]

    def _at(self, group: str, step: int):
        """The value of series `group` at `step`, or None when it has none there."""
        if group not in self.f:
            return None
        if group not in self._steps:
            self._steps[group] = self.f[f"{group}/step"][()]
        steps = self._steps[group]
        k = int(np.searchsorted(steps, step))
        return self.f[f"{group}/value"][k] if k < steps.shape[0] and steps[k] == step else None

    def bond_state(self, k: int):
        """The bonds' state codes at frame k; None before the bonds formed or without bonds."""
        return None if self.bond_i is None else self._at("bonds/state", int(self.steps[k]))

    def particles(self, k: int) -> dict:
        """Per-particle fields at frame k (name -> [N] or [N, 3])."""
        step = int(self.steps[k])
        out = {name: self._at(f"{PARTICLES}/{name}", step)
               for name in ("position", "velocity", "angular_velocity", "force", "torque", "contacts")}
        out = {name: value for name, value in out.items() if value is not None}
        out["id"], out["radius"] = self.ids, self.radius
        if self._origin is not None:
            out["displacement"] = out["position"] - self._origin
        out.update(self.static)
        state = self.bond_state(k)
        if state is not None:
            intact = state == INTACT
            out["bonds"] = (np.bincount(self.bond_i[intact], minlength=self.n)
                            + np.bincount(self.bond_j[intact], minlength=self.n)).astype(np.int32)
            out["damage"] = damage(self.n, self.bond_i, self.bond_j, intact)
            out["fragment"] = fragment_ids(self.n, self.bond_i[intact], self.bond_j[intact])
        else:
            out["bonds"] = np.zeros(self.n, np.int32)
            out["damage"] = np.zeros(self.n)
            out["fragment"] = fragment_ids(self.n, np.zeros(0, np.int64), np.zeros(0, np.int64))
        return out

    def bonds(self, k: int, position: np.ndarray) -> dict | None:
        """The intact bonds at frame k: `i`, `j` and per-bond fields; None before they formed."""
        state = self.bond_state(k)
        if state is None:
            return None
        step = int(self.steps[k])
        keep = np.flatnonzero(state == INTACT)
        i, j = self.bond_i[keep], self.bond_j[keep]
        out = {"i": i, "j": j, "bond": keep, "state": state[keep],
               "length": np.linalg.norm(position[j] - position[i], axis=1)}
        loads = {name: self._at(f"bonds/{name}", step)
                 for name in ("normal_force", "shear_force", "twisting_moment", "bending_moment")}
        if any(value is None for value in loads.values()):
            return out
        fn, fs, mn, mb = (loads[name][keep] for name in ("normal_force", "shear_force", "twisting_moment",
                                                          "bending_moment"))
        out.update(normal_force=fn, shear_force=np.linalg.norm(fs, axis=1), twisting_moment=np.abs(mn),
                   bending_moment=np.linalg.norm(mb, axis=1))
        if "radius" in self.bond_static:
            sigma, tau = bond_stresses(fn, fs, mn, mb, self.bond_static["radius"][keep])
            out.update(normal_stress=sigma, shear_stress=tau)
            if "normal_strength" in self.bond_static:
                out["utilisation"] = np.maximum(sigma / self.bond_static["normal_strength"][keep],
                                                tau / self.bond_static["shear_strength"][keep])
        return out

    def cracks(self, k: int) -> dict:
        """The break and loss events up to frame k: `position` [E, 3] and per-event fields."""
        step = int(self.steps[k])
        e = self.events if self.events is not None else NO_EVENTS
        upto = e["step"] <= step
        mode = np.array([BOND_STATE_CODES[m] for m in e["mode"][upto]], np.int8)
        out = {"position": np.stack([e["x"][upto], e["y"][upto], e["z"][upto]], axis=1), "mode": mode}
        out.update({name: e[name][upto] for name in ("time", "step", "bond", "i", "j", "sigma", "tau")})
        return out

    def wall_state(self, k: int) -> list[dict]:
        """Each wall's shape with its position, force and moment at frame k (None where unknown)."""
        step = int(self.steps[k])
        series = {name: self._at(f"walls/{name}", step) for name in ("position", "force", "moment")}
        out = []
        for w, wall in enumerate(self.walls):
            state = dict(wall, index=w)
            for name, value in series.items():
                state[name] = value[w] if value is not None else self._observed(wall["name"], name, step)
            out.append(state)
        return out

    def _observed(self, wall: str, name: str, step: int):
        """A wall's position or force from the observables (older results.h5), None without a sample."""
        prefix = {"position": "", "force": "f"}.get(name)
        if prefix is None:
            return None
        values = [self._at(f"observables/{wall}_{prefix}{c}", step) for c in "xyz"]
        return None if any(v is None for v in values) else np.array(values, dtype=np.float64)
