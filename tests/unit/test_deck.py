"""The deck loader: a valid deck resolves and round-trips; bad decks name file, line and key."""

import re
import textwrap

import pytest

from dembond.deck import Deck, DeckError, load_deck, resolved_yaml
from dembond.deck.models import VelocityMotion

# Line numbers in the cases below refer to this text (line 1 = `format: 1`).
VALID = textwrap.dedent("""\
    format: 1
    name: ucs
    seed: 7
    materials:
      oxide: {density: 5240.0, youngs_modulus: 1.0e11, poisson_ratio: 0.25}
      steel: {density: 7850.0, youngs_modulus: 2.1e11, poisson_ratio: 0.3}
    interactions:
      - materials: [oxide, oxide]
        restitution: 0.5
        friction: 0.5
      - {materials: [oxide, steel], restitution: 0.5, friction: 0.3}
    particles:
      - material: oxide
        lattice:
          kind: fcc
          region: {box: {min: [0, 0, 0], max: [1.0e-3, 1.0e-3, 2.0e-3]}}
          radius: 5.0e-5
      - material: oxide
        list:
          - {position: [0, 0, 0.01], radius: 1.0e-4, velocity: [1, 0, 0]}
    bonds:
      formation_time: 0.0
      normal_stiffness: 2.0e15
      shear_stiffness: 1.0e15
      normal_strength: 2.0e8
      shear_strength: .inf
      scatter: {strength: {distribution: weibull, modulus: 10}}
    walls:
      - name: bottom
        material: steel
        plane: {point: [0, 0, 0], normal: [0, 0, 1]}
      - name: top
        material: steel
        plane: {point: [0, 0, 2.0e-3], normal: [0, 0, -1]}
        motion: {velocity: [0, 0, -0.05], start: 1.0e-5}
    groups:
      - name: clamp
        region: {box: {min: [-1, -1, -1], max: [1, 1, 1.0e-4]}}
        motion: fixed
    gravity: [0, 0, -9.81]
    time:
      end: 2.0e-3
      dt: auto
    stop:
      force_drop: {wall: top, fraction: 0.5}
    output:
      frames_every: 1.0e-4
    """)

LATTICE_BLOCK = """\
    lattice:
      kind: fcc
      region: {box: {min: [0, 0, 0], max: [1.0e-3, 1.0e-3, 2.0e-3]}}
      radius: 5.0e-5
"""
PACK_BLOCK = """\
    pack:
      region: {box: {min: [0, 0, 0], max: [1.0e-3, 1.0e-3, 2.0e-3]}}
      radius: {distribution: uniform, min: 4.0e-5, max: 6.0e-5}
      solid_fraction: 0.6
"""
BOTTOM_PLANE = "    plane: {point: [0, 0, 0], normal: [0, 0, 1]}\n"


def write(tmp_path, monkeypatch, text, name="deck.yaml"):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).write_text(text)
    return name


def edited(old, new):
    assert old in VALID, old
    return VALID.replace(old, new, 1)


def test_valid_deck_resolves_defaults(tmp_path, monkeypatch):
    deck = load_deck(write(tmp_path, monkeypatch, VALID))
    assert deck.name == "ucs" and deck.source_path.name == "deck.yaml"
    assert deck.materials["steel"].youngs_modulus == 2.1e11
    assert deck.interactions[0].rolling_friction == 0.0
    assert deck.particles[0].lattice.spacing == pytest.approx(1.0e-4)
    bonds = deck.bonds
    assert (bonds.contact_radius_factor, bonds.radius_ratio, bonds.radius) == (1.1, 1.0, None)
    assert (bonds.damping.normal, bonds.damping.tangential) == (0.7, 0.1)
    assert bonds.materials == [("oxide", "oxide"), ("oxide", "steel"), ("steel", "steel")]
    assert bonds.shear_strength == float("inf")
    assert deck.walls[0].motion == "fixed"
    assert isinstance(deck.walls[1].motion, VelocityMotion) and deck.walls[1].motion.start == 1.0e-5
    assert deck.walls[1].shape_kind == "plane" and deck.walls[1].shape.normal == (0.0, 0.0, -1.0)
    assert deck.time.dt == "auto" and deck.time.rayleigh_fraction == 0.2 and not deck.time.allow_unstable
    assert deck.particle_damping.translational == 0.0
    assert str(deck.output.dir) == "runs/ucs"
    assert deck.output.sample_every == pytest.approx(2.0e-6)
    assert deck.output.frames_every == 1.0e-4
    assert deck.output.checkpoint_every == pytest.approx(2.0e-4)
    assert deck.interaction("steel", "oxide").friction == 0.3


