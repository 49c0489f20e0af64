"""The bonded-particle model (MODEL.md section 4): incremental bond loads, breakage, loss, damping.

Bonds are flat arrays sorted by (i, j) with i < j, walked in chunks of consecutive particles
(kernels/layout.py Bonds): each chunk sums its bonds' loads straight into its own particles, in
bond order, and leaves only the loads on particles of later chunks per bond. The sums never leave
the cache (no per-bond loads to write and gather again) and their order depends on the particle
count alone, so results are the same bits on any number of threads.
"""

import math

import numpy as np
from numba import njit, prange

from .contacts import (BLOCK, MAX_OVERLAP_FRACTION, N_INPUT_ROWS, X_BETA, X_DX, X_ESTAR, X_GSTAR, X_HIST,
                       X_HIST_NORMAL, X_INV_MI, X_INV_MJ, X_MU_R, X_MU_S, X_RI, X_RJ, X_VI, X_VJ, X_WI, X_WJ, add_loads,
                       check_overlap, clear_sums, col3, contact_math, effective_mass, gather_contact, one_material_rows,
                       set3)
from .layout import LAW_KN, LAW_KT, LAW_RADIUS, LAW_RATIO, LAW_REACH, LAW_SIGMA, LAW_TAU
from .prefetch import prefetch
from .vector import SERIES_LIMIT, carry_by, cos_sin, cos_sin_series, cross, dot

BOND_INTACT = 0
BOND_TENSILE = 1
BOND_SHEAR = 2
BOND_LOST = 3


# Bonds are processed in blocks of BLOCK, like the touching pairs (contacts.py): gather each
# bond's inputs into a column of one scratch array, compute every bond of the block in loops that
# touch nothing but that array (LLVM vectorises them: it would not with the particles' rows
# gathered by index, with two arrays that might alias, or with calls to cos and sin inside), then
# write the results back bond by bond. The same arithmetic runs for every bond; which results are
# kept (bonded or broken, touching or apart, lost or broken this step) is decided for the whole
# block in one more vectorised loop (_decide), and the write-back looks bond by bond only at events.
# input rows: the contact's (contacts.py, rows 0 to N_INPUT_ROWS - 1), whose spring normal
# X_HIST_NORMAL is the bond's stored normal (layout.py Bonds), then the bond's
X_FS, X_MB = N_INPUT_ROWS, N_INPUT_ROWS + 3
X_FN, X_MN, X_RB, X_KN, X_KT, X_INTACT, X_SIGMA_MAX, X_TAU_MAX, X_REACH = range(N_INPUT_ROWS + 6, N_INPUT_ROWS + 15)
N_BOND_INPUT_ROWS = N_INPUT_ROWS + 15
# rows computed in the block: the geometry first, then the carry angle's cosines and sines, then the results
Y_NV, Y_DIST, Y_DELTA, Y_PHI, Y_COS, Y_SIN, Y_COS2, Y_SIN2 = 45, 48, 49, 50, 51, 52, 53, 54
Y_CF, Y_CTI, Y_CTJ, Y_HIST, Y_BF, Y_BTI, Y_BTJ, Y_FS, Y_MB, Y_VREL = range(55, 85, 3)
Y_CWORK, Y_AI, Y_FN, Y_MN, Y_SIGMA, Y_TAU = range(85, 91)
# what the write-back keeps (_decide): flags 1.0 or 0.0, and the loads kept, over the contact's rows
Y_KEPT, Y_TOUCHING, Y_EVENT = range(91, 94)
Y_F, Y_TI, Y_TJ, Y_WORK = Y_CF, Y_CTI, Y_CTJ, Y_CWORK
N_ROWS = 94
assert N_BOND_INPUT_ROWS == Y_NV
# bond_loads asks for each bond array's row this many bonds ahead (kernels/prefetch.py; measured on
# the AMD EPYC at 64,000 spheres, one thread: 64 ahead 66 ns per bond, 128 63.5, 256 65.6, 512 74.5,
# none 70; on the Intel Xeon 32, 64 and 256 were within 1 % of 128). The damping pass, with six
# bond arrays, gained nothing from it (three rounds, one thread).
AHEAD = 128


