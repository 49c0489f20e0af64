"""The blocked bond pass (kernels/bonds.py bond_loads) gives every bond the result it gets alone.

bond_loads gathers blocks of BLOCK bonds into one scratch array, computes them in vectorised loops
and writes them back. A bond's result must not depend on the block it falls in, on its column, on
its neighbours in the block or on the spare columns of the last block: evaluating each bond on its
own (a one-bond bundle, a single partial block) must give the same numbers bit for bit. The scene
is a crushed and sheared FCC block (63 spheres, 240 bonds: three full blocks and a partial one) with
broken bonds, touching and separated bonded pairs, and, in the evaluated step, bonds that are lost,
break in tension or break in shear.
"""

import numpy as np

from dembond.deck import load_deck
from dembond.engine.setup import build_system
from dembond.kernels.bonds import BLOCK, BOND_INTACT, BOND_LOST, BOND_SHEAR, BOND_TENSILE, bond_loads
from dembond.kernels.layout import FLAG_BONDED_IN_LIST

DECK = """\
name: block
materials:
  glass: {density: 2500.0, youngs_modulus: 7.0e10, poisson_ratio: 0.25}
interactions:
  - {materials: [glass, glass], restitution: 0.5, friction: 0.5, rolling_friction: 0.02}
particles:
  - material: glass
    lattice: {kind: fcc, region: {box: {min: [0, 0, 0], max: [4.0e-3, 4.0e-3, 4.0e-3]}}, radius: 5.0e-4}
bonds:
  normal_stiffness: 1.0e13
  shear_stiffness: 4.0e12
  normal_strength: 2.0e7
  shear_strength: 2.0e7
groups:
  - {name: bottom, region: {box: {min: [-1, -1, -1], max: [1, 1, 6.0e-4]}}, motion: fixed}
  - {name: top, region: {box: {min: [-1, -1, 3.3e-3], max: [1, 1, 1]}}, motion: {velocity: [0.3, 0.2, -2.0]}}
time: {end: 1.0e-5, dt: 2.0e-8}
"""

PER_BOND = ("i", "j", "state", "fn", "fs", "mn", "mb", "normal", "radius", "kn", "kt", "sigma_max", "tau_max",
            "reach", "force", "torque_i", "torque_j", "rel_vel", "damp_force", "damp_torque",
            "event_step", "event_sigma", "event_tau", "event_pos", "damp_work", "hist", "hist_normal",
            "contact_work")
WRITTEN = ("state", "fn", "fs", "mn", "mb", "normal", "force", "torque_i", "torque_j", "rel_vel",
           "event_step", "event_sigma", "event_tau", "event_pos", "hist", "hist_normal", "contact_work")


def _crushed_block(tmp_path):
    path = tmp_path / "deck.yaml"
    path.write_text(DECK)
    system, _ = build_system(load_deck(path))
    system.initialise()
    system.run(600)
    return system


def _copy(bonds, take=slice(None)):
    """The bundle with its per-bond arrays copied (only the bonds `take`)."""
    return bonds._replace(**{name: getattr(bonds, name)[take].copy() for name in PER_BOND})


def _step(system, bonds):
    diag = np.array([0, -1, -1], np.int64)
    contacts = system.kernel_flags[FLAG_BONDED_IN_LIST] == 0
    bond_loads(system.dt, 601, True, contacts, True, system._particles, bonds, bonds.state, system.table, diag)
    return diag


def test_each_bond_gets_the_result_it_gets_alone(tmp_path):
    system = _crushed_block(tmp_path)
    bonds = _copy(system._bonds)
    m = bonds.i.shape[0]
    assert m > 3 * BLOCK and m % BLOCK != 0, "the scene must fill several blocks and leave a partial one"
    # make this step retire bonds in every way: lost (reach below the distance), tensile, shear
    intact = np.flatnonzero(bonds.state == BOND_INTACT)
    bonds.reach[intact[::11]] = 0.0
    bonds.sigma_max[intact[3::7]] = -1.0e12
    bonds.tau_max[intact[5::7]] = 0.0

    batch = _copy(bonds)
    _step(system, batch)
    alone = [_copy(bonds, slice(b, b + 1)) for b in range(m)]
    for one in alone:
        _step(system, one)

    for name in WRITTEN:
        together = getattr(batch, name)
        separately = np.concatenate([getattr(one, name) for one in alone])
        np.testing.assert_array_equal(together, separately, err_msg=name)
    states = set(batch.state[intact].tolist())
    assert {BOND_INTACT, BOND_LOST, BOND_TENSILE, BOND_SHEAR} <= states, states
    assert np.sum(bonds.state != BOND_INTACT) > 0, "the crushed block must hold broken bonds already"
    touching = batch.contact_work != 0.0
    assert 0 < touching.sum() < m, "some bonded pairs must touch and some not"
