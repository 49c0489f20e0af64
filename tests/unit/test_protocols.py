"""Test protocols (deck section `protocol`): validation, and the engineering results that
`dembond summarize` derives from run directories written by hand (no simulation)."""

import csv
import json
import math
import sys
import textwrap

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dembond.analysis import summarize_run, write_summary
from dembond.analysis.protocols import analyze, components, fit_modulus
from dembond.cli import main
from dembond.deck import DeckError, load_deck, resolved_yaml
from dembond.io.events import EVENT_COLUMNS, read_events
from dembond.io.timeseries import read_timeseries

E = 7.3e9
AREA, LENGTH = 3.1e-4, 0.02
COUNTS = ("broken_tensile", "broken_shear", "lost")


# ---- run directories written by hand -----------------------------------------------------------

def _write_run(run_dir, resolved, columns, events=(), bonds=None, radius=None):
    """A run directory: resolved.yaml, run_info.json, timeseries.csv from {column: values},
    bonds_broken.csv from event rows and, given radius, results.h5 with the bond list."""
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "resolved.yaml").write_text(yaml.safe_dump(resolved, sort_keys=False))
    n = len(columns["time"])
    info = {"status": "finished", "steps": n, "time": float(columns["time"][-1])}
    (run_dir / "run_info.json").write_text(json.dumps(info))
    base = {"step": np.arange(n), "bonds_intact": np.zeros(n), "kinetic_energy": np.zeros(n),
            "coordination": np.zeros(n), "contacts": np.zeros(n), **{c: np.zeros(n) for c in COUNTS}}
    table = {"time": columns["time"], **base, **columns}
    names = list(table)
    with open(run_dir / "timeseries.csv", "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(names)
        for k in range(n):
            writer.writerow([repr(float(table[c][k])) if c not in ("step", *COUNTS, "bonds_intact")
                             else str(int(table[c][k])) for c in names])
    with open(run_dir / "bonds_broken.csv", "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(EVENT_COLUMNS)
        for step, (time, bond, i, j, mode) in enumerate(events):
            writer.writerow([repr(time), step, bond, i, j, mode, 0.0, 0.0, 0.0, 0.0, 0.0])
    if radius is not None:
        with h5py.File(run_dir / "results.h5", "w") as f:
            f["particles/all/radius"] = np.asarray(radius, dtype=np.float64)
            f["particles/all/id"] = np.arange(len(radius))
            if bonds is not None:
                f["bonds/i"] = np.array([b[0] for b in bonds], dtype=np.int64)
                f["bonds/j"] = np.array([b[1] for b in bonds], dtype=np.int64)
    return run_dir


def _analyze(run_dir):
    resolved = yaml.safe_load((run_dir / "resolved.yaml").read_text())
    return analyze(run_dir, resolved, read_timeseries(run_dir / "timeseries.csv"),
                   read_events(run_dir / "bonds_broken.csv"))


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(v) for v in row] for row in rows[1:]])


def _wall(name, z, fz):
    return {f"{name}_x": np.zeros_like(z), f"{name}_y": np.zeros_like(z), f"{name}_z": z,
            f"{name}_fx": np.zeros_like(z), f"{name}_fy": np.zeros_like(z), f"{name}_fz": fz}


PLATENS = [
    {"name": "bottom", "material": "steel", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]},
     "motion": {"velocity": [0, 0, 0.002], "start": 0.0}},
    {"name": "top", "material": "steel", "plane": {"point": [0, 0, LENGTH], "normal": [0, 0, -1]},
     "motion": {"velocity": [0, 0, -0.01], "start": 0.0}},
]


def _ucs_curve(n_load=41, n_drop=30):
    """Strain rising linearly to 1e-3 (stress E * strain), then falling on a softening branch that
    crosses the modulus window at another slope (including it would spoil E)."""
    strain = np.concatenate([np.linspace(0.0, 1.0e-3, n_load), 1.0e-3 + np.linspace(0, 4e-4, n_drop + 1)[1:]])
    stress = np.where(np.arange(strain.size) < n_load, E * strain, 0.0)
    stress[n_load:] = E * 1.0e-3 * np.linspace(1.0, 0.05, n_drop + 1)[1:]
    return strain, stress, n_load - 1


