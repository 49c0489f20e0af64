"""The specialised kernels give the results of the general ones (ARCHITECTURE.md, issue 5 item 4).

engine/specialise.py switches work off when the deck says a scene cannot need it. Each test runs a
scene twice from the same deck: with the flags setup chose, and with one flag forced back to the
general path (1). Flags that only skip work that would add zeros must agree bit for bit; evaluating
a bonded pair's contact with its bond instead of through the contact list only changes the order of
floating-point sums, so positions agree to 1e-10 of the particle radius and the same bonds break at
the same steps.
"""

import numpy as np
import pytest

from dembond.deck import load_deck
from dembond.engine.setup import build_system
from dembond.engine.specialise import skipped_work
from dembond.engine.system import System
from dembond.kernels.layout import (FLAG_APPLIED_LOADS, FLAG_BOND_ARRAYS, FLAG_BONDED_IN_LIST, FLAG_BREAKAGE,
                                   FLAG_EVERY_WALL, FLAG_FRICTION, FLAG_GRAVITY, FLAG_ROLLING, FLAG_SPIN)

BLOCK = """\
name: block
materials:
  glass: {{density: 2500.0, youngs_modulus: 7.0e10, poisson_ratio: 0.25}}
interactions:
  - {{materials: [glass, glass], restitution: 0.5, friction: 0.5}}
particles:
  - material: glass
    lattice: {{kind: fcc, region: {{box: {{min: [0, 0, 0], max: [4.0e-3, 4.0e-3, 4.0e-3]}}}}, radius: 5.0e-4}}
bonds:
  normal_stiffness: 1.0e13
  shear_stiffness: 4.0e12
  normal_strength: {strength}
  shear_strength: {strength}
  damping: {{normal: {damping}, tangential: {damping}}}
groups:
  - {{name: bottom, region: {{box: {{min: [-1, -1, -1], max: [1, 1, 6.0e-4]}}}}, motion: fixed}}
  - {{name: top, region: {{box: {{min: [-1, -1, 3.3e-3], max: [1, 1, 1]}}}}, motion: {{velocity: [0.3, 0.2, -2.0]}}}}
time: {{end: 1.0e-5, dt: 2.0e-8}}
"""

BED = """\
name: bed
materials:
  glass: {density: 2500.0, youngs_modulus: 5.0e7, poisson_ratio: 0.25}
interactions:
  - {materials: [glass, glass], restitution: 0.5, friction: 0.0}
particles:
  - material: glass
    lattice: {kind: hcp, region: {box: {min: [0, 0, 0.001], max: [0.006, 0.006, 0.008]}}, radius: 5.0e-4,
              spacing: 1.05e-3}
walls:
  - {name: floor, material: glass, plane: {point: [0, 0, 0], normal: [0, 0, 1]}}
  - {name: x0, material: glass, plane: {point: [0, 0, 0], normal: [1, 0, 0]}}
  - {name: x1, material: glass, plane: {point: [0.006, 0, 0], normal: [-1, 0, 0]}}
gravity: [0, 0, -9.81]
time: {end: 1.0e-2}
"""


# Polydisperse bonded packing (79 spheres of R = 0.3-0.6 mm, 196 bonds of radius 0.3 min(R_i, R_j)),
# crushed until about 80 bonds break in 300 steps, in tension and in shear: the bond law must give
# each bond the radius, reach and strengths of its own pair.
POLY = """\
name: poly
seed: 3
materials:
  glass: {density: 2500.0, youngs_modulus: 7.0e10, poisson_ratio: 0.25}
interactions:
  - {materials: [glass, glass], restitution: 0.5, friction: 0.5}
particles:
  - material: glass
    pack:
      region: {box: {min: [0, 0, 0], max: [4.0e-3, 4.0e-3, 4.0e-3]}}
      radius: {distribution: uniform, min: 3.0e-4, max: 6.0e-4}
      solid_fraction: 0.50
bonds:
  normal_stiffness: 1.0e13
  shear_stiffness: 4.0e12
  radius_ratio: 0.3
  normal_strength: 1.0e7
  shear_strength: 0.6e7
groups:
  - {name: bottom, region: {box: {min: [-1, -1, -1], max: [1, 1, 6.0e-4]}}, motion: fixed}
  - {name: top, region: {box: {min: [-1, -1, 3.4e-3], max: [1, 1, 1]}}, motion: {velocity: [0.3, 0.2, -2.0]}}
time: {end: 1.0e-5, dt: 2.0e-8}
"""


