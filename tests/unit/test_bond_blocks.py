"""The blocked, chunked bond passes (kernels/bonds.py bond_loads, bond_damping) give every bond the
result it gets alone, and sum the loads in the order the layout promises.

Both passes gather blocks of BLOCK bonds into one scratch array, compute them in vectorised loops
and write them back; a bond's result must not depend on the block it falls in, on its column, on
its neighbours in the block or on the spare columns of a chunk's last block. Each chunk sums its
bonds' loads into its own particles in bond order and leaves a crossing bond's loads on j (j in a
later chunk) per bond (kernels/layout.py Bonds). So: each bond evaluated on its own (a one-bond
bundle, one chunk) gives the same per-bond results bit for bit, and its loads, summed in bond
order within each chunk, give the batch's sums bit for bit. The scene is a crushed and sheared FCC
block (63 spheres, 240 bonds, cut into 4 chunks for the test) with broken bonds, touching and
separated bonded pairs, and, in the evaluated step, bonds that are lost, break in tension or break
in shear.
"""

import math

import numpy as np

from dembond.deck import load_deck
from dembond.engine.setup import build_system
from dembond.engine.system import System
from dembond.kernels.bonds import (BLOCK, BOND_INTACT, BOND_LOST, BOND_SHEAR, BOND_TENSILE, bond_damping, bond_loads,
                                  bond_math)
from dembond.kernels.layout import FLAG_BONDED_IN_LIST
from dembond.kernels.neighbors import sum_chunks
from dembond.kernels.vector import SERIES_LIMIT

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
            "reach", "rel_vel", "cross_force", "cross_torque", "cross_work", "event_step", "event_sigma",
            "event_tau", "event_pos", "m_star", "i_star", "hist")
PER_PARTICLE = ("sum_force", "sum_torque", "sum_work")
WRITTEN = ("state", "fn", "fs", "mn", "mb", "normal", "rel_vel", "event_step", "event_sigma", "event_tau",
           "event_pos", "hist")
CHUNKS = 4


def _crushed_block(tmp_path):
    path = tmp_path / "deck.yaml"
    path.write_text(DECK)
    system, _ = build_system(load_deck(path))
    system.initialise()
    system.run(600)
    return system


def _chunked(system, bonds):
    """The bundle cut into CHUNKS chunks, its arrays copied (the scene alone would be one chunk)."""
    n = system.n
    particles, first_bonds, cross_end = sum_chunks(n, system._bond_rows(), bonds.rev_start, bonds.rev_bond, CHUNKS)
    copied = {name: getattr(bonds, name).copy() for name in PER_BOND + PER_PARTICLE}
    return bonds._replace(chunk_particles=particles, chunk_bonds=first_bonds, cross_end=cross_end, **copied)


def _alone(system, bonds, b):
    """Bond b alone: a one-bond bundle, one chunk over every particle (nothing crosses)."""
    n = system.n
    one = {name: getattr(bonds, name)[b:b + 1].copy() for name in PER_BOND}
    fresh = {"sum_force": np.zeros((n, 3)), "sum_torque": np.zeros((n, 3)), "sum_work": np.zeros(n)}
    return bonds._replace(chunk_particles=np.array([0, n]), chunk_bonds=np.array([0, 1]), **one, **fresh)


def _bond_step(system, bonds):
    diag = np.array([0, -1, -1], np.int64)
    contacts = system.kernel_flags[FLAG_BONDED_IN_LIST] == 0
    bond_loads(system.dt, 601, True, contacts, True, True, system._particles, bonds, bonds.state, system.table, diag)


def _damping_step(system, bonds):
    bond_damping(system._particles.omega, bonds, 0.7, 0.1)


def _per_bond_loads(system, alone):
    """Each bond's loads from its one-bond run: force and torque on j, torque on i, work."""
    force = np.array([one.sum_force[one.j[0]] for one in alone])
    torque_j = np.array([one.sum_torque[one.j[0]] for one in alone])
    torque_i = np.array([one.sum_torque[one.i[0]] for one in alone])
    work = np.array([one.sum_work[one.i[0]] for one in alone])
    return force, torque_i, torque_j, work