def test_name_defaults_to_file_stem(tmp_path, monkeypatch):
    deck = load_deck(write(tmp_path, monkeypatch, edited("name: ucs\n", ""), name="beam-3pt.yaml"))
    assert deck.name == "beam-3pt" and str(deck.output.dir) == "runs/beam-3pt"


def test_resolved_yaml_round_trips(tmp_path, monkeypatch):
    deck = load_deck(write(tmp_path, monkeypatch, VALID))
    text = resolved_yaml(deck)
    assert "!!" not in text and "{" not in text  # plain YAML, mappings in block style
    assert text.index("materials:") < text.index("particles:") < text.index("time:") < text.index("output:")
    again = load_deck(write(tmp_path, monkeypatch, text, name="resolved.yaml"))
    assert again == deck
    assert resolved_yaml(again) == text


def test_restitution_zero_is_accepted(tmp_path, monkeypatch):
    deck = load_deck(write(tmp_path, monkeypatch, edited("    restitution: 0.5", "    restitution: 0")))
    assert deck.interactions[0].restitution == 0.0


def test_missing_file_names_the_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(DeckError, match=r"^nowhere\.yaml: deck file not found$"):
        load_deck("nowhere.yaml")


BAD_DECKS = {
    "wrong type": (edited("density: 5240.0", "density: abc"),
                   5, "materials.oxide.density", "wrong type: expected a number, got 'abc'"),
    "integer expected": (edited("seed: 7", "seed: 7.5"), 3, "seed", "expected an integer"),
    "missing pair": (edited("  - {materials: [oxide, steel], restitution: 0.5, friction: 0.3}\n", ""),
                     7, "interactions", "no interaction for material pair [oxide, steel]"),
    "duplicate pair": (edited("[oxide, steel], restitution", "[oxide, oxide], restitution"),
                       11, "interactions[1].materials", "duplicate interaction for material pair"),
    "unknown key": (edited("      radius: 5.0e-5", "      radious: 5.0e-5"),
                    17, "particles[0].lattice.radious", "unknown key 'radious'; did you mean 'radius'?"),
    "unknown top-level key": (edited("gravity:", "gravty:"),
                              40, "gravty", "unknown key 'gravty'; did you mean 'gravity'?"),
    "unknown motion key": (edited("start: 1.0e-5", "strat: 1.0e-5"),
                           35, "walls[1].motion.strat", "did you mean 'start'?"),
    "unknown particle material": (edited("- material: oxide\n    list", "- material: oxdie\n    list"),
                                  18, "particles[1].material", "unknown material 'oxdie'; did you mean 'oxide'?"),
    "unknown wall material": (edited("    material: steel", "    material: stel"),
                              30, "walls[0].material", "unknown material 'stel'; did you mean 'steel'?"),
    "negative radius": (edited("radius: 1.0e-4", "radius: -1.0e-4"),
                        20, "particles[1].list[0].radius", "must be > 0, got -0.0001"),
    "poisson ratio": (edited("poisson_ratio: 0.25", "poisson_ratio: 0.5"),
                      5, "materials.oxide.poisson_ratio", "must be in (-1, 0.5), got 0.5"),
    "restitution": (edited("    restitution: 0.5", "    restitution: 1.5"),
                    9, "interactions[0].restitution", "must be in [0, 1], got 1.5"),
    "empty particles": (edited("particles:\n", "particles: []\nunused:\n"),
                        12, "particles", "must not be empty"),
    "non-unit normal": (edited("normal: [0, 0, 1]", "normal: [0, 0, 2]"), 31, "walls[0].plane.normal",
                        "normal must be a unit vector (|n| = 2.0); did you mean [0, 0, 1]?"),
    "two wall shapes": (edited(BOTTOM_PLANE, BOTTOM_PLANE + "    sphere: {center: [0, 0, 1], radius: 0.1}\n"),
                        29, "walls[0]", "give exactly one of plane, sphere or cylinder (got plane and sphere)"),
    "yaml syntax": (edited("seed: 7", "seed: [7"), 4, "",
                    "invalid YAML: expected ',' or ']', but got ':' (while parsing a flow sequence started at line 3)"),
    "duplicate key": (edited("seed: 7", "seed: 7\nseed: 8"), 4, "seed", "duplicate key 'seed'"),
    "negative dt": (edited("dt: auto", "dt: -1.0e-6"),
                    43, "time.dt", "must be 'auto' or a positive number of seconds"),
    "missing end": (edited("  end: 2.0e-3\n", ""), 41, "time.end", "missing required key 'end'"),
    "short vector": (edited("gravity: [0, 0, -9.81]", "gravity: [0, -9.81]"), 40, "gravity", "too few values"),
    "formation after end": (edited("formation_time: 0.0", "formation_time: 1.0"),
                            22, "bonds.formation_time", "must be within [0, time.end = 0.002], got 1.0"),
    "bond radius twice": (edited("  formation_time: 0.0\n", "  formation_time: 0.0\n  radius_ratio: 1.0\n"
                                                          "  radius: 1.0e-5\n"),
                          21, "bonds", "give either radius_ratio or radius, not both"),
    "pack fraction": (edited(LATTICE_BLOCK, PACK_BLOCK.replace("solid_fraction: 0.6", "solid_fraction: 1.2")),
                      17, "particles[0].pack.solid_fraction", "must be in (0, 1), got 1.2"),
    "servo speed": (edited("{velocity: [0, 0, -0.05], start: 1.0e-5}",
                           "{servo: {axis: [0, 0, -1], force: 5.0, max_speed: -0.1}}"),
                    35, "walls[1].motion.servo.max_speed", "must be > 0, got -0.1"),
    "duplicate wall name": (edited("  - name: top", "  - name: bottom"),
                            32, "walls[1].name", "duplicate name 'bottom' (also walls[0])"),
    "lattice kind": (edited("kind: fcc", "kind: fc"), 15, "particles[0].lattice.kind", "did you mean 'fcc'?"),
    "box min above max": (edited("max: [1.0e-3, 1.0e-3", "max: [1.0e-3, -1.0e-3"),
                          16, "particles[0].lattice.region.box", "min must be < max in every component (y:"),
    "negative group id": (edited("    region: {box: {min: [-1, -1, -1], max: [1, 1, 1.0e-4]}}", "    ids: [3, -1]"),
                          38, "groups[0].ids[1]", "must be >= 0, got -1"),
    "group motion and load": (edited("    motion: fixed\n", "    motion: fixed\n    load: {force: [0, 0, 1]}\n"),
                              37, "groups[0]", "give exactly one of motion or load"),
    "force drop wall": (edited("wall: top", "wall: tpo"),
                        45, "stop.force_drop.wall", "unknown wall 'tpo'; did you mean 'top'?"),
    "format": (edited("format: 1", "format: 2"), 1, "format", "must be 1"),
    "scatter distribution": (edited("distribution: weibull", "distribution: weibul"),
                             27, "bonds.scatter.strength.distribution", "did you mean 'weibull'?"),
    # names a directory: one plain file name (deck/sanity.py)
    "name with a path": (edited("name: ucs", "name: ../../ucs"), 2, "name", "must be a plain file name"),
    "name dot-dot": (edited("name: ucs", "name: '..'"), 2, "name", "must be a plain file name"),
    "contact radius factor below 1": (edited("  formation_time: 0.0\n", "  formation_time: 0.0\n"
                                                                     "  contact_radius_factor: 0.5\n"),
                                      23, "bonds.contact_radius_factor", "must be >= 1, got 0.5"),
    "end below one step": (edited("dt: auto", "dt: 1.0e-2"), 42, "time.end", "shorter than one time step"),
    # hostile or broken files (deck/loader.py limits)
    "NUL byte": (edited("seed: 7", "seed: 7\x00"), 3, "", "a NUL byte"),
    "control character": (edited("seed: 7", "seed: 7\x07"), 3, "", "the control character U+0007"),
    "deep nesting": (edited("gravity: [0, 0, -9.81]", "gravity: " + "[" * 100 + "]" * 100), 40, "",
                     "nested more than 64 levels deep"),
    "alias bomb": (edited("seed: 7\n", "seed: 7\nx0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"x{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 10)}]\n" for k in range(1, 8))), 9, "",
        "holds more than 1,000,000 values once its aliases (*name) are expanded"),
    "huge integer": (edited("seed: 7", "seed: " + "9" * 5000), 3, "", "cannot read this value"),
}