# The same packing, unbreakable, its top pulled up at 20 m/s: 7 bonds are lost in 300 steps, at the
# law's reach.
UNBREAKABLE_PULLED = (POLY.replace("normal_strength: 1.0e7", "normal_strength: .inf")
                      .replace("shear_strength: 0.6e7", "shear_strength: .inf")
                      .replace("velocity: [0.3, 0.2, -2.0]", "velocity: [0.0, 0.0, 20.0]"))


# The packing without bonds, crushed: some 60 of its listed pairs touch in 300 steps.
CRUSHED_PACK = POLY[:POLY.index("bonds:\n")] + POLY[POLY.index("groups:\n"):]


# The bed with friction: spinning spheres in the contact list (the bonded block has its contacts
# evaluated with the bonds).
FRICTIONAL_BED = BED.replace("friction: 0.0}", "friction: 0.5}")


def _with_bond_line(text, line):
    return text.replace("  shear_stiffness: 4.0e12\n", f"  shear_stiffness: 4.0e12\n  {line}\n")


def _system(tmp_path, text, general_flag=None):
    path = tmp_path / "deck.yaml"
    path.write_text(text)
    system, _ = build_system(load_deck(path))
    if general_flag is not None:
        system.kernel_flags[general_flag] = 1
    system.initialise()
    return system


def _pair(tmp_path, text, flag, steps):
    specialised = _system(tmp_path, text)
    general = _system(tmp_path, text, flag)
    assert specialised.kernel_flags[flag] == 0, "the scene should not need this work"
    for system in (specialised, general):
        system.run(steps)
    return specialised, general


def test_setup_chooses_the_flags_from_the_deck(tmp_path):
    block = _system(tmp_path, BLOCK.format(strength="1.0e7", damping=0.7)).kernel_flags
    assert (block[FLAG_BONDED_IN_LIST], block[FLAG_BREAKAGE], block[FLAG_FRICTION], block[FLAG_SPIN],
            block[FLAG_GRAVITY]) == (0, 1, 1, 1, 0)
    assert _system(tmp_path, BLOCK.format(strength=".inf", damping=0.7)).kernel_flags[FLAG_BREAKAGE] == 0
    assert block[FLAG_BOND_ARRAYS] == 0, "bonds without scatter share one law"
    scattered = _system(tmp_path, _with_bond_line(BLOCK.format(strength="1.0e7", damping=0.7),
                                                  "scatter: {strength: {distribution: uniform, range: 0.2}}"))
    assert scattered.kernel_flags[FLAG_BOND_ARRAYS] == 1, "scattered strengths are read per bond"
    bed = _system(tmp_path, BED).kernel_flags
    assert (bed[FLAG_FRICTION], bed[FLAG_SPIN], bed[FLAG_GRAVITY]) == (0, 0, 1)
    rolling = _system(tmp_path, BED.replace("friction: 0.0}", "friction: 0.0, rolling_friction: 0.1}")).kernel_flags
    assert rolling[FLAG_SPIN] == 1, "rolling resistance makes torques"
    assert rolling[FLAG_ROLLING] == 1 and bed[FLAG_ROLLING] == 0 and block[FLAG_ROLLING] == 0
    assert bed[FLAG_APPLIED_LOADS] == 0 and block[FLAG_APPLIED_LOADS] == 0
    pushed = BED.replace("gravity:", "groups:\n  - {name: pushed, ids: [0], load: {torque: [0, 0, 1.0e-9]}}\ngravity:")
    assert _system(tmp_path, pushed).kernel_flags[FLAG_APPLIED_LOADS] == 1, "an applied torque is a load"
    path = tmp_path / "bed.yaml"
    path.write_text(BED)
    one_off, _ = build_system(load_deck(path), general_kernels=["spin-integration"])  # as bench --general
    assert skipped_work(one_off.kernel_flags) == ["tangential-history", "far-wall-tests", "rolling-torques",
                                                  "applied-loads"]


