"""Sphere-sphere and sphere-wall contact loads (MODEL.md sections 2, 3 and 7).

Pair loads are summed into the particles chunk by chunk (race-free, kernels/layout.py Pairs); wall
loads are computed per particle, with each block of particles summing its share of the wall
reaction so the total is deterministic whatever the thread count.
"""

import math

import numpy as np
from numba import njit, prange

from .hertz import COL_BETA, COL_ESTAR, COL_GSTAR, COL_MU_R, COL_MU_S, hertz_mindlin, rolling_torque
from .vector import SERIES_LIMIT, carry_by, carry_tangential, cos_sin, cos_sin_series, cross, dot

WALL_PLANE = 0
WALL_SPHERE = 1
WALL_CYLINDER = 2

STATUS_OK = 0
STATUS_REBUILD = 1
STATUS_UNSTABLE = 2
# Overlap beyond this fraction of the smaller radius means the step is far too large.
MAX_OVERLAP_FRACTION = 0.5


@njit(cache=True, error_model="numpy", inline="always")
def effective_mass(inv_a, inv_b):
    s = inv_a + inv_b
    return 1.0 / s if s > 0.0 else 0.0  # 0: both bodies driven, no damping needed


@njit(cache=True, error_model="numpy", inline="always")
def _work_taken(f_damp_n, nv, f_t, v_rel, roll_a, w_a, roll_b, w_b, dt):
    """-(power of the non-Hertzian loads) dt: the force on body j (normal damping along n plus the
    tangential force) against the contact-point relative velocity, and each rolling torque against
    its own body's spin."""
    power = (f_damp_n * (nv[0] * v_rel[0] + nv[1] * v_rel[1] + nv[2] * v_rel[2])
             + f_t[0] * v_rel[0] + f_t[1] * v_rel[1] + f_t[2] * v_rel[2]
             + roll_a[0] * w_a[0] + roll_a[1] * w_a[1] + roll_a[2] * w_a[2]
             + roll_b[0] * w_b[0] + roll_b[1] * w_b[1] + roll_b[2] * w_b[2])
    return -power * dt


@njit(cache=True, error_model="numpy", inline="always")
def contact_math(nv, delta, ri, rj, vi, vj, wi, wj, inv_mi, inv_mj, e_star, g_star, beta, mu_s, mu_r, s, n_old,
                 phi, cos_phi, sin_phi, dt, rolling):
    """Hertz-Mindlin loads of a touching pair (i, j) (delta > 0), without side effects, so that a
    block of pairs vectorises (kernels/bonds.py). nv is the unit normal from i to j, s the contact
    spring last stored with normal n_old, phi = (w_i + w_j)/2 . n dt its carry angle with cos_phi
    and sin_phi (used with friction only). rolling False: no pair has rolling friction, and the
    rolling torques are left out (adding the zero they would be keeps the same bits). Returns the
    force on j (on i: minus it), the torques on i and j, the work the non-Hertzian part of the
    loads (normal damping, tangential force, rolling resistance) takes out of the pair this step
    (MODEL.md 2, 3 and 9), and the new spring."""
    a_i = ri - 0.5 * delta
    a_j = rj - 0.5 * delta
    # contact-point velocities: r_i = a_i n, r_j = -a_j n (MODEL.md section 2)
    wxri = cross(wi, nv)
    wxrj = cross(wj, nv)
    v_rel = (vj[0] - a_j * wxrj[0] - vi[0] - a_i * wxri[0],
             vj[1] - a_j * wxrj[1] - vi[1] - a_i * wxri[1],
             vj[2] - a_j * wxrj[2] - vi[2] - a_i * wxri[2])
    if mu_s != 0.0:
        c = dot(n_old, nv)
        s = carry_by(s, c, cross(n_old, nv), 1.0 / (1.0 + c), nv, phi, cos_phi, sin_phi)
    r_star = ri * rj / (ri + rj)
    m_star = effective_mass(inv_mi, inv_mj)
    f_n, f_nh, f_t, s, _ = hertz_mindlin(delta, nv, v_rel, r_star, m_star, e_star, g_star, beta, mu_s, s, dt)
    force = (f_n * nv[0] + f_t[0], f_n * nv[1] + f_t[1], f_n * nv[2] + f_t[2])
    nxf = cross(nv, f_t)
    roll_i = rolling_torque(mu_r, f_nh, a_i, wi) if rolling else (0.0, 0.0, 0.0)
    roll_j = rolling_torque(mu_r, f_nh, a_j, wj) if rolling else (0.0, 0.0, 0.0)
    t_i = (-a_i * nxf[0] + roll_i[0], -a_i * nxf[1] + roll_i[1], -a_i * nxf[2] + roll_i[2])
    t_j = (-a_j * nxf[0] + roll_j[0], -a_j * nxf[1] + roll_j[1], -a_j * nxf[2] + roll_j[2])
    return force, t_i, t_j, _work_taken(f_n - f_nh, nv, f_t, v_rel, roll_i, wi, roll_j, wj, dt), s