def _assert_summed_as_laid_out(batch, force, torque_i, torque_j, work, with_work):
    """The batch's sums equal the bonds' loads summed in bond order within each chunk, and each
    crossing bond's loads on j sit in its cross_* entries."""
    sums = {"sum_force": np.zeros_like(batch.sum_force), "sum_torque": np.zeros_like(batch.sum_torque),
            "sum_work": np.zeros_like(batch.sum_work)}
    crossing = 0
    for c in range(CHUNKS):
        last = batch.chunk_particles[c + 1]
        for b in range(batch.chunk_bonds[c], batch.chunk_bonds[c + 1]):
            i, j = batch.i[b], batch.j[b]
            sums["sum_force"][i] -= force[b]
            sums["sum_torque"][i] += torque_i[b]
            sums["sum_work"][i] += work[b]
            if j < last:
                sums["sum_force"][j] += force[b]
                sums["sum_torque"][j] += torque_j[b]
                sums["sum_work"][j] += work[b]
            else:
                crossing += 1
                np.testing.assert_array_equal(batch.cross_force[b], force[b])
                np.testing.assert_array_equal(batch.cross_torque[b], torque_j[b])
                if with_work:
                    assert batch.cross_work[b] == work[b]
    assert crossing > 0, "the chunks must leave crossing bonds"
    assert crossing == np.sum(batch.cross_end - batch.rev_start[:-1]), "cross_end must count them"
    for name in ("sum_force", "sum_torque") + (("sum_work",) if with_work else ()):
        np.testing.assert_array_equal(getattr(batch, name), sums[name], err_msg=name)


def test_each_bond_gets_the_result_it_gets_alone(tmp_path):
    system = _crushed_block(tmp_path)
    # the per-bond property arrays (no bond law), edited below so that bonds retire in every way
    bonds = _chunked(system, system._bonds._replace(law=system._bonds.law[:0]))
    m = bonds.i.shape[0]
    per_chunk = np.diff(bonds.chunk_bonds)
    assert per_chunk.max() > 3 * BLOCK and (per_chunk % BLOCK != 0).any(), \
        "the scene must fill several blocks and leave a partial one"
    # make this step retire bonds in every way: lost (reach below the distance), tensile, shear
    intact = np.flatnonzero(bonds.state == BOND_INTACT)
    bonds.reach[intact[::11]] = 0.0
    bonds.sigma_max[intact[3::7]] = -1.0e12
    bonds.tau_max[intact[5::7]] = 0.0

    batch = _chunked(system, bonds)
    _bond_step(system, batch)
    alone = [_alone(system, bonds, b) for b in range(m)]
    for one in alone:
        _bond_step(system, one)

    for name in WRITTEN:
        together = getattr(batch, name)
        separately = np.concatenate([getattr(one, name) for one in alone])
        np.testing.assert_array_equal(together, separately, err_msg=name)
    force, torque_i, torque_j, work = _per_bond_loads(system, alone)
    _assert_summed_as_laid_out(batch, force, torque_i, torque_j, work, with_work=True)
    states = set(batch.state[intact].tolist())
    assert {BOND_INTACT, BOND_LOST, BOND_TENSILE, BOND_SHEAR} <= states, states
    assert np.sum(bonds.state != BOND_INTACT) > 0, "the crushed block must hold broken bonds already"
    touching = work != 0.0
    assert 0 < touching.sum() < m, "some bonded pairs must touch and some not"


