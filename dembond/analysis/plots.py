"""PNG plots of a summarized run (`dembond summarize RUN --plots`): matplotlib, Agg canvas, optional.

matplotlib is an optional extra (`pip install dembond[plots]`); nothing here imports it at module
load. Plots are drawn on Figure objects with the Agg canvas (no pyplot, no display, no global
state) and written atomically:

- stress_strain.png: the protocol's stress [MPa] against strain (stress_strain.csv), peak marked,
  the modulus fit over its window drawn for ucs/tension;
- bonds_broken.png (runs with bonds): cumulative bonds broken by mode (tensile, shear, lost)
  against strain when the run has a stress-strain table, against time otherwise;
- energy.png: the energy ledger terms (MODEL.md section 9) that are not zero throughout, and their
  balance, against time, the legend beside the axes;
- wear.png (fretting): detached particles and worn volume per cycle (wear.csv);
- specimen.png: section views of the specimen, damage, fragments and breaks (analysis/specimen.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dembond.analysis.specimen import write_specimen_picture
from dembond.io.atomic import atomic_path
from dembond.io.timeseries import read_csv_columns, read_timeseries

INSTALL_HINT = "pip install dembond[plots]"
MPA = 1.0e6
LEDGER = ("kinetic_energy", "gravitational_energy", "contact_energy", "bond_energy", "dissipated_energy",
          "released_energy", "work_in", "energy_balance")


class PlotsUnavailable(Exception):
    """matplotlib is not installed."""


def require_matplotlib():
    """The Figure and Agg canvas classes; PlotsUnavailable (naming the extra) without matplotlib."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise PlotsUnavailable(f"--plots needs matplotlib, which is not installed: {INSTALL_HINT}") from None
    return Figure, FigureCanvasAgg


def _table(path: Path) -> dict | None:
    if not path.is_file():
        return None
    columns = read_csv_columns(path)
    return {name: np.array([float(v) if v != "" else np.nan for v in values]) for name, values in columns.items()}


def _save(fig, canvas_class, path: Path) -> Path:
    canvas_class(fig)
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    return path


def energy_terms(series: dict) -> list[str]:
    """The ledger columns energy.png draws: the balance, and the terms that are not zero throughout
    (no gravity, no bonds, nothing driven: a flat zero line only hides the others)."""
    return [t for t in LEDGER if t in series and (t == "energy_balance" or np.any(series[t] != 0.0))]


def write_plots(run_dir, summary: dict | None = None) -> list[Path]:
    """Write the PNGs that the run's outputs support into run_dir; return their paths."""
    Figure, Canvas = require_matplotlib()
    run_dir = Path(run_dir)
    series = read_timeseries(run_dir / "timeseries.csv")
    protocol = (summary or {}).get("protocol") or {}
    kind = protocol.get("kind")
    written = []

    # Only this summary's protocol decides which tables are current (an older one may linger).
    files = protocol.get("files") or []
    table = _table(run_dir / "stress_strain.csv") if "stress_strain.csv" in files else None
    if table is not None and not table["strain"].size:
        table = None
    if table is not None:
        fig = Figure(figsize=(6.4, 4.8))
        ax = fig.add_subplot()
        stress = table["stress"] / MPA
        ax.plot(table["strain"], stress, lw=1.2, label=kind or "stress")
        peak = int(np.nanargmax(stress))
        ax.plot(table["strain"][peak], stress[peak], "o", color="C3", label=f"peak {stress[peak]:.4g} MPa")
        fit = protocol.get("modulus_fit") or {}
        modulus = protocol.get("youngs_modulus")
        if modulus is not None and fit.get("strain_range"):
            e = np.linspace(*fit["strain_range"], 20)
            ax.plot(e, (modulus * e + (fit.get("intercept") or 0.0)) / MPA, "--", color="C2",
                    label=f"E = {modulus / 1e9:.4g} GPa (R² {fit.get('r_squared') or float('nan'):.4f})")
        ax.set_xlabel("strain" if kind in ("ucs", "tension") else
                      f"displacement / {'D' if kind == 'brazilian' else 'span'}")
        ax.set_ylabel({"brazilian": "indirect tensile stress 2F/(πDt) [MPa]",
                       "bending": "flexural stress 3FL/(2bh²) [MPa]"}.get(kind, "stress [MPa]"))
        ax.grid(alpha=0.3)
        ax.legend()
        written.append(_save(fig, Canvas, run_dir / "stress_strain.png"))

    source = table if table is not None else series
    counts = [c for c in ("broken_tensile", "broken_shear", "lost") if c in source]
    bonded = ((summary or {}).get("bonds") or {}).get("formed") or any(np.any(source[c] != 0) for c in counts)
    if counts and source["time"].size and bonded:  # a run without bonds: no flat zero lines
        fig = Figure(figsize=(6.4, 4.8))
        ax = fig.add_subplot()
        x = source["strain"] if source is table else source["time"]
        for name in counts:
            ax.step(x, source[name], where="post", label=name.replace("_", " "))
        ax.set_xlabel("strain" if source is table else "time [s]")
        ax.set_ylabel("bonds")
        ax.grid(alpha=0.3)
        ax.legend()
        written.append(_save(fig, Canvas, run_dir / "bonds_broken.png"))

    terms = energy_terms(series)
    if len(terms) > 1 and series["time"].size:
        fig = Figure(figsize=(8.0, 4.8))
        ax = fig.add_subplot()
        for term in terms:
            ax.plot(series["time"], series[term], lw=2.0 if term == "energy_balance" else 1.2,
                    ls="--" if term == "energy_balance" else "-", label=term.replace("_", " "))
        ax.set_xlabel("time [s]")
        ax.set_ylabel("energy [J]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
        written.append(_save(fig, Canvas, run_dir / "energy.png"))

    wear = _table(run_dir / "wear.csv") if "wear.csv" in files else None
    if wear is not None and wear["cycle"].size:
        from matplotlib.ticker import MaxNLocator

        fig = Figure(figsize=(6.4, 4.8))
        ax = fig.add_subplot()
        worn = ax.plot(wear["cycle"], wear["worn_volume"] * 1e9, "o-", label="worn volume")
        ax.set_xlabel("cycle")
        ax.set_ylabel("worn volume [mm³]")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # whole cycles
        other = ax.twinx()
        detached = other.plot(wear["cycle"], wear["detached"], "s--", color="C1", label="detached particles")
        other.set_ylabel("detached particles")
        ax.grid(alpha=0.3)
        ax.legend(handles=worn + detached, loc="upper left")
        written.append(_save(fig, Canvas, run_dir / "wear.png"))

    specimen = write_specimen_picture(run_dir, Figure, Canvas, _save)
    if specimen is not None:
        written.append(specimen)
    return written