@njit(cache=True, error_model="numpy", inline="always")
def clear_sums(first, end, sum_force, sum_torque, sum_work):
    """Zero the sums of particles first to end - 1, a chunk's own (kernels/layout.py Pairs, Bonds);
    an empty sum_work (a pass without work) is left alone."""
    for p in range(first, end):
        for d in range(3):
            sum_force[p, d] = 0.0
            sum_torque[p, d] = 0.0
        if sum_work.shape[0] != 0:
            sum_work[p] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def add_loads(i, j, own_j, q, f, t_i, t_j, work, sum_force, sum_torque, sum_work, cross_force, cross_torque,
              cross_work):
    """Add pair or bond q's loads to its chunk's sums: force f and torque t_j on j, -f and t_i on
    i, the work on both (none with an empty sum_work). j in a later chunk (not own_j): its share
    goes to q's cross_* entries instead."""
    ledger = sum_work.shape[0] != 0
    for d in range(3):
        sum_force[i, d] -= f[d]
        sum_torque[i, d] += t_i[d]
    if ledger:
        sum_work[i] += work
    if own_j:
        for d in range(3):
            sum_force[j, d] += f[d]
            sum_torque[j, d] += t_j[d]
        if ledger:
            sum_work[j] += work
    else:
        for d in range(3):
            cross_force[q, d] = f[d]
            cross_torque[q, d] = t_j[d]
        if ledger:
            cross_work[q] = work


@njit(cache=True, error_model="numpy", inline="always")
def check_overlap(i, j, delta, ri, rj, diag):
    """Flag a pair that overlaps by more than MAX_OVERLAP_FRACTION of its smaller radius."""
    if delta > MAX_OVERLAP_FRACTION * min(ri, rj):
        diag[1] = i
        diag[2] = j


# Touching pairs are processed in blocks of BLOCK, as the bonds are (kernels/bonds.py): each
# touching pair's inputs are gathered into a column of one scratch array, the block is computed in
# loops that touch nothing but that array (LLVM vectorises them: it would not with the particles'
# rows gathered by index, with two arrays that might alias, or with calls to cos and sin inside),
# then the results are written back pair by pair. Only touching pairs enter a block (about half of
# the listed pairs in a dense packing), so no lane but a partial block's spare ones computes a
# contact that is thrown away.
# A block of 16 keeps the bond pass's scratch (94 rows, 12 KB) in L1. On the Intel Xeon that runs
# the benchmarks, the bond pass ran 14 % faster in blocks of 16 than in blocks of 64 (whose 48 KB
# scratch spilled to L2), 9 % faster in blocks of 32 and 7 % in blocks of 8 (README, Speed).
BLOCK = 16
# input rows (the first N_INPUT_ROWS of a bond block too: kernels/bonds.py)
X_DX, X_VI, X_VJ, X_WI, X_WJ, X_HIST, X_HIST_NORMAL = 0, 3, 6, 9, 12, 15, 18
X_RI, X_RJ, X_INV_MI, X_INV_MJ, X_ESTAR, X_GSTAR, X_BETA, X_MU_S, X_MU_R = range(21, 30)
N_INPUT_ROWS = 30
# rows computed in the block: the geometry, the carry angle's cosine and sine, then the results
Y_NV, Y_DELTA, Y_PHI, Y_COS, Y_SIN = 30, 33, 34, 35, 36
Y_FORCE, Y_TI, Y_TJ, Y_HIST = range(37, 49, 3)
Y_WORK = 49
N_ROWS = 50


