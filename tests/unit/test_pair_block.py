"""The blocked contact pass (kernels/contacts.py pair_loads) gives every listed pair the result the
per-pair path (touching_loads below, no_contact) gives it alone.

pair_loads gathers the touching pairs into blocks of BLOCK columns of one scratch array, computes
them in vectorised loops and writes them back. A pair's result must not depend on the block it falls
in, on its column, on the other pairs of the block or on the spare columns of a partial block: the
list evaluated pair by pair, in list order, must give the same numbers bit for bit, whatever the
thread count. The scene is a jittered cubic packing of two materials (frictional with rolling
resistance, frictionless between the two) with listed pairs apart (some touching last step, to be
zeroed), new and old contacts, sliding and sticking springs, driven particles, spins fast enough for
carry angles past cos_sin's series, and one pair overlapping too far (diag).
"""

import math

import numba
import numpy as np
import pytest
from numba import njit

from dembond.engine.materials import interaction_tables
from dembond.kernels.contacts import BLOCK, ROWS, check_overlap, contact_math, no_contact, pair_loads
from dembond.kernels.hertz import COL_BETA, COL_ESTAR, COL_GSTAR, COL_MU_R, COL_MU_S
from dembond.kernels.vector import cos_sin
from dembond.kernels.neighbors import build_half_list

MATERIALS = [
    dict(name="glass", density=2500.0, youngs_modulus=7.0e10, poisson_ratio=0.22),
    dict(name="steel", density=7850.0, youngs_modulus=2.1e11, poisson_ratio=0.29),
]
LAWS = {
    frozenset(("glass",)): dict(restitution=0.6, friction=0.5, rolling_friction=0.02),
    frozenset(("glass", "steel")): dict(restitution=0.3, friction=0.0, rolling_friction=0.0),
    frozenset(("steel",)): dict(restitution=0.9, friction=0.3, rolling_friction=0.05),
}
SPACING = 1.0e-3
DT = 1.0e-7
OUTPUTS = ("hist", "hist_normal", "force", "torque_i", "torque_j", "work", "touching", "diag")


@njit(error_model="numpy", inline="always")
def touching_loads(i, j, p, nv, delta, wi, wj, phi, vel, radius, inv_mass, mat, hist, hist_normal, table, dt,
                   out_force, out_ti, out_tj, out_work, diag):
    """contact_math for listed pair p of particles (i, j), written to its per-pair arrays (the
    spring and its normal to hist[p] and hist_normal[p]): what pair_loads does for each touching
    pair, one pair at a time."""
    check_overlap(i, j, delta, radius[i], radius[j], diag)
    mi = mat[i]
    mj = mat[j]
    mu_s = table[mi, mj, COL_MU_S]
    cos_phi, sin_phi = cos_sin(phi) if mu_s != 0.0 else (1.0, 0.0)
    force, t_i, t_j, work, s = contact_math(
        nv, delta, radius[i], radius[j], (vel[i, 0], vel[i, 1], vel[i, 2]), (vel[j, 0], vel[j, 1], vel[j, 2]),
        wi, wj, inv_mass[i], inv_mass[j], table[mi, mj, COL_ESTAR], table[mi, mj, COL_GSTAR],
        table[mi, mj, COL_BETA], mu_s, table[mi, mj, COL_MU_R], (hist[p, 0], hist[p, 1], hist[p, 2]),
        (hist_normal[p, 0], hist_normal[p, 1], hist_normal[p, 2]), phi, cos_phi, sin_phi, dt)
    for d in range(3):
        hist[p, d] = s[d]
        hist_normal[p, d] = nv[d]
        out_force[p, d] = force[d]
        out_ti[p, d] = t_i[d]
        out_tj[p, d] = t_j[d]
    out_work[p] = work


@njit(error_model="numpy")
def pair_by_pair(pos, vel, omega, radius, inv_mass, mat, row_start, nbr, hist, hist_normal, table, dt,
                 pair_force, pair_torque_i, pair_torque_j, pair_work, touching, diag):
    """The contact pass one listed pair at a time, in list order."""
    for i in range(pos.shape[0]):
        for p in range(row_start[i], row_start[i + 1]):
            j = nbr[p]
            dx = (pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2])
            dist = math.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])
            delta = radius[i] + radius[j] - dist
            if delta <= 0.0:
                if touching[p]:
                    no_contact(p, hist, pair_force, pair_torque_i, pair_torque_j, pair_work)
                    touching[p] = False
                continue
            touching[p] = True
            inv_d = 1.0 / dist
            nv = (dx[0] * inv_d, dx[1] * inv_d, dx[2] * inv_d)
            wi = (omega[i, 0], omega[i, 1], omega[i, 2])
            wj = (omega[j, 0], omega[j, 1], omega[j, 2])
            phi = 0.5 * ((wi[0] + wj[0]) * nv[0] + (wi[1] + wj[1]) * nv[1] + (wi[2] + wj[2]) * nv[2]) * dt
            touching_loads(i, j, p, nv, delta, wi, wj, phi, vel, radius, inv_mass, mat, hist, hist_normal, table,
                           dt, pair_force, pair_torque_i, pair_torque_j, pair_work, diag)


