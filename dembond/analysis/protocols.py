"""Engineering results of a run's test protocol (deck section `protocol`, dembond/deck/protocol.py).

Reads the run directory only. `analyze(run_dir, resolved, series, events)` returns a JSON-ready dict
for summary.json and writes the protocol's table into the run directory:

- ucs, tension, brazilian, bending: `stress_strain.csv` (time, strain, stress, broken_tensile,
  broken_shear, lost, force, displacement, load_force[, support_force]) and the peak stress, strain at
  peak, peak force, residual stress ratio and bonds broken at the peak; for ucs and tension also the
  Young's modulus fitted over the modulus window.
- impact: bonds broken by mode and as a fraction of those formed, kinetic energy before (maximum) and
  after (final) the impact, energy dissipated and released (ledger columns), fragments.
- fretting: `wear.csv` (cycle, time, detached, worn_volume, detached_in_cycle, worn_volume_in_cycle).

Sign conventions. `axis` is the direction the load body moves: into the specimen for ucs,
brazilian and bending, away from it for tension. The specimen pushes (or pulls) the load body back
against that direction, so the load force is F_load = -(f . axis), with f the force the particles
exert on the load wall (`<w>_f*`) or the total load on the group's particles from the rest
(`<g>_f*`); the support is loaded the other way, F_support = +(f . axis). Both are positive while the
specimen is loaded in the protocol's sense. With a support, F is their mean. The displacement is
u = (d_load - d_support) . axis, with d a wall's position minus its first row's, or a group's
prescribed velocity times time (a group moves rigidly from t = 0).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from dembond.deck.protocol import QUASI_STATIC, STRENGTH_NAMES, Protocol
from dembond.io.atomic import atomic_write_text
from dembond.io.timeseries import format_value
from dembond.analysis.values import json_number as _num

STRESS_STRAIN_FILE = "stress_strain.csv"
WEAR_FILE = "wear.csv"
RESULTS_FILE = "results.h5"
COUNT_COLUMNS = ("broken_tensile", "broken_shear", "lost")


class ProtocolAnalysisError(Exception):
    """The run directory lacks what the protocol's analysis needs (a column, results.h5, ...)."""


# ---- small helpers -----------------------------------------------------------------------------

def _write_csv(path: Path, header: list[str], columns: list) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in zip(*columns):
        writer.writerow([format_value(v.item() if isinstance(v, np.generic) else v) for v in row])
    atomic_write_text(path, buffer.getvalue())


def _column(series: dict, name: str) -> np.ndarray:
    if name not in series:
        raise ProtocolAnalysisError(f"timeseries.csv has no column '{name}'")
    return np.asarray(series[name], dtype=np.float64)


def _counts_at(series: dict, row: int) -> dict:
    return {c: (int(series[c][row]) if c in series else None) for c in COUNT_COLUMNS}


def _named(items, name):
    for item in items or []:
        if isinstance(item, dict) and item.get("name") == name:
            return item
    return None


def parse_protocol(resolved: dict) -> Protocol | None:
    """The resolved deck's protocol section as a model (defaults filled in), or None."""
    data = resolved.get("protocol")
    if data is None:
        return None
    try:
        return Protocol.model_validate(data)
    except Exception as err:  # pydantic.ValidationError: resolved.yaml edited by hand or a newer schema
        raise ProtocolAnalysisError(f"resolved.yaml: invalid protocol section: {err}") from None


# ---- kinematics of the load and support bodies -------------------------------------------------

