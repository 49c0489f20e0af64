"""Verlet neighbour list from cell lists, as a half list in CSR form (ARCHITECTURE.md).

Row i holds the neighbours j > i with |x_j - x_i| < R_i + R_j + skin, sorted by j, so that every
per-particle sum runs in the same order whenever the list was built: forces do not depend on when
a rebuild happened. A reverse index (pairs where a particle is the j side, sorted by i) lets the
gather step sum pair loads per particle without atomics.
"""

import numpy as np
from numba import njit, prange

MAX_CELLS_PER_PARTICLE = 4


@njit(cache=True)
def cell_grid(lo, hi, n, cell_min):
    """Cells of at least cell_min over [lo, hi], grown until there are at most ~4 per particle
    (a sparse cloud would otherwise allocate a huge empty grid). Returns (cell, dims)."""
    cell = cell_min
    dims = np.empty(3, np.int64)
    while True:
        for d in range(3):
            dims[d] = max(1, int((hi[d] - lo[d]) / cell) + 1)
        if dims[0] * dims[1] * dims[2] <= MAX_CELLS_PER_PARTICLE * n + 27:
            return cell, dims
        cell *= 1.26


@njit(cache=True, inline="always")
def _cell_coord(x, lo, cell, dim):
    """Cell index along one axis; points outside [lo, hi] fall into the border cells."""
    c = int((x - lo) / cell) if x > lo else 0
    return min(c, dim - 1)


@njit(cache=True)
def bin_particles(pos, lo, cell, dims):
    """Counting sort of the particles into cells: (cell_start[ncell+1], members[N]), members of a
    cell in increasing index order."""
    n = pos.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cell_of = np.empty(n, np.int64)
    cell_start = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        c = ((_cell_coord(pos[i, 2], lo[2], cell, dims[2]) * dims[1]
              + _cell_coord(pos[i, 1], lo[1], cell, dims[1])) * dims[0]
             + _cell_coord(pos[i, 0], lo[0], cell, dims[0]))
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(ncell):
        cell_start[c + 1] += cell_start[c]
    members = np.empty(n, np.int64)
    fill = cell_start[:-1].copy()
    for i in range(n):  # serial and in index order
        members[fill[cell_of[i]]] = i
        fill[cell_of[i]] += 1
    return cell_start, members


@njit(cache=True, inline="always")
def _scan_row(i, pos, radius, skin, lo, cell, dims, cell_start, members, out, write):
    """Count (write=False) or write into out (write=True) the neighbours j > i of particle i."""
    cx = _cell_coord(pos[i, 0], lo[0], cell, dims[0])
    cy = _cell_coord(pos[i, 1], lo[1], cell, dims[1])
    cz = _cell_coord(pos[i, 2], lo[2], cell, dims[2])
    reach = radius[i] + skin
    k = 0
    for z in range(max(cz - 1, 0), min(cz + 2, dims[2])):
        for y in range(max(cy - 1, 0), min(cy + 2, dims[1])):
            for x in range(max(cx - 1, 0), min(cx + 2, dims[0])):
                c = (z * dims[1] + y) * dims[0] + x
                for m in range(cell_start[c], cell_start[c + 1]):
                    j = members[m]
                    if j <= i:
                        continue
                    rx = pos[j, 0] - pos[i, 0]
                    ry = pos[j, 1] - pos[i, 1]
                    rz = pos[j, 2] - pos[i, 2]
                    cut = reach + radius[j]
                    if rx * rx + ry * ry + rz * rz < cut * cut:
                        if write:
                            out[k] = j
                        k += 1
    return k


@njit(cache=True, parallel=True)
def half_rows(pos, radius, skin, lo, cell, dims, cell_start, members):
    """Half list (j > i within R_i + R_j + skin) in CSR form, rows in cell-scan order: counted,
    then written, both in parallel over rows."""
    n = pos.shape[0]
    counts = np.zeros(n + 1, np.int64)
    dummy = np.empty(0, np.int64)
    for i in prange(n):
        counts[i + 1] = _scan_row(i, pos, radius, skin, lo, cell, dims, cell_start, members, dummy, False)
    for i in range(n):
        counts[i + 1] += counts[i]
    nbr = np.empty(counts[n], np.int64)
    for i in prange(n):
        _scan_row(i, pos, radius, skin, lo, cell, dims, cell_start, members, nbr[counts[i]:counts[i + 1]], True)
    return counts, nbr


@njit(cache=True, parallel=True)
def build_half_list(pos, radius, skin):
    """Return (row_start[N+1], nbr[P]) of the half list; rows sorted by neighbour index."""
    n = pos.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for d in range(3):
        lo[d] = pos[:, d].min()
        hi[d] = pos[:, d].max()
    cell, dims = cell_grid(lo, hi, n, 2.0 * radius.max() + skin)
    cell_start, members = bin_particles(pos, lo, cell, dims)
    row_start, nbr = half_rows(pos, radius, skin, lo, cell, dims, cell_start, members)
    for i in prange(n):
        _sort_row(nbr, row_start[i], row_start[i + 1])
    return row_start, nbr


@njit(cache=True, inline="always")
def _sort_row(nbr, first, end):
    """Insertion sort of one row: rows hold a few dozen neighbours at most, and numba's quicksort
    would cost seconds of compile time on every first run."""
    for a in range(first + 1, end):
        value = nbr[a]
        b = a - 1
        while b >= first and nbr[b] > value:
            nbr[b + 1] = nbr[b]
            b -= 1
        nbr[b + 1] = value