def packing(shape, seed, deep):
    """A jittered cubic packing: each pair of lattice neighbours overlaps or not at random (about
    half do), the face diagonals are listed (skin) but apart; the particles' state and the pairs'
    histories, flags and loads from a last step, all random. `deep`: particles 0 and 1 (lattice
    neighbours along z) overlap by 0.3 mm, more than MAX_OVERLAP_FRACTION of their radii."""
    rng = np.random.default_rng(seed)
    grid = np.stack(np.meshgrid(*[np.arange(m) for m in shape], indexing="ij"), axis=-1).reshape(-1, 3)
    n = grid.shape[0]
    pos = grid * SPACING + rng.uniform(-2.0e-6, 2.0e-6, (n, 3))
    radius = 0.5 * SPACING * (1.0 + rng.uniform(-4.0e-3, 4.0e-3, n))
    if deep:
        pos[1, 2] -= 0.3 * SPACING
    mat = rng.integers(0, 2, n).astype(np.int32)
    density = np.array([m["density"] for m in MATERIALS])[mat]
    inv_mass = 1.0 / (density * 4.0 / 3.0 * math.pi * radius ** 3)
    inv_mass[rng.random(n) < 0.05] = 0.0  # driven
    vel = rng.normal(0.0, 0.1, (n, 3))
    omega = rng.normal(0.0, 300.0, (n, 3))
    omega[rng.random(n) < 0.1] *= 300.0  # carry angles past 1e-3 rad

    row_start, nbr = build_half_list(pos, radius, 0.5 * SPACING)
    m = nbr.shape[0]
    normal = rng.normal(size=(m, 3))
    hist_normal = normal / np.linalg.norm(normal, axis=1)[:, None]
    tangent = rng.normal(size=(m, 3))
    tangent -= np.einsum("pd,pd->p", tangent, hist_normal)[:, None] * hist_normal
    # springs from 1e-10 to 1e-6 m: the contacts (overlaps of a few um) stick or slide; some are new
    hist = tangent * (10.0 ** rng.uniform(-10.0, -6.0, m))[:, None]
    hist[rng.random(m) < 0.2] = 0.0
    table, _ = interaction_tables(MATERIALS, LAWS, mat, [])
    state = dict(pos=pos, vel=vel, omega=omega, radius=radius, inv_mass=inv_mass, mat=mat, row_start=row_start,
                 nbr=nbr, hist=hist, hist_normal=hist_normal, table=table, dt=DT,
                 force=rng.normal(size=(m, 3)), torque_i=rng.normal(size=(m, 3)), torque_j=rng.normal(size=(m, 3)),
                 work=rng.normal(size=m), touching=rng.random(m) < 0.5, diag=np.array([0, -1, -1], np.int64))
    return state


def run(kernel, state):
    """kernel on a copy of the state: the arrays it writes."""
    s = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in state.items()}
    kernel(s["pos"], s["vel"], s["omega"], s["radius"], s["inv_mass"], s["mat"], s["row_start"], s["nbr"],
           s["hist"], s["hist_normal"], s["table"], s["dt"], s["force"], s["torque_i"], s["torque_j"], s["work"],
           s["touching"], s["diag"])
    return {k: s[k] for k in OUTPUTS}


@pytest.mark.parametrize("shape, seed, deep", [((11, 10, 9), 5, True), ((2, 2, 1), 6, False)])
def test_each_pair_gets_the_result_it_gets_alone(shape, seed, deep):
    state = packing(shape, seed, deep)
    want = run(pair_by_pair, state)
    threads = numba.get_num_threads()
    try:
        for t in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(t)
            got = run(pair_loads, state)
            for name in OUTPUTS:
                np.testing.assert_array_equal(got[name], want[name], err_msg=f"{name}, {t} threads")
    finally:
        numba.set_num_threads(threads)

    # what the scene covers
    touching, was = want["touching"], state["touching"]
    if not deep:
        assert list(want["diag"]) == [0, -1, -1] and 0 < touching.sum() < BLOCK
        return
    row_start, nbr, mat = state["row_start"], state["nbr"], state["mat"]
    i = np.repeat(np.arange(len(row_start) - 1), np.diff(row_start))
    assert list(want["diag"]) == [0, 0, 1]
    assert (was & ~touching).any(), "pairs that separated must be zeroed"
    assert (~was & ~touching).any(), "pairs that stay apart must be left alone"
    assert np.all(want["force"][was & ~touching] == 0.0)
    mu_s = state["table"][mat[i], mat[nbr], COL_MU_S]
    assert (touching & (mu_s == 0.0)).any() and (touching & (mu_s != 0.0)).any()
    # several full blocks, and in some chunk of ROWS rows a partial last one
    per_chunk = np.add.reduceat(touching.astype(np.int64), row_start[:-1:ROWS])
    assert len(per_chunk) > 1 and per_chunk.max() > 2 * BLOCK and (per_chunk % BLOCK != 0).any()
    assert (touching & ~state["hist"].any(axis=1)).any(), "new contacts"
    # sliding (|F_t| = mu_s F_nH) and sticking springs; carry angles past cos_sin's series
    frictional = touching & (mu_s != 0.0)
    ri, rj, nv, force = state["radius"][i], state["radius"][nbr], want["hist_normal"], want["force"]
    delta = np.maximum(ri + rj - np.linalg.norm(state["pos"][nbr] - state["pos"][i], axis=1), 0.0)
    f_nh = 4.0 / 3.0 * state["table"][mat[i], mat[nbr], COL_ESTAR] * np.sqrt(ri * rj / (ri + rj) * delta) * delta
    f_t = np.linalg.norm(force - np.einsum("pd,pd->p", force, nv)[:, None] * nv, axis=1)
    slide = f_t[frictional] / (mu_s * f_nh)[frictional]
    assert (np.abs(slide - 1.0) < 1e-9).any() and (slide < 0.99).any()
    phi = 0.5 * np.einsum("pd,pd->p", state["omega"][i] + state["omega"][nbr], nv) * DT
    assert (np.abs(phi[frictional]) > 1.0e-3).any()
    assert (touching & ((state["inv_mass"][i] == 0.0) | (state["inv_mass"][nbr] == 0.0))).any(), "driven"