@njit(cache=True, error_model="numpy", inline="always")
def bond_math(nv, n_old, vi, vj, wi, wj, a_i, a_j, fn, fs, mn, mb, rb, kn, kt, phi, cos_phi, sin_phi, dt):
    """One step of an intact bond (MODEL.md sections 4 and 5), without side effects.

    Second-order objective update: relative motion measured in the mid-step frame (normal n_mid
    half-way between the old normal n_old and the new nv), the stored shear force and bending
    moment carried half-way, incremented, then carried the other half, each carry also turning them
    by phi, half the step's mean spin about n. The tilt n_old -> n_mid equals the tilt n_mid -> nv
    (same cosine (1 + c)/L and axis n_old x nv / L, L = |n_old + nv|). Using the end-of-step normal
    instead shortens a spinning bond by pi d Omega dt per turn.
    Returns (F_n, M_n, shear force, bending moment, contact-point relative velocity, sigma, tau)
    with the stresses of MODEL.md section 4.
    """
    c = dot(n_old, nv)
    n_mid = nv
    c_half = 1.0
    k_half = (0.0, 0.0, 0.0)
    if c > -1.0:
        inv_len = 1.0 / math.sqrt(2.0 + 2.0 * c)
        n_mid = ((n_old[0] + nv[0]) * inv_len, (n_old[1] + nv[1]) * inv_len, (n_old[2] + nv[2]) * inv_len)
        c_half = (1.0 + c) * inv_len
        k = cross(n_old, nv)
        k_half = (k[0] * inv_len, k[1] * inv_len, k[2] * inv_len)
    r_half = 1.0 / (1.0 + c_half)
    wxi = cross(wi, n_mid)
    wxj = cross(wj, n_mid)
    v_rel = (vj[0] - a_j * wxj[0] - vi[0] - a_i * wxi[0],
             vj[1] - a_j * wxj[1] - vi[1] - a_i * wxi[1],
             vj[2] - a_j * wxj[2] - vi[2] - a_i * wxi[2])
    w_rel = (wj[0] - wi[0], wj[1] - wi[1], wj[2] - wi[2])
    v_n = dot(v_rel, n_mid)
    w_n = dot(w_rel, n_mid)
    v_t = (v_rel[0] - v_n * n_mid[0], v_rel[1] - v_n * n_mid[1], v_rel[2] - v_n * n_mid[2])
    w_t = (w_rel[0] - w_n * n_mid[0], w_rel[1] - w_n * n_mid[1], w_rel[2] - w_n * n_mid[2])
    s = carry_by(fs, c_half, k_half, r_half, n_mid, phi, cos_phi, sin_phi)
    m = carry_by(mb, c_half, k_half, r_half, n_mid, phi, cos_phi, sin_phi)

    area = math.pi * rb * rb
    polar = 0.5 * area * rb * rb
    f_n = fn - v_n * kn * area * dt
    m_n = mn - w_n * kt * polar * dt
    c_s = kt * area * dt
    c_b = kn * 0.5 * polar * dt
    s = carry_by((s[0] - v_t[0] * c_s, s[1] - v_t[1] * c_s, s[2] - v_t[2] * c_s), c_half, k_half, r_half, nv,
                 phi, cos_phi, sin_phi)
    m = carry_by((m[0] - w_t[0] * c_b, m[1] - w_t[1] * c_b, m[2] - w_t[2] * c_b), c_half, k_half, r_half, nv,
                 phi, cos_phi, sin_phi)
    inv_area_rb = 1.0 / (area * rb)  # one division for 1 / A and the lever R_b / J = 2 / (A R_b)
    inv_area = rb * inv_area_rb
    lever = 2.0 * inv_area_rb
    sigma = -f_n * inv_area + 2.0 * math.sqrt(dot(m, m)) * lever
    tau = math.sqrt(dot(s, s)) * inv_area + abs(m_n) * lever
    return f_n, m_n, s, m, v_rel, sigma, tau