def test_bonded_contacts_with_their_bonds_match_the_contact_list(tmp_path):
    """A 4 mm FCC block (63 spheres, 240 bonds), sheared and crushed by its top layer until about
    100 bonds break: the same breaks at the same steps, positions within 1e-10 R (seen: 1e-15 R).
    Bond damping is off here: local damping is a sign function of the relative velocity, so any
    round-off difference where a velocity passes zero changes the force by 2 alpha |F|, and damped
    trajectories part after a few hundred steps whatever the order of the sums."""
    specialised, general = _pair(tmp_path, BLOCK.format(strength="2.0e7", damping=0.0), FLAG_BONDED_IN_LIST, 600)
    broken = specialised.bond_state != 0
    assert broken.sum() > 50, "the scene must break bonds to test the contact that remains"
    np.testing.assert_array_equal(specialised.bond_state, general.bond_state)
    np.testing.assert_array_equal(specialised.bond_event_step, general.bond_event_step)
    assert np.max(np.abs(specialised.pos - general.pos)) < 1e-10 * 5.0e-4
    assert np.max(np.abs(specialised.omega - general.omega)) < 1e-9 * np.max(np.abs(general.omega))
    assert specialised.nbr.shape[0] < general.nbr.shape[0], "bonded pairs must leave the contact list"


@pytest.mark.parametrize("text, flag, steps", [
    (BLOCK.format(strength=".inf", damping=0.7), FLAG_BREAKAGE, 300),
    (BLOCK.format(strength="1.0e7", damping=0.7), FLAG_GRAVITY, 300),
    (BED, FLAG_FRICTION, 3000),
    (BED, FLAG_SPIN, 3000),
    (BED, FLAG_EVERY_WALL, 3000),
    (POLY, FLAG_BOND_ARRAYS, 300),
    (POLY.replace("radius_ratio: 0.3", "radius: 2.0e-4"), FLAG_BOND_ARRAYS, 300),
    (UNBREAKABLE_PULLED, FLAG_BOND_ARRAYS, 300),
    (BLOCK.format(strength="1.0e7", damping=0.7), FLAG_ROLLING, 300),
    (FRICTIONAL_BED, FLAG_ROLLING, 3000),
    (BLOCK.format(strength="1.0e7", damping=0.7), FLAG_APPLIED_LOADS, 300),
], ids=["no-breakage-tests", "no-gravity", "no-tangential-history", "no-spin-integration", "walls-where-near",
        "bond-law-radius-ratio", "bond-law-fixed-radius", "bond-law-reach", "no-rolling-torques-bonded",
        "no-rolling-torques-listed", "no-applied-loads"])
def test_skipped_work_changes_no_bit(tmp_path, text, flag, steps):
    specialised, general = _pair(tmp_path, text, flag, steps)
    for name in ("pos", "vel", "omega", "force", "bond_state", "bond_fn", "bond_fs", "hist", "wall_hist",
                 "wall_force", "energy"):
        np.testing.assert_array_equal(getattr(specialised, name), getattr(general, name), err_msg=name)
    assert specialised.rebuilds > 1 or text is not BED, "the bed must rebuild its list (history carry)"
    if flag == FLAG_BOND_ARRAYS:  # the law's strengths, radii and reach must decide breaks and losses
        assert np.any(specialised.bond_state != 0), "the packing must break or lose bonds"


@pytest.mark.parametrize("text", [BLOCK.format(strength="1.0e7", damping=0.7), CRUSHED_PACK],
                         ids=["bond-pass", "contact-pass"])
def test_one_materials_table_rows_set_once_a_pass_change_no_bit(tmp_path, text):
    """With one material the bond and contact passes set the pair table's rows of their blocks once
    a pass instead of reading them pair by pair (kernels/contacts.py gather_contact). The same table
    padded to two materials, every entry the one pair's, takes the pair-by-pair path: same bits."""
    path = tmp_path / "deck.yaml"
    path.write_text(text)
    once, _ = build_system(load_deck(path))
    per_pair, _ = build_system(load_deck(path))
    assert once.table.shape[0] == 1
    per_pair.table = np.ascontiguousarray(np.repeat(np.repeat(per_pair.table, 2, axis=0), 2, axis=1))
    for system in (once, per_pair):
        system.initialise()
        system.run(300)
    for name in ("pos", "vel", "omega", "force", "bond_state", "bond_fn", "bond_fs", "hist", "energy"):
        np.testing.assert_array_equal(getattr(once, name), getattr(per_pair, name), err_msg=name)
    if once.bond_i.shape[0]:
        assert np.any(once.bond_state != 0) and np.any(once.bond_hist != 0), "bonds must break, bonded pairs touch"
    else:
        assert np.count_nonzero(once.hist) > 50, "listed pairs must touch"


