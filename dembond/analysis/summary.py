"""A run's key numbers, read from its directory only (never the live engine): summary.json / .csv."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np
import yaml

from dembond.io.atomic import atomic_write_text
from dembond.io.events import read_events
from dembond.io.timeseries import read_timeseries
from dembond.analysis.values import json_number as _number


BALANCE_FLAG = 0.01  # relative energy-balance drift above which the summary warns (engine/drift.py)


class SummaryError(Exception):
    """The directory is not a dembond run directory."""


def _load_json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}


def _load_yaml(path: Path) -> dict:
    return (yaml.safe_load(path.read_text(encoding="utf-8")) or {}) if path.is_file() else {}


def _last(series: dict, column: str):
    values = series.get(column)
    return _number(values[-1]) if values is not None and values.size else None


def _last_count(series: dict, column: str) -> int | None:
    value = _last(series, column)
    return None if value is None else int(value)


def _reduce(series: dict, column: str, how):
    values = series.get(column)
    return _number(how(values)) if values is not None and values.size else None


def _wall_summary(series: dict, wall: str) -> dict:
    force_columns = [f"{wall}_f{c}" for c in "xyz"]
    position_columns = [f"{wall}_{c}" for c in "xyz"]
    has_rows = series["step"].size > 0
    summary = {"peak_force": None, "peak_fx": None, "peak_fy": None, "peak_fz": None,
               "final_position": None}
    if has_rows and all(c in series for c in force_columns):
        forces = np.stack([series[c] for c in force_columns], axis=1)
        summary["peak_force"] = _number(np.max(np.linalg.norm(forces, axis=1)))
        for axis, column in zip("xyz", force_columns):
            summary[f"peak_f{axis}"] = _number(np.max(np.abs(series[column])))
    if has_rows and all(c in series for c in position_columns):
        summary["final_position"] = [_last(series, c) for c in position_columns]
    return summary


def summarize_run(run_dir: str | os.PathLike) -> dict:
    run_dir = Path(run_dir)
    for required in ("run_info.json", "timeseries.csv"):
        if not (run_dir / required).is_file():
            raise SummaryError(f"{run_dir} is not a dembond run directory (no {required})")
    try:
        return _summarize(run_dir)
    except (OSError, ValueError, yaml.YAMLError) as err:
        raise SummaryError(f"cannot summarize {run_dir}: {err}") from None


def _summarize(run_dir: Path) -> dict:
    info = _load_json(run_dir / "run_info.json")
    provenance = _load_json(run_dir / "provenance.json")
    resolved = _load_yaml(run_dir / "resolved.yaml")
    series = read_timeseries(run_dir / "timeseries.csv")

    steps, stepping = info.get("steps"), info.get("stepping_time_s")
    n_particles = info.get("n_particles")
    rate = (n_particles * steps / stepping) if (steps is not None and n_particles is not None
                                               and stepping) else None
    walls = [w["name"] for w in resolved.get("walls") or [] if isinstance(w, dict) and "name" in w]
    seed = provenance.get("seed", resolved.get("seed"))
    summary = {
        "name": resolved.get("name"),
        "status": info.get("status"),
        "steps": _number(steps),
        "simulated_time": _number(info.get("time")),
        "dt": _number(info.get("dt")),
        "dt_source": info.get("dt_source"),
        "rayleigh_time": _number(info.get("rayleigh_time")),
        "bond_limit": _number(info.get("bond_limit")),
        "stop_reason": info.get("stop_reason"),
        "warnings": info.get("warnings", []),  # e.g. too few steps per Hertz contact (engine/stability.py)
        "wall_time_s": _number(info.get("wall_time_s")),
        "particle_steps_per_s": _number(rate),
        "particles": _number(n_particles),
        "mean_coordination": _reduce(series, "coordination", np.mean),
        "final_coordination": _last(series, "coordination"),
        "kinetic_energy_final": _last(series, "kinetic_energy"),
        "kinetic_energy_max": _reduce(series, "kinetic_energy", np.max),
        "walls": {wall: _wall_summary(series, wall) for wall in walls},
        "energy": _energy_summary(series),
        "bonds": {
            "formed": info.get("bonds_formed"),
            "first_break_time": _first_break_time(run_dir / "bonds_broken.csv"),
            "intact_final": _last_count(series, "bonds_intact"),
            "broken_tensile": _last_count(series, "broken_tensile"),
            "broken_shear": _last_count(series, "broken_shear"),
            "lost": _last_count(series, "lost"),
        },
        "code_version": provenance.get("dembond_version"),
        "git_commit": provenance.get("git_commit"),
        "seed": _number(seed),
    }
    if resolved.get("protocol") is not None:
        summary["protocol"] = _protocol_summary(run_dir, resolved, series)
    return summary


def _protocol_summary(run_dir: Path, resolved: dict, series: dict) -> dict:
    """The deck's test protocol analysed (dembond/analysis/protocols.py, which also writes its CSV).

    A failure of this analysis never costs the rest of the summary (it runs at the end of every
    run): it is reported as protocol.error instead."""
    from dembond.analysis.protocols import analyze

    kind = resolved["protocol"].get("kind") if isinstance(resolved["protocol"], dict) else None
    try:
        events_path = run_dir / "bonds_broken.csv"
        events = read_events(events_path) if events_path.is_file() else None
        return analyze(run_dir, resolved, series, events)
    except Exception as err:  # noqa: BLE001 - reported in the summary, see the docstring
        return {"kind": kind, "error": f"{type(err).__name__}: {err}"}


ENERGY_TERMS = ("kinetic_energy", "gravitational_energy", "contact_energy", "bond_energy", "dissipated_energy",
                "released_energy", "work_in")


def _energy_summary(series) -> dict:
    """Final ledger terms (MODEL.md section 9) and how far their balance drifted over the run,
    absolute and relative to the largest term seen."""
    if "energy_balance" not in series or len(series["energy_balance"]) == 0:
        return {}
    out = {term: _last(series, term) for term in ENERGY_TERMS if term in series}
    balance = series["energy_balance"]
    drift = float(np.max(np.abs(balance - balance[0])))
    scale = max(float(np.max(np.abs(series[t]))) for t in ENERGY_TERMS if t in series)
    out["balance_drift"] = _number(drift)
    relative = drift / scale if scale > 0 else None
    out["balance_drift_relative"] = _number(relative)
    out["balance_warning"] = (
        f"the energy balance drifted by {100 * relative:.3g} % of the largest energy term (over "
        f"{100 * BALANCE_FLAG:g} %): the integration created or lost energy, so the results are suspect; run "
        f"again with a smaller time.dt (or dt: auto)") if relative is not None and relative > BALANCE_FLAG else None
    return out


def _first_break_time(path: Path):
    """Time of the first tensile or shear break (losses are not breaks); None without one."""
    if not path.is_file():
        return None
    events = read_events(path)
    broken = [t for t, mode in zip(events["time"], events["mode"]) if mode in ("tensile", "shear")]
    return _number(min(broken)) if broken else None


def flatten(summary: dict, prefix: str = "") -> dict:
    """Nested dicts become dotted keys (walls.top.peak_force); lists stay values."""
    flat = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, f"{name}."))
        else:
            flat[name] = value
    return flat


def _csv_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return json.dumps(value)
    return str(value)


def write_summary(run_dir: str | os.PathLike, summary: dict) -> None:
    run_dir = Path(run_dir)
    atomic_write_text(run_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["key", "value"])
    writer.writerows([key, _csv_cell(value)] for key, value in flatten(summary).items())
    atomic_write_text(run_dir / "summary.csv", buffer.getvalue())


# SI units of the summary's quantities, by the last part of their dotted key (counts, names and
# flags have none); the first matching rule wins.
_UNIT_RULES = (
    (("particle_steps_per_s",), "1/s"),
    (("wall_time_s", "dt", "rayleigh_time", "bond_limit", "simulated_time"), "s"),
    (("_relative", "_ratio", "_fraction", "r_squared", "post_peak_drop", "coordination", "strain",
      "strain_at_peak", "final_strain", "strain_range"), "-"),
    (("_time", "time_at_peak", "time_of_kinetic_energy_max"), "s"),
    (("_energy", "work_in", "balance_drift", "kinetic_energy_max", "kinetic_energy_final"), "J"),
    (("force", "_fx", "_fy", "_fz"), "N"),
    (("final_position", "displacement_at_peak", "displacement"), "m"),
    (("stress", "youngs_modulus", "stress_range", "intercept"), "Pa"),
    (("frequency",), "Hz"),
    (("worn_volume", "worn_volume_per_cycle"), "m^3"),
)


def unit_of(key: str) -> str:
    """The SI unit of a flattened summary key ('' for counts, names and flags)."""
    last = key.rsplit(".", 1)[-1]
    for endings, unit in _UNIT_RULES:
        if any(last == e or (e.startswith("_") and last.endswith(e)) or last.endswith("_" + e) for e in endings):
            return unit
    return ""


def _display(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list):
        return "[" + ", ".join(_display(v) for v in value) + "]"
    return str(value)


def format_summary_table(summary: dict) -> str:
    """One line per quantity: key, value and its SI unit in brackets."""
    flat = flatten(summary)
    width = max((len(key) for key in flat), default=0)
    lines = []
    for key, value in flat.items():
        unit = unit_of(key) if value is not None and not isinstance(value, (str, bool)) else ""
        lines.append(f"{key:<{width}}  {_display(value)}" + (f" [{unit}]" if unit else ""))
    return "\n".join(lines)
