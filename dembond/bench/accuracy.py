"""Run time against error (issue 5, item 3; `dembond bench --accuracy`).

Three studies, run in this process through the engine's `start_run`, each swept over the solver's
accuracy knobs:

- ``hertz_impact``: two glass spheres meet head-on (Chung & Ooi test 1, e = 1). Contact duration
  and largest overlap against Hertz theory (Johnson 1985, section 11.4);
  ``hertz_impact_damped`` is the same impact with e = 0.5: the restitution against e.
- ``cantilever``: a clamped chain of 10 bonds under a tip load. Static tip deflection against the
  exact discrete solution (dembond/verify/closed_forms.py, cantilever_exact); the first
  overshoot of the tip against the finest-step run.
- ``compression``: a bonded packed cylinder (343 spheres) crushed between platens. Young's
  modulus and peak stress (dembond/analysis/protocols.py) against the finest-step run, whose
  convergence is shown by the difference of the two finest settings (and, in the full run, by
  its sensitivity to a 1 % change of dt).

Knobs: ``time.rayleigh_fraction`` and ``time.bond_fraction`` (MODEL.md section 6; values above 1
are run as a user dt of that many T_R or 2/omega_max with ``allow_unstable``), and the Verlet
skin (``dembond.engine.setup.SKIN_FRACTION_OF_RADIUS``, a speed knob: results must not depend on
it). Output cadence does not count as a knob.

Every setting is run once for the measurement (fine outputs: a frame per step for the impact, a
row every 0.2 us for the cantilever, every 0.5 us for the compression) and then, for the wall
time, ``repeats`` times with minimal output (one row at the start and the end, no frames) and the
same number of steps; the time is the median of their stepping times (run_info.json
``stepping_time_s``: the jitted chunks only, no setup, compile or output). Each case first runs a
few throwaway steps so that the kernels are loaded (or compiled) before anything is timed. The
timed runs must end in exactly the state of the measurement run (checked: ``reproduced``).

Outputs in ``out_dir``: accuracy.csv, accuracy.json (rows and machine, load and reference
checks), accuracy.md (the table), accuracy.png (needs matplotlib), runs/ (measurement runs).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import datetime
import io
import json
import math
import os
import platform
import shutil
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from dembond.verify.closed_forms import HERTZ_TIME_FACTOR, cantilever_exact, hertz_impact, restitution_ode

CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs" / "bench" / "accuracy"
COMMAND = "dembond bench --accuracy"
DEFAULT_FRACTIONS = {"rayleigh_fraction": 0.2, "bond_fraction": 0.2}

FULL_RAYLEIGH_HERTZ = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0, 1.5, 2.0, 3.0)
FULL_RAYLEIGH_BONDED = (0.05, 0.1, 0.2, 0.5, 0.9)
FULL_BOND = (0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0)
FULL_SKIN = (0.05, 0.1, 0.2, 0.4, 0.8)
NOISE_FACTOR = 1.01   # the compression reference is re-run at 1.01 x its dt: the sensitivity floor
# A run that finishes with its energy ledger off by more than this fraction of the energy put in
# (summary energy.balance_drift_relative) created energy from nothing: it diverged ('unstable').
# Stable runs here stay below 0.25 (the damped impact at 5 steps per contact).
DIVERGED_DRIFT = 0.5

CSV_COLUMNS = ["case", "knob", "value", "dt", "dt_fraction_of_auto", "dt_source", "steps", "wall_time_s",
               "metric", "measured", "reference", "reference_source", "error", "status", "pareto",
               "energy_drift", "note"]


# ---- closed forms: dembond/verify/closed_forms.py (shared with `dembond verify` and the tests) ---

# ---- settings ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Setting:
    knob: str          # rayleigh_fraction | bond_fraction | skin_fraction
    value: float
    note: str = ""

    @property
    def label(self):
        return f"{self.knob}={self.value:g}"


@dataclass
class Outcome:
    """One distinct run (settings giving the same dt and skin share it)."""
    status: str
    dt: float | None = None
    dt_source: str | None = None
    steps: int | None = None
    measured: dict = field(default_factory=dict)
    wall_times: list = field(default_factory=list)
    loads: list = field(default_factory=list)
    reproduced: bool | None = None
    message: str = ""
    first_label: str = ""
    warnings: list = field(default_factory=list)
    energy_drift: float | None = None

    @property
    def wall_time(self):
        return statistics.median(self.wall_times) if self.wall_times else None


class Case:
    """A study: its deck template, its metrics and references, the knob values it sweeps."""

    name = ""
    deck_file = ""
    metrics: tuple = ()
    dt_knob = ""      # the knob that sets dt in this scene

    def __init__(self, quick):
        self.quick = quick
        self.template = load_template(CONFIG_DIR / self.deck_file)
        self.references = {}   # metric -> (value, source); None: the finest run (filled in later)
        self.reference_runs = {}   # metric -> label of the setting whose run is the reference
        self.checks = {}       # what the JSON reports about the references

    # subclasses
    def settings(self):
        raise NotImplementedError

    def measure(self, run_dir, summary, deck):
        raise NotImplementedError

    def prepare(self, work_dir, echo):
        """Once per bench run, before anything else (e.g. pack a specimen)."""

    def adjust(self, deck):
        """Quick-mode changes to a deck (shorter runs)."""


def load_template(path):
    """A deck file as a plain dict with every default filled in (resolved.yaml's form: numbers
    parsed the deck's way, e.g. 4.8e10 is a float), without its name."""
    from dembond.deck import load_deck, resolved_yaml

    data = yaml.safe_load(resolved_yaml(load_deck(path)))
    data.pop("name", None)
    return data


def _time_keys(setting, limits):
    """The deck's `time` entries for a setting (end excluded). Fractions above 1 become a user dt
    of that many T_R or 2/omega_max with allow_unstable (the deck refuses fractions above 1)."""
    if setting.knob == "skin_fraction":
        return {}
    if setting.value <= 1.0:
        return {setting.knob: float(setting.value)}
    limit = limits["rayleigh_time"] if setting.knob == "rayleigh_fraction" else limits["bond_limit"]
    return {"dt": float(setting.value * limit), "allow_unstable": True}


class HertzCase(Case):
    name = "hertz_impact"
    deck_file = "hertz_impact.yaml"
    metrics = ("contact_time", "max_overlap")
    dt_knob = "rayleigh_fraction"

    def __init__(self, quick):
        super().__init__(quick)
        glass = next(iter(self.template["materials"].values()))
        spheres = self.template["particles"][0]["list"]
        self.radius = float(spheres[0]["radius"])
        self.speed = abs(spheres[0]["velocity"][0] - spheres[1]["velocity"][0])
        mass = glass["density"] * 4.0 / 3.0 * math.pi * self.radius ** 3
        self.m_star, self.r_star = mass / 2.0, self.radius / 2.0
        self.e_star = glass["youngs_modulus"] / (2.0 * (1.0 - glass["poisson_ratio"] ** 2))
        self.restitution = float(self.template["interactions"][0]["restitution"])
        delta_max, _, t_c = hertz_impact(self.m_star, self.r_star, self.e_star, self.speed)
        self.references = {
            "contact_time": (t_c, f"Hertz: t_c = {HERTZ_TIME_FACTOR:.5f} delta_max / v (Johnson 1985 eq. 11.24)"),
            "max_overlap": (delta_max, "Hertz: delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)"),
        }
        self.checks = {"contact_time_factor": HERTZ_TIME_FACTOR,
                       "contact_time_constant": HERTZ_TIME_FACTOR * (15.0 / 16.0) ** 0.4,
                       "contact_time_constant_literature": 2.868}

    def settings(self):
        values = (0.05, 0.1, 0.2, 3.0) if self.quick else FULL_RAYLEIGH_HERTZ
        return [Setting("rayleigh_fraction", v) for v in values]

    def measure(self, run_dir, summary, deck):
        """From the frames (one per step): the largest overlap over the steps, and the contact
        duration t_out - t_in from the free flight before and after (exact for the discrete
        motion too: velocity Verlet moves force-free spheres exactly): t_in = g_0 / v_in,
        t_out = t_end - g_end / v_out with g the gap and v the relative speed."""
        import h5py

        with h5py.File(run_dir / "results.h5", "r") as handle:
            group = handle["particles/all"]
            pos = group["position/value"][:]
            vel = group["velocity/value"][:]
            t = group["position/time"][:]
        gap = np.linalg.norm(pos[:, 1] - pos[:, 0], axis=1) - 2.0 * self.radius
        axis = (pos[0, 1] - pos[0, 0]) / np.linalg.norm(pos[0, 1] - pos[0, 0])
        v_in = float((vel[0, 0] - vel[0, 1]) @ axis)
        v_out = float((vel[-1, 1] - vel[-1, 0]) @ axis)
        out = {"max_overlap": float(-gap.min()), "restitution": v_out / v_in}
        if gap[-1] > 0.0 and v_out > 0.0 and gap[0] > 0.0:
            out["contact_time"] = float((t[-1] - gap[-1] / v_out) - gap[0] / v_in)
        else:
            out["contact_time"] = float("nan")
        return out


class DampedHertzCase(HertzCase):
    name = "hertz_impact_damped"
    deck_file = "hertz_impact_damped.yaml"
    metrics = ("restitution",)

    def __init__(self, quick):
        super().__init__(quick)
        e = self.restitution
        self.references = {"restitution": (e, "input e (MODEL.md section 3: the law gives e exactly)")}
        ode = restitution_ode(self.m_star, self.r_star, self.e_star, self.speed, e)
        self.checks = {"restitution_input": e, "restitution_ode": ode,
                       "ode": "scipy DOP853, rtol 1e-13" if ode is not None else "scipy not installed"}

    def settings(self):
        values = (0.2,) if self.quick else FULL_RAYLEIGH_HERTZ
        return [Setting("rayleigh_fraction", v) for v in values]


class CantileverCase(Case):
    name = "cantilever"
    deck_file = "cantilever.yaml"
    metrics = ("tip_deflection_static", "tip_deflection_peak")
    dt_knob = "bond_fraction"

    def __init__(self, quick):
        super().__init__(quick)
        lattice = self.template["particles"][0]["lattice"]
        bonds = self.template["bonds"]
        radius = float(lattice["radius"])
        spacing = float(lattice.get("spacing", 2.0 * radius))
        tip = next(g for g in self.template["groups"] if g["name"] == "tip")
        p = float(np.linalg.norm(tip["load"]["force"]))
        n = int(tip["ids"][0])
        r_b = float(bonds.get("radius_ratio", 1.0)) * radius
        exact = cantilever_exact(n, p, spacing, r_b, float(bonds["normal_stiffness"]),
                                 float(bonds["shear_stiffness"]))["w"]
        self.references = {
            "tip_deflection_static": (exact, "exact discrete chain: P L^2 (4N^3 - N)/(12 S_n I) + N P/(S_t A)"),
            "tip_deflection_peak": None,
        }
        self.checks = {"tip_deflection_exact": exact, "bonds": n, "load": p}

    def settings(self):
        if self.quick:
            return [Setting("bond_fraction", v) for v in (0.3, 0.6)]
        return ([Setting("bond_fraction", v) for v in FULL_BOND]
                + [Setting("rayleigh_fraction", v) for v in FULL_RAYLEIGH_BONDED])

    def adjust(self, deck):
        if self.quick:
            deck["time"]["end"] = 2.0e-3
            deck["output"]["sample_every"] = 1.0e-6

    def measure(self, run_dir, summary, deck):
        from dembond.io.timeseries import read_timeseries

        series = read_timeseries(run_dir / "timeseries.csv")
        uz = -np.asarray(series["tip_uz"], float)   # the load points along -z
        return {"tip_deflection_static": float(uz[-1]), "tip_deflection_peak": float(uz.max())}


class CompressionCase(Case):
    name = "compression"
    deck_file = "compression.yaml"
    metrics = ("youngs_modulus", "peak_stress")
    dt_knob = "bond_fraction"

    def __init__(self, quick):
        super().__init__(quick)
        self.references = {"youngs_modulus": None, "peak_stress": None}

    def settings(self):
        if self.quick:
            return [Setting("bond_fraction", v) for v in (0.5, 1.0)]
        return ([Setting("bond_fraction", v) for v in FULL_BOND]
                + [Setting("bond_fraction", round(FULL_BOND[0] * NOISE_FACTOR, 12),
                           "reference dt x 1.01: the sensitivity floor")]
                + [Setting("rayleigh_fraction", v) for v in FULL_RAYLEIGH_BONDED]
                + [Setting("skin_fraction", v) for v in FULL_SKIN])

    def prepare(self, work_dir, echo):
        """Pack the specimen once (seeded: every run bonds the same packing) and read it back as a
        `file` source from then on."""
        from dembond.deck import load_deck
        from dembond.engine.packing import write_specimen
        from dembond.engine.particles import build_particles

        specimen = work_dir / "compression_specimen.h5"
        path = work_dir / "compression_pack.yaml"
        deck = copy.deepcopy(self.template)
        deck["name"] = "accuracy-compression-pack"
        text = yaml.safe_dump(deck, sort_keys=False)
        path.write_text(text, encoding="utf-8")
        loaded = load_deck(path)
        reports = []
        particles = build_particles(loaded, reports)
        attrs = write_specimen(specimen, loaded, particles, reports, text)
        material = self.template["particles"][0]["material"]
        self.template["particles"] = [{"material": material, "file": str(specimen.resolve())}]
        self.checks["specimen"] = {"particles": int(attrs["particles"]),
                                   "solid_fraction": float(np.asarray(attrs["solid_fraction"]).ravel()[0]),
                                   "coordination": float(attrs["coordination"])}
        echo(f"  compression: packed {attrs['particles']} spheres into {specimen}")

    def adjust(self, deck):
        if self.quick:   # the loading branch only: a modulus, the peak is the last row
            deck["time"]["end"] = 1.0e-4
            deck.pop("stop", None)
            deck["output"]["sample_every"] = 1.0e-6

    def measure(self, run_dir, summary, deck):
        protocol = summary.get("protocol") or {}
        if "error" in protocol:
            raise RuntimeError(f"protocol analysis failed: {protocol['error']}")
        return {"youngs_modulus": _finite(protocol.get("youngs_modulus")),
                "peak_stress": _finite(protocol.get("peak_stress"))}


CASES = (HertzCase, DampedHertzCase, CantileverCase, CompressionCase)


def _finite(x):
    return float(x) if x is not None else float("nan")


# ---- running -----------------------------------------------------------------------------------

@contextlib.contextmanager
def _skin(fraction):
    """Set the Verlet skin (a fraction of the mean radius) for the systems built inside."""
    if fraction is None:
        yield
        return
    from dembond.engine import setup

    old = setup.SKIN_FRACTION_OF_RADIUS
    setup.SKIN_FRACTION_OF_RADIUS = fraction
    try:
        yield
    finally:
        setup.SKIN_FRACTION_OF_RADIUS = old


def _skin_available():
    from dembond.engine import setup

    return hasattr(setup, "SKIN_FRACTION_OF_RADIUS")


def _default_skin():
    from dembond.engine import setup

    return getattr(setup, "SKIN_FRACTION_OF_RADIUS", None)


def _run_deck(deck, run_dir, threads, skin=None):
    """Write deck into run_dir, run it; returns (summary or None, run_info, error message or None)."""
    from dembond.deck import load_deck, resolved_yaml
    from dembond.engine.run import start_run
    from dembond.engine.system import UnstableError
    from dembond.io.provenance import make_provenance
    from dembond.io.rundir import prepare_run_dir

    run_dir.mkdir(parents=True, exist_ok=True)
    deck = copy.deepcopy(deck)
    deck["output"]["dir"] = str(run_dir.resolve())
    text = yaml.safe_dump(deck, sort_keys=False)
    path = run_dir / "input.yaml"
    path.write_text(text, encoding="utf-8")
    loaded = load_deck(path)
    resolved = resolved_yaml(loaded)
    prepare_run_dir(loaded.output.dir, text, resolved, make_provenance(text, loaded.seed, COMMAND.split()), True)
    error = None
    summary = None
    # The engine prints warnings and errors even when quiet; they are in run.log and run_info.json.
    with _skin(skin), contextlib.redirect_stderr(io.StringIO()):
        try:
            summary = start_run(loaded, text, resolved, run_dir, quiet=True, threads=threads)
        except UnstableError as err:
            error = str(err)
    info_path = run_dir / "run_info.json"
    info = json.loads(info_path.read_text()) if info_path.is_file() else {}
    info.setdefault("dt", None)
    info.setdefault("dt_source", None)
    info.setdefault("steps", None)
    info.setdefault("stepping_time_s", None)
    info.setdefault("warnings", [])
    return summary, info, error


def _probe_limits(deck, work_dir):
    """T_R, 2/omega_max and the automatic dt of a deck (setup only, no stepping)."""
    from dembond.deck import load_deck
    from dembond.engine.setup import build_system

    path = work_dir / "probe.yaml"
    path.write_text(yaml.safe_dump(deck, sort_keys=False), encoding="utf-8")
    _, scene = build_system(load_deck(path))
    return dict(scene.dt_info)


def _final_kinetic(run_dir):
    from dembond.io.timeseries import read_timeseries

    series = read_timeseries(run_dir / "timeseries.csv")
    return float(series["kinetic_energy"][-1]), int(series["step"][-1])


class Study:
    def __init__(self, case, out_dir, repeats, threads, echo):
        self.case = case
        self.runs_dir = out_dir / "runs" / case.name
        self.work_dir = out_dir / "work"
        self.repeats = repeats
        self.threads = threads
        self.echo = echo
        self.outcomes = {}   # (dt, skin) -> Outcome
        self.rows = []

    def deck_for(self, setting, limits):
        deck = copy.deepcopy(self.case.template)
        deck["name"] = f"{self.case.name}-{setting.label}".replace("=", "-").replace("_", "-")
        end = deck["time"]["end"]
        deck["time"] = {"end": end, **_time_keys(setting, limits)}
        self.case.adjust(deck)
        return deck

    def warm_up(self, limits):
        """A throwaway run of a few steps: loads (or compiles) every kernel before any timing."""
        deck = self.deck_for(Setting(self.case.dt_knob, 0.5), limits)   # dt = 2.5 x the automatic step
        deck.pop("stop", None)
        deck["time"]["end"] = 20 * 2.5 * limits["dt"]                    # 20 steps
        deck["output"] = {"sample_every": deck["time"]["end"], "frames_every": 0,
                          "checkpoint_every": deck["time"]["end"]}
        t0 = time.monotonic()
        _, info, _ = _run_deck(deck, self.runs_dir / "_warmup", self.threads)
        shutil.rmtree(self.runs_dir / "_warmup", ignore_errors=True)
        return time.monotonic() - t0, info.get("compile_time_s")

    def run(self):
        case = self.case
        limits = _probe_limits(self.deck_for(Setting("skin_fraction", 0.0), {}), self.work_dir)
        auto_dt = limits["dt"]   # the template has the default fractions (0.2, 0.2)
        spent, compile_s = self.warm_up(limits)
        self.echo(f"  {case.name}: T_R = {limits['rayleigh_time']:.4g} s, 2/omega_max = "
                  f"{_fmt(limits['bond_limit'])} s, auto dt = {auto_dt:.4g} s ({limits['dt_source']}); "
                  f"warm-up {spent:.1f} s (compile {_fmt(compile_s)} s)")
        self.limits = limits
        for setting in case.settings():
            if setting.knob == "skin_fraction" and not _skin_available():
                self.echo(f"  {case.name}: no SKIN_FRACTION_OF_RADIUS in dembond.engine.setup: skin sweep skipped")
                continue
            outcome = self._outcome(setting, limits)
            self.rows.append((setting, outcome))
        self._fill_references()
        return self._table(auto_dt)

    def _outcome(self, setting, limits):
        deck = self.deck_for(setting, limits)
        skin = setting.value if setting.knob == "skin_fraction" else None
        dt_guess = _expected_dt(deck, limits)
        key = (round(dt_guess, 20), skin if skin is not None else _default_skin())
        if key in self.outcomes:
            return self.outcomes[key]
        outcome = self._execute(setting, deck, skin)
        self.outcomes[key] = outcome
        return outcome

    def _execute(self, setting, deck, skin):
        case = self.case
        run_dir = self.runs_dir / setting.label.replace("=", "-")
        t0 = time.monotonic()
        summary, info, error = _run_deck(deck, run_dir, self.threads, skin)
        outcome = Outcome(status="ok", dt=info["dt"], dt_source=info["dt_source"], steps=info["steps"],
                          first_label=setting.label, warnings=list(info["warnings"]))
        if error is not None:
            outcome.status, outcome.message = "unstable", error.split(". Reduce")[0]
            self.echo(f"  {case.name} {setting.label}: dt = {_fmt(info['dt'])} s: unstable at step "
                      f"{info['steps']} ({outcome.message})")
            return outcome
        outcome.energy_drift = ((summary or {}).get("energy") or {}).get("balance_drift_relative")
        try:
            outcome.measured = case.measure(run_dir, summary, deck)
        except Exception as err:  # a run that finished but cannot be measured (e.g. no peak)
            outcome.status, outcome.message = "failed", f"measurement failed: {err}"
            return outcome
        if not all(math.isfinite(v) for v in outcome.measured.values()):
            outcome.status, outcome.message = "unstable", "non-finite result"
        elif outcome.energy_drift is not None and outcome.energy_drift > DIVERGED_DRIFT:
            outcome.status = "unstable"
            outcome.message = (f"diverged: energy balance off by {outcome.energy_drift:.2g} of the energy put in "
                               f"(> {DIVERGED_DRIFT})")
        ke, step = _final_kinetic(run_dir)
        timed = copy.deepcopy(deck)
        if info["status"] == "stopped":   # the same steps, without the (sample-timed) stop condition
            timed["time"]["end"] = info["steps"] * info["dt"]
        timed.pop("stop", None)
        end = timed["time"]["end"]
        timed["output"] = {"sample_every": end, "frames_every": 0, "checkpoint_every": end}
        if not self.repeats:   # quick: the measurement run's own stepping time
            outcome.wall_times.append(info["stepping_time_s"])
            outcome.loads.append(os.getloadavg()[0])
        reproduced = True if self.repeats else None
        for k in range(self.repeats):
            load = os.getloadavg()[0]
            rep_dir = self.runs_dir / f"_timed-{setting.label.replace('=', '-')}-{k}"
            _, rep_info, rep_error = _run_deck(timed, rep_dir, self.threads, skin)
            if rep_error is None:
                rep_ke, rep_step = _final_kinetic(rep_dir)
                reproduced &= (rep_ke == ke and rep_step == step)
            else:
                reproduced = False
            outcome.wall_times.append(rep_info["stepping_time_s"])
            outcome.loads.append(load)
            shutil.rmtree(rep_dir, ignore_errors=True)
        outcome.reproduced = reproduced
        shown = ", ".join(f"{m} {outcome.measured[m]:.6g}" for m in case.metrics)
        self.echo(f"  {case.name} {setting.label}: dt = {outcome.dt:.4g} s, {outcome.steps} steps, "
                  f"stepping {outcome.wall_time:.3g} s (median of {max(self.repeats, 1)}), {shown} "
                  f"[{time.monotonic() - t0:.1f} s]")
        return outcome

    def _fill_references(self):
        """Metrics without a closed form: the finest-step successful run of the dt knob, and its
        convergence: the difference between the two finest settings."""
        case = self.case
        finest = sorted({o.dt: o for s, o in self.rows if s.knob == case.dt_knob and o.status == "ok"
                         and not s.note}.items())
        for metric, ref in list(case.references.items()):
            if ref is not None:
                continue
            if not finest:
                case.references[metric] = (float("nan"), "no successful run")
                continue
            dt0, best = finest[0]
            label = best.first_label
            case.references[metric] = (best.measured[metric], f"finest run ({label})")
            case.reference_runs[metric] = label
            check = {"reference_setting": label, "reference_value": best.measured[metric]}
            if len(finest) > 1:
                dt1, second = finest[1]
                check["second_finest_setting"] = second.first_label
                check["second_finest_value"] = second.measured[metric]
                check["two_finest_relative_difference"] = abs(second.measured[metric] / best.measured[metric] - 1.0)
            noise = [o for s, o in self.rows if s.note and o.status == "ok"]
            if noise:
                check["perturbed_dt_relative_difference"] = abs(noise[0].measured[metric] / best.measured[metric] - 1.0)
            case.checks[f"{metric}_convergence"] = check

    def _table(self, auto_dt):
        case = self.case
        out = []
        for setting, o in self.rows:
            for metric in case.metrics:
                ref_value, ref_source = case.references[metric]
                measured = o.measured.get(metric)
                status = o.status
                note = setting.note
                if o.first_label and o.first_label != setting.label:
                    note = _join(note, f"same dt as {o.first_label}: same run")
                if setting.value > 1.0 and setting.knob != "skin_fraction":
                    note = _join(note, "user dt with allow_unstable (fraction > 1)")
                if o.message:
                    note = _join(note, o.message)
                if o.reproduced is False:
                    note = _join(note, "timed runs did not reproduce the measured run")
                for warning in o.warnings:
                    note = _join(note, "engine warning: " + warning.split(";")[0])
                error = None
                if status == "ok" and measured is not None and math.isfinite(ref_value):
                    error = abs(measured / ref_value - 1.0)
                    if o.first_label == case.reference_runs.get(metric):
                        status, error = "reference", None
                out.append({
                    "case": case.name, "knob": setting.knob, "value": setting.value,
                    "dt": o.dt, "dt_fraction_of_auto": (o.dt / auto_dt) if o.dt else None,
                    "dt_source": o.dt_source, "steps": o.steps,
                    "skin_fraction": setting.value if setting.knob == "skin_fraction" else _default_skin(),
                    "wall_time_s": o.wall_time, "wall_time_repeats_s": list(o.wall_times),
                    "load_avg_1min": (statistics.mean(o.loads) if o.loads else None),
                    "metric": metric, "measured": measured, "reference": ref_value, "reference_source": ref_source,
                    "error": error, "status": status, "pareto": False, "energy_drift": o.energy_drift, "note": note,
                    "reproduced": o.reproduced,
                })
        return out


def _expected_dt(deck, limits):
    t = deck["time"]
    if "dt" in t:
        return float(t["dt"])
    rf = t.get("rayleigh_fraction", DEFAULT_FRACTIONS["rayleigh_fraction"])
    bf = t.get("bond_fraction", DEFAULT_FRACTIONS["bond_fraction"])
    dt = rf * limits["rayleigh_time"]
    if limits["bond_limit"] is not None:
        dt = min(dt, bf * limits["bond_limit"])
    return dt


def _join(a, b):
    return f"{a}; {b}" if a else b


def _fmt(x):
    return "n/a" if x is None else f"{x:.4g}"


def mark_pareto(rows):
    """Per (case, metric): a row is on the Pareto front when no other row is at least as fast and
    at least as accurate and strictly better in one of the two. Rows without an error or a time
    (unstable, reference) take no part."""
    groups = {}
    for row in rows:
        if row["error"] is not None and row["wall_time_s"] is not None and row["status"] == "ok":
            groups.setdefault((row["case"], row["metric"]), []).append(row)
    for members in groups.values():
        for row in members:
            t, e = row["wall_time_s"], row["error"]
            row["pareto"] = not any((o["wall_time_s"] <= t and o["error"] <= e)
                                    and (o["wall_time_s"] < t or o["error"] < e) for o in members)
    return rows


# ---- writing -----------------------------------------------------------------------------------

def _csv_value(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


def write_csv(path, rows):
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for row in rows:
        writer.writerow([_csv_value(row[c]) for c in CSV_COLUMNS])
    path.write_text(buffer.getvalue(), encoding="utf-8")


def _json_clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_clean(v) for v in x]
    if isinstance(x, np.generic):
        return _json_clean(x.item())
    return x


def _g(x, digits=3):
    if x is None:
        return "-"
    if isinstance(x, float) and not math.isfinite(x):
        return "nan"
    return f"{x:.{digits}g}"


def markdown_table(rows):
    """The table as Markdown: one line per run (its metrics' errors side by side, * on a Pareto
    point); settings that shared a run with another are listed on one line."""
    lines = ["| case | setting | dt [s] | dt / auto | steps | wall [s] | error (relative) | energy drift | status |",
             "|---|---|---|---|---|---|---|---|---|"]
    runs, shared = {}, {}
    for r in rows:
        key = (r["case"], r["knob"], r["value"])
        if r["note"] and "same run" in r["note"]:
            target = r["note"].split("same dt as ", 1)[1].split(":", 1)[0]
            group = shared.setdefault((r["case"], r["knob"], target), [])
            if key not in group:
                group.append(key)
            continue
        runs.setdefault(key, []).append(r)
    for (case, knob, value), members in runs.items():
        r = members[0]
        errors = []
        for m in members:
            if m["status"] == "reference":
                text = "reference"
            elif m["error"] is None:
                text = "-"
            else:
                text = f"{m['error']:.2g}" + (" *" if m["pareto"] else "")
            errors.append(f"{m['metric']} {text}")
        lines.append(f"| {case} | {knob} = {value:g} | {_g(r['dt'])} | {_g(r['dt_fraction_of_auto'])} "
                     f"| {r['steps'] if r['steps'] is not None else '-'} | {_g(r['wall_time_s'])} "
                     f"| {'; '.join(errors)} | {_g(r['energy_drift'], 2)} | {r['status']} |")
    for (case, knob, target), keys in shared.items():
        values = ", ".join(f"{v:g}" for _, _, v in keys)
        lines.append(f"| {case} | {knob} = {values} | | | | | same run as {target} | | |")
    return "\n".join(lines) + "\n"


def write_plot(path, rows, echo):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        echo("matplotlib is not installed (pip install -e '.[plots]'): accuracy.png skipped")
        return None
    fig, (ax, ax_dt) = plt.subplots(1, 2, figsize=(14.0, 6.0))
    markers = {"hertz_impact": "o", "hertz_impact_damped": "s", "cantilever": "^", "compression": "D"}
    keys = []
    for r in rows:
        if (r["case"], r["metric"]) not in keys:
            keys.append((r["case"], r["metric"]))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (case, metric) in enumerate(keys):
        pts = [r for r in rows if r["case"] == case and r["metric"] == metric and r["status"] == "ok"
               and r["error"] is not None and r["error"] > 0 and r["wall_time_s"]]
        pts = list({(r["dt"], r["skin_fraction"]): r for r in pts}.values())   # a shared run once
        if not pts:
            continue
        colour, marker = colours[k % len(colours)], markers.get(case, "o")
        line = sorted((r for r in pts if r["knob"] != "skin_fraction"), key=lambda r: r["dt"])
        ax.plot([r["wall_time_s"] for r in line], [r["error"] for r in line], "-", color=colour, lw=1,
                marker=marker, ms=4, label=f"{case}: {metric}")
        ax_dt.plot([r["dt_fraction_of_auto"] for r in line], [r["error"] for r in line], "-", color=colour, lw=1,
                   marker=marker, ms=4, label=f"{case}: {metric}")
        skins = [r for r in pts if r["knob"] == "skin_fraction"]
        if skins:
            ax.plot([r["wall_time_s"] for r in skins], [r["error"] for r in skins], "x", color=colour, ms=6)
        front = [r for r in pts if r["pareto"]]
        ax.plot([r["wall_time_s"] for r in front], [r["error"] for r in front], "o", ms=10, mfc="none",
                mec="black", mew=1.0)
        for r in line:
            ax.annotate(f"{r['dt_fraction_of_auto']:.2g}", (r["wall_time_s"], r["error"]), fontsize=6,
                        xytext=(3, 3), textcoords="offset points", color=colour)
        bad = sorted({r["dt_fraction_of_auto"] for r in rows if r["case"] == case and r["status"] == "unstable"
                      and r["dt_fraction_of_auto"]})
        if bad:
            ax_dt.axvline(bad[0], color=colour, lw=0.8, ls=":")
    ax.plot([], [], "o", ms=10, mfc="none", mec="black", label="Pareto front")
    for a in (ax, ax_dt):
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_ylabel("relative error")
        a.grid(True, which="both", lw=0.3)
    ax.set_xlabel("stepping wall time [s] (median of repeats)")
    ax.set_title("Run time against error (labels: dt / automatic dt; x: skin sweep)", fontsize=10)
    ax_dt.set_xlabel("dt / automatic dt (rayleigh_fraction = bond_fraction = 0.2)")
    ax_dt.set_title("Error against dt (dotted: first unstable setting of the case)", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _machine():
    model = None
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    import numba

    from dembond.io.provenance import _git

    commit = _git("rev-parse", "HEAD")
    dirty = _git("status", "--porcelain", "--", ".")
    return {"cpu": model or platform.processor(), "cpu_count": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": np.__version__, "numba": numba.__version__,
            "numba_threads": numba.config.NUMBA_NUM_THREADS, "git_commit": commit,
            "git_dirty": None if dirty is None else bool(dirty)}


# ---- entry point -------------------------------------------------------------------------------

def run_accuracy(out_dir: Path, quick: bool = False, threads: int | None = None, echo=print) -> list[dict]:
    """Run the studies, write accuracy.csv / .json / .md / .png into out_dir and return the rows.

    quick: a few settings per case and shorter runs, one timed repeat (seconds; for tests).
    threads: passed to the engine (None: its size rule, one thread for these small scenes)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "work").mkdir(exist_ok=True)
    repeats = 0 if quick else 3   # quick: the measurement run is also the timed one
    started = time.monotonic()
    started_utc = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    load_start = os.getloadavg()
    echo(f"{COMMAND}{' (quick)' if quick else ''}: writing {out_dir}; load average {load_start[0]:.2f}")
    rows, checks, limits, case_loads = [], {}, {}, {}
    for cls in CASES:
        case = cls(quick)
        case.prepare(out_dir / "work", echo)
        study = Study(case, out_dir, repeats, threads, echo)
        before = os.getloadavg()
        rows += study.run()
        case_loads[case.name] = {"before": list(before), "after": list(os.getloadavg())}
        checks[case.name] = case.checks
        limits[case.name] = {k: study.limits.get(k) for k in ("rayleigh_time", "bond_limit", "dt", "dt_source")}
    mark_pareto(rows)
    for name, case_checks in checks.items():
        for key, check in case_checks.items():
            if key.endswith("_convergence"):
                echo(f"  {name} {key[:-len('_convergence')]}: reference {check['reference_setting']}"
                     + (f", two finest differ by {check['two_finest_relative_difference']:.2g}"
                        if "two_finest_relative_difference" in check else "")
                     + (f", dt x {NOISE_FACTOR} changes it by {check['perturbed_dt_relative_difference']:.2g}"
                        if "perturbed_dt_relative_difference" in check else ""))
    meta = {
        "command": COMMAND + (" (quick)" if quick else ""),
        "argv": list(sys.argv),
        "quick": quick,
        "repeats": repeats,
        "threads_requested": threads,
        "started_utc": started_utc,
        "total_wall_time_s": time.monotonic() - started,
        "machine": _machine(),
        "load_average": {"start": list(load_start), "end": list(os.getloadavg()), "per_case": case_loads},
        "default_fractions": DEFAULT_FRACTIONS,
        "default_skin_fraction": _default_skin(),
        "limits": limits,
        "reference_checks": checks,
        "wall_time": ("stepping_time_s of the measurement run (quick)" if quick else
                      "median of the repeats' stepping_time_s (run_info.json): jitted chunks only"),
        "error": "|measured / reference - 1|",
    }
    write_csv(out_dir / "accuracy.csv", rows)
    (out_dir / "accuracy.json").write_text(json.dumps(_json_clean({"meta": meta, "rows": rows}), indent=1) + "\n",
                                           encoding="utf-8")
    (out_dir / "accuracy.md").write_text(markdown_table(rows), encoding="utf-8")
    plot = write_plot(out_dir / "accuracy.png", rows, echo)
    echo(f"wrote {out_dir / 'accuracy.csv'}, accuracy.json, accuracy.md" + (", accuracy.png" if plot else "")
         + f" in {meta['total_wall_time_s']:.0f} s")
    return rows


if __name__ == "__main__":   # python -m dembond.bench.accuracy OUT_DIR [--quick]
    run_accuracy(Path(sys.argv[1] if len(sys.argv) > 1 else "bench-accuracy"), quick="--quick" in sys.argv)