def test_a_checkpoint_from_before_the_bond_law_resumes_on_the_bond_arrays(tmp_path):
    """Checkpoints before 2026-12-15 hold 6 flags and no bond law: they resume reading each bond's
    properties from its arrays, with the results of the run that computes them from the law."""
    system = _system(tmp_path, POLY)
    system.run(100)
    old = {name: value for name, value in system.state_arrays().items() if name != "bond_law"}
    old["kernel_flags"] = old["kernel_flags"][:6]
    restored = System.from_state(old, system.state_scalars())
    assert restored.kernel_flags[FLAG_BOND_ARRAYS] == 1 and restored._bonds.law.shape[0] == 0
    assert system._bonds.law.shape[0] != 0
    for run in (system, restored):
        run.run(200)
    for name in ("pos", "omega", "bond_state", "bond_fs"):
        np.testing.assert_array_equal(getattr(restored, name), getattr(system, name), err_msg=name)


ROLLING_PAIR = """\
name: rolling-pair
materials:
  glass: {density: 2500.0, youngs_modulus: 7.0e10, poisson_ratio: 0.25}
interactions:
  - {materials: [glass, glass], restitution: 1.0, friction: 0.0, rolling_friction: 0.1}
particles:
  - material: glass
    list:
      - {position: [0, 0, 0], radius: 5.0e-4, angular_velocity: [0, 30.0, 40.0]}
      - {position: [9.99e-4, 0, 0], radius: 5.0e-4}
time: {end: 1.0e-5, dt: 2.0e-8}
"""


def test_a_deck_with_rolling_friction_gets_its_rolling_torques(tmp_path):
    """The flag reaches the kernels (kernels/step.py): two touching spheres (overlap 1 um), no
    sliding friction, the first spinning at 50 rad/s, rolling friction 0.1. The loads at t = 0
    give each sphere only its rolling torque (MODEL.md section 3, type A): on the spinning one
    -mu_r F_nH a_i w_i/|w_i|, F_nH = 4/3 E* sqrt(R*) delta^(3/2), a_i = R - delta/2; none on the
    one at rest. Expected to 1e-9 relative; with the flag's value dropped the torque is zero."""
    system = _system(tmp_path, ROLLING_PAIR)
    assert system.kernel_flags[FLAG_ROLLING] == 1
    radius, delta = 5.0e-4, 1.0e-6
    e_star = 7.0e10 / (2.0 * (1.0 - 0.25 ** 2))
    f_nh = 4.0 / 3.0 * e_star * np.sqrt(radius / 2.0) * delta ** 1.5
    spin = np.array([0.0, 30.0, 40.0])
    want = -0.1 * f_nh * (radius - 0.5 * delta) * spin / np.linalg.norm(spin)
    np.testing.assert_allclose(system.torque[0], want, rtol=1e-9, atol=0.0)
    assert np.all(system.torque[1] == 0.0)


@pytest.mark.parametrize("text, steps", [(CRUSHED_PACK, 300), (FRICTIONAL_BED, 6000)], ids=["pack", "bed"])
def test_a_scene_without_bonds_or_walls_skips_their_passes_without_changing_a_bit(tmp_path, text, steps):
    """Without bonds (both scenes) or walls (the packing) the step kernels get None for that bundle
    (engine/system.py _advance), so numba compiles them without the bond passes or the wall
    contacts; given the empty bundles instead (the general path) they give the same bits."""
    from dembond.kernels.step import advance

    pruned = _system(tmp_path, text)
    path = tmp_path / "deck.yaml"
    general, _ = build_system(load_deck(path))
    general._advance = lambda nsteps, mid_step: advance(
        nsteps, mid_step, general.step, general.dt, 0.5 * general.skin, general.gravity, general.damp_t,
        general.damp_r, general._particles, general._pairs, general._bonds, general._walls, general._work)
    general.initialise()
    assert pruned.bond_i.shape[0] == 0
    for system in (pruned, general):
        system.run(steps)
    for name in ("pos", "vel", "omega", "force", "hist", "wall_force", "energy"):
        np.testing.assert_array_equal(getattr(pruned, name), getattr(general, name), err_msg=name)
    assert np.count_nonzero(pruned.hist) > 0 or np.any(pruned.wall_force != 0.0), "the scene must have contacts"
