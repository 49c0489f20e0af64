"""The unit-mistake guard (deck/plausible.py): a value far outside its quantity's physical range is
accepted with a warning naming the key and the likely unit, and an instability that follows names
the warned key."""

import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from dembond.cli import main
from dembond.deck import load_deck

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
IMPACT = (CONFIGS / "two_sphere_impact.yaml").read_text()


def _deck(tmp_path, text):
    path = tmp_path / "deck.yaml"
    path.write_text(text)
    return load_deck(path)


@pytest.mark.parametrize("old, new, key, hint", [
    ("youngs_modulus: 4.8e10", "youngs_modulus: 48", "materials.glass.youngs_modulus", "48 GPa = 4.8e+10"),
    ("density: 2800.0", "density: 2.8", "materials.glass.density", "2.8 g/cm^3 (or kg/dm^3) = 2.8e+03"),
    ("radius: 0.010, velocity: [10.0", "radius: 10.0, velocity: [10.0", "particles[0].list[0].radius",
     "10 mm = 0.01"),
])
def test_a_value_in_the_wrong_unit_is_named_with_the_likely_unit(tmp_path, old, new, key, hint):
    assert old in IMPACT
    warnings = _deck(tmp_path, IMPACT.replace(old, new, 1)).unit_warnings
    assert len(warnings) == 1
    text = warnings[0].format()
    assert re.match(rf"^.*deck\.yaml:\d+:\d+: {re.escape(key)}: ", text), text
    assert f"did you mean {hint}?" in text, text


@pytest.mark.parametrize("deck", sorted(CONFIGS.glob("*.yaml")), ids=lambda p: p.name)
def test_the_example_decks_raise_no_unit_warning(deck):
    assert load_deck(deck).unit_warnings == []


def test_validate_warns_and_still_exits_0(tmp_path):
    path = tmp_path / "deck.yaml"
    path.write_text(IMPACT.replace("youngs_modulus: 4.8e10", "youngs_modulus: 48"))
    result = CliRunner().invoke(main, ["validate", str(path)])
    assert result.exit_code == 0
    assert "warning:" in result.stderr and "materials.glass.youngs_modulus" in result.stderr


def test_an_instability_after_a_unit_warning_names_the_key(tmp_path, monkeypatch):
    """E = 48 Pa instead of 48 GPa, with the time step the real glass needs: the spheres at 10 m/s
    sink into each other by more than half a radius (exit 3), and the message points at the
    modulus, not only at the time step."""
    monkeypatch.chdir(tmp_path)
    text = IMPACT.replace("youngs_modulus: 4.8e10", "youngs_modulus: 48").replace("  end: 1.5e-4",
                                                                                 "  end: 1.0e-3\n  dt: 1.0e-6")
    (tmp_path / "deck.yaml").write_text(text)
    result = CliRunner().invoke(main, ["run", "deck.yaml", "-q"])
    assert result.exit_code == 3, result.output + result.stderr
    assert "check materials.glass.youngs_modulus first" in result.stderr


def test_a_refusal_that_follows_from_a_unit_mistake_names_the_key(tmp_path, monkeypatch):
    """E = 48 Pa: the automatic step grows with 1/sqrt(E) beyond the whole run, which is refused
    (exit 2) naming time.end and, first, the modulus."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "deck.yaml").write_text(IMPACT.replace("youngs_modulus: 4.8e10", "youngs_modulus: 48"))
    result = CliRunner().invoke(main, ["run", "deck.yaml", "-q"])
    assert result.exit_code == 2, result.output + result.stderr
    assert "time.end" in result.output and "check materials.glass.youngs_modulus first" in result.output
