"""Observables of the current state, computed at sample and frame times only."""

import math

import numpy as np
from numba import njit, prange

from .contacts import wall_geometry


@njit(cache=True, inline="always")
def _touching(pos, radius, i, j):
    dx = pos[j, 0] - pos[i, 0]
    dy = pos[j, 1] - pos[i, 1]
    dz = pos[j, 2] - pos[i, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz) < radius[i] + radius[j]


@njit(cache=True, parallel=True)
def count_contacts(pos, radius, row_start, nbr, bond_i, bond_j):
    """Number of particle-particle pairs that physically overlap (delta > 0): listed pairs plus
    the bonded pairs whose contacts live with their bonds (System.bonded_contact_pairs)."""
    n = pos.shape[0]
    total = 0
    for i in prange(n):
        k = 0
        for p in range(row_start[i], row_start[i + 1]):
            if _touching(pos, radius, i, nbr[p]):
                k += 1
        total += k
    for b in prange(bond_i.shape[0]):
        if _touching(pos, radius, bond_i[b], bond_j[b]):
            total += 1
    return total


@njit(cache=True)
def contacts_per_particle(pos, radius, row_start, nbr, bond_i, bond_j):
    """Each particle's number of particle contacts (delta > 0), over the same pairs as count_contacts:
    the counts sum to twice its total. Serial: each pair adds to both its particles."""
    n = pos.shape[0]
    count = np.zeros(n, np.int32)
    for i in range(n):
        for p in range(row_start[i], row_start[i + 1]):
            if _touching(pos, radius, i, nbr[p]):
                count[i] += 1
                count[nbr[p]] += 1
    for b in range(bond_i.shape[0]):
        if _touching(pos, radius, bond_i[b], bond_j[b]):
            count[bond_i[b]] += 1
            count[bond_j[b]] += 1
    return count


@njit(cache=True, inline="always")
def _hertz_and_spring(delta, r_star, e_star, g_star, s2):
    """8/15 E* sqrt(R*) delta^(5/2) and the tangential spring's S_t |s|^2 / 2 (MODEL.md section 9)."""
    hertz = (8.0 / 15.0) * e_star * math.sqrt(r_star) * delta ** 2.5
    spring = 0.5 * 8.0 * g_star * math.sqrt(r_star * delta) * s2
    return hertz, spring


@njit(cache=True, inline="always")
def _pair_energy(pos, radius, mat, table, i, j, hist, p):
    d = math.sqrt((pos[j, 0] - pos[i, 0]) ** 2 + (pos[j, 1] - pos[i, 1]) ** 2 + (pos[j, 2] - pos[i, 2]) ** 2)
    delta = radius[i] + radius[j] - d
    if delta <= 0.0:
        return 0.0, 0.0
    return _hertz_and_spring(delta, radius[i] * radius[j] / (radius[i] + radius[j]), table[mat[i], mat[j], 0],
                             table[mat[i], mat[j], 1], hist[p, 0] ** 2 + hist[p, 1] ** 2 + hist[p, 2] ** 2)


@njit(cache=True)
def contact_energy(pos, radius, mat, row_start, nbr, hist, bond_i, bond_j, bond_hist, table, wall_kind, wall_pos,
                   wall_normal, wall_radius, wall_length, wall_table, wall_hist):
    """Elastic energy stored in the contacts (listed pairs, the bonded pairs of
    System.bonded_contact_pairs, walls): (Hertz normal part, tangential springs)."""
    hertz = 0.0
    spring = 0.0
    for b in range(bond_i.shape[0]):
        h, s = _pair_energy(pos, radius, mat, table, bond_i[b], bond_j[b], bond_hist, b)
        hertz += h
        spring += s
    n = pos.shape[0]
    for i in range(n):
        for p in range(row_start[i], row_start[i + 1]):
            h, s = _pair_energy(pos, radius, mat, table, i, nbr[p], hist, p)
            hertz += h
            spring += s
        for w in range(wall_kind.shape[0]):
            delta, _, r_star = wall_geometry((pos[i, 0], pos[i, 1], pos[i, 2]), radius[i], wall_kind[w],
                                             (wall_pos[w, 0], wall_pos[w, 1], wall_pos[w, 2]),
                                             (wall_normal[w, 0], wall_normal[w, 1], wall_normal[w, 2]),
                                             wall_radius[w], wall_length[w])
            if delta > 0.0:
                h, s = _hertz_and_spring(delta, r_star, wall_table[mat[i], w, 0], wall_table[mat[i], w, 1],
                                         wall_hist[i, w, 0] ** 2 + wall_hist[i, w, 1] ** 2 + wall_hist[i, w, 2] ** 2)
                hertz += h
                spring += s
    return hertz, spring