@njit(cache=True, error_model="numpy", inline="always")
def _gather_bond(b, k, X, pos, vel, omega, radius, inv_mass, mat, bond_i, bond_j, state, fn, fs, mn, mb,
                 normal, bond_radius, kn, kt, sigma_max, tau_max, reach, law, hist, table, update):
    i = np.uint64(bond_i[b])
    j = np.uint64(bond_j[b])
    gather_contact(i, j, b, k, X, (pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2]), vel, omega,
                   radius, inv_mass, mat, hist, normal, table)  # the spring's normal and the bond's: one row
    for d in range(3):
        X[X_FS + d, k] = fs[b, d]
        X[X_MB + d, k] = mb[b, d]
    X[X_FN, k] = fn[b]
    X[X_MN, k] = mn[b]
    if law.shape[0] == 0:
        X[X_RB, k] = bond_radius[b]
        X[X_KN, k] = kn[b]
        X[X_KT, k] = kt[b]
        X[X_SIGMA_MAX, k] = sigma_max[b]
        X[X_TAU_MAX, k] = tau_max[b]
        X[X_REACH, k] = reach[b]
    else:  # as engine/bonding.py bond_properties computes them: the same bits (the rest: _uniform_rows, _decide)
        ratio = law[LAW_RATIO]
        X[X_RB, k] = law[LAW_RADIUS] if ratio == 0.0 else ratio * min(X[X_RI, k], X[X_RJ, k])
    X[X_INTACT, k] = 1.0 if update and state[b] == BOND_INTACT else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _uniform_rows(S, table, law):
    """The rows that are the same for every bond, set once a pass: the pair table's with one
    material, the stiffnesses and strengths with a law. A chunk's last block's spare columns are
    zeroed after (their results are never used)."""
    one_material_rows(S, table)
    if law.shape[0] != 0:
        for k in range(BLOCK):
            S[X_KN, k] = law[LAW_KN]
            S[X_KT, k] = law[LAW_KT]
            S[X_SIGMA_MAX, k] = law[LAW_SIGMA]
            S[X_TAU_MAX, k] = law[LAW_TAU]


@njit(cache=True, error_model="numpy", inline="always")
def _prefetch_bond(b, bond_i, bond_j, state, fn, fs, mn, mb, normal, hist, rel_vel, bond_radius, kn, kt, sigma_max,
                   tau_max, reach, law):
    """Ask for the rows of bond b that bond_loads reads or writes (the property arrays without a law)."""
    prefetch(bond_i, b)
    prefetch(bond_j, b)
    prefetch(state, b)
    prefetch(fn, b)
    prefetch(mn, b)
    prefetch(fs, b)
    prefetch(mb, b)
    prefetch(normal, b)
    prefetch(hist, b)
    prefetch(rel_vel, b)
    if law.shape[0] == 0:
        prefetch(bond_radius, b)
        prefetch(kn, b)
        prefetch(kt, b)
        prefetch(sigma_max, b)
        prefetch(tau_max, b)
        prefetch(reach, b)


@njit(cache=True, error_model="numpy", inline="always")
def _pair_geometry(k, S, dt):
    """Column k of a block: distance, unit normal, overlap and the carry angle phi, half the
    step's mean spin about n (the bond carries its loads by it twice, the contact once by 2 phi)."""
    dx = col3(S, X_DX, k)
    dist = math.sqrt(dot(dx, dx))
    inv_d = 1.0 / dist
    nv = (dx[0] * inv_d, dx[1] * inv_d, dx[2] * inv_d)
    set3(S, Y_NV, k, nv)
    S[Y_DIST, k] = dist
    S[Y_DELTA, k] = S[X_RI, k] + S[X_RJ, k] - dist
    S[Y_PHI, k] = 0.25 * (dot(col3(S, X_WI, k), nv) + dot(col3(S, X_WJ, k), nv)) * dt


@njit(cache=True, error_model="numpy", inline="always")
def _carry_trig_series(k, S):
    """_carry_trig of an intact bond whose carry angle lies below SERIES_LIMIT."""
    cos_phi, sin_phi = cos_sin_series(S[Y_PHI, k])
    S[Y_COS, k] = cos_phi
    S[Y_SIN, k] = sin_phi
    S[Y_COS2, k] = 1.0 - 2.0 * sin_phi * sin_phi
    S[Y_SIN2, k] = 2.0 * sin_phi * cos_phi


@njit(cache=True, error_model="numpy", inline="always")
def _carry_trig(k, S):
    """Cosine and sine of phi (the bond's carries) and of 2 phi (the contact's): from phi's for an
    intact bond, as in the general contact path otherwise."""
    cos_phi, sin_phi = cos_sin(S[Y_PHI, k])
    S[Y_COS, k] = cos_phi
    S[Y_SIN, k] = sin_phi
    if S[X_INTACT, k] != 0.0:
        S[Y_COS2, k] = 1.0 - 2.0 * sin_phi * sin_phi
        S[Y_SIN2, k] = 2.0 * sin_phi * cos_phi
    else:
        S[Y_COS2, k], S[Y_SIN2, k] = cos_sin(2.0 * S[Y_PHI, k])