@njit(cache=True, error_model="numpy", inline="always")
def col3(S, row, k):
    """Rows row..row+2 of column k of a block's scratch array."""
    return (S[row, k], S[row + 1, k], S[row + 2, k])


@njit(cache=True, error_model="numpy", inline="always")
def set3(S, row, k, v):
    S[row, k] = v[0]
    S[row + 1, k] = v[1]
    S[row + 2, k] = v[2]


@njit(cache=True, error_model="numpy", inline="always")
def gather_contact(i, j, p, k, S, dx, vel, omega, radius, inv_mass, mat, hist, hist_normal, table):
    """Column k of a block: the contact inputs of pair (i, j) whose spring is hist[p], dx = x_j - x_i
    (rows X_DX to X_MU_R, shared with the bond blocks); the indices are np.uint64 (see pair_loads)."""
    for d in range(3):
        S[X_DX + d, k] = dx[d]
        S[X_VI + d, k] = vel[i, d]
        S[X_VJ + d, k] = vel[j, d]
        S[X_WI + d, k] = omega[i, d]
        S[X_WJ + d, k] = omega[j, d]
        S[X_HIST + d, k] = hist[p, d]
        S[X_HIST_NORMAL + d, k] = hist_normal[p, d]
    S[X_RI, k] = radius[i]
    S[X_RJ, k] = radius[j]
    S[X_INV_MI, k] = inv_mass[i]
    S[X_INV_MJ, k] = inv_mass[j]
    if table.shape[0] != 1:  # one material: its rows are set once a pass (one_material_rows)
        pair_table_rows(k, S, table, mat[i], mat[j])


@njit(cache=True, error_model="numpy", inline="always")
def one_material_rows(S, table):
    """With one material, every column's pair table rows, set once a pass (gather_contact then
    leaves them alone; a chunk's last block's spare columns are zeroed after, unused)."""
    if table.shape[0] == 1:
        for k in range(BLOCK):
            pair_table_rows(k, S, table, 0, 0)


@njit(cache=True, error_model="numpy", inline="always")
def pair_table_rows(k, S, table, mat_i, mat_j):
    """Column k's rows of the pair table (X_ESTAR to X_MU_R) for materials mat_i and mat_j."""
    mi = np.uint64(mat_i)
    mj = np.uint64(mat_j)
    S[X_ESTAR, k] = table[mi, mj, COL_ESTAR]
    S[X_GSTAR, k] = table[mi, mj, COL_GSTAR]
    S[X_BETA, k] = table[mi, mj, COL_BETA]
    S[X_MU_S, k] = table[mi, mj, COL_MU_S]
    S[X_MU_R, k] = table[mi, mj, COL_MU_R]


@njit(cache=True, error_model="numpy", inline="always")
def _contact_geometry(k, S, dt):
    """Column k of a block: overlap, unit normal and the carry angle phi = (w_i + w_j)/2 . n dt
    (the distance and overlap as pair_loads found them touching: the same operations, the same bits)."""
    dx = col3(S, X_DX, k)
    dist = math.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])
    inv_d = 1.0 / dist
    nv = (dx[0] * inv_d, dx[1] * inv_d, dx[2] * inv_d)
    set3(S, Y_NV, k, nv)
    S[Y_DELTA, k] = S[X_RI, k] + S[X_RJ, k] - dist
    wi = col3(S, X_WI, k)
    wj = col3(S, X_WJ, k)
    S[Y_PHI, k] = 0.5 * ((wi[0] + wj[0]) * nv[0] + (wi[1] + wj[1]) * nv[1] + (wi[2] + wj[2]) * nv[2]) * dt


