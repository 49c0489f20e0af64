"""Skip what a scene does not need, decided once at setup (ARCHITECTURE.md, issue 5).

The kernels read the flags of kernels/layout.py (FLAG_*) and leave out the work a flag says the
scene cannot need; every flag set (general=True) runs the general kernels, which give the same
results (tests/engine/test_specialise.py). Walls need no flag: with none, their loops are empty.
"""

import math

import numpy as np

from ..kernels.hertz import COL_MU_R, COL_MU_S
from ..kernels.layout import (FLAG_APPLIED_LOADS, FLAG_BOND_ARRAYS, FLAG_BONDED_IN_LIST, FLAG_BREAKAGE,
                              FLAG_EVERY_WALL, FLAG_FRICTION, FLAG_GRAVITY, FLAG_ROLLING, FLAG_SPIN, N_FLAGS)
from .bonding import bond_law


# Names of the work each flag switches on, for `dembond bench --general` (one specialisation off at a time).
FLAG_NAMES = {FLAG_BONDED_IN_LIST: "bonded-pair-search", FLAG_BREAKAGE: "strength-tests",
              FLAG_FRICTION: "tangential-history", FLAG_SPIN: "spin-integration", FLAG_GRAVITY: "gravity",
              FLAG_EVERY_WALL: "far-wall-tests", FLAG_BOND_ARRAYS: "per-bond-properties",
              FLAG_ROLLING: "rolling-torques", FLAG_APPLIED_LOADS: "applied-loads"}


def scene_flags(deck, system, general=False):
    """The kernel flags for a deck's system (1 = the work is needed).

    general: True for the general kernels (every flag set), or a collection of FLAG_NAMES values
    to set, i.e. the specialisations to switch off."""
    flags = np.ones(N_FLAGS, np.int8)
    if general is True:
        return flags
    bonds = deck.bonds
    friction = bool(np.any(system.table[..., COL_MU_S] != 0.0) or np.any(system.wall_table[..., COL_MU_S] != 0.0))
    rolling = bool(np.any(system.table[..., COL_MU_R] != 0.0) or np.any(system.wall_table[..., COL_MU_R] != 0.0))
    # A flag is only cleared where there is work to skip (no bonds: nothing to say about them).
    # Bonded pairs' contacts are evaluated with their bond: no contact search between bonded pairs.
    flags[FLAG_BONDED_IN_LIST] = int(bonds is None)
    flags[FLAG_BREAKAGE] = int(bonds is None or math.isfinite(bonds.normal_strength)
                               or math.isfinite(bonds.shear_strength))
    flags[FLAG_FRICTION] = int(friction)
    # Torques come from friction, rolling resistance, bonds (shear force, moments) or the deck's
    # own torques; without any of them every spin keeps its initial value.
    flags[FLAG_SPIN] = int(friction or rolling or bonds is not None or bool(np.any(system.t_ext != 0.0)))
    flags[FLAG_GRAVITY] = int(bool(np.any(system.gravity != 0.0)))
    # The deck's applied loads are set at setup and never change during a run.
    flags[FLAG_APPLIED_LOADS] = int(bool(np.any(system.f_ext != 0.0) or np.any(system.t_ext != 0.0)))
    flags[FLAG_ROLLING] = int(rolling)  # (a wall's rolling torque is tested per contact, as before)
    # A fixed wall is only tested for the particles that were near it at the last list rebuild.
    flags[FLAG_EVERY_WALL] = int(len(deck.walls) == 0)
    # Bonds formed without scatter share one radius rule, stiffnesses, strengths and reach.
    flags[FLAG_BOND_ARRAYS] = int(bonds is None or bond_law(bonds.model_dump()).shape[0] == 0)
    by_name = {name: flag for flag, name in FLAG_NAMES.items()}
    for name in general or ():
        flags[by_name[name]] = 1
    return flags


def skipped_work(flags):
    """FLAG_NAMES of the work these flags skip."""
    return [name for flag, name in FLAG_NAMES.items() if not flags[flag]]