def test_each_bond_gets_the_damping_it_gets_alone(tmp_path):
    system = _crushed_block(tmp_path)
    bonds = _chunked(system, system._bonds)
    assert np.sum(bonds.state != BOND_INTACT) > 0, "broken bonds must take no damping"
    m = bonds.i.shape[0]

    batch = _chunked(system, bonds)
    _damping_step(system, batch)
    alone = [_alone(system, bonds, b) for b in range(m)]
    for one in alone:
        _damping_step(system, one)

    force, torque_i, torque_j, _ = _per_bond_loads(system, alone)
    np.testing.assert_array_equal(torque_i, -torque_j)  # both damping loads act at the centres
    broken = bonds.state != BOND_INTACT
    assert np.all(force[broken] == 0.0) and np.any(force[~broken] != 0.0)
    _assert_summed_as_laid_out(batch, force, torque_i, torque_j, np.zeros(m), with_work=False)


def test_a_checkpoint_with_the_overlay_normal_apart_resumes_with_it(tmp_path):
    """Checkpoints before 2026-12-15 kept the overlay contact's normal (bond_hist_normal) apart
    from the bond's; a spring that is not zero must resume with the normal it was stored with."""
    system = _crushed_block(tmp_path)
    springs = np.any(system.bond_hist != 0.0, axis=1)
    assert springs.any() and not springs.all()
    old = dict(system.state_arrays(), bond_hist_normal=np.roll(system.bond_normal, 1, axis=0))
    restored = System.from_state(old, system.state_scalars())
    np.testing.assert_array_equal(restored.bond_normal[springs], old["bond_hist_normal"][springs])
    np.testing.assert_array_equal(restored.bond_normal[~springs], system.bond_normal[~springs])


def test_fast_spinning_bonds_are_carried_by_the_exact_angle(tmp_path):
    """bond_loads takes the carry angle's cosine and sine from their series below SERIES_LIMIT
    and from cos and sin above it. The block spun rigidly about z at 0.4 rad per step (only the
    kernel's arithmetic is tested: one bond pass) gives the bonds at 45 degrees to z (FCC, cubic
    axes) the angle phi = 0.14 and those across z phi = 0: each bond's stored shear force and
    bending moment must equal bond_math's with math.cos and math.sin to 1e-12 of their largest (the
    series at 0.14 rad is off by 1e-8)."""
    system = _crushed_block(tmp_path)
    bonds = _chunked(system, system._bonds)
    P = system._particles
    dt = system.dt
    rate = 0.4 / dt
    centre = P.pos.mean(axis=0)
    P.omega[:] = (0.0, 0.0, rate)
    P.vel[:] = np.cross(P.omega, P.pos - centre)
    before = {name: getattr(bonds, name).copy() for name in ("state", "fn", "fs", "mn", "mb", "normal")}
    _bond_step(system, bonds)

    kept = (before["state"] == BOND_INTACT) & (bonds.state != BOND_LOST)
    phis, want_fs, want_mb = [], [], []
    for b in np.flatnonzero(kept):
        i, j = bonds.i[b], bonds.j[b]
        dx = P.pos[j] - P.pos[i]
        dist = math.sqrt(dx @ dx)
        nv = dx / dist
        delta = P.radius[i] + P.radius[j] - dist
        phi = 0.25 * (P.omega[i] @ nv + P.omega[j] @ nv) * dt
        _, _, s, m, _, _, _ = bond_math(
            tuple(nv), tuple(before["normal"][b]), tuple(P.vel[i]), tuple(P.vel[j]), tuple(P.omega[i]),
            tuple(P.omega[j]), P.radius[i] - 0.5 * delta, P.radius[j] - 0.5 * delta, before["fn"][b],
            tuple(before["fs"][b]), before["mn"][b], tuple(before["mb"][b]), bonds.radius[b], bonds.kn[b],
            bonds.kt[b], phi, math.cos(phi), math.sin(phi), dt)
        phis.append(abs(phi))
        want_fs.append(s)
        want_mb.append(m)
    phis = np.array(phis)
    assert phis.max() > 0.1 and phis.min() < SERIES_LIMIT, "both ways of taking the angle must be used"
    for got, want in ((bonds.fs[kept], np.array(want_fs)), (bonds.mb[kept], np.array(want_mb))):
        assert np.abs(got - want).max() <= 1e-12 * np.abs(want).max()