# Summing chunks: the pairs or bonds of a chunk whose j lies beyond it pay a per-item store and a
# gather (24 % of the bonds of the 64,000-sphere FCC block in 8 chunks, 10 % in 4). A chunk holds at
# least CHUNK_PARTICLES particles; beyond PARALLEL_CHUNKS chunks (enough for 2 or 4 threads) the
# count only grows while chunks keep LARGE_CHUNK_PARTICLES. Whole step of that block, 4 chunks
# against 8, paired in one process: x0.972 on 2 threads, x0.969 on 1 (README, Speed). The count is
# a power of two so that it splits evenly over 2 or 4 threads.
CHUNK_PARTICLES = 4096
PARALLEL_CHUNKS = 4
LARGE_CHUNK_PARTICLES = 32768
MAX_CHUNKS = 64


def sum_chunks(n, row_start, rev_start, rev, count=0):
    """(chunk_particles, chunk_rows, cross_end) of a CSR half list (pairs or bonds, rows by i, j > i)
    cut into `count` chunks of consecutive particles (0: by the sizes above): chunk c holds the
    particles chunk_particles[c] to chunk_particles[c + 1] - 1 and their rows, entries chunk_rows[c]
    to chunk_rows[c + 1] - 1; cross_end[j] ends j's reverse rows (from rev_start[j]) whose i lies in
    an earlier chunk. Fixed by n and the list alone, never by the thread count (kernels/layout.py)."""
    if count == 0:
        count = 1
        while count < MAX_CHUNKS and 2 * count * (CHUNK_PARTICLES if count < PARALLEL_CHUNKS
                                                  else LARGE_CHUNK_PARTICLES) <= n:
            count *= 2
    chunk_particles = np.linspace(0, n, count + 1).astype(np.int64)
    chunk_rows = row_start[chunk_particles]
    particles = np.arange(n)
    chunk_of = np.searchsorted(chunk_particles, particles, side="right") - 1
    first = np.repeat(particles, np.diff(row_start))[rev]  # the i of each reverse row
    second = np.repeat(particles, np.diff(rev_start))  # its j
    crossing = first < chunk_particles[chunk_of[second]]
    cross_end = rev_start[:-1] + np.bincount(second[crossing], minlength=n)
    return chunk_particles, chunk_rows, cross_end.astype(np.int64)


@njit(cache=True)
def reverse_index(n, row_start, nbr):
    """Pairs grouped by their j side: rev_start[N+1], rev_pair[P] (pair ids, increasing i)."""
    npair = nbr.shape[0]
    rev_start = np.zeros(n + 1, np.int64)
    for p in range(npair):
        rev_start[nbr[p] + 1] += 1
    for i in range(n):
        rev_start[i + 1] += rev_start[i]
    fill = rev_start[:-1].copy()
    rev_pair = np.empty(npair, np.int64)
    for i in range(n):
        for p in range(row_start[i], row_start[i + 1]):
            j = nbr[p]
            rev_pair[fill[j]] = p
            fill[j] += 1
    return rev_start, rev_pair


@njit(cache=True, parallel=True)
def carry_history(row_start, nbr, old_start, old_nbr, old_hist, old_normal, hist, normal):
    """Copy each surviving pair's contact history from the old list into the new one."""
    n = row_start.shape[0] - 1
    for i in prange(n):
        a = old_start[i]
        b = old_start[i + 1]
        for p in range(row_start[i], row_start[i + 1]):
            j = nbr[p]
            lo = a
            hi = b
            while lo < hi:  # old rows are sorted: binary search for j
                mid = (lo + hi) // 2
                if old_nbr[mid] < j:
                    lo = mid + 1
                else:
                    hi = mid
            if lo < b and old_nbr[lo] == j:
                for d in range(3):
                    hist[p, d] = old_hist[lo, d]
                    normal[p, d] = old_normal[lo, d]
            else:
                for d in range(3):
                    hist[p, d] = 0.0
                    normal[p, d] = 0.0


@njit(cache=True)
def drop_listed(row_start, nbr, ex_start, ex_j):
    """The half list without the pairs (i, ex_j[ex_start[i]:ex_start[i+1]]) (rows and exclusions
    both sorted by j): bonded pairs, whose contacts are evaluated with their bond."""
    n = row_start.shape[0] - 1
    keep = np.ones(nbr.shape[0], np.bool_)
    for i in range(n):
        q = ex_start[i]
        q_end = ex_start[i + 1]
        for p in range(row_start[i], row_start[i + 1]):
            while q < q_end and ex_j[q] < nbr[p]:
                q += 1
            if q < q_end and ex_j[q] == nbr[p]:
                keep[p] = False
    out_start = np.zeros(n + 1, np.int64)
    for i in range(n):
        k = 0
        for p in range(row_start[i], row_start[i + 1]):
            if keep[p]:
                k += 1
        out_start[i + 1] = out_start[i] + k
    return out_start, nbr[keep]


@njit(cache=True)
def find_pairs(row_start, nbr, qi, qj):
    """Index in the half list of each pair (qi[k], qj[k]) with qi < qj, or -1 if it is not listed."""
    out = np.full(qi.shape[0], -1, np.int64)
    for k in range(qi.shape[0]):
        lo = row_start[qi[k]]
        hi = row_start[qi[k] + 1]
        end = hi
        while lo < hi:  # rows are sorted: binary search
            mid = (lo + hi) // 2
            if nbr[mid] < qj[k]:
                lo = mid + 1
            else:
                hi = mid
        if lo < end and nbr[lo] == qj[k]:
            out[k] = lo
    return out
