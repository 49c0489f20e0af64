"""The blocked contact pass (kernels/contacts.py pair_loads) gives every listed pair the result the
per-pair path (touching_loads below) gives it alone, summed in the order the layout promises.

pair_loads gathers the touching pairs into blocks of BLOCK columns of one scratch array, computes
them in vectorised loops and sums their loads into the particles chunk by chunk (a crossing pair's
loads on j, j in a later chunk, stay per pair: kernels/layout.py Pairs). A pair's result must not
depend on the block it falls in, on its column, on the other pairs of the block or on the spare
columns of a partial block: the list evaluated pair by pair, in list order, then summed in pair
order within each chunk, must give the same numbers bit for bit, whatever the thread count, for
a layout of a few chunks and for one where every pair crosses. The scene is a jittered cubic
packing of two materials (frictional with rolling resistance, frictionless between the two) with
listed pairs apart (some touching last step, to be cleared), new and old contacts, sliding and
sticking springs, driven particles, spins fast enough for carry angles past cos_sin's series, and
one pair overlapping too far (diag).
"""

import math

import numba
import numpy as np
import pytest
from numba import njit

from dembond.engine.materials import interaction_tables
from dembond.kernels.contacts import BLOCK, check_overlap, contact_math, pair_loads
from dembond.kernels.hertz import COL_BETA, COL_ESTAR, COL_GSTAR, COL_MU_R, COL_MU_S
from dembond.kernels.vector import cos_sin
from dembond.kernels.neighbors import build_half_list, reverse_index, sum_chunks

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
OUTPUTS = ("hist", "hist_normal", "touching", "diag")
CHUNKS = 4


@njit(error_model="numpy", inline="always")
def no_contact(p, hist, out_force, out_ti, out_tj, out_work):
    for d in range(3):
        hist[p, d] = 0.0
        out_force[p, d] = 0.0
        out_ti[p, d] = 0.0
        out_tj[p, d] = 0.0
    out_work[p] = 0.0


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
        (hist_normal[p, 0], hist_normal[p, 1], hist_normal[p, 2]), phi, cos_phi, sin_phi, dt, True)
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


def by_pairs(state):
    """The per-pair path on a copy of the state: the arrays it writes, per pair."""
    s = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in state.items()}
    pair_by_pair(s["pos"], s["vel"], s["omega"], s["radius"], s["inv_mass"], s["mat"], s["row_start"], s["nbr"],
                 s["hist"], s["hist_normal"], s["table"], s["dt"], s["force"], s["torque_i"], s["torque_j"],
                 s["work"], s["touching"], s["diag"])
    return s


def chunked(state, chunk_particles):
    """pair_loads on a copy of the state, in the given chunks: what it writes."""
    s = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in state.items()}
    n, m = len(s["pos"]), len(s["nbr"])
    out = dict(sum_force=np.full((n, 3), np.nan), sum_torque=np.full((n, 3), np.nan), sum_work=np.full(n, np.nan),
               cross_force=np.full((m, 3), np.nan), cross_torque=np.full((m, 3), np.nan),
               cross_work=np.full(m, np.nan))
    pair_loads(s["pos"], s["vel"], s["omega"], s["radius"], s["inv_mass"], s["mat"], s["row_start"], s["nbr"],
               chunk_particles, s["row_start"][chunk_particles], s["hist"], s["hist_normal"], s["table"], s["dt"],
               out["sum_force"], out["sum_torque"], out["sum_work"], out["cross_force"], out["cross_torque"],
               out["cross_work"], s["touching"], s["diag"], True)
    return {**{k: s[k] for k in OUTPUTS}, **out}


def summed_as_laid_out(want, row_start, nbr, chunk_particles):
    """The per-pair loads summed as pair_loads promises: in pair order within each chunk, touching
    pairs only; a crossing pair's loads on j per pair (NaN where pair_loads writes nothing)."""
    n, m = len(row_start) - 1, len(nbr)
    sums = dict(sum_force=np.zeros((n, 3)), sum_torque=np.zeros((n, 3)), sum_work=np.zeros(n),
                cross_force=np.full((m, 3), np.nan), cross_torque=np.full((m, 3), np.nan),
                cross_work=np.full(m, np.nan))
    for c in range(len(chunk_particles) - 1):
        last = chunk_particles[c + 1]
        for i in range(chunk_particles[c], last):
            for p in range(row_start[i], row_start[i + 1]):
                if not want["touching"][p]:
                    continue
                j = nbr[p]
                sums["sum_force"][i] -= want["force"][p]
                sums["sum_torque"][i] += want["torque_i"][p]
                sums["sum_work"][i] += want["work"][p]
                if j < last:
                    sums["sum_force"][j] += want["force"][p]
                    sums["sum_torque"][j] += want["torque_j"][p]
                    sums["sum_work"][j] += want["work"][p]
                else:
                    sums["cross_force"][p] = want["force"][p]
                    sums["cross_torque"][p] = want["torque_j"][p]
                    sums["cross_work"][p] = want["work"][p]
    return sums


@pytest.mark.parametrize("shape, seed, deep", [((11, 10, 9), 5, True), ((2, 2, 1), 6, False)])
def test_each_pair_gets_the_result_it_gets_alone(shape, seed, deep):
    state = packing(shape, seed, deep)
    want = by_pairs(state)
    n, row_start, nbr = len(state["pos"]), state["row_start"], state["nbr"]
    rev_start, rev_pair = reverse_index(n, row_start, nbr)
    few, _, cross_end = sum_chunks(n, row_start, rev_start, rev_pair, CHUNKS if n >= CHUNKS else 1)
    layouts = {"a few chunks": few, "every pair crossing": np.arange(n + 1)}
    threads = numba.get_num_threads()
    try:
        for t in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(t)
            for layout, chunk_particles in layouts.items():
                got = chunked(state, chunk_particles)
                expected = {**{k: want[k] for k in OUTPUTS}, **summed_as_laid_out(want, row_start, nbr,
                                                                                  chunk_particles)}
                for name, value in expected.items():
                    np.testing.assert_array_equal(got[name], value, err_msg=f"{name}, {layout}, {t} threads")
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
    # several full blocks and a partial last one in a chunk, and pairs crossing to a later chunk
    per_chunk = np.add.reduceat(touching.astype(np.int64), row_start[few[:-1]])
    assert len(per_chunk) == CHUNKS and per_chunk.max() > 2 * BLOCK and (per_chunk % BLOCK != 0).any()
    assert np.any(cross_end > rev_start[:-1]), "pairs crossing to a later chunk"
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
