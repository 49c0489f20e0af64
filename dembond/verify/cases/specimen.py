"""Specimens: the packing a `pack` source makes, and the UCS test's similarity under stiffness scaling."""

import math

import h5py
import numpy as np

from .. import scenes
from ..case import CLOSED_FORM, DECK_TARGET, MODEL_IDENTITY, case

OXIDE = {"density": 2650.0, "youngs_modulus": 2.0e10, "poisson_ratio": 0.25}
STEEL = {"density": 7850.0, "youngs_modulus": 2.1e11, "poisson_ratio": 0.30}
R_MIN, R_MAX = 4.0e-4, 6.0e-4
KS_CRITICAL_1PCT = 1.628   # Kolmogorov-Smirnov: sqrt(n) D exceeds this with probability 0.01


def _frame0(run_dir):
    with h5py.File(run_dir / "results.h5", "r") as f:
        return np.array(f["particles/all/position/value"][0]), np.array(f["particles/all/radius"])


@case("packing", title="Packed cylinder: solid fraction, radius distribution, overlaps, containment",
      group="Specimens", source="the deck's targets (DECK.md `pack`); Kolmogorov-Smirnov test of the radii",
      proves="a `pack` source delivers the fraction and the size distribution the deck asks for", quick=True)
def packing(rec):
    """`dembond run` of a deck whose particles are a `pack` source: a cylinder D = 8 mm, H = 16 mm,
    radii uniform in [0.4, 0.6] mm, solid fraction 0.55 (about 800 spheres; a few steps, the frame
    at t = 0 is read from results.h5). Expected: the fraction within 0.005 of the target (the
    packer's own guarantee, tests/unit/test_packing.py); the radii uniform on [R_min, R_max]
    (Kolmogorov-Smirnov statistic sqrt(n) D below 1.628, the 1 % critical value); the largest
    overlap at most 1e-3 of the mean radius; every sphere inside the cylinder."""
    radius, height, target = 4.0e-3, 1.6e-2, 0.55
    deck = scenes.deck("packing", {"oxide": OXIDE}, [scenes.interaction("oxide", "oxide", 0.5, 0.5)],
                       particles=[{"material": "oxide", "pack": {
                           "region": {"cylinder": {"base": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0],
                                                   "radius": radius, "height": height}},
                           "radius": {"distribution": "uniform", "min": R_MIN, "max": R_MAX},
                           "solid_fraction": target}}], seed=4, end=1.0e-6)
    deck["output"] = {"sample_every": 1.0, "frames_every": 1.0, "checkpoint_every": 1.0}
    run_dir, _ = scenes.run(deck, rec.work_dir)
    pos, r = _frame0(run_dir)
    n = r.shape[0]
    fraction = float(np.sum(4.0 / 3.0 * math.pi * r ** 3)) / (math.pi * radius ** 2 * height)
    rec.abs("solid fraction", fraction, target, 0.005, "deck target (packer guarantee 0.005)", DECK_TARGET)
    u = np.sort((r - R_MIN) / (R_MAX - R_MIN))
    k = np.arange(1, n + 1)
    d_ks = float(max(np.max(k / n - u), np.max(u - (k - 1) / n)))
    rec.at_most(f"radii: Kolmogorov-Smirnov sqrt(n) D against uniform (n = {n})", math.sqrt(n) * d_ks,
                KS_CRITICAL_1PCT, "uniform [R_min, R_max], 1 % critical value", DECK_TARGET)
    rec.within("radii: smallest and largest inside [R_min, R_max] (1 = yes)",
               float(r.min() >= R_MIN and r.max() <= R_MAX), 1.0, 1.0, "truncation", DECK_TARGET, expected=1.0)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    overlap = (r[:, None] + r[None, :] - d)[np.triu_indices(n, 1)]
    rec.at_most("largest overlap / mean radius", max(float(overlap.max()), 0.0) / float(r.mean()), 1e-3,
                "packer guarantee (engine/packing.py TOLERANCE)", MODEL_IDENTITY)
    outside = np.maximum.reduce([np.hypot(pos[:, 0], pos[:, 1]) + r - radius, r - pos[:, 2], pos[:, 2] + r - height])
    rec.at_most("largest distance outside the cylinder / mean radius", max(float(outside.max()), 0.0)
                / float(r.mean()), 1e-9, "every sphere inside the region", MODEL_IDENTITY)
    edges = np.linspace(R_MIN, R_MAX, 11)
    counts, _ = np.histogram(r, edges)
    centres = 0.5 * (edges[1:] + edges[:-1]) * 1e3
    rec.figure("radii", f"Packed cylinder: radius histogram ({n} spheres)", "radius [mm]", "spheres per bin").add(
        "dembond", centres, counts, "points").add("uniform (expected)", centres, [n / 10.0] * 10, "dashed")