def body_force_and_displacement(resolved: dict, series: dict, name: str, axis) -> tuple[np.ndarray, np.ndarray]:
    """(f . axis, d . axis) per row for the wall or prescribed group `name`: f is the force the
    particles exert on it, d its displacement since the first row (walls) or since t = 0 (groups)."""
    axis = np.asarray(axis, dtype=np.float64)
    time = _column(series, "time")
    force = np.stack([_column(series, f"{name}_f{c}") for c in "xyz"], axis=1) @ axis
    if _named(resolved.get("walls"), name) is not None:
        position = np.stack([_column(series, f"{name}_{c}") for c in "xyz"], axis=1)
        displacement = (position - position[0]) @ axis if len(time) else np.zeros(0)
        return force, displacement
    group = _named(resolved.get("groups"), name)
    if group is None:
        raise ProtocolAnalysisError(f"'{name}' is neither a wall nor a group of resolved.yaml")
    motion = group.get("motion")
    if motion == "fixed":
        velocity = np.zeros(3)
    elif isinstance(motion, dict) and "velocity" in motion:
        velocity = np.asarray(motion["velocity"], dtype=np.float64)
    else:
        raise ProtocolAnalysisError(f"group '{name}' has no prescribed motion: its displacement is unknown")
    return force, float(velocity @ axis) * time


def load_curve(protocol: Protocol, resolved: dict, series: dict) -> dict:
    """Force F (positive while loading), the load's and support's forces and displacement u."""
    f_load, d_load = body_force_and_displacement(resolved, series, protocol.load, protocol.axis)
    curve = {"load_force": 0.0 - f_load, "force": 0.0 - f_load, "displacement": d_load}
    if protocol.support is not None:
        f_support, d_support = body_force_and_displacement(resolved, series, protocol.support, protocol.axis)
        curve["support_force"] = f_support
        curve["force"] = 0.5 * (f_support - f_load)
        curve["displacement"] = d_load - d_support
    return curve


def stress_and_strain(protocol: Protocol, force: np.ndarray, displacement: np.ndarray):
    """The protocol's stress measure from the force and its strain measure from the displacement."""
    p = protocol
    if p.kind in ("ucs", "tension"):
        return force / p.area, displacement / p.length
    if p.kind == "brazilian":
        return 2.0 * force / (math.pi * p.diameter * p.thickness), displacement / p.diameter
    if p.kind == "bending":
        return 3.0 * force * p.span / (2.0 * p.width * p.height ** 2), displacement / p.span
    raise ValueError(f"no stress measure for a {p.kind} protocol")


def fit_modulus(strain: np.ndarray, stress: np.ndarray, peak_index: int, window) -> dict:
    """Least-squares line stress = E strain + c through the loading branch (rows up to the peak)
    whose stress lies within [lo, hi] * peak. E is None when fewer than two distinct strains qualify."""
    lo, hi = window
    peak = float(stress[peak_index])
    out = {"youngs_modulus": None, "window": [float(lo), float(hi)],
           "stress_range": [lo * peak, hi * peak], "strain_range": None, "points": 0,
           "r_squared": None, "intercept": None}
    if not peak > 0:
        return out
    e, s = strain[:peak_index + 1], stress[:peak_index + 1]
    chosen = (s >= lo * peak) & (s <= hi * peak)
    e, s = e[chosen], s[chosen]
    out["points"] = int(e.size)
    if e.size == 0:
        return out
    out["strain_range"] = [float(e.min()), float(e.max())]
    de = e - e.mean()
    sxx = float(de @ de)
    if e.size < 2 or sxx == 0.0:
        return out
    slope = float(de @ (s - s.mean())) / sxx
    intercept = float(s.mean() - slope * e.mean())
    residual = s - (slope * e + intercept)
    total = float(((s - s.mean()) ** 2).sum())
    out.update(youngs_modulus=slope, intercept=intercept,
               r_squared=(1.0 - float(residual @ residual) / total) if total > 0 else None)
    return out


# ---- the analyses ------------------------------------------------------------------------------

