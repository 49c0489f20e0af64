"""The test protocols end to end (issue 4): decks through `dembond run`, results from
`dembond summarize`'s protocol section."""

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from dembond.deck import load_deck, resolved_yaml

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _example(name):
    """An example deck as a plain dict, every default filled in (resolved.yaml's form)."""
    return yaml.safe_load(resolved_yaml(load_deck(CONFIGS / f"{name}.yaml")))


def _run(deck_path):
    result = subprocess.run([sys.executable, "-m", "dembond.cli", "run", str(deck_path), "-q"],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    data = yaml.safe_load(deck_path.read_text())
    return json.loads((Path(data["output"]["dir"]) / "summary.json").read_text())


SC_COLUMN = """\
    name: sc
    materials:
      soft: {{density: 2650.0, youngs_modulus: 1.0e7, poisson_ratio: 0.25}}
    interactions:
      - {{materials: [soft, soft], restitution: 0.5, friction: 0.0}}
    particles:
      - material: soft
        lattice: {{kind: sc, region: {{box: {{min: [0, 0, 0], max: [4.0e-3, 4.0e-3, 1.6e-2]}}}}, radius: 5.0e-4}}
    bonds:
      normal_stiffness: 1.0e13
      shear_stiffness: 4.0e12
      normal_strength: .inf
      shear_strength: .inf
      contact_radius_factor: 1.05
    groups:
      - {{name: bottom, region: {{box: {{min: [-1, -1, -1], max: [1, 1, 6.0e-4]}}}}, motion: fixed}}
      - {{name: top, region: {{box: {{min: [-1, -1, 1.54e-2], max: [1, 1, 1]}}}}, motion: {{velocity: [0, 0, -0.02]}}}}
    time: {{end: 4.0e-4}}
    protocol: {{kind: ucs, load: top, support: bottom, axis: [0, 0, -1], length: {length}, area: {area}}}
    output: {{dir: {out}, sample_every: 4.0e-6, frames_every: 0, checkpoint_every: 4.0e-4}}
    """


def test_simple_cubic_lattice_modulus_is_sn_a_over_l(tmp_path):
    """A bonded simple-cubic column (4 x 4 x 16 spheres, L = 2R = 1 mm) compressed between its end
    layers: each column of bonds is a chain of springs S_n A, so E = S_n A / L (stress over the
    4 x 4 L^2 section, strain over the 15 L between the end layers' centres). Soft particles
    (E = 10 MPa) keep the Hertz overlay below 0.1 % of the bonds' stiffness. Tolerance 1 %."""
    length, area = 15 * 1.0e-3, 16 * 1.0e-6
    deck = tmp_path / "sc.yaml"
    deck.write_text(textwrap.dedent(SC_COLUMN.format(length=length, area=area, out=tmp_path / "out")))
    summary = _run(deck)
    expected = 1.0e13 * math.pi * 5.0e-4 ** 2 / 1.0e-3
    assert summary["protocol"]["youngs_modulus"] == pytest.approx(expected, rel=0.01)


def _coarsen(deck):
    """Spheres 1.5x larger (about 3.4x fewer), at a fraction the smaller specimen can reach."""
    pack = deck["particles"][0]["pack"]
    pack["radius"] = {"distribution": "uniform", "min": 6.0e-4, "max": 9.0e-4}
    pack["solid_fraction"] = 0.52


def _scaled_tension(tmp_path, k, name):
    """configs/direct_tension.yaml at a reduced size, with every stiffness and strength times k.

    Dynamic similarity: time scales as 1/sqrt(k) (wave speeds grow as sqrt(k)), so the grip speed
    is multiplied and the end time divided by sqrt(k); the automatic dt scales the same way and the
    same packing (same seed) is bonded, so the runs are the same in dimensionless form."""
    deck = _example("direct_tension")
    deck["name"] = name
    _coarsen(deck)
    deck["materials"]["oxide"]["youngs_modulus"] *= k
    for key in ("normal_stiffness", "shear_stiffness", "normal_strength", "shear_strength"):
        deck["bonds"][key] *= k
    grip = next(g for g in deck["groups"] if g["name"] == "top_grip")
    grip["motion"]["velocity"] = [0, 0, 0.1 * math.sqrt(k)]
    deck["time"]["end"] /= math.sqrt(k)
    deck["output"] = {"dir": str(tmp_path / name), "sample_every": 2.0e-6 / math.sqrt(k), "frames_every": 0,
                      "checkpoint_every": 1.0}
    deck.pop("stop", None)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(deck))
    return _run(path)["protocol"]