@njit(cache=True, error_model="numpy", inline="always")
def _bonded_pair_math(k, S, dt, rolling):
    """Column k of a block: the pair's Hertz-Mindlin contact and its bond's step."""
    nv = col3(S, Y_NV, k)
    ri = S[X_RI, k]
    rj = S[X_RJ, k]
    delta = S[Y_DELTA, k]
    phi = S[Y_PHI, k]
    vi = col3(S, X_VI, k)
    vj = col3(S, X_VJ, k)
    wi = col3(S, X_WI, k)
    wj = col3(S, X_WJ, k)
    force, t_i, t_j, work, spring = contact_math(
        nv, delta, ri, rj, vi, vj, wi, wj, S[X_INV_MI, k], S[X_INV_MJ, k], S[X_ESTAR, k], S[X_GSTAR, k],
        S[X_BETA, k], S[X_MU_S, k], S[X_MU_R, k], col3(S, X_HIST, k), col3(S, X_HIST_NORMAL, k), 2.0 * phi,
        S[Y_COS2, k], S[Y_SIN2, k], dt, rolling)
    a_i = ri - 0.5 * delta
    a_j = rj - 0.5 * delta
    f_n, m_n, s, m, v_rel, sigma, tau = bond_math(
        nv, col3(S, X_HIST_NORMAL, k), vi, vj, wi, wj, a_i, a_j, S[X_FN, k], col3(S, X_FS, k), S[X_MN, k],
        col3(S, X_MB, k), S[X_RB, k], S[X_KN, k], S[X_KT, k], phi, S[Y_COS, k], S[Y_SIN, k], dt)
    nxs = cross(nv, s)
    couple = (m_n * nv[0] + m[0], m_n * nv[1] + m[1], m_n * nv[2] + m[2])
    set3(S, Y_CF, k, force)
    set3(S, Y_CTI, k, t_i)
    set3(S, Y_CTJ, k, t_j)
    set3(S, Y_HIST, k, spring)
    set3(S, Y_BF, k, (f_n * nv[0] + s[0], f_n * nv[1] + s[1], f_n * nv[2] + s[2]))
    # r_i x (-F) with r_i = a_i n, r_j x F with r_j = -a_j n
    set3(S, Y_BTI, k, (-couple[0] - a_i * nxs[0], -couple[1] - a_i * nxs[1], -couple[2] - a_i * nxs[2]))
    set3(S, Y_BTJ, k, (couple[0] - a_j * nxs[0], couple[1] - a_j * nxs[1], couple[2] - a_j * nxs[2]))
    set3(S, Y_FS, k, s)
    set3(S, Y_MB, k, m)
    set3(S, Y_VREL, k, v_rel)
    S[Y_CWORK, k] = work
    S[Y_AI, k] = a_i
    S[Y_FN, k] = f_n
    S[Y_MN, k] = m_n
    S[Y_SIGMA, k] = sigma
    S[Y_TAU, k] = tau