def _quasi_static(run_dir: Path, p: Protocol, resolved: dict, series: dict) -> dict:
    time = _column(series, "time")
    if time.size == 0:
        raise ProtocolAnalysisError("timeseries.csv has no rows")
    curve = load_curve(p, resolved, series)
    stress, strain = stress_and_strain(p, curve["force"], curve["displacement"])
    counts = {c: (np.asarray(series[c]) if c in series else np.zeros(time.size)) for c in COUNT_COLUMNS}

    header = ["time", "strain", "stress", *COUNT_COLUMNS, "force", "displacement", "load_force"]
    columns = [time, strain, stress, *(counts[c].astype(np.int64) for c in COUNT_COLUMNS),
               curve["force"], curve["displacement"], curve["load_force"]]
    if "support_force" in curve:
        header.append("support_force")
        columns.append(curve["support_force"])
    _write_csv(run_dir / STRESS_STRAIN_FILE, header, columns)

    peak = int(np.argmax(stress))
    peak_stress = float(stress[peak])
    out = {
        "kind": p.kind, "load": p.load, "support": p.support, "axis": list(p.axis),
        "strength": STRENGTH_NAMES[p.kind],
        "peak_stress": _num(peak_stress),
        "strain_at_peak": _num(strain[peak]),
        "time_at_peak": _num(time[peak]),
        "peak_force": _num(curve["force"][peak]),
        "displacement_at_peak": _num(curve["displacement"][peak]),
        "max_load_force": _num(np.max(curve["load_force"])),
        "max_support_force": _num(np.max(curve["support_force"])) if "support_force" in curve else None,
    }
    if p.kind in ("ucs", "tension"):
        fit = fit_modulus(strain, stress, peak, p.modulus_window)
        out["youngs_modulus"] = _num(fit.pop("youngs_modulus"))
        out["modulus_fit"] = {k: ([_num(x) for x in v] if isinstance(v, list) else _num(v)) for k, v in fit.items()}
    out.update({
        # The stress left at the end as a fraction of the peak (1.0: no softening seen).
        "post_peak_drop": _num(stress[-1] / peak_stress) if peak_stress > 0 else None,
        "peak_at_end": bool(peak == time.size - 1),
        "final_stress": _num(stress[-1]),
        "final_strain": _num(strain[-1]),
        "bonds_at_peak": _counts_at(series, peak),
        "bonds_final": _counts_at(series, -1),
        "files": [STRESS_STRAIN_FILE],
    })
    return out


def _bonds_formed(run_dir: Path, series: dict):
    info_path = run_dir / "run_info.json"
    if info_path.is_file():
        formed = json.loads(info_path.read_text(encoding="utf-8")).get("bonds_formed")
        if formed is not None:
            return int(formed)
    if series.get("time") is None or len(series["time"]) == 0:
        return None
    names = ("bonds_intact", *COUNT_COLUMNS)
    if not all(n in series for n in names):
        return None
    return int(sum(series[n][-1] for n in names))


def read_bond_list(run_dir: Path):
    """(radius [N], bond_i [M], bond_j [M]) from results.h5; bond arrays are None without bonds."""
    path = run_dir / RESULTS_FILE
    if not path.is_file():
        raise ProtocolAnalysisError(f"{path} is missing (the bond list and radii are read from it)")
    import h5py

    with h5py.File(path, "r") as f:
        radius = np.asarray(f["particles/all/radius"][()], dtype=np.float64)
        if "bonds/i" not in f:
            return radius, None, None
        return radius, np.asarray(f["bonds/i"][()], dtype=np.int64), np.asarray(f["bonds/j"][()], dtype=np.int64)


def bond_end_times(n_bonds: int, events) -> np.ndarray:
    """Time each bond broke or was lost (the first event naming it); inf while it is intact."""
    end = np.full(n_bonds, np.inf)
    if events and len(events.get("bond", ())):
        bond, time = np.asarray(events["bond"], dtype=np.int64), np.asarray(events["time"], dtype=np.float64)
        valid = (bond >= 0) & (bond < n_bonds)
        np.minimum.at(end, bond[valid], time[valid])
    return end