@pytest.mark.slow
def test_stiffness_and_strength_scaling(tmp_path):
    """Multiplying every stiffness- and strength-like input (particle E, S_n, S_t, sigma_max,
    tau_max) by k = 4 multiplies the modulus and the peak strength by 4 and leaves the strain at
    the peak unchanged: within 0.5 % on the same packing (issue 4)."""
    base = _scaled_tension(tmp_path, 1.0, "k1")
    scaled = _scaled_tension(tmp_path, 4.0, "k4")
    assert scaled["youngs_modulus"] / base["youngs_modulus"] == pytest.approx(4.0, rel=0.005)
    assert scaled["peak_stress"] / base["peak_stress"] == pytest.approx(4.0, rel=0.005)
    assert scaled["strain_at_peak"] == pytest.approx(base["strain_at_peak"], rel=0.005)


@pytest.mark.parametrize("name", ["ucs", "brazilian", pytest.param("three_point_bending", marks=pytest.mark.slow),
                                  "direct_tension"])
def test_example_protocol_deck_runs_at_reduced_size(tmp_path, name):
    """Each example protocol deck, with spheres 1.5x larger (about 3.4x fewer), runs to completion
    and its summary holds finite, physically sensible values: a positive strength, a peak before
    the end (failure after the peak), a positive modulus where the protocol defines one."""
    deck = _example(name)
    _coarsen(deck)
    deck["output"]["dir"] = str(tmp_path / name)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(deck))
    summary = _run(path)
    protocol = summary["protocol"]
    assert "error" not in protocol, protocol
    assert protocol["peak_stress"] > 0 and math.isfinite(protocol["peak_stress"])
    assert protocol["peak_at_end"] is False, "the specimen must fail after its peak"
    assert protocol["post_peak_drop"] < 0.9
    if protocol["kind"] in ("ucs", "tension"):
        assert protocol["youngs_modulus"] > 0 and protocol["modulus_fit"]["r_squared"] > 0.95
    assert summary["bonds"]["broken_tensile"] + summary["bonds"]["broken_shear"] > 0


def test_fretting_deck_runs_at_reduced_size(tmp_path):
    """configs/fretting.yaml with coarser spheres and one stroke cycle: the servo-held, oscillating
    ball wears the layer; the summary counts the cycles and a finite, non-negative worn volume."""
    deck = _example("fretting")
    pack = deck["particles"][0]["pack"]
    pack["radius"] = {"distribution": "uniform", "min": 4.0e-4, "max": 5.5e-4}
    pack["solid_fraction"] = 0.52
    deck["time"]["end"] = 5.0e-4
    deck["groups"][0]["region"]["box"]["max"][2] = 6.5e-4  # the clamped bottom row of the coarser layer
    deck["output"] = {"dir": str(tmp_path / "fretting"), "sample_every": 5.0e-6, "frames_every": 1.0e-4,
                      "checkpoint_every": 1.0}
    path = tmp_path / "fretting.yaml"
    path.write_text(yaml.safe_dump(deck))
    protocol = _run(path)["protocol"]
    assert "error" not in protocol, protocol
    assert protocol["cycles"] == pytest.approx(1.0, rel=1e-3)
    assert protocol["worn_volume"] >= 0 and math.isfinite(protocol["worn_volume"])
    assert (tmp_path / "fretting" / "wear.csv").is_file()


def test_agglomerate_impact_deck_runs_at_reduced_size(tmp_path):
    """configs/agglomerate_impact.yaml with a 4 mm ball (about 260 spheres): the impact breaks
    bonds; kinetic energy falls and the ledger shows dissipation."""
    deck = _example("agglomerate_impact")
    pack = deck["particles"][0]["pack"]
    pack["region"]["sphere"] = {"center": [0.0, 0.0, 4.1e-3], "radius": 4.0e-3}
    pack["solid_fraction"] = 0.55
    deck["time"]["end"] = 1.5e-4
    deck["output"]["dir"] = str(tmp_path / "impact")
    path = tmp_path / "impact.yaml"
    path.write_text(yaml.safe_dump(deck))
    protocol = _run(path)["protocol"]
    assert "error" not in protocol, protocol
    assert 0 < protocol["broken_fraction"] < 1
    assert protocol["kinetic_energy_final"] < protocol["kinetic_energy_max"]
    assert protocol["dissipated_energy"] > 0
