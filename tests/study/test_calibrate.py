"""Calibration on the small bonded UCS specimen: targets set from a run with known bond parameters
(the same three packings), which the calibration, started from the deck's own values, must recover
within 2 % in at most 8 iterations; running it again resumes without running anything."""

import csv
import json

import pytest
from click.testing import CliRunner

from dembond.cli import main
from dembond.deck import load_deck
from studyfiles import BASE, write

# Known parameters: stiffness x 1.6 and strength x 1.3 from the deck's (S_t/S_n and tau/sigma kept).
TRUTH = {"bonds.normal_stiffness": 3.2e13, "bonds.shear_stiffness": 1.28e13,
         "bonds.normal_strength": 2.6e7, "bonds.shear_strength": 2.6e7}


def _invoke(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result


def test_calibration_recovers_known_bond_parameters(tmp_path):
    row = ", ".join(f"{k}: {v!r}" for k, v in TRUTH.items())
    truth = write(tmp_path, "truth.yaml", f"""\
        base: {BASE}
        dir: {tmp_path / 'truth'}
        design: {{kind: table, rows: [{{{row}}}]}}
        replicates: {{seeds: [1, 2, 3]}}
        collect: [protocol.youngs_modulus, protocol.peak_stress]
        """)
    assert _invoke("sweep", truth).exit_code == 0
    target = next(csv.DictReader((tmp_path / "truth" / "results.csv").open()))
    modulus, strength = float(target["protocol.youngs_modulus.mean"]), float(target["protocol.peak_stress.mean"])

    path = write(tmp_path, "calibrate.yaml", f"""\
        deck: {BASE}
        dir: {tmp_path / 'cal'}
        targets: {{youngs_modulus: {modulus!r}, peak_stress: {strength!r}}}
        tolerance: 0.01
        replicates: {{seeds: [1, 2, 3]}}
        """)
    result = _invoke("calibrate", path)
    assert result.exit_code == 0, result.output
    history = json.loads((tmp_path / "cal" / "history.json").read_text())
    iterations = history["iterations"]
    errors = [[round(100 * q["error"], 2) for q in it["quantities"]] for it in iterations]  # per cent
    assert history["converged"] and len(iterations) <= 8, errors
    last = iterations[-1]
    assert all(abs(q["error"]) <= 0.01 for q in last["quantities"])
    for key, value in TRUTH.items():
        assert last["parameters"][key] == pytest.approx(value, rel=0.02), key

    calibrated = tmp_path / "cal" / "calibrated.yaml"
    deck = load_deck(calibrated)
    assert deck.bonds.normal_stiffness == last["parameters"]["bonds.normal_stiffness"]
    assert deck.bonds.shear_strength == last["parameters"]["bonds.shear_strength"]
    assert "# A small uniaxial compression (UCS) specimen" in calibrated.read_text()  # the deck's comments kept

    attempts = [c["attempts"] for k in range(1, len(iterations) + 1)
                for c in json.loads((tmp_path / "cal" / "iterations" / f"{k:02d}" / "manifest.json")
                                    .read_text())["cases"]]
    again = _invoke("calibrate", path)
    assert again.exit_code == 0, again.output
    assert json.loads((tmp_path / "cal" / "history.json").read_text())["iterations"] == iterations
    assert [c["attempts"] for k in range(1, len(iterations) + 1)
            for c in json.loads((tmp_path / "cal" / "iterations" / f"{k:02d}" / "manifest.json").read_text())["cases"]
            ] == attempts, "a resumed calibration must not run its finished cases again"