@njit(cache=True, error_model="numpy", parallel=True)
def bond_loads(dt, step, update, contacts, breakage, rolling, P, B, bond_state, table, diag):
    """Sum every bonded pair's loads this step; with `update`, advance the intact bonds first.

    Chunk by chunk (kernels/layout.py Bonds): sum_force/sum_torque/sum_work of each particle get
    its bonds' loads in bond order (the force on j is F, on i -F; each torque includes the moment
    of F about its centre; the work is counted for both bodies); a crossing bond's loads on j go to
    cross_force/cross_torque/cross_work. rel_vel keeps the contact-point relative velocity for the
    damping pass (which takes the relative spin from the spins themselves: unchanged until the
    kick). A bond that breaks or is lost records the event and carries no load.
    `contacts`: the pair's Hertz-Mindlin contact (the overlay, MODEL.md section 4) is evaluated
    here, with its spring in B.hist, bonded or broken: bonded pairs stay out of the contact list.
    `breakage` False skips the strength tests (every strength infinite), `rolling` False the
    overlay's rolling torques (no rolling friction). With a B.law (bonds formed
    without scatter) the per-bond radius, stiffness, reach and strength arrays are not read: each
    bond's values are computed from the law and its particles' radii. bond_state is B.state,
    passed on its own: numba (0.6x) lost the writes to it when it was unpacked from the bundle.
    """
    pos, vel, omega, radius, inv_mass, mat = P.pos, P.vel, P.omega, P.radius, P.inv_mass, P.mat
    bond_i, bond_j, fn, fs, mn, mb, normal = B.i, B.j, B.fn, B.fs, B.mn, B.mb, B.normal
    bond_radius, kn, kt, sigma_max, tau_max, reach = B.radius, B.kn, B.kt, B.sigma_max, B.tau_max, B.reach
    event_step, event_sigma, event_tau, event_pos = B.event_step, B.event_sigma, B.event_tau, B.event_pos
    hist, rel_vel, law = B.hist, B.rel_vel, B.law
    chunk_bonds, chunk_particles = B.chunk_bonds, B.chunk_particles
    sum_force = B.sum_force
    sum_torque = B.sum_torque
    sum_work = B.sum_work
    last_bond = bond_i.shape[0] - 1
    cross_force = B.cross_force
    cross_torque = B.cross_torque
    cross_work = B.cross_work
    for c in prange(chunk_bonds.shape[0] - 1):
        last = np.uint64(chunk_particles[c + 1])  # bonds with j >= last are crossing
        clear_sums(chunk_particles[c], chunk_particles[c + 1], sum_force, sum_torque, sum_work)
        S = np.empty((N_ROWS, BLOCK))
        _uniform_rows(S, table, law)
        for lo in range(chunk_bonds[c], chunk_bonds[c + 1], BLOCK):
            width = min(chunk_bonds[c + 1], lo + BLOCK) - lo
            for k in range(width):  # unsigned indices: numba tests signed ones for wrap-around (contacts.py)
                _prefetch_bond(min(lo + k + AHEAD, last_bond), bond_i, bond_j, bond_state, fn, fs, mn, mb, normal,
                               hist, rel_vel, bond_radius, kn, kt, sigma_max, tau_max, reach, law)
                _gather_bond(np.uint64(lo + k), k, S, pos, vel, omega, radius, inv_mass, mat, bond_i, bond_j,
                             bond_state, fn, fs, mn, mb, normal, bond_radius, kn, kt, sigma_max, tau_max, reach, law,
                             hist, table, update)
            for k in range(width, BLOCK):  # a chunk's last block's spare columns: computed, never used
                for row in range(N_BOND_INPUT_ROWS):
                    S[row, k] = 0.0
            for k in range(BLOCK):
                _pair_geometry(k, S, dt)
            for k in range(BLOCK):  # the series, as for nearly every bond: this loop vectorises
                _carry_trig_series(k, S)
            for k in range(width):
                if S[X_INTACT, k] == 0.0 or not abs(S[Y_PHI, k]) < SERIES_LIMIT:
                    _carry_trig(k, S)
            for k in range(BLOCK):
                _bonded_pair_math(k, S, dt, rolling)
            for k in range(BLOCK):
                _decide(k, S, contacts, breakage, law)
            for k in range(width):
                b = np.uint64(lo + k)
                i = np.uint64(bond_i[b])
                j = np.uint64(bond_j[b])
                if S[Y_EVENT, k] != 0.0:
                    _record_events(b, k, S, i, j, step, breakage, pos, bond_state, event_step, event_sigma, event_tau,
                                   event_pos, diag)
                kept = S[Y_KEPT, k] != 0.0
                # normal[b] is the pair's normal at its last step intact or touching: the bond's
                # and, for a spring that is not zero, the contact's own history normal
                new_normal = kept or S[Y_TOUCHING, k] != 0.0
                for d in range(3):
                    hist[b, d] = S[Y_HIST + d, k]
                    if new_normal:
                        normal[b, d] = S[Y_NV + d, k]
                if kept:
                    fn[b] = S[Y_FN, k]
                    mn[b] = S[Y_MN, k]
                    for d in range(3):
                        fs[b, d] = S[Y_FS + d, k]
                        mb[b, d] = S[Y_MB + d, k]
                        rel_vel[b, d] = S[Y_VREL + d, k]
                add_loads(i, j, j < last, b, col3(S, Y_F, k), col3(S, Y_TI, k), col3(S, Y_TJ, k), S[Y_WORK, k],
                          sum_force, sum_torque, sum_work, cross_force, cross_torque, cross_work)