@njit(cache=True, error_model="numpy", inline="always")
def _contact_trig(k, S):
    """Column k of a block: cosine and sine of the carry angle, wanted with friction only."""
    S[Y_COS, k], S[Y_SIN, k] = cos_sin(S[Y_PHI, k]) if S[X_MU_S, k] != 0.0 else (1.0, 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _contact_trig_series(k, S):
    """_contact_trig of a frictional pair whose carry angle lies below SERIES_LIMIT."""
    S[Y_COS, k], S[Y_SIN, k] = cos_sin_series(S[Y_PHI, k])


@njit(cache=True, error_model="numpy", inline="always")
def _block_contact(k, S, dt, rolling):
    """Column k of a block: contact_math of the touching pair."""
    force, t_i, t_j, work, s = contact_math(
        col3(S, Y_NV, k), S[Y_DELTA, k], S[X_RI, k], S[X_RJ, k], col3(S, X_VI, k), col3(S, X_VJ, k),
        col3(S, X_WI, k), col3(S, X_WJ, k), S[X_INV_MI, k], S[X_INV_MJ, k], S[X_ESTAR, k], S[X_GSTAR, k],
        S[X_BETA, k], S[X_MU_S, k], S[X_MU_R, k], col3(S, X_HIST, k), col3(S, X_HIST_NORMAL, k), S[Y_PHI, k],
        S[Y_COS, k], S[Y_SIN, k], dt, rolling)
    set3(S, Y_FORCE, k, force)
    set3(S, Y_TI, k, t_i)
    set3(S, Y_TJ, k, t_j)
    set3(S, Y_HIST, k, s)
    S[Y_WORK, k] = work


@njit(cache=True, error_model="numpy", parallel=True)
def pair_loads(pos, vel, omega, radius, inv_mass, mat, row_start, nbr, chunk_particles, chunk_pairs, hist,
               hist_normal, table, dt, sum_force, sum_torque, sum_work, cross_force, cross_torque, cross_work,
               touching, diag, rolling):
    """Hertz-Mindlin loads of every listed pair (contact_math for the touching ones), bit for bit
    as a pair-by-pair loop gives them (the same arithmetic in the same order), summed chunk by
    chunk as the bonds' are (kernels/layout.py Pairs): sum_force/sum_torque/sum_work of each
    particle get its touching pairs' loads in pair order (the force on j is F, on i -F), and a
    crossing pair's loads on j go to cross_force/cross_torque/cross_work.

    touching[p] says whether pair p touches; a pair that came apart drops its spring, and its
    cross_* entries are skipped by gather_loads. An empty list has empty sums: nothing to do.
    rolling False: no pair has rolling friction (contact_math)."""
    if sum_force.shape[0] == 0:
        return
    for c in prange(chunk_pairs.shape[0] - 1):
        last = np.uint64(chunk_particles[c + 1])  # pairs with j >= last are crossing
        clear_sums(chunk_particles[c], chunk_particles[c + 1], sum_force, sum_torque, sum_work)
        S = np.empty((N_ROWS, BLOCK))
        one_material_rows(S, table)
        col_i = np.empty(BLOCK, np.uint64)  # particle i and pair p of each column
        col_p = np.empty(BLOCK, np.uint64)
        i = chunk_particles[c]
        p = chunk_pairs[c]
        end = chunk_pairs[c + 1]
        while p < end:
            # the next block: the touching pairs among the next listed ones, in pair order
            width = 0
            while p < end and width < BLOCK:
                while row_start[i + 1] <= p:  # the row of pair p
                    i += 1
                # The gather and the write-back are little but loads and stores by index, and numba
                # tests every signed index for a negative one (Python's wrap-around): they index with
                # np.uint64 copies of the particle, pair and column indices, which it does not test.
                ui = np.uint64(i)
                up = np.uint64(p)
                j = np.uint64(nbr[up])
                dx = (pos[j, 0] - pos[ui, 0], pos[j, 1] - pos[ui, 1], pos[j, 2] - pos[ui, 2])
                dist = math.sqrt(dx[0] * dx[0] + dx[1] * dx[1] + dx[2] * dx[2])
                if radius[ui] + radius[j] - dist > 0.0:
                    k = np.uint64(width)
                    gather_contact(ui, j, up, k, S, dx, vel, omega, radius, inv_mass, mat, hist, hist_normal, table)
                    col_i[k] = ui
                    col_p[k] = up
                    width += 1
                elif touching[up]:
                    for d in range(3):
                        hist[up, d] = 0.0
                    touching[up] = False
                p += 1
            for k in range(width, BLOCK):  # the chunk's last block's spare columns: computed, never used
                for row in range(N_INPUT_ROWS):
                    S[row, k] = 0.0
            for k in range(BLOCK):
                _contact_geometry(k, S, dt)
            for k in range(BLOCK):  # the series, as for nearly every pair: this loop vectorises
                _contact_trig_series(k, S)
            for k in range(width):
                if S[X_MU_S, k] == 0.0 or not abs(S[Y_PHI, k]) < SERIES_LIMIT:
                    _contact_trig(k, S)
            for k in range(BLOCK):
                _block_contact(k, S, dt, rolling)
            for k in range(width):
                q = col_p[k]
                ci = col_i[k]
                j = np.uint64(nbr[q])
                touching[q] = True
                check_overlap(ci, j, S[Y_DELTA, k], S[X_RI, k], S[X_RJ, k], diag)
                for d in range(3):
                    hist[q, d] = S[Y_HIST + d, k]
                    hist_normal[q, d] = S[Y_NV + d, k]
                add_loads(ci, j, j < last, q, col3(S, Y_FORCE, k), col3(S, Y_TI, k), col3(S, Y_TJ, k), S[Y_WORK, k],
                          sum_force, sum_torque, sum_work, cross_force, cross_torque, cross_work)


@njit(cache=True, error_model="numpy", inline="always")
def wall_geometry(x, ri, kind, centre, normal, wall_radius, wall_length):
    """Overlap delta of a sphere (centre x, radius ri) with a wall, the unit normal from the sphere
    towards the wall, and R* (MODEL.md sections 3 and 7).

    plane: point `centre`, normal `normal` (spheres live on its side); sphere: `centre`, radius;
    finite solid cylinder: `centre`, axis `normal`, radius, length, with the nearest point of the
    solid (lateral face, end caps or rim). R* uses the wall's curvature: R_i for a plane, a cap or
    a rim, R_i R_w / (R_i + R_w) for a sphere or the lateral face.
    """
    if kind == WALL_PLANE:
        gap = (x[0] - centre[0]) * normal[0] + (x[1] - centre[1]) * normal[1] + (x[2] - centre[2]) * normal[2]
        return ri - gap, (-normal[0], -normal[1], -normal[2]), ri
    r = (x[0] - centre[0], x[1] - centre[1], x[2] - centre[2])
    if kind == WALL_SPHERE:
        dist = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
        inv = 1.0 / dist if dist > 0.0 else 0.0
        return ri + wall_radius - dist, (-r[0] * inv, -r[1] * inv, -r[2] * inv), ri * wall_radius / (ri + wall_radius)
    axial = r[0] * normal[0] + r[1] * normal[1] + r[2] * normal[2]
    radial = (r[0] - axial * normal[0], r[1] - axial * normal[1], r[2] - axial * normal[2])
    rho = math.sqrt(radial[0] ** 2 + radial[1] ** 2 + radial[2] ** 2)
    half = 0.5 * wall_length
    if abs(axial) <= half and rho >= wall_radius:  # lateral face
        inv = 1.0 / rho
        return (ri + wall_radius - rho, (-radial[0] * inv, -radial[1] * inv, -radial[2] * inv),
                ri * wall_radius / (ri + wall_radius))
    a = min(max(axial, -half), half)  # end cap or rim: the nearest point of the solid
    b = min(rho, wall_radius) / rho if rho > 0.0 else 0.0
    d = (a * normal[0] + b * radial[0] - r[0], a * normal[1] + b * radial[1] - r[1],
         a * normal[2] + b * radial[2] - r[2])
    dist = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    inv = 1.0 / dist if dist > 0.0 else 0.0
    return ri - dist, (d[0] * inv, d[1] * inv, d[2] * inv), ri


@njit(cache=True, error_model="numpy", inline="always")
def wall_contact(i, w, pos, vel, omega, radius, inv_mass, mat, wall_kind, wall_pos, wall_normal,
                 wall_radius, wall_length, wall_vel, wall_table, wall_hist, wall_hist_normal, dt, diag):
    """Load of wall w on particle i: (force, torque, force on the wall, its moment about wall_pos,
    work taken out by the non-Hertzian part this step)."""
    zero = (0.0, 0.0, 0.0)
    ri = radius[i]
    delta, nv, r_star = wall_geometry((pos[i, 0], pos[i, 1], pos[i, 2]), ri, wall_kind[w],
                                      (wall_pos[w, 0], wall_pos[w, 1], wall_pos[w, 2]),
                                      (wall_normal[w, 0], wall_normal[w, 1], wall_normal[w, 2]),
                                      wall_radius[w], wall_length[w])
    if delta <= 0.0:
        for d in range(3):
            wall_hist[i, w, d] = 0.0
        return zero, zero, zero, zero, 0.0
    if delta > MAX_OVERLAP_FRACTION * ri:
        diag[1] = i
        diag[2] = -1 - w
    a_i = ri - 0.5 * delta
    wi = (omega[i, 0], omega[i, 1], omega[i, 2])
    wxn = cross(wi, nv)
    # the wall is body j: v_rel = v_wall - (v_i + w_i x a_i n)
    v_rel = (wall_vel[w, 0] - vel[i, 0] - a_i * wxn[0],
             wall_vel[w, 1] - vel[i, 1] - a_i * wxn[1],
             wall_vel[w, 2] - vel[i, 2] - a_i * wxn[2])
    m = mat[i]
    mu_s = wall_table[m, w, COL_MU_S]
    s = (wall_hist[i, w, 0], wall_hist[i, w, 1], wall_hist[i, w, 2])
    if mu_s != 0.0:
        n_old = (wall_hist_normal[i, w, 0], wall_hist_normal[i, w, 1], wall_hist_normal[i, w, 2])
        spin_n = 0.5 * (wi[0] * nv[0] + wi[1] * nv[1] + wi[2] * nv[2])
        s = carry_tangential(s, n_old, nv, spin_n, dt)
    m_star = 1.0 / inv_mass[i] if inv_mass[i] > 0.0 else 0.0
    f_n, f_nh, f_t, s, _ = hertz_mindlin(delta, nv, v_rel, r_star, m_star, wall_table[m, w, COL_ESTAR],
                                         wall_table[m, w, COL_GSTAR], wall_table[m, w, COL_BETA], mu_s, s, dt)
    for d in range(3):
        wall_hist[i, w, d] = s[d]
        wall_hist_normal[i, w, d] = nv[d]
    f_wall = (f_n * nv[0] + f_t[0], f_n * nv[1] + f_t[1], f_n * nv[2] + f_t[2])
    nxf = cross(nv, f_t)
    roll = rolling_torque(wall_table[m, w, COL_MU_R], f_nh, a_i, wi)
    torque = (-a_i * nxf[0] + roll[0], -a_i * nxf[1] + roll[1], -a_i * nxf[2] + roll[2])
    arm = (pos[i, 0] + a_i * nv[0] - wall_pos[w, 0], pos[i, 1] + a_i * nv[1] - wall_pos[w, 1],
           pos[i, 2] + a_i * nv[2] - wall_pos[w, 2])
    work = _work_taken(f_n - f_nh, nv, f_t, v_rel, roll, wi, zero, zero, dt)
    return (-f_wall[0], -f_wall[1], -f_wall[2]), torque, f_wall, cross(arm, f_wall), work
