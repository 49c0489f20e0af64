"""Impacts resolved by fewer than 10 steps per Hertz contact produce a warning at setup.

engine/stability.py takes the largest approach speed the initial state can produce (gravity-free:
the largest |v_i - v_j| between particles, and for each wall max_i |v_i - u_wall| plus its
oscillation or servo speed), the smallest spheres of each material, and the Hertz contact time
    t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5)
(Johnson 1985, Contact Mechanics, ch. 11; the closed form of dembond/verify/closed_forms.py,
MODEL.md section 3 for m*, R*, E*: R* = R and m* = m against a plane). It warns when
t_c / dt < 10, on stderr and in run.log, and lists the warning in run_info.json["warnings"].
"""

import json
import math
import subprocess
import sys
import textwrap

import pytest

from dembond.deck import load_deck
from dembond.engine.setup import build_system
from dembond.engine.stability import fastest_impacts

# Chung & Ooi (2011) test 1: two glass spheres, R = 0.01 m, 10 m/s each (inputs as in
# dembond/verify/cases/chung_ooi.py); their Hertz contact lasts t_c = 4.034e-5 s.
GLASS = dict(density=2800.0, youngs_modulus=4.8e10, poisson_ratio=0.20)
T_C_TEST_1 = 4.034e-5


def _two_spheres(tmp_path, dt="auto", speed=10.0, end=1.0e-3, wall=None, name="pair"):
    walls = ""
    if wall is not None:
        walls = "walls:\n  - " + wall + "\n"
    text = textwrap.dedent(f"""\
        name: {name}
        materials:
          glass: {{density: 2800.0, youngs_modulus: 4.8e10, poisson_ratio: 0.20}}
        interactions:
          - {{materials: [glass, glass], restitution: 1.0, friction: 0.0}}
        particles:
          - material: glass
            list:
              - {{position: [0, 0, 0], radius: 0.01, velocity: [{speed!r}, 0, 0]}}
              - {{position: [0.0201, 0, 0], radius: 0.01, velocity: [{-speed!r}, 0, 0]}}
        """) + walls + f"time: {{end: {end!r}, dt: {dt if dt == 'auto' else repr(dt)}}}\n" + \
        f"output: {{dir: {tmp_path / name}}}\n"
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def _closed_form(m_star, r_star, e_star, v):
    return 2.868 * (m_star ** 2 / (r_star * e_star ** 2 * v)) ** 0.2


def test_contact_time_of_chung_ooi_test_1(tmp_path):
    """Source: Chung & Ooi test 1 (glass, R = 0.01 m, +-10 m/s). Expected: the particle-particle
    approach speed 20 m/s exactly and t_c = 4.034e-5 s within 1e-3 relative (the four digits of
    2.868); no warning at the automatic step (t_c / dt = 62 here)."""
    system, scene = build_system(load_deck(_two_spheres(tmp_path)))
    (impact,) = fastest_impacts(system)
    assert impact["kind"] == "particle-particle"
    assert impact["speed"] == pytest.approx(20.0, rel=1e-12)
    assert impact["t_c"] == pytest.approx(T_C_TEST_1, rel=1e-3)
    assert scene.dt_info["warnings"] == []


@pytest.mark.parametrize("steps, warned", [(8.0, True), (9.9, True), (10.1, False), (12.0, False)])
def test_warns_below_ten_steps_per_contact(tmp_path, steps, warned):
    """User dt = t_c / steps for Chung & Ooi test 1 (t_c from the closed form, E* = E/(2(1-nu^2)),
    R* = R/2, m* = m/2). Expected: a warning exactly when steps < 10, naming the speed (20 m/s),
    t_c (4 significant digits), the steps per contact and the fix time.dt <= t_c/10 (a user dt:
    rayleigh_fraction would change nothing, so it is not offered)."""
    m = GLASS["density"] * 4.0 / 3.0 * math.pi * 0.01 ** 3
    e_star = GLASS["youngs_modulus"] / (2.0 * (1.0 - GLASS["poisson_ratio"] ** 2))
    t_c = _closed_form(m / 2.0, 0.005, e_star, 20.0)
    _, scene = build_system(load_deck(_two_spheres(tmp_path, dt=t_c / steps)))
    warnings = scene.dt_info["warnings"]
    assert len(warnings) == int(warned)
    if warned:
        w = warnings[0]
        assert "particle-particle" in w and "20 m/s" in w and f"t_c = {t_c:.4g} s" in w
        assert f"only {steps:.3g} steps" in w and f"time.dt <= {t_c / 10:.3g} s" in w
        assert "rayleigh_fraction" not in w