@njit(cache=True, error_model="numpy", inline="always")
def _decide(k, S, contacts, breakage, law):
    """Column k, after its step: what the write-back keeps, in a loop of its own (it vectorises).

    Y_KEPT: the bond's new state is stored (intact and its contact radii not apart, MODEL.md
    section 4: loss; broken this step or not). Y_TOUCHING: the pair's contact acts. Y_EVENT: the
    bond broke or was lost, or the pair overlaps too far (_record_events). Y_F, Y_TI, Y_TJ, Y_WORK,
    over the contact's rows: the loads kept, the contact's if touching plus the bond's if still
    bonded. Y_HIST: the spring, zero when apart."""
    delta = S[Y_DELTA, k]
    touching = contacts and delta > 0.0
    intact = S[X_INTACT, k] != 0.0
    reach = S[X_REACH, k] if law.shape[0] == 0 else law[LAW_REACH] * (S[X_RI, k] + S[X_RJ, k])
    kept = intact and not S[Y_DIST, k] > reach
    broken = breakage and (S[Y_SIGMA, k] >= S[X_SIGMA_MAX, k] or S[Y_TAU, k] >= S[X_TAU_MAX, k])
    bonded = kept and not broken
    overlap = touching and delta > MAX_OVERLAP_FRACTION * min(S[X_RI, k], S[X_RJ, k])
    S[Y_KEPT, k] = 1.0 if kept else 0.0
    S[Y_TOUCHING, k] = 1.0 if touching else 0.0
    S[Y_EVENT, k] = 1.0 if (intact and not bonded) or overlap else 0.0
    for row in range(3):
        S[Y_F + row, k] = (S[Y_CF + row, k] if touching else 0.0) + (S[Y_BF + row, k] if bonded else 0.0)
        S[Y_TI + row, k] = (S[Y_CTI + row, k] if touching else 0.0) + (S[Y_BTI + row, k] if bonded else 0.0)
        S[Y_TJ + row, k] = (S[Y_CTJ + row, k] if touching else 0.0) + (S[Y_BTJ + row, k] if bonded else 0.0)
        S[Y_HIST + row, k] = S[Y_HIST + row, k] if touching else 0.0
    S[Y_WORK, k] = S[Y_CWORK, k] if touching else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _record_events(b, k, S, i, j, step, breakage, pos, state, event_step, event_sigma, event_tau, event_pos, diag):
    """Column k's event (_decide's Y_EVENT), bond b of pair (i, j): a pair overlapping too far is
    flagged; a bond lost or broken is retired, the loss first, then the tensile test, then the shear."""
    if S[Y_TOUCHING, k] != 0.0:
        check_overlap(i, j, S[Y_DELTA, k], S[X_RI, k], S[X_RJ, k], diag)
    if S[X_INTACT, k] == 0.0:
        return
    nv = col3(S, Y_NV, k)
    a_i = S[Y_AI, k]
    sigma = S[Y_SIGMA, k]
    tau = S[Y_TAU, k]
    if S[Y_KEPT, k] == 0.0:
        _retire(b, BOND_LOST, step, 0.0, 0.0, pos, i, a_i, nv, state, event_step, event_sigma, event_tau, event_pos)
    elif breakage and sigma >= S[X_SIGMA_MAX, k]:
        _retire(b, BOND_TENSILE, step, sigma, tau, pos, i, a_i, nv, state, event_step, event_sigma, event_tau,
                event_pos)
    elif breakage and tau >= S[X_TAU_MAX, k]:
        _retire(b, BOND_SHEAR, step, sigma, tau, pos, i, a_i, nv, state, event_step, event_sigma, event_tau,
                event_pos)


@njit(cache=True, error_model="numpy", inline="always")
def _retire(b, mode, step, sigma, tau, pos, i, a_i, nv, state, event_step, event_sigma, event_tau, event_pos):
    """Record the bond's end; from this step on it carries no load (its pair's contact remains)."""
    state[b] = mode
    event_step[b] = step
    event_sigma[b] = sigma
    event_tau[b] = tau
    for d in range(3):
        event_pos[b, d] = pos[i, d] + a_i * nv[d]


@njit(cache=True, error_model="numpy", inline="always")
def _damp(alpha_n, alpha_t, load, nv, rate):
    """Local non-viscous damping of one load (force or moment) against a relative rate."""
    l_n = dot(load, nv)
    r_n = dot(rate, nv)
    l_t = (load[0] - l_n * nv[0], load[1] - l_n * nv[1], load[2] - l_n * nv[2])
    r_t = (rate[0] - r_n * nv[0], rate[1] - r_n * nv[1], rate[2] - r_n * nv[2])
    c_n = -alpha_n * abs(l_n) * np.sign(r_n)
    r_t_mag = math.sqrt(dot(r_t, r_t))
    c_t = -alpha_t * math.sqrt(dot(l_t, l_t)) / r_t_mag if r_t_mag > 0.0 else 0.0
    return (c_n * nv[0] + c_t * r_t[0], c_n * nv[1] + c_t * r_t[1], c_n * nv[2] + c_t * r_t[2])


