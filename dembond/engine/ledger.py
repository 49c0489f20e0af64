"""The energy ledger (MODEL.md section 9), evaluated at sample times from the system's arrays.

Balance: kinetic + gravitational + contact + bond energy + dissipated + released - work_in stays
equal to its value at t = 0; its drift is the integrator's error (O(dt^2) for an undamped,
frictionless, unbroken elastic scene).
"""

import math

import numpy as np

from ..kernels.bonds import BOND_INTACT
from ..kernels.layout import ENERGY_BOND_DAMPING, ENERGY_CONTACT, ENERGY_DRIVE, ENERGY_LOAD, ENERGY_PARTICLE_DAMPING
from ..kernels.observe import contact_energy

LEDGER_COLUMNS = ["gravitational_energy", "contact_energy", "bond_energy", "dissipated_energy",
                  "released_energy", "work_in", "energy_balance"]


def bond_elastic_energy(s, mask):
    """F_n^2/(2 S_n A) + |F_s|^2/(2 S_t A) + M_n^2/(2 S_t J) + |M_b|^2/(S_n J) per bond in mask."""
    rb = s.bond_radius[mask]
    area = math.pi * rb ** 2
    polar = 0.5 * math.pi * rb ** 4
    kn, kt = s.bond_kn[mask], s.bond_kt[mask]
    return (s.bond_fn[mask] ** 2 / (2 * kn * area) + np.sum(s.bond_fs[mask] ** 2, axis=1) / (2 * kt * area)
            + s.bond_mn[mask] ** 2 / (2 * kt * polar) + np.sum(s.bond_mb[mask] ** 2, axis=1) / (kn * polar))


def kinetic_energy(s):
    inertia = 0.4 * s.mass * s.radius ** 2
    return 0.5 * float(np.sum(s.mass * np.sum(s.vel ** 2, axis=1)) + np.sum(inertia * np.sum(s.omega ** 2, axis=1)))


def ledger(s):
    """Ledger values in LEDGER_COLUMNS order, kinetic energy first."""
    kinetic = kinetic_energy(s)
    free = ~s.driven
    gravitational = -float(np.sum(s.mass[free] * (s.pos[free] @ s.gravity)))
    hertz, spring = contact_energy(s.pos, s.radius, s.mat, s.row_start, s.nbr, s.hist, *s.bonded_contact_pairs(),
                                   s.table, s.wall_kind,
                                   s.wall_pos, s.wall_normal, s.wall_radius, s.wall_length, s.wall_table,
                                   s.wall_hist)
    intact = s.bond_state == BOND_INTACT
    bond = float(np.sum(bond_elastic_energy(s, intact)))
    released = float(np.sum(bond_elastic_energy(s, ~intact)))
    # work the contacts took out, less what their tangential springs still hold, is dissipated
    dissipated = (float(np.sum(s.energy[:, ENERGY_CONTACT])) - spring
                  + float(np.sum(s.energy[:, ENERGY_PARTICLE_DAMPING]))
                  + float(np.sum(s.energy[:, ENERGY_BOND_DAMPING])))
    work_in = (float(np.sum(s.wall_work)) + float(np.sum(s.energy[:, ENERGY_DRIVE]))
               + float(np.sum(s.energy[:, ENERGY_LOAD])))
    contact = hertz + spring
    balance = kinetic + gravitational + contact + bond + dissipated + released - work_in
    return kinetic, [gravitational, contact, bond, dissipated, released, work_in, balance]
