"""Decks for the verification cases, and the two ways a case runs one through the engine.

A deck is a plain dict in the format of DECK.md, written to a YAML file and loaded with
`load_deck`, exactly as `dembond run` reads a user's deck. Then either

- `build(...)`: `build_system` + `initialise`, and the case advances the System itself
  (`System.run(n)`, the jitted chunks a run uses) to sample the state between steps, or
- `run(...)`: the whole `dembond run` path (run directory, `start_run`, outputs, summary), and the
  case reads the run's files (timeseries.csv, bonds_broken.csv, summary.json, stress_strain.csv).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import yaml

ZERO = (0.0, 0.0, 0.0)


def _plain(x):
    """numpy scalars and arrays as YAML-safe floats and lists."""
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    return x


def sphere(position, radius, velocity=ZERO, angular_velocity=ZERO, force=ZERO, torque=ZERO):
    return {"position": list(position), "radius": radius, "velocity": list(velocity),
            "angular_velocity": list(angular_velocity), "force": list(force), "torque": list(torque)}


def interaction(a, b, restitution, friction, rolling_friction=0.0):
    return {"materials": [a, b], "restitution": restitution, "friction": friction,
            "rolling_friction": rolling_friction}


def deck(name, materials, interactions, spheres=None, particles=None, bonds=None, walls=None, groups=None,
         dt="auto", end=1.0, **sections):
    """A deck dict. spheres: {material: [sphere(...), ...]} as `list` sources (in that order), or
    particles: the `particles` list itself. Further top-level sections as keyword arguments."""
    out = {"name": name, "materials": materials, "interactions": interactions}
    if particles is None:
        particles = [{"material": m, "list": items} for m, items in spheres.items()]
    out["particles"] = particles
    if bonds is not None:
        out["bonds"] = bonds
    if walls:
        out["walls"] = walls
    if groups:
        out["groups"] = groups
    time = {"end": end, "dt": dt}
    time.update(sections.pop("time", {}))
    out["time"] = time
    out.update(sections)
    return _plain(out)


def write(deck_dict, directory: Path, name=None) -> Path:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{name or deck_dict['name']}.yaml"
    path.write_text(yaml.safe_dump(deck_dict, sort_keys=False), encoding="utf-8")
    return path


def build(deck_dict, directory: Path, name=None):
    """(system, scene) of a deck, loads at t = 0 computed (System.initialise)."""
    from dembond.deck import load_deck
    from dembond.engine.setup import build_system

    system, scene = build_system(load_deck(write(deck_dict, directory, name)))
    system.initialise()
    return system, scene


def run(deck_dict, directory: Path, name=None):
    """Run a deck as `dembond run` does, in directory/<name>/; returns (run_dir, summary dict)."""
    from dembond.deck import load_deck, resolved_yaml
    from dembond.engine.run import start_run
    from dembond.io.provenance import make_provenance
    from dembond.io.rundir import prepare_run_dir

    name = name or deck_dict["name"]
    run_dir = (Path(directory) / name).resolve()
    deck_dict = dict(deck_dict)
    deck_dict["output"] = dict(deck_dict.get("output", {}), dir=str(run_dir))
    path = write(deck_dict, directory, name)
    text = path.read_text(encoding="utf-8")
    loaded = load_deck(path)
    resolved = resolved_yaml(loaded)
    prepare_run_dir(loaded.output.dir, text, resolved, make_provenance(text, loaded.seed, ["dembond", "verify"]),
                    True)
    # warnings go to run.log and run_info.json; the verify table is the user-facing output here
    with contextlib.redirect_stderr(io.StringIO()):
        start_run(loaded, text, resolved, run_dir, quiet=True)
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    return run_dir, summary


def timeseries(run_dir: Path):
    from dembond.io.timeseries import read_timeseries

    return {k: np.asarray(v, float) for k, v in read_timeseries(Path(run_dir) / "timeseries.csv").items()}


def break_events(run_dir: Path):
    """Rows of bonds_broken.csv as dicts (strings as written)."""
    import csv

    path = Path(run_dir) / "bonds_broken.csv"
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def step_through_contact(system, overlap_of, probes, max_steps):
    """Advance one step at a time from before first touch until the contact has opened again.

    overlap_of(system) -> overlap; probes: {name: f(system)} sampled after every step (and at
    t = 0). Returns (t, overlap, {name: array}). Stops at the first step after the contact whose
    overlap is <= 0: with no other load acting the velocities are final from then on."""
    t, overlap = [system.time], [overlap_of(system)]
    if overlap[0] >= 0.0:
        raise RuntimeError("the bodies must start apart")
    rec = {name: [f(system)] for name, f in probes.items()}
    touched = False
    for _ in range(max_steps):
        system.run(1)
        t.append(system.time)
        overlap.append(overlap_of(system))
        for name, f in probes.items():
            rec[name].append(f(system))
        if overlap[-1] > 0.0:
            touched = True
        elif touched:
            break
    else:
        raise RuntimeError(f"contact not over after {max_steps} steps (touched: {touched})")
    return np.array(t), np.array(overlap), {k: np.array(v) for k, v in rec.items()}


def contact_duration(t, overlap):
    """Time between the zero crossings of the overlap, linearly interpolated between steps."""
    inside = np.flatnonzero(overlap > 0.0)
    a, b = inside[0], inside[-1]
    if not (a >= 1 and b + 1 < len(t) and np.all(overlap[a:b + 1] > 0.0)):
        raise RuntimeError("one contact expected")
    t_in = t[a - 1] + (t[a] - t[a - 1]) * (-overlap[a - 1]) / (overlap[a] - overlap[a - 1])
    t_out = t[b] + (t[b + 1] - t[b]) * overlap[b] / (overlap[b] - overlap[b + 1])
    return t_out - t_in


def zero_crossings(t, y):
    """Times where y changes sign (linear interpolation)."""
    t, y = np.asarray(t), np.asarray(y)
    k = np.nonzero(y[:-1] * y[1:] < 0)[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def period_from_crossings(t, y):
    c = zero_crossings(t, y)
    if c.shape[0] < 5:
        return math.nan, c.shape[0]
    return 2.0 * (c[-1] - c[0]) / (c.shape[0] - 1), c.shape[0]