# The damping pass runs in blocks too (the same scratch layout): per bond, rows of the gathered
# inputs (an intact bond's normal, contact-point relative velocity and relative spin, both bodies'
# F/m and T/I, the pair's mass and inertia), then the damping loads.
D_NV, D_VREL, D_WREL, D_AI, D_AJ, D_EI, D_EJ = range(0, 21, 3)
D_MSTAR, D_ISTAR = 21, 22
D_DF, D_DM = 23, 26
N_DAMP_ROWS = 29


@njit(cache=True, error_model="numpy")
def pair_effective(inv, bond_i, bond_j):
    """Per bond, 1/(inv_i + inv_j) (0 when both bodies are driven): effective_mass of the pair's
    inverse masses or inertias, the same bits the damping would compute from them."""
    out = np.empty(bond_i.shape[0])
    for b in range(bond_i.shape[0]):
        out[b] = effective_mass(inv[bond_i[b]], inv[bond_j[b]])
    return out


@njit(cache=True, error_model="numpy", inline="always")
def _gather_damping(b, k, S, acc, ang_acc, omega, m_star, i_star, bond_i, bond_j, state, normal, rel_vel):
    """Column k: bond b's damping inputs; all zeros for a bond that is no longer intact (its
    damping loads come out zero)."""
    if state[b] != BOND_INTACT:
        for row in range(D_DF):
            S[row, k] = 0.0
        return
    i = bond_i[b]
    j = bond_j[b]
    for d in range(3):
        S[D_NV + d, k] = normal[b, d]
        S[D_VREL + d, k] = rel_vel[b, d]
        S[D_WREL + d, k] = omega[j, d] - omega[i, d]
        S[D_AI + d, k] = acc[i, d]
        S[D_AJ + d, k] = acc[j, d]
        S[D_EI + d, k] = ang_acc[i, d]
        S[D_EJ + d, k] = ang_acc[j, d]
    S[D_MSTAR, k] = m_star[b]
    S[D_ISTAR, k] = i_star[b]


@njit(cache=True, error_model="numpy", inline="always")
def _unbalanced(m_star, rate_a, rate_b):
    """m* (L_b/m_b - L_a/m_a) from the bodies' L/m: the pair's unbalanced relative load (0 when
    both bodies are driven)."""
    return (m_star * (rate_b[0] - rate_a[0]), m_star * (rate_b[1] - rate_a[1]), m_star * (rate_b[2] - rate_a[2]))


@njit(cache=True, error_model="numpy", inline="always")
def _damping_math(k, S, alpha_n, alpha_t):
    """Column k: the bond's damping force and moment on j (MODEL.md section 4)."""
    nv = col3(S, D_NV, k)
    f = _unbalanced(S[D_MSTAR, k], col3(S, D_AI, k), col3(S, D_AJ, k))
    t = _unbalanced(S[D_ISTAR, k], col3(S, D_EI, k), col3(S, D_EJ, k))
    set3(S, D_DF, k, _damp(alpha_n, alpha_t, f, nv, col3(S, D_VREL, k)))
    set3(S, D_DM, k, _damp(alpha_n, alpha_t, t, nv, col3(S, D_WREL, k)))