def _hammer(tmp_path, dt):
    path = tmp_path / "wall.yaml"
    path.write_text(textwrap.dedent(f"""\
        materials:
          alumina: {{density: 4000.0, youngs_modulus: 3.8e11, poisson_ratio: 0.23}}
        interactions:
          - {{materials: [alumina, alumina], restitution: 1.0, friction: 0.0}}
        particles:
          - material: alumina
            list: [{{position: [0, 0, 0.003], radius: 0.0025}}]
        walls:
          - {{name: hammer, material: alumina, plane: {{point: [0, 0, 0], normal: [0, 0, 1]}},
             motion: {{velocity: [0, 0, 100.0]}}}}
        time: {{end: 1.0e-4, dt: {dt!r}}}
        """))
    return build_system(load_deck(path))


@pytest.mark.parametrize("steps, warned", [(5.0, True), (12.0, False)])
def test_moving_wall_impact(tmp_path, steps, warned):
    """Particle-wall: one resting alumina sphere (R = 2.5 mm, Chung & Ooi test 3's material) and a
    plane wall of the same material approaching at 100 m/s (velocity motion), user dt = t_c/steps.
    Expected: approach speed 100 m/s (the wall's), t_c from the closed form with R* = R, m* = m,
    E* = E/(2(1-nu^2)) within 1e-12 relative; one warning naming wall 'hammer' at 5 steps per
    contact, none at 12."""
    m = 4000.0 * 4.0 / 3.0 * math.pi * 0.0025 ** 3
    t_c = _closed_form(m, 0.0025, 3.8e11 / (2.0 * (1.0 - 0.23 ** 2)), 100.0)
    system, scene = _hammer(tmp_path, t_c / steps)
    (impact,) = fastest_impacts(system, wall_names=["hammer"])
    assert impact["kind"] == "particle-wall" and impact["speed"] == pytest.approx(100.0, rel=1e-12)
    assert impact["t_c"] == pytest.approx(t_c, rel=1e-12)
    warnings = scene.dt_info["warnings"]
    assert len(warnings) == int(warned)
    if warned:
        assert "particle-wall impacts at up to 100 m/s" in warnings[0] and "wall 'hammer'" in warnings[0]
        assert "only 5 steps" in warnings[0]


def test_fast_impact_at_the_automatic_step_offers_a_rayleigh_fraction_that_fixes_it(tmp_path):
    """Chung & Ooi test 1's spheres at +-150 m/s, dt: auto (0.2 T_R): t_c / dt = 9.1 (t_c falls
    as v^(-1/5)). Expected: one warning offering time.dt <= t_c/10 or time.rayleigh_fraction <= f
    with f = (t_c/10)/T_R between 0.1 and 0.2, both rounded down to 3 digits; the same deck with
    rayleigh_fraction f as printed gives no warning."""
    def warnings(fraction):
        path = _two_spheres(tmp_path, speed=150.0)
        path.write_text(path.read_text().replace("dt: auto", f"dt: auto, rayleigh_fraction: {fraction!r}"))
        return build_system(load_deck(path))[1].dt_info["warnings"]

    (warning,) = warnings(0.2)
    assert "at up to 300 m/s" in warning and "time.dt <= " in warning and "time.rayleigh_fraction <= " in warning
    fraction = float(warning.split("time.rayleigh_fraction <= ")[1])
    assert 0.1 < fraction < 0.2
    assert warnings(fraction) == []


def test_warning_reaches_stderr_run_log_and_run_info(tmp_path):
    """`dembond run -q` of Chung & Ooi test 1 at dt = t_c / 8 for 20 steps. Expected: exit code 0;
    the warning (starting 'warning: particle-particle impacts at up to 20 m/s') on stderr even
    with -q, in run.log, and as the one entry of run_info.json["warnings"] and summary.json's."""
    dt = T_C_TEST_1 / 8.0
    deck = _two_spheres(tmp_path, dt=dt, end=20 * dt, name="cli")
    result = subprocess.run([sys.executable, "-m", "dembond.cli", "run", str(deck), "-q"], capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stderr
    assert "warning: particle-particle impacts at up to 20 m/s" in result.stderr
    run_dir = tmp_path / "cli"
    info = json.loads((run_dir / "run_info.json").read_text())
    assert len(info["warnings"]) == 1 and info["warnings"][0].startswith("particle-particle impacts at up to 20 m/s")
    assert f"warning: {info['warnings'][0]}" in (run_dir / "run.log").read_text()
    assert json.loads((run_dir / "summary.json").read_text())["warnings"] == info["warnings"]
