"""Per-pair material tables mixed once at setup (MODEL.md section 3), and the Rayleigh time step."""

import math
import os

import numpy as np

from ..kernels.hertz import COL_BETA, COL_ESTAR, COL_GSTAR, COL_MU_R, COL_MU_S, N_COLS


# A planted physics error for the verification suite's own test (tests/validation/
# test_verify_cases.py), never for use: read once at import, it only flips a sign in the mixed
# tables built at setup, so the kernels and the normal path are untouched.
#   friction-sign: the Coulomb limit mu_s F_nH acts along the slip instead of against it
#   damping-sign:  the restitution damping pumps energy in instead of taking it out
TEST_FAULT_ENV = "DEMBOND_TEST_FAULT"
TEST_FAULTS = {"friction-sign": COL_MU_S, "damping-sign": COL_BETA}
TEST_FAULT = os.environ.get(TEST_FAULT_ENV) or None
if TEST_FAULT is not None and TEST_FAULT not in TEST_FAULTS:
    raise ImportError(f"{TEST_FAULT_ENV}={TEST_FAULT!r}: the planted faults are {', '.join(TEST_FAULTS)}")


def damping_ratio(restitution):
    """beta = ln e / sqrt(ln^2 e + pi^2); its limit for e -> 0 is -1."""
    if restitution <= 0.0:
        return -1.0
    log_e = math.log(restitution)
    return log_e / math.sqrt(log_e * log_e + math.pi * math.pi)


def _inverse_star(mat_a, mat_b):
    """(1/E*, 1/G*) of two materials."""
    g_a = mat_a["youngs_modulus"] / (2.0 * (1.0 + mat_a["poisson_ratio"]))
    g_b = mat_b["youngs_modulus"] / (2.0 * (1.0 + mat_b["poisson_ratio"]))
    inv_e = ((1.0 - mat_a["poisson_ratio"] ** 2) / mat_a["youngs_modulus"]
             + (1.0 - mat_b["poisson_ratio"] ** 2) / mat_b["youngs_modulus"])
    inv_g = (2.0 - mat_a["poisson_ratio"]) / g_a + (2.0 - mat_b["poisson_ratio"]) / g_b
    return inv_e, inv_g


def _row(mat_a, mat_b, law):
    inv_e, inv_g = _inverse_star(mat_a, mat_b)
    row = np.zeros(N_COLS)
    row[COL_ESTAR] = 1.0 / inv_e
    row[COL_GSTAR] = 1.0 / inv_g
    row[COL_BETA] = damping_ratio(law["restitution"])
    row[COL_MU_S] = law["friction"]
    row[COL_MU_R] = law["rolling_friction"]
    if TEST_FAULT is not None:
        row[TEST_FAULTS[TEST_FAULT]] *= -1.0
    return row


def interaction_tables(materials, laws, particle_materials, wall_materials):
    """Mixed constants: table[m_i, m_j, col] for particle pairs, wall_table[m_i, w, col] for walls.

    materials: list of dicts (density, youngs_modulus, poisson_ratio) in index order;
    laws: dict frozenset({name_a, name_b}) -> dict(restitution, friction, rolling_friction);
    names: list of material names; only pairs that occur need a law (the deck checked that).
    """
    names = [m["name"] for m in materials]
    nm = len(materials)
    table = np.zeros((nm, nm, N_COLS))
    used = sorted(set(int(m) for m in particle_materials))
    for a in used:
        for b in used:
            table[a, b] = _row(materials[a], materials[b], laws[frozenset((names[a], names[b]))])
    wall_table = np.zeros((nm, len(wall_materials), N_COLS))
    for w, mw in enumerate(wall_materials):
        for a in used:
            wall_table[a, w] = _row(materials[a], materials[mw], laws[frozenset((names[a], names[mw]))])
    return table, wall_table


def rayleigh_time(materials, particle_materials, radius):
    """T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766), smallest over the particles (MODEL.md section 6)."""
    t_r = math.inf
    for m in set(int(k) for k in particle_materials):
        props = materials[m]
        g = props["youngs_modulus"] / (2.0 * (1.0 + props["poisson_ratio"]))
        r_min = float(radius[particle_materials == m].min())
        t = math.pi * r_min * math.sqrt(props["density"] / g) / (0.1631 * props["poisson_ratio"] + 0.8766)
        t_r = min(t_r, t)
    return t_r