@pytest.mark.parametrize("text, line, key, message", BAD_DECKS.values(), ids=BAD_DECKS.keys())
def test_bad_deck_names_line_and_key(tmp_path, monkeypatch, text, line, key, message):
    with pytest.raises(DeckError) as caught:
        load_deck(write(tmp_path, monkeypatch, text))
    key_part = f" {re.escape(key)}:" if key else ""
    pattern = rf"^deck\.yaml:{line}:\d+:{key_part} .*{re.escape(message)}"
    assert any(re.match(pattern, row) for row in str(caught.value).splitlines()), str(caught.value)


def test_error_lists_every_issue(tmp_path, monkeypatch):
    text = edited("density: 5240.0", "density: -1.0").replace("friction: 0.5", "friction: x")
    with pytest.raises(DeckError) as caught:
        load_deck(write(tmp_path, monkeypatch, text))
    assert [issue.line for issue in caught.value.issues] == [5, 10]


def test_error_at_points_at_the_key(tmp_path, monkeypatch):
    deck = load_deck(write(tmp_path, monkeypatch, VALID))
    error = deck.error_at(("particles", 0, "lattice", "radius"), "too small")
    assert str(error) == "deck.yaml:17:7: particles[0].lattice.radius: too small"
    assert isinstance(deck, Deck)