def components(n: int, bond_i: np.ndarray, bond_j: np.ndarray) -> np.ndarray:
    """Connected-component label of each of n particles over the given bonds (min-label propagation
    with pointer jumping; labels are the smallest particle id of each component)."""
    labels = np.arange(n, dtype=np.int64)
    if bond_i.size == 0:
        return labels
    while True:
        before = labels.copy()
        low = np.minimum(labels[bond_i], labels[bond_j])
        np.minimum.at(labels, bond_i, low)
        np.minimum.at(labels, bond_j, low)
        labels = labels[labels]
        if np.array_equal(labels, before):
            return labels


def fragments(radius: np.ndarray, bond_i: np.ndarray, bond_j: np.ndarray, intact: np.ndarray) -> dict:
    """Fragments: the groups of particles still joined by intact bonds (single particles apart)."""
    labels = components(radius.size, bond_i[intact], bond_j[intact])
    _, inverse, sizes = np.unique(labels, return_inverse=True, return_counts=True)
    volume = 4.0 / 3.0 * math.pi * radius ** 3
    fragment_volume = np.bincount(inverse, weights=volume)
    biggest = int(np.argmax(sizes))
    size_values, size_counts = np.unique(sizes, return_counts=True)
    return {
        "count": int(np.count_nonzero(sizes > 1)),
        "single_particles": int(np.count_nonzero(sizes == 1)),
        "largest": int(sizes[biggest]),
        "largest_volume_fraction": _num(fragment_volume[biggest] / volume.sum()) if volume.sum() > 0 else None,
        "sizes": [[int(s), int(c)] for s, c in zip(size_values, size_counts)],  # [particles, how many]
    }


def _impact(run_dir: Path, p: Protocol, resolved: dict, series: dict, events) -> dict:
    time = _column(series, "time")
    if time.size == 0:
        raise ProtocolAnalysisError("timeseries.csv has no rows")
    kinetic = _column(series, "kinetic_energy")
    at_max = int(np.argmax(kinetic))
    formed = _bonds_formed(run_dir, series)
    final = _counts_at(series, -1)
    broken = None if None in (final["broken_tensile"], final["broken_shear"]) else (
        final["broken_tensile"] + final["broken_shear"])
    out = {
        "kind": p.kind, "load": p.load,
        "bonds_formed": formed, **final,
        "broken_fraction": _num(broken / formed) if formed and broken is not None else None,
        "lost_fraction": _num(final["lost"] / formed) if formed and final["lost"] is not None else None,
        "kinetic_energy_max": _num(kinetic[at_max]),
        "time_of_kinetic_energy_max": _num(time[at_max]),
        "kinetic_energy_final": _num(kinetic[-1]),
        "kinetic_energy_ratio": _num(kinetic[-1] / kinetic[at_max]) if kinetic[at_max] > 0 else None,
    }
    for term in ("dissipated_energy", "released_energy"):
        values = series.get(term)
        if values is not None and len(values):
            out[term] = _num(values[-1])
            out[term.replace("_energy", "_since_kinetic_max")] = _num(values[-1] - values[at_max])
        else:
            out[term] = out[term.replace("_energy", "_since_kinetic_max")] = None
    if p.load is not None and all(f"{p.load}_f{c}" in series for c in "xyz"):
        force = np.stack([series[f"{p.load}_f{c}"] for c in "xyz"], axis=1)
        out["peak_force"] = _num(np.max(np.linalg.norm(force, axis=1)))
        out["time_of_peak_force"] = _num(time[int(np.argmax(np.linalg.norm(force, axis=1)))])
    out["fragments"] = None
    if (run_dir / RESULTS_FILE).is_file():
        radius, bond_i, bond_j = read_bond_list(run_dir)
        if bond_i is not None:
            out["fragments"] = fragments(radius, bond_i, bond_j, np.isinf(bond_end_times(bond_i.size, events)))
    return out


