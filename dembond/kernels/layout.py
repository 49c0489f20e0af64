"""Named bundles of the arrays the step kernels share (numba passes namedtuples of arrays by reference).

Python builds them around the System's arrays before each jitted call; the kernels read and write
the arrays in place.
"""

from collections import namedtuple

Particles = namedtuple("Particles", [
    "pos", "vel", "omega", "force", "torque", "radius", "mass", "inv_mass", "inv_inertia", "mat", "driven",
    "drive_vel", "f_ext", "t_ext", "x_ref", "energy"])
# f_ext, t_ext: applied loads per particle; both empty without FLAG_APPLIED_LOADS (the kernels skip them).
# energy[N, N_ENERGY]: cumulative per-particle ledger terms (engine/ledger.py): work taken by contacts
# (damping, tangential force, rolling), by particle damping, work done by drives and by loads, and
# work taken by the bond damping loads on the particle.
ENERGY_CONTACT, ENERGY_PARTICLE_DAMPING, ENERGY_DRIVE, ENERGY_LOAD, ENERGY_BOND_DAMPING = range(5)
N_ENERGY = 5

# Contact pairs: the Verlet half list (CSR, rows by i, j > i), its reverse index and histories; the
# loads summed chunk by chunk like the bonds' (below: chunk_pairs and cross_* as chunk_bonds and
# cross_*); touching[p]: pair p touched at its last evaluation (cross_* of the others are stale).
Pairs = namedtuple("Pairs", [
    "row_start", "nbr", "rev_start", "rev_pair", "cross_end", "chunk_pairs", "chunk_particles", "hist",
    "hist_normal", "sum_force", "sum_torque", "sum_work", "cross_force", "cross_torque", "cross_work", "table",
    "touching"])

# Bonds sorted by (i, j), in chunks of consecutive particles (kernels/neighbors.py sum_chunks): the
# bonds of chunk c, bonds chunk_bonds[c] to chunk_bonds[c + 1], are those whose i lies in particles
# chunk_particles[c] to chunk_particles[c + 1]. Each chunk sums its bonds' loads into sum_* for its
# own particles, in bond order; a bond whose j lies in a later chunk ("crossing") leaves its loads
# on j in cross_* instead, and j's gather adds them: they are the first cross_end[j] - rev_start[j]
# entries of j's reverse rows (rev_start/rev_bond: the bonds with j as second body, sorted by i).
# The bond pass fills sum_*/cross_* with the bonds' loads, the damping pass then with the damping's.
Bonds = namedtuple("Bonds", [
    "rev_start", "rev_bond", "cross_end", "chunk_bonds", "chunk_particles", "i", "j", "state", "fn",
    "fs", "mn", "mb", "normal", "radius", "kn", "kt", "sigma_max", "tau_max", "reach", "rel_vel", "sum_force",
    "sum_torque", "sum_work", "cross_force", "cross_torque", "cross_work", "event_step", "event_sigma", "event_tau",
    "event_pos", "damping", "m_star", "i_star", "acc", "ang_acc", "hist", "law"])
# hist: the spring of the bonded pair's own Hertz-Mindlin contact (the overlay), kept with the bond
# so that bonded pairs never enter the contact search (unless FLAG_BONDED_IN_LIST); its normal is
# the bond's `normal`, kept up to date while the pair is intact or touching. sum_work/cross_work:
# the work that contact took out this step.
# m_star, i_star: each bond's pair mass and inertia 1/(1/m_i + 1/m_j), 1/(1/I_i + 1/I_j); acc, ang_acc:
# each particle's F/m and T/I before damping. The damping pass reads these (MODEL.md section 4).
# law: empty, or one set of properties for every bond (bonds formed without scatter, engine/bonding.py
# bond_law): the bond pass then computes each bond's radius, stiffnesses, reach and strengths from
# it and the particles' radii, the same bits as the per-bond arrays hold, without reading those.
LAW_RADIUS, LAW_RATIO, LAW_KN, LAW_KT, LAW_SIGMA, LAW_TAU, LAW_REACH = range(7)
N_LAW = 7

# Wall motion: `v` is the velocity (constant motion) or the servo axis; `amp` an oscillation
# amplitude (oscillating or oscillating servo walls); `param` is (start, -, -) for constant
# motion, (-, -, frequency) for oscillation, (target force, max speed, frequency) for a servo.
# A servo wall's p0 is its current base position (integrated each step); servo_vel its speed.
Walls = namedtuple("Walls", [
    "motion", "p0", "v", "amp", "param", "kind", "normal", "radius", "length", "pos", "vel", "servo_vel", "table",
    "hist", "hist_normal", "force", "moment", "work", "near"])
# near[i, w]: wall w can touch particle i before the next list rebuild (kernels/step.py near_walls).

# Per-block partial results (fixed blocks: deterministic sums), the instability diagnostics and
# the kernel flags.
Work = namedtuple("Work", ["blocks", "blk_max", "blk_wf", "blk_wm", "diag", "flags"])

# What the scene needs, decided once at setup (engine/specialise.py); all 1 = the general kernels.
FLAG_BONDED_IN_LIST = 0     # bonded pairs' contacts come from the contact list (else: with the bond)
FLAG_BREAKAGE = 1           # some bond strength is finite: test the strengths
FLAG_FRICTION = 2           # some friction coefficient is non-zero: tangential springs and their history
FLAG_SPIN = 3               # something can create a torque: integrate the spins
FLAG_GRAVITY = 4            # gravity is non-zero
FLAG_EVERY_WALL = 5         # test every wall for every particle (else: the walls near it at the last rebuild)
FLAG_BOND_ARRAYS = 6        # read each bond's radius, stiffnesses, reach, strengths (else: Bonds.law)
FLAG_ROLLING = 7            # some rolling friction coefficient is non-zero: rolling torques
FLAG_APPLIED_LOADS = 8      # some particle has an applied force or torque: add them and their work
N_FLAGS = 9