def test_non_utf8_bytes_are_named_by_line(tmp_path):
    (tmp_path / "deck.yaml").write_bytes(VALID.replace("name: ucs", "name: uc\xe9s").encode("latin-1"))
    with pytest.raises(DeckError, match=r"deck\.yaml:2:9: not UTF-8 text: byte 0xe9"):
        load_deck(tmp_path / "deck.yaml")


def test_a_deck_over_the_size_limit_is_refused_before_parsing(tmp_path):
    from dembond.deck.loader import MAX_DECK_BYTES

    (tmp_path / "deck.yaml").write_text(VALID + "# " + "x" * MAX_DECK_BYTES + "\n")
    with pytest.raises(DeckError, match="over the limit of 2,097,152: put large particle sets in a particle file"):
        load_deck(tmp_path / "deck.yaml")


def test_max_energy_drift_is_a_positive_fraction(tmp_path):
    (tmp_path / "deck.yaml").write_text(edited("dt: auto", "dt: auto\n  max_energy_drift: 0.05"))
    assert load_deck(tmp_path / "deck.yaml").time.max_energy_drift == 0.05
    (tmp_path / "deck.yaml").write_text(edited("dt: auto", "dt: auto\n  max_energy_drift: -1"))
    with pytest.raises(DeckError, match=r"time\.max_energy_drift: must be > 0"):
        load_deck(tmp_path / "deck.yaml")