@njit(cache=True, error_model="numpy", parallel=True)
def bond_damping(omega, B, alpha_n, alpha_t):
    """Damping loads of every intact bond from the pair's unbalanced relative load (MODEL.md 4),
    summed chunk by chunk into B.sum_force/B.sum_torque (crossing bonds' loads on j: B.cross_force/
    B.cross_torque), as bond_loads sums the bonds' own loads.

    f = m* (F_j/m_j - F_i/m_i) and t = I* (T_j/I_j - T_i/I_i) from the particles' total loads
    before damping (B.acc, B.ang_acc, written by the gather; B.m_star, B.i_star): both vanish at
    equilibrium, so damping never biases a static result. The loads act at the centres; their work
    is taken per particle, from the sums, when the particles are finished (step.py finish_step).
    """
    bond_i, bond_j, state, normal, rel_vel = B.i, B.j, B.state, B.normal, B.rel_vel
    acc, ang_acc, m_star, i_star = B.acc, B.ang_acc, B.m_star, B.i_star
    chunk_bonds, chunk_particles = B.chunk_bonds, B.chunk_particles
    sum_force = B.sum_force
    sum_torque = B.sum_torque
    cross_force = B.cross_force
    cross_torque = B.cross_torque
    no_work = B.sum_work[:0]
    for c in prange(chunk_bonds.shape[0] - 1):
        last = np.uint64(chunk_particles[c + 1])  # bonds with j >= last are crossing
        clear_sums(chunk_particles[c], chunk_particles[c + 1], sum_force, sum_torque, no_work)
        S = np.empty((N_DAMP_ROWS, BLOCK))
        for lo in range(chunk_bonds[c], chunk_bonds[c + 1], BLOCK):
            width = min(chunk_bonds[c + 1], lo + BLOCK) - lo
            for k in range(width):
                _gather_damping(np.uint64(lo + k), k, S, acc, ang_acc, omega, m_star, i_star, bond_i, bond_j, state,
                                normal, rel_vel)
            for k in range(width, BLOCK):  # a chunk's last block's spare columns: computed, never used
                for row in range(D_DF):
                    S[row, k] = 0.0
            for k in range(BLOCK):
                _damping_math(k, S, alpha_n, alpha_t)
            for k in range(width):
                b = np.uint64(lo + k)
                j = np.uint64(bond_j[b])
                dm = col3(S, D_DM, k)  # on j; on i, minus it (both act at the centres)
                add_loads(np.uint64(bond_i[b]), j, j < last, b, col3(S, D_DF, k), (-dm[0], -dm[1], -dm[2]), dm, 0.0,
                          sum_force, sum_torque, no_work, cross_force, cross_torque, no_work)


@njit(cache=True, error_model="numpy")
def bond_frequency_bound(n, bond_i, bond_j, radius, pos, inv_mass, inv_inertia, bond_radius, kn, kt):
    """Upper bound on the highest angular frequency of the bond network (MODEL.md section 6).

    Each bond is a 12-dof element; its largest mass-scaled eigenvalue is bounded by the Gershgorin
    row sums of M^-1/2 K M^-1/2 written in the bond's own frame (axial, shear with the lever-arm
    coupling to rotation, bending, twisting). Since x'Kx = sum_e x_e'K_e x_e, omega_max^2 is at most
    the largest per-particle sum of its bonds' element bounds: valid for any coordination number.
    Returns (omega_max, the particle that sets it).
    """
    load = np.zeros(n)
    for b in range(bond_i.shape[0]):
        i = bond_i[b]
        j = bond_j[b]
        dx = pos[j] - pos[i]
        dist = math.sqrt(dx[0] ** 2 + dx[1] ** 2 + dx[2] ** 2)
        delta = radius[i] + radius[j] - dist
        a = (radius[i] - 0.5 * delta, radius[j] - 0.5 * delta)
        rb = bond_radius[b]
        area = math.pi * rb * rb
        polar = 0.5 * math.pi * rb ** 4
        k_ax = kn[b] * area
        k_sh = kt[b] * area
        k_bend = kn[b] * 0.5 * polar
        k_tw = kt[b] * polar
        im = (inv_mass[i], inv_mass[j])
        ii = (inv_inertia[i], inv_inertia[j])
        sm = (math.sqrt(im[0]), math.sqrt(im[1]))
        si = (math.sqrt(ii[0]), math.sqrt(ii[1]))
        worst = 0.0
        for p in range(2):  # rows of particle p; q is the other one
            q = 1 - p
            shear_row = sm[p] * (sm[p] + sm[q] + a[p] * si[p] + a[q] * si[q])
            spin_row = si[p] * (a[p] * (sm[p] + sm[q] + a[p] * si[p] + a[q] * si[q]))
            rows = (k_sh * shear_row,
                    k_ax * sm[p] * (sm[p] + sm[q]),
                    k_sh * spin_row + k_bend * si[p] * (si[p] + si[q]),
                    k_tw * si[p] * (si[p] + si[q]))
            for r in rows:
                worst = max(worst, r)
        load[i] += worst
        load[j] += worst
    k = 0
    for p in range(n):
        if load[p] > load[k]:
            k = p
    return math.sqrt(load[k]) if n > 0 else 0.0, k