def detachment_times(n_particles: int, bond_i: np.ndarray, bond_j: np.ndarray, events) -> np.ndarray:
    """When each particle lost its last bond (all its bonds broken or lost); inf while one holds and
    for particles that never had a bond."""
    end = bond_end_times(bond_i.size, events)
    detach = np.full(n_particles, -np.inf)
    np.maximum.at(detach, bond_i, end)
    np.maximum.at(detach, bond_j, end)
    detach[detach == -np.inf] = np.inf  # no bond at all: never counted as worn off
    return detach


def _fretting(run_dir: Path, p: Protocol, resolved: dict, series: dict, events) -> dict:
    time = _column(series, "time")
    if time.size == 0:
        raise ProtocolAnalysisError("timeseries.csv has no rows")
    walls = [w for w in resolved.get("walls") or [] if isinstance(w, dict)]
    oscillating = [w for w in walls if isinstance(w.get("motion"), dict) and "oscillate" in w["motion"]]
    wall = _named(walls, p.load) if p.load is not None else (oscillating[0] if len(oscillating) == 1 else None)
    if wall is None or wall not in oscillating:
        raise ProtocolAnalysisError("a fretting protocol needs an oscillating wall (protocol.load)")
    frequency = float(wall["motion"]["oscillate"]["frequency"])
    t_end = float(time[-1])
    cycles = t_end * frequency

    radius, bond_i, bond_j = read_bond_list(run_dir)
    if bond_i is None:
        bond_i = bond_j = np.zeros(0, dtype=np.int64)
    detach = detachment_times(radius.size, bond_i, bond_j, events)
    volume = 4.0 / 3.0 * math.pi * radius ** 3

    # The run ends at the first step at or after time.end, up to one step past the last full cycle:
    # that is not a cycle of its own.
    info = run_dir / "run_info.json"
    step = (json.loads(info.read_text(encoding="utf-8")).get("dt") or 0.0) * frequency if info.is_file() else 0.0
    slack = max(1e-9, step)  # in cycles
    full = int(math.floor(cycles + slack))
    ends = [k / frequency for k in range(1, full + 1)]
    numbers = list(range(1, full + 1))
    if cycles - full > slack:  # the run ended during a cycle: a last, partial row
        ends.append(t_end)
        numbers.append(full + 1)
    elif ends:  # the last cycle's row counts up to the run's last step
        ends[-1] = max(ends[-1], t_end)
    ends = np.asarray(ends, dtype=np.float64)
    tolerance = 1e-9 / frequency
    detached = np.array([np.count_nonzero(detach <= t + tolerance) for t in ends], dtype=np.int64)
    worn = np.array([volume[detach <= t + tolerance].sum() for t in ends], dtype=np.float64)
    _write_csv(run_dir / WEAR_FILE,
               ["cycle", "time", "detached", "worn_volume", "detached_in_cycle", "worn_volume_in_cycle"],
               [numbers, ends, detached, worn, np.diff(detached, prepend=0), np.diff(worn, prepend=0.0)])

    final = detach <= t_end + tolerance
    total = float(volume[final].sum())
    return {
        "kind": p.kind, "load": wall["name"], "frequency": _num(frequency), "cycles": _num(cycles),
        "bonds_formed": int(bond_i.size), **_counts_at(series, -1),
        "detached_particles": int(np.count_nonzero(final)),
        "worn_volume": _num(total),
        "worn_volume_per_cycle": _num(total / cycles) if cycles > 0 else None,
        "files": [WEAR_FILE],
    }


def analyze(run_dir, resolved: dict, series: dict, events=None) -> dict:
    """The protocol's engineering results (and its CSV in run_dir); {} when the deck has none."""
    run_dir = Path(run_dir)
    p = parse_protocol(resolved)
    if p is None:
        return {}
    if p.kind in QUASI_STATIC:
        return _quasi_static(run_dir, p, resolved, series)
    if p.kind == "impact":
        return _impact(run_dir, p, resolved, series, events)
    if p.kind == "fretting":
        return _fretting(run_dir, p, resolved, series, events)
    raise ProtocolAnalysisError(f"no analysis for protocol kind '{p.kind}'")
