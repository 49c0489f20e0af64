"""Property-based deck fuzzing (hypothesis): whatever the file holds, loading it either gives a valid
deck or a DeckError whose every issue names the file and a line, and the key for anything beyond
the file's text (YAML syntax, encoding, size limits) (exit 2 on the command line), never another
exception.

Two kinds of damage to a valid deck exercising every section: structural edits (a value replaced by
any YAML value, a key removed, an unknown key added) and textual edits (characters and bytes inserted,
removed or replaced, YAML punctuation, control characters, NUL, broken UTF-8 included). A few
hundred cases in the default suite, in this process; thousands under `-m slow`; a handful through the
`dembond validate` command to pin exit codes 0 or 2 without a traceback.
"""

import copy
import subprocess
import sys

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dembond.deck import DeckError, load_deck, resolved_yaml

BASE = {
    "name": "fuzz",
    "seed": 3,
    "materials": {
        "glass": {"density": 2500.0, "youngs_modulus": 7.0e10, "poisson_ratio": 0.25},
        "steel": {"density": 7800.0, "youngs_modulus": 2.0e11, "poisson_ratio": 0.3},
    },
    "interactions": [
        {"materials": ["glass", "glass"], "restitution": 0.5, "friction": 0.5, "rolling_friction": 0.01},
        {"materials": ["glass", "steel"], "restitution": 0.6, "friction": 0.3},
    ],
    "particles": [
        {"material": "glass", "lattice": {"kind": "fcc", "region": {"box": {"min": [0, 0, 0.001],
                                                                            "max": [0.004, 0.004, 0.005]}},
                                          "radius": 5.0e-4, "spacing": 1.0e-3},
         "velocity": [0.0, 0.0, -1.0]},
        {"material": "glass", "list": [{"position": [0.002, 0.002, 0.008], "radius": 6.0e-4,
                                        "velocity": [0.1, 0.0, -2.0], "angular_velocity": [0, 5, 0]}]},
    ],
    "bonds": {"normal_stiffness": 1.0e13, "shear_stiffness": 4.0e12, "normal_strength": 5.0e6,
              "shear_strength": 5.0e6, "contact_radius_factor": 1.1, "damping": {"normal": 0.05, "tangential": 0.05}},
    "walls": [{"name": "plate", "material": "steel", "plane": {"point": [0, 0, 0], "normal": [0, 0, 1]},
               "motion": {"velocity": [0, 0, 0.1]}}],
    "groups": [{"name": "top", "region": {"box": {"min": [0, 0, 0.004], "max": [0.004, 0.004, 0.006]}},
                "load": {"force": [0, 0, -1.0]}}],
    "gravity": [0, 0, -9.81],
    "particle_damping": {"translational": 0.1, "rotational": 0.1},
    "time": {"end": 1.0e-4, "dt": "auto", "rayleigh_fraction": 0.2, "bond_fraction": 0.2},
    "stop": {"broken_fraction": 0.5, "force_drop": {"wall": "plate", "fraction": 0.3}},
    "output": {"sample_every": 1.0e-6, "frames_every": 1.0e-5, "checkpoint_every": 5.0e-5},
}

SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10**30, max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=20),
    st.sampled_from(["auto", "glass", "steel", "plate", "fcc", ".inf", "-.nan", "1e999", "0x1F", "~", "0",
                     "../x", "a/b", "..", "", "1.0e-4"]))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                      max_leaves=12)
PUNCTUATION = list(":[]{}&*!|>'\"%@`#,-?\t\n ") + ["\x00", "\x07", "\x1b", "\ufeff", "\u2028", "é", "𝜋"]


def _paths(node, path=()):
    """Every key path of a nested dict/list, the root included."""
    yield path
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in items:
        yield from _paths(child, path + (key,))


def _parent(deck, path):
    node = deck
    for key in path[:-1]:
        node = node[key]
    return node


@st.composite
def structural_edits(draw):
    deck = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(deck) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(deck, path)
        action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(VALUES)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(VALUES)
        else:
            parent.append(draw(VALUES))
    return yaml.safe_dump(deck, sort_keys=False).encode("utf-8")


@st.composite
def textual_edits(draw):
    data = bytearray(yaml.safe_dump(BASE, sort_keys=False, default_flow_style=None).encode("utf-8"))
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(data)))
        action = draw(st.sampled_from(["insert", "delete", "replace", "bytes"]))
        if action == "bytes":
            data[at:at] = draw(st.binary(min_size=1, max_size=4))
            continue
        piece = draw(st.one_of(st.sampled_from(PUNCTUATION), st.text(max_size=6))).encode("utf-8")
        if action == "insert":
            data[at:at] = piece
        elif action == "delete":
            del data[at:at + draw(st.integers(1, 40))]
        else:
            data[at:at + len(piece)] = piece
    return bytes(data)


def _check_in_process(tmp_path, content):
    path = tmp_path / "deck.yaml"
    path.write_bytes(content)
    try:
        deck = load_deck(path)
    except DeckError as err:
        assert err.issues
        for issue in err.issues:
            assert issue.file == str(path) and issue.line is not None, issue.format()
            assert issue.format().startswith(f"{path}:{issue.line}:"), issue.format()
            # what is not about the file's text (YAML syntax, limits, encoding) names its key
            assert issue.key_path or issue.message.startswith(FILE_LEVEL), issue.format()
        return
    resolved_yaml(deck)  # a valid deck also prints


FILE_LEVEL = ("invalid YAML", "invalid deck", "a NUL byte", "not UTF-8", "the deck must be a mapping")
FAST = settings(max_examples=300, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
THOROUGH = settings(FAST, max_examples=3000)


def test_the_base_deck_is_valid(tmp_path):
    (tmp_path / "deck.yaml").write_text(yaml.safe_dump(BASE, sort_keys=False))
    load_deck(tmp_path / "deck.yaml")


@FAST
@given(content=structural_edits())
def test_structural_edits_give_a_deck_or_located_errors(tmp_path, content):
    _check_in_process(tmp_path, content)


@FAST
@given(content=textual_edits())
def test_textual_edits_give_a_deck_or_located_errors(tmp_path, content):
    _check_in_process(tmp_path, content)


@pytest.fixture
def only_with_slow(request):
    """Slow cases run only when asked for (`-m slow`), not in a plain `pytest` run."""
    selected = request.config.getoption("markexpr") or ""
    if "slow" not in selected or "not slow" in selected:
        pytest.skip("runs with -m slow")


@pytest.mark.slow
@THOROUGH
@given(content=st.one_of(structural_edits(), textual_edits()))
def test_thousands_of_edits_give_a_deck_or_located_errors(tmp_path, only_with_slow, content):
    _check_in_process(tmp_path, content)


@settings(FAST, max_examples=6)
@given(content=st.one_of(structural_edits(), textual_edits()))
def test_validate_exits_0_or_2_without_a_traceback(tmp_path, content):
    path = tmp_path / "deck.yaml"
    path.write_bytes(content)
    result = subprocess.run([sys.executable, "-m", "dembond.cli", "validate", str(path)], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode in (0, 2), result.stderr
    assert "Traceback" not in result.stderr
    if result.returncode == 2:
        assert result.stderr.startswith(f"{path}:"), result.stderr