def _ucs_run(tmp_path, protocol_extra=None, support=True):
    strain, stress, peak = _ucs_curve()
    shortening = strain * LENGTH
    # The top moves down 5 times faster than the bottom rises: u = d_top - d_bottom along -z.
    z_top, z_bottom = LENGTH - shortening * 5 / 6, shortening / 6
    force = stress * AREA
    n = strain.size
    columns = {"time": np.linspace(0, 1e-2, n),
               **_wall("bottom", z_bottom, -force), **_wall("top", z_top, force),
               "broken_tensile": np.minimum(np.arange(n) // 10, 99), "broken_shear": np.arange(n) // 20}
    protocol = {"kind": "ucs", "load": "top", "axis": [0, 0, -1], "length": LENGTH, "area": AREA,
                **({"support": "bottom"} if support else {}), **(protocol_extra or {})}
    resolved = {"name": "ucs", "walls": PLATENS, "protocol": protocol}
    return _write_run(tmp_path / "run", resolved, columns), columns, peak


# ---- ucs, tension, brazilian, bending ----------------------------------------------------------

def test_ucs_modulus_peak_and_table(tmp_path):
    run_dir, columns, peak = _ucs_run(tmp_path)
    r = _analyze(run_dir)
    assert r["kind"] == "ucs" and r["strength"] == "uniaxial compressive strength"
    assert r["youngs_modulus"] == pytest.approx(E, rel=1e-9)
    assert r["modulus_fit"]["window"] == [0.1, 0.5]
    assert r["modulus_fit"]["r_squared"] == pytest.approx(1.0, abs=1e-12)
    peak_force = columns["top_fz"][peak]
    assert r["peak_force"] == peak_force and r["peak_stress"] == peak_force / AREA
    shortening = (columns["bottom_z"][peak] - columns["bottom_z"][0]) - (columns["top_z"][peak] - columns["top_z"][0])
    assert r["strain_at_peak"] == pytest.approx(shortening / LENGTH, rel=1e-15)
    assert r["strain_at_peak"] == pytest.approx(1.0e-3, rel=1e-12)
    assert r["time_at_peak"] == columns["time"][peak]
    assert r["post_peak_drop"] == pytest.approx(0.05, rel=1e-12) and r["peak_at_end"] is False
    assert r["bonds_at_peak"] == {"broken_tensile": peak // 10, "broken_shear": peak // 20, "lost": 0}
    assert r["max_support_force"] == pytest.approx(r["max_load_force"])

    header, rows = _read_csv(run_dir / "stress_strain.csv")
    assert header[:6] == ["time", "strain", "stress", "broken_tensile", "broken_shear", "lost"]
    assert "support_force" in header and rows.shape[0] == columns["time"].size
    assert rows[peak, 2] == r["peak_stress"] and rows[peak, 3] == peak // 10
    assert np.all(rows[:, header.index("force")] >= 0.0)


def test_modulus_window_selects_the_loading_branch_only(tmp_path):
    # A toe of slope E/4 up to 1/7 of the peak, then slope E, then a softening branch through the
    # same stresses: [0.3, 0.9] sees only slope E; the default [0.1, 0.5] straddles the toe.
    e = np.linspace(0, 1e-3, 201)
    knee = 4e-4  # stress E * 1e-4 there; the peak is E * 7e-4
    s = np.where(e < knee, E / 4 * e, E / 4 * knee + E * (e - knee))
    peak = s[-1]
    s = np.concatenate([s, peak * np.linspace(1, 0, 50)[1:]])
    e = np.concatenate([e, e[-1] + np.linspace(0, 1e-4, 50)[1:]])
    fit = fit_modulus(e, s, 200, (0.3, 0.9))
    assert fit["youngs_modulus"] == pytest.approx(E, rel=1e-9)
    assert fit["stress_range"] == [0.3 * peak, 0.9 * peak]
    chosen = (s[:201] >= 0.3 * peak) & (s[:201] <= 0.9 * peak)
    assert fit["points"] == int(chosen.sum())
    assert fit["strain_range"] == [e[:201][chosen].min(), e[:201][chosen].max()]
    assert fit_modulus(e, s, 200, (0.1, 0.5))["youngs_modulus"] < 0.99 * E
    single = fit_modulus(e, s, 200, (0.9999, 1.0))  # the peak alone: no fit
    assert single["points"] == 1 and single["youngs_modulus"] is None
    assert fit_modulus(e, -s, 200, (0.1, 0.5))["youngs_modulus"] is None   # never loaded


def test_ucs_window_from_the_deck(tmp_path):
    run_dir, _, _ = _ucs_run(tmp_path, {"modulus_window": [0.3, 0.9]}, support=False)
    r = _analyze(run_dir)
    assert r["modulus_fit"]["window"] == [0.3, 0.9] and r["support"] is None
    # Without the support, the strain is the top's travel only: 5/6 of the shortening.
    assert r["youngs_modulus"] == pytest.approx(E * 6 / 5, rel=1e-9)
    assert r["max_support_force"] is None


def test_tension_with_prescribed_groups(tmp_path):
    v, n = 1.0e-3, 60
    time = np.linspace(0, 1.2e-3, n)
    strain = v * time / LENGTH
    peak = 44
    stress = np.where(np.arange(n) <= peak, E * strain, 0.0)
    force = stress * AREA
    resolved = {"name": "pull", "groups": [
        {"name": "anchor", "ids": [0], "motion": "fixed"},
        {"name": "puller", "ids": [1], "motion": {"velocity": [v, 0.0, 0.0]}}],
        "protocol": {"kind": "tension", "load": "puller", "support": "anchor", "axis": [1.0, 0.0, 0.0],
                     "length": LENGTH, "area": AREA}}
    zero = np.zeros(n)
    columns = {"time": time, "anchor_fx": force, "anchor_fy": zero, "anchor_fz": zero,
               "puller_fx": -force, "puller_fy": zero, "puller_fz": zero,
               "broken_tensile": (np.arange(n) > peak).astype(int)}
    r = _analyze(_write_run(tmp_path / "run", resolved, columns))
    assert r["strength"] == "tensile strength"
    assert r["youngs_modulus"] == pytest.approx(E, rel=1e-9)
    assert r["peak_stress"] == force[peak] / AREA and r["peak_force"] == force[peak]
    assert r["strain_at_peak"] == v * time[peak] / LENGTH
    assert r["post_peak_drop"] == 0.0
    assert r["bonds_at_peak"]["broken_tensile"] == 0 and r["bonds_final"]["broken_tensile"] == 1


def test_brazilian_indirect_tensile_strength(tmp_path):
    D, t, n = 0.05, 0.025, 30
    time = np.linspace(0, 3e-3, n)
    f_top = 1.0e4 * np.concatenate([np.linspace(0, 1, 20), np.linspace(0.9, 0.2, 10)])
    f_bottom = 0.9 * f_top
    columns = {"time": time, **_wall("top", 0.05 - 0.01 * time, f_top), **_wall("bottom", 0 * time, -f_bottom)}
    resolved = {"walls": PLATENS, "protocol": {"kind": "brazilian", "load": "top", "support": "bottom",
                                               "axis": [0, 0, -1], "diameter": D, "thickness": t}}
    r = _analyze(_write_run(tmp_path / "run", resolved, columns))
    f_max = 0.5 * (f_top[19] + f_bottom[19])
    assert r["peak_force"] == pytest.approx(f_max, rel=1e-15)
    assert r["peak_stress"] == pytest.approx(2 * f_max / (math.pi * D * t), rel=1e-14)
    assert r["strain_at_peak"] == pytest.approx(0.01 * time[19] / D, rel=1e-12)
    assert r["max_load_force"] == 1.0e4 and r["max_support_force"] == pytest.approx(9.0e3)
    assert r["post_peak_drop"] == pytest.approx(0.2, rel=1e-12)
    assert "youngs_modulus" not in r and r["strength"].startswith("indirect")
    header, rows = _read_csv(tmp_path / "run" / "stress_strain.csv")
    assert rows[19, header.index("stress")] == r["peak_stress"]


def test_bending_flexural_strength_with_a_loading_group(tmp_path):
    L, b, h, v, n = 0.04, 0.01, 0.008, 0.02, 25
    time = np.linspace(0, 1e-3, n)
    force = 250.0 * np.concatenate([np.linspace(0, 1, 15), np.linspace(0.6, 0.1, 10)])
    zero = np.zeros(n)
    resolved = {"groups": [{"name": "nose", "ids": [3], "motion": {"velocity": [0.0, 0.0, -v]}}],
                "protocol": {"kind": "bending", "load": "nose", "axis": [0, 0, -1],
                             "span": L, "width": b, "height": h}}
    columns = {"time": time, "nose_fx": zero, "nose_fy": zero, "nose_fz": force}
    r = _analyze(_write_run(tmp_path / "run", resolved, columns))
    assert r["peak_force"] == 250.0
    assert r["peak_stress"] == pytest.approx(3 * 250.0 * L / (2 * b * h ** 2), rel=1e-14)
    assert r["strain_at_peak"] == pytest.approx(v * time[14] / L, rel=1e-14)
    assert r["strength"] == "flexural strength" and "modulus_fit" not in r


# ---- impact and fretting -----------------------------------------------------------------------

def test_impact_energies_bonds_and_fragments(tmp_path):
    n = 11
    time = np.linspace(0, 1e-3, n)
    kinetic = np.concatenate([[1.0, 2.0], np.linspace(1.5, 0.25, n - 2)])
    dissipated = np.linspace(0.0, 1.0, n)
    released = np.linspace(0.0, 0.5, n)
    # A chain 0-1-2-3-4-5 and a free particle 6; bond 2 (2-3) breaks, bond 4 (4-5) is lost.
    bonds = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]
    events = [(4e-4, 2, 2, 3, "tensile"), (6e-4, 4, 4, 5, "lost")]
    columns = {"time": time, "kinetic_energy": kinetic, "dissipated_energy": dissipated,
               "released_energy": released, "bonds_intact": np.full(n, 3),
               "broken_tensile": np.full(n, 1), "lost": np.full(n, 1),
               **_wall("plate", 0 * time, np.linspace(0, 5, n))}
    resolved = {"walls": [{"name": "plate", "material": "steel", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}],
                "protocol": {"kind": "impact", "load": "plate"}}
    radius = [1e-3] * 6 + [2e-3]
    r = _analyze(_write_run(tmp_path / "run", resolved, columns, events, bonds, radius))
    assert r["bonds_formed"] == 5 and r["broken_tensile"] == 1 and r["broken_shear"] == 0 and r["lost"] == 1
    assert r["broken_fraction"] == pytest.approx(0.2) and r["lost_fraction"] == pytest.approx(0.2)
    assert r["kinetic_energy_max"] == 2.0 and r["time_of_kinetic_energy_max"] == time[1]
    assert r["kinetic_energy_final"] == 0.25 and r["kinetic_energy_ratio"] == 0.125
    assert r["dissipated_energy"] == 1.0 and r["dissipated_since_kinetic_max"] == pytest.approx(0.9)
    assert r["released_energy"] == 0.5 and r["released_since_kinetic_max"] == pytest.approx(0.45)
    assert r["peak_force"] == 5.0
    frag = r["fragments"]
    assert frag["count"] == 2 and frag["single_particles"] == 2 and frag["largest"] == 3
    assert frag["sizes"] == [[1, 2], [2, 1], [3, 1]]
    assert frag["largest_volume_fraction"] == pytest.approx(3 / (6 + 8))


def test_components_match_a_plain_union_find():
    rng = np.random.default_rng(3)
    n = 300
    bi, bj = rng.integers(0, n, 280), rng.integers(0, n, 280)
    labels = components(n, bi, bj)
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in zip(bi, bj):
        parent[find(a)] = find(b)
    roots = [find(k) for k in range(n)]
    assert all((labels[a] == labels[b]) == (roots[a] == roots[b]) for a in range(0, n, 7) for b in range(n))


def test_fretting_cycles_detached_particles_and_worn_volume(tmp_path):
    f_osc = 100.0
    time = np.linspace(0, 0.035, 36)  # 3.5 cycles
    radius = [1e-4, 2e-4, 3e-4, 4e-4, 5e-4]
    bonds = [(0, 1), (1, 2), (2, 3), (0, 2)]  # particle 4 has no bond: never worn
    events = [(0.005, 0, 0, 1, "tensile"),   # 1 keeps bond 1-2
              (0.015, 1, 1, 2, "shear"),     # 1 detached in cycle 2
              (0.025, 2, 2, 3, "lost"),      # 3 detached in cycle 3
              (0.032, 3, 0, 2, "tensile")]   # 0 and 2 detached in the partial cycle 4
    columns = {"time": time, **_wall("pad", 1e-3 + 0 * time, 0 * time),
               "broken_tensile": np.full(36, 2), "broken_shear": np.full(36, 1), "lost": np.full(36, 1)}
    resolved = {"walls": [{"name": "pad", "material": "steel", "sphere": {"center": [0, 0, 1e-3], "radius": 1e-3},
                           "motion": {"oscillate": {"amplitude": [1e-5, 0, 0], "frequency": f_osc}}}],
                "protocol": {"kind": "fretting", "load": "pad"}}
    r = _analyze(_write_run(tmp_path / "run", resolved, columns, events, bonds, radius))
    v = [4 / 3 * math.pi * x ** 3 for x in radius]
    assert r["load"] == "pad" and r["frequency"] == f_osc
    assert r["cycles"] == pytest.approx(3.5)
    assert r["detached_particles"] == 4
    assert r["worn_volume"] == pytest.approx(sum(v[:4]), rel=1e-14)
    assert r["worn_volume_per_cycle"] == pytest.approx(sum(v[:4]) / 3.5, rel=1e-14)
    header, rows = _read_csv(tmp_path / "run" / "wear.csv")
    assert header[:4] == ["cycle", "time", "detached", "worn_volume"]
    assert rows[:, 0].tolist() == [1, 2, 3, 4]
    assert rows[:, 1] == pytest.approx([0.01, 0.02, 0.03, 0.035])
    assert rows[:, 2].tolist() == [0, 1, 2, 4]
    assert rows[:, 3] == pytest.approx([0, v[1], v[1] + v[3], sum(v[:4])], rel=1e-14)
    assert rows[:, header.index("detached_in_cycle")].tolist() == [0, 1, 1, 2]


def test_fretting_run_ending_a_step_past_its_last_cycle_has_no_extra_row(tmp_path):
    """The run stops at the first step at or after time.end (configs/fretting.yaml: 3 cycles end
    3.6 ns, less than one step, after 1.5 ms); that sliver is not a fourth cycle, and a particle
    detached in it counts in cycle 3."""
    f_osc, dt = 100.0, 1.0e-5
    time = np.append(np.linspace(0, 0.03, 31), 0.03 + 0.4 * dt)
    radius = [1e-4, 2e-4]
    columns = {"time": time, **_wall("pad", 1e-3 + 0 * time, 0 * time)}
    resolved = {"walls": [{"name": "pad", "material": "steel", "sphere": {"center": [0, 0, 1e-3], "radius": 1e-3},
                           "motion": {"oscillate": {"amplitude": [1e-5, 0, 0], "frequency": f_osc}}}],
                "protocol": {"kind": "fretting", "load": "pad"}}
    run_dir = _write_run(tmp_path / "run", resolved, columns, [(0.03 + 0.2 * dt, 0, 0, 1, "tensile")], [(0, 1)],
                         radius)
    info = json.loads((run_dir / "run_info.json").read_text())
    (run_dir / "run_info.json").write_text(json.dumps({**info, "dt": dt}))
    r = _analyze(run_dir)
    header, rows = _read_csv(run_dir / "wear.csv")
    assert rows[:, 0].tolist() == [1, 2, 3]
    assert rows[:, 1] == pytest.approx([0.01, 0.02, 0.03 + 0.4 * dt])
    assert rows[:, 2].tolist() == [0, 0, 2] and r["detached_particles"] == 2


# ---- summary and command line ------------------------------------------------------------------

def test_summary_carries_the_protocol_results(tmp_path):
    run_dir, _, _ = _ucs_run(tmp_path)
    s = summarize_run(run_dir)
    assert s["protocol"]["youngs_modulus"] == pytest.approx(E, rel=1e-9)
    write_summary(run_dir, s)
    assert json.loads((run_dir / "summary.json").read_text())["protocol"] == s["protocol"]
    table = dict(row for row in csv.reader(open(run_dir / "summary.csv")))
    assert float(table["protocol.youngs_modulus"]) == pytest.approx(E, rel=1e-9)
    assert float(table["protocol.modulus_fit.r_squared"]) == pytest.approx(1.0)


def test_summary_without_protocol_or_with_a_broken_one(tmp_path):
    run_dir, _, _ = _ucs_run(tmp_path)
    resolved = yaml.safe_load((run_dir / "resolved.yaml").read_text())
    (run_dir / "resolved.yaml").write_text(yaml.safe_dump({**resolved, "protocol": None}))
    assert "protocol" not in summarize_run(run_dir)
    resolved["protocol"]["load"] = "piston"  # not in timeseries.csv
    (run_dir / "resolved.yaml").write_text(yaml.safe_dump(resolved))
    s = summarize_run(run_dir)
    assert s["protocol"]["kind"] == "ucs" and "piston_fx" in s["protocol"]["error"]
    assert s["walls"]["top"]["peak_force"] is not None  # the rest of the summary is intact


def test_summarize_plots_writes_pngs(tmp_path):
    pytest.importorskip("matplotlib")
    run_dir, _, _ = _ucs_run(tmp_path)
    result = CliRunner().invoke(main, ["summarize", str(run_dir), "--plots"])
    assert result.exit_code == 0, result.output
    for name in ("stress_strain.png", "bonds_broken.png"):
        assert (run_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert name in result.output
    # its only ledger column, kinetic energy, is zero throughout: nothing to draw; no frames: no specimen
    assert not (run_dir / "energy.png").exists() and not (run_dir / "specimen.png").exists()


def test_energy_plot_draws_the_terms_that_are_not_zero():
    from dembond.analysis.plots import energy_terms

    zero, some = np.zeros(4), np.array([0.0, 1.0, 2.0, 0.5])
    series = {"time": some, "kinetic_energy": some, "gravitational_energy": zero, "bond_energy": some,
              "work_in": zero, "energy_balance": zero}
    assert energy_terms(series) == ["kinetic_energy", "bond_energy", "energy_balance"]


def test_plots_of_a_run_without_bonds_leave_out_the_bonds_plot(tmp_path):
    pytest.importorskip("matplotlib")
    from dembond.analysis.plots import write_plots

    time = np.linspace(0, 1e-3, 11)
    run_dir = _write_run(tmp_path / "run", {"name": "loose"}, {"time": time, "kinetic_energy": time,
                                                               "work_in": 2 * time, "energy_balance": -time})
    assert [p.name for p in write_plots(run_dir, summarize_run(run_dir))] == ["energy.png"]


def test_summarize_plots_without_matplotlib_exits_2(tmp_path, monkeypatch):
    for module in ("matplotlib", "matplotlib.figure", "matplotlib.backends", "matplotlib.backends.backend_agg"):
        monkeypatch.setitem(sys.modules, module, None)
    run_dir, _, _ = _ucs_run(tmp_path)
    result = CliRunner().invoke(main, ["summarize", str(run_dir), "--plots"])
    assert result.exit_code == 2
    assert "pip install dembond[plots]" in result.output and "Traceback" not in result.output
    assert not (run_dir / "summary.json").exists()  # refused before doing anything
    assert CliRunner().invoke(main, ["summarize", str(run_dir)]).exit_code == 0  # plots stay optional


# ---- deck validation ---------------------------------------------------------------------------

DECK = textwrap.dedent("""\
    name: proto
    materials:
      rock: {density: 2650.0, youngs_modulus: 5.0e9, poisson_ratio: 0.25}
      steel: {density: 7850.0, youngs_modulus: 2.1e11, poisson_ratio: 0.3}
    interactions:
      - {materials: [rock, rock], restitution: 0.5, friction: 0.5}
      - {materials: [rock, steel], restitution: 0.5, friction: 0.3}
    particles:
      - material: rock
        list:
          - {position: [0, 0, 1.0e-3], radius: 1.0e-3}
          - {position: [0, 0, 3.0e-3], radius: 1.0e-3}
    walls:
      - {name: bottom, material: steel, plane: {point: [0, 0, 0], normal: [0, 0, 1]}}
      - name: top
        material: steel
        plane: {point: [0, 0, 4.0e-3], normal: [0, 0, -1]}
        motion: {velocity: [0, 0, -0.01]}
    groups:
      - {name: pusher, ids: [1], load: {force: [0, 0, -1.0]}}
    time: {end: 1.0e-3}
    protocol:
    """)
UCS = "  kind: ucs\n  load: top\n  support: bottom\n  axis: [0, 0, -1]\n  length: 4.0e-3\n  area: 1.0e-5\n"


def _load(tmp_path, protocol_text):
    path = tmp_path / "deck.yaml"
    path.write_text(DECK + protocol_text)
    return load_deck(path)


def _issues(tmp_path, protocol_text):
    with pytest.raises(DeckError) as err:
        _load(tmp_path, protocol_text)
    return [(issue.key_path, issue.message) for issue in err.value.issues]


def test_valid_protocol_resolves_and_round_trips(tmp_path):
    deck = _load(tmp_path, UCS)
    assert deck.protocol.kind == "ucs" and deck.protocol.modulus_window == (0.1, 0.5)
    text = resolved_yaml(deck)
    assert yaml.safe_load(text)["protocol"]["modulus_window"] == [0.1, 0.5]
    (tmp_path / "resolved.yaml").write_text(text)
    assert load_deck(tmp_path / "resolved.yaml") == deck
    brazilian = _load(tmp_path, "  kind: brazilian\n  load: top\n  axis: [0, 0, -1]\n"
                                "  diameter: 2.0e-3\n  thickness: 1.0e-3\n")
    assert "modulus_window" not in yaml.safe_load(resolved_yaml(brazilian))["protocol"]
    assert _load(tmp_path, "  kind: impact\n").protocol.load is None


def test_missing_kind_specific_key(tmp_path):
    issues = _issues(tmp_path, UCS.replace("  area: 1.0e-5\n", ""))
    assert issues == [(("protocol",), "missing required key 'area' for a ucs protocol")]
    issues = _issues(tmp_path, "  kind: bending\n  load: top\n  axis: [0, 0, -1]\n  span: 0.01\n")
    assert sorted(m for _, m in issues) == ["missing required key 'height' for a bending protocol",
                                             "missing required key 'width' for a bending protocol"]


def test_unknown_load_names_get_a_hint(tmp_path):
    issues = _issues(tmp_path, UCS.replace("load: top", "load: tpo").replace("support: bottom", "support: botom"))
    assert (("protocol", "load"), "unknown wall or moving group 'tpo'; did you mean 'top'?") in issues
    assert (("protocol", "support"), "unknown wall or moving group 'botom'; did you mean 'bottom'?") in issues
    [(path, message)] = _issues(tmp_path, UCS.replace("load: top", "load: pusher"))
    assert path == ("protocol", "load") and "has a `load`, not a `motion`" in message
    [(path, message)] = _issues(tmp_path, UCS.replace("load: top", "load: zzz"))
    assert message.startswith("unknown wall or moving group 'zzz' (walls and groups with motion: bottom, top")


def test_protocol_key_errors(tmp_path):
    [(path, message)] = _issues(tmp_path, UCS + "  span: 0.01\n")
    assert path == ("protocol", "span") and message.startswith("not used by a ucs protocol")
    [(path, message)] = _issues(tmp_path, UCS + "  areaa: 0.01\n")
    assert path == ("protocol", "areaa") and "did you mean 'area'" in message
    [(path, message)] = _issues(tmp_path, UCS.replace("kind: ucs", "kind: usc"))
    assert path == ("protocol", "kind") and "did you mean 'ucs'" in message
    [(path, message)] = _issues(tmp_path, UCS + "  modulus_window: [0.5, 0.1]\n")
    assert path[0] == "protocol" and "0 <= lo < hi <= 1" in message
    [(path, message)] = _issues(tmp_path, UCS.replace("axis: [0, 0, -1]", "axis: [0, 0, 1]"))
    assert path == ("protocol", "axis") and "points against the velocity" in message
    [(path, message)] = _issues(tmp_path, UCS.replace("support: bottom", "support: top"))
    assert path == ("protocol", "support") and "must differ from load" in message
    [(path, message)] = _issues(tmp_path, "  kind: fretting\n")
    assert path == ("protocol",) and "oscillating wall" in message
    [(path, message)] = _issues(tmp_path, "  kind: fretting\n  load: top\n")
    assert path == ("protocol", "load") and "does not oscillate" in message


def test_protocol_errors_name_the_line(tmp_path):
    with pytest.raises(DeckError) as err:
        _load(tmp_path, UCS.replace("load: top", "load: tpo"))
    line = (DECK + UCS).splitlines().index("  load: top") + 1
    assert f"deck.yaml:{line}:3: protocol.load: unknown wall" in err.value.format()