# ---- UCS similarity ----------------------------------------------------------------------------

SCALE = 4.0   # a power of two: every scaled quantity below is exact in binary floating point


def ucs_deck(name, k):
    """A small UCS specimen (D = 6 mm, H = 12 mm, about 340 spheres, configs/bench/accuracy/
    compression.yaml) with every modulus, bond stiffness and strength times k, the platen speed
    times sqrt(k) and every time (end, outputs) over sqrt(k)."""
    root = math.sqrt(k)
    oxide = dict(OXIDE, youngs_modulus=OXIDE["youngs_modulus"] * k)
    steel = dict(STEEL, youngs_modulus=STEEL["youngs_modulus"] * k)
    deck = scenes.deck(
        name, {"oxide": oxide, "steel": steel},
        [scenes.interaction("oxide", "oxide", 0.5, 0.5), scenes.interaction("oxide", "steel", 0.5, 0.3)],
        particles=[{"material": "oxide", "pack": {
            "region": {"cylinder": {"base": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0], "radius": 3.0e-3,
                                    "height": 1.2e-2}},
            "radius": {"distribution": "uniform", "min": R_MIN, "max": R_MAX}, "solid_fraction": 0.55}}],
        bonds={"normal_stiffness": 2.0e13 * k, "shear_stiffness": 8.0e12 * k, "normal_strength": 2.0e7 * k,
               "shear_strength": 2.0e7 * k, "materials": [["oxide", "oxide"]]},
        walls=[{"name": "bottom", "material": "steel", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}},
               {"name": "top", "material": "steel", "plane": {"point": [0, 0, 1.2e-2], "normal": [0, 0, -1]},
                "motion": {"velocity": [0.0, 0.0, -0.24 * root]}}],
        seed=3, end=6.0e-4 / root,
        stop={"force_drop": {"wall": "top", "fraction": 0.8}},
        protocol={"kind": "ucs", "load": "top", "support": "bottom", "axis": [0, 0, -1], "length": 1.2e-2,
                  "area": 2.8274334e-5})
    deck["output"] = {"sample_every": 5.0e-7 / root, "frames_every": 0, "checkpoint_every": 6.0e-4 / root}
    return deck


@case("ucs-scaling", title="UCS similarity: stiffness and strength x k give modulus and strength x k",
      group="Specimens", source="dimensional analysis of MODEL.md 3-6 (every force law is homogeneous in the "
      "moduli)", proves="the UCS protocol's modulus and strength scale exactly with the specimen's stiffness",
      quick=True)
def ucs_scaling(rec):
    """Two UCS runs of the same packed specimen (same seed: the packing is geometric): the base
    deck and one with every Young's modulus, bond stiffness and strength times k = 4. With the
    platen speed times sqrt(k) and all times over sqrt(k), the scaled run is the base run in the
    time t sqrt(k): Hertz and bond forces scale with the moduli, the Hertz damping
    sqrt(S_n m) v and the bond and particle damping with the forces, the automatic dt
    (T_R ~ 1/sqrt(G), 2/omega_max ~ 1/sqrt(S)) by 1/sqrt(k). So the strain at the peak is the
    same and the modulus and the UCS are k times the base values, up to round-off (1e-6
    relative); a force law that is not homogeneous in the moduli (or a time step that does not
    follow them) breaks the similarity."""
    results = {}
    for k in (1.0, SCALE):
        run_dir, summary = scenes.run(ucs_deck(f"ucs-k{k:g}", k), rec.work_dir)
        results[k] = (summary.get("protocol") or {}, run_dir)
    base, scaled = results[1.0][0], results[SCALE][0]
    for key, label in (("youngs_modulus", "Young's modulus"), ("peak_stress", "UCS (peak stress)")):
        rec.rel(f"{label}: scaled / base", (scaled.get(key) or math.nan) / (base.get(key) or math.nan), SCALE, 1e-6,
                f"x k = {SCALE:g}", CLOSED_FORM)
    rec.rel("strain at the peak: scaled / base", (scaled.get("strain_at_peak") or math.nan)
            / (base.get("strain_at_peak") or math.nan), 1.0, 1e-6, "similarity: unchanged", CLOSED_FORM)
    fig = rec.figure("stress-strain", f"UCS: stress-strain of the base and the x{SCALE:g} specimen",
                     "strain", "stress [MPa]")
    for k, (_, run_dir) in results.items():
        table = np.genfromtxt(run_dir / "stress_strain.csv", delimiter=",", names=True)
        fig.add(f"k = {k:g} (stress / k)", table["strain"], table["stress"] / k * 1e-6,
                "line" if k == 1.0 else "dashed")
