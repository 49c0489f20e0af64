"""The deck reference is read from the models (deck/reference.py): every key documents its meaning
and unit, docs/deck.md is the generator's output, and `dembond keys` prints it."""

from pathlib import Path

import pytest
from click.testing import CliRunner

from dembond.cli import main
from dembond.deck.reference import find_keys, key_entries, markdown_reference

DOCS = Path(__file__).resolve().parents[2] / "docs" / "deck.md"


def test_every_key_has_a_meaning_and_every_value_a_unit():
    entries = key_entries()
    assert len(entries) > 150  # the walk reached the nested sections (a broken walk finds a handful)
    undocumented = [e.dotted for e in entries if not e.meaning]
    unitless = [e.dotted for e in entries if not e.section and not e.unit]
    assert not undocumented, f"keys without a description: {undocumented}"
    assert not unitless, f"keys without a unit ('-' for none): {unitless}"


def test_docs_deck_md_is_the_generated_reference():
    assert DOCS.read_text(encoding="utf-8") == markdown_reference(), (
        "docs/deck.md is out of date: python -m dembond.deck.reference > docs/deck.md")


def test_reference_states_units_defaults_and_ranges():
    (stiffness,) = find_keys("bonds.normal_stiffness")
    assert (stiffness.unit, stiffness.default, stiffness.allowed) == ("N/m^3", "required", "> 0")
    (damping,) = find_keys("bonds.damping.normal")
    assert (damping.default, damping.allowed) == ("0.7", "in [0, 1)")
    density = find_keys("materials.oxide.density")  # a mapping key may be any name
    assert [e.dotted for e in density] == ["materials.<name>.density"]


def test_keys_command_prints_a_section_and_one_key():
    result = CliRunner().invoke(main, ["keys", "bonds.normal_stiffness"])
    assert result.exit_code == 0
    assert "N/m^3" in result.output and "default required" in result.output and "S_n" in result.output
    section = CliRunner().invoke(main, ["keys", "bonds"]).output
    assert "bonds.shear_strength" in section and "bonds.damping.tangential" in section
    assert "walls" not in section


def test_keys_command_refuses_an_unknown_key_with_a_hint():
    result = CliRunner().invoke(main, ["keys", "bonds.normal_stifness"])
    assert result.exit_code == 2 and "did you mean 'bonds.normal_stiffness'" in result.output


@pytest.mark.parametrize("key", ["particles[0].list[0].radius", "walls.motion.servo.force", "time.dt"])
def test_list_items_may_be_written_or_left_out(key):
    assert find_keys(key)
