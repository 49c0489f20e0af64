"""The simulated system as plain numpy arrays (structure of arrays), and its neighbour list.

Everything a checkpoint needs lives in the fields listed in STATE_FIELDS, so that a resumed run
starts from exactly the arrays the uninterrupted run had.
"""

from dataclasses import dataclass, field, fields

import numba
import numpy as np

from ..kernels.bonds import pair_effective
from ..kernels.contacts import STATUS_OK, STATUS_REBUILD, STATUS_UNSTABLE
from ..kernels.neighbors import build_half_list, carry_history, drop_listed, find_pairs, reverse_index, sum_chunks
from ..kernels.layout import (ENERGY_BOND_DAMPING, FLAG_APPLIED_LOADS, FLAG_BOND_ARRAYS, FLAG_BONDED_IN_LIST,
                              FLAG_EVERY_WALL, FLAG_FRICTION, N_ENERGY, N_FLAGS, Bonds, Pairs, Particles, Walls,
                              Work)
from ..kernels.step import advance, make_blocks, near_walls, place_walls
from .threads import threads_for

# Arrays restored from a checkpoint; the remaining ones are derived or scratch.
STATE_FIELDS = (
    "pos", "vel", "omega", "force", "torque", "radius", "mass", "inv_mass", "inv_inertia", "mat",
    "driven", "drive_vel", "f_ext", "t_ext", "x_ref", "step", "row_start", "nbr", "hist", "hist_normal",
    "table", "gravity", "wall_motion", "wall_p0", "wall_v", "wall_amp", "wall_param", "wall_kind", "wall_normal",
    "wall_radius", "wall_length", "wall_table", "wall_hist", "wall_hist_normal", "wall_force", "wall_moment",
    "wall_work", "energy",
) + tuple(f"bond_{name}" for name in (
    "i", "j", "state", "fn", "fs", "mn", "mb", "normal", "radius", "kn", "kt", "sigma_max", "tau_max", "reach",
    "event_step", "event_sigma", "event_tau", "event_pos", "damping", "hist", "law")
) + ("kernel_flags",)
SCALAR_FIELDS = ("dt", "skin", "damp_t", "damp_r")


def _with_bond_damping_column(energy, bond_i, bond_j, bond_damp_work):
    """An older checkpoint's ledger terms (N x 4) with the work each bond's damping took out
    shared half and half by its two bodies as the ENERGY_BOND_DAMPING column: the ledger's sum is kept
    (no bond_damp_work, as before bonds were damped: nothing to share)."""
    out = np.zeros((energy.shape[0], N_ENERGY))
    out[:, :energy.shape[1]] = energy
    if bond_damp_work.shape[0]:
        out[:, ENERGY_BOND_DAMPING] = 0.5 * (np.bincount(bond_i, bond_damp_work, energy.shape[0])
                                             + np.bincount(bond_j, bond_damp_work, energy.shape[0]))
    return out


class UnstableError(RuntimeError):
    """The integration blew up; the message says where and what to change."""


@dataclass
class System:
    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inv_mass: np.ndarray  # 0 for driven (fixed or prescribed-velocity) particles
    inv_inertia: np.ndarray
    mat: np.ndarray
    driven: np.ndarray
    drive_vel: np.ndarray
    f_ext: np.ndarray
    t_ext: np.ndarray
    table: np.ndarray
    gravity: np.ndarray
    wall_motion: np.ndarray
    wall_p0: np.ndarray
    wall_v: np.ndarray
    wall_amp: np.ndarray
    wall_param: np.ndarray
    wall_kind: np.ndarray
    wall_normal: np.ndarray
    wall_radius: np.ndarray
    wall_length: np.ndarray
    wall_table: np.ndarray
    dt: float
    skin: float
    damp_t: float = 0.0
    damp_r: float = 0.0
    step: np.ndarray = None
    x_ref: np.ndarray = None
    row_start: np.ndarray = None
    nbr: np.ndarray = None
    hist: np.ndarray = None
    hist_normal: np.ndarray = None
    wall_hist: np.ndarray = None
    wall_hist_normal: np.ndarray = None
    wall_force: np.ndarray = None
    wall_moment: np.ndarray = None
    wall_work: np.ndarray = None  # work each wall has done on the particles (energy ledger)
    energy: np.ndarray = None  # [N, N_ENERGY] cumulative ledger terms, see kernels/layout.py
    # bonds (MODEL.md section 4), sorted by (i, j) with i < j; see engine/bonding.py
    bond_i: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    bond_j: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    bond_state: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    bond_fn: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_fs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    bond_mn: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_mb: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    bond_normal: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    bond_radius: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_kn: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_kt: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_sigma_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_tau_max: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_reach: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_event_step: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    bond_event_sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_event_tau: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bond_event_pos: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    bond_damping: np.ndarray = field(default_factory=lambda: np.zeros(2))  # (normal, tangential)
    bond_hist: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # the bonded pair's contact spring
    bond_law: np.ndarray = field(default_factory=lambda: np.zeros(0))  # what every bond shares (engine/bonding.py)
    # What the scene needs (kernels/layout.py FLAG_*), set by engine/specialise.py; all 1 = general.
    kernel_flags: np.ndarray = field(default_factory=lambda: np.ones(N_FLAGS, np.int8))
    rebuilds: int = 0
    threads: int = None  # None: chosen from the scene's size at each run() (engine/threads.py)

    @property
    def n(self):
        return self.pos.shape[0]

    @property
    def time(self):
        return int(self.step[0]) * self.dt

    def initialise(self):
        """Fresh start: empty histories, first list, loads at t = 0 (so the first kick is right)."""
        n, nw = self.n, self.wall_kind.shape[0]
        self.step = np.zeros(1, np.int64)
        self.x_ref = self.pos.copy()
        self.row_start = np.zeros(n + 1, np.int64)
        self.nbr = np.zeros(0, np.int64)
        self.hist = np.zeros((0, 3))
        self.hist_normal = np.zeros((0, 3))
        self.wall_hist = np.zeros((n, nw, 3))
        self.wall_hist_normal = np.zeros((n, nw, 3))
        self.wall_force = np.zeros((nw, 3))
        self.wall_moment = np.zeros((nw, 3))
        self.wall_work = np.zeros(nw)
        self.energy = np.zeros((n, N_ENERGY))
        self.rebuild()
        self._advance(0, mid_step=True)  # loads at x_0 with v_0, no kick: F_0 for the first half kick
        self.hist[:] = 0.0  # ... and every contact spring still starts at s = 0 (MODEL.md section 3)
        self.wall_hist[:] = 0.0
        self.bond_hist[:] = 0.0

    def restore(self):
        """After loading STATE_FIELDS from a checkpoint: derived arrays only, no physics. Nothing to
        do before initialise()."""
        if self.row_start is not None:
            self._derive()

    @property
    def bonded_contacts_with_bonds(self):
        """Whether bonded pairs' contacts are evaluated with their bond (and kept out of the list)."""
        return self.kernel_flags[FLAG_BONDED_IN_LIST] == 0 and self.bond_i.shape[0] > 0

    def _bond_rows(self):
        start = np.zeros(self.n + 1, np.int64)
        np.cumsum(np.bincount(self.bond_i, minlength=self.n), out=start[1:])
        return start

    def rebuild(self):
        row_start, nbr = build_half_list(self.pos, self.radius, self.skin)
        if self.bonded_contacts_with_bonds:
            row_start, nbr = drop_listed(row_start, nbr, self._bond_rows(), self.bond_j)
        hist = np.zeros((nbr.shape[0], 3))
        hist_normal = np.zeros((nbr.shape[0], 3))
        if self.kernel_flags[FLAG_FRICTION]:  # without friction every spring stays zero
            carry_history(row_start, nbr, self.row_start, self.nbr, self.hist, self.hist_normal, hist, hist_normal)
        self.row_start, self.nbr, self.hist, self.hist_normal = row_start, nbr, hist, hist_normal
        self.x_ref[:] = self.pos
        self.rebuilds += 1
        self._derive()

    def _derive(self):
        """Bundles for the kernels around the current arrays, plus per-pair and per-bond scratch."""
        n, nw, npair, nbond = self.n, self.wall_kind.shape[0], self.nbr.shape[0], self.bond_i.shape[0]
        rev_start, rev_pair = reverse_index(n, self.row_start, self.nbr)
        bond_start = self._bond_rows()
        bond_rev_start, bond_rev = reverse_index(n, bond_start, self.bond_j)
        blocks = make_blocks(n)
        nb = blocks.shape[0] - 1
        loaded = self.kernel_flags[FLAG_APPLIED_LOADS] != 0  # without applied loads the kernels skip them
        self._particles = Particles(self.pos, self.vel, self.omega, self.force, self.torque, self.radius,
                                    self.mass, self.inv_mass, self.inv_inertia, self.mat, self.driven,
                                    self.drive_vel, self.f_ext if loaded else self.f_ext[:0],
                                    self.t_ext if loaded else self.t_ext[:0], self.x_ref, self.energy)
        pair_chunks = sum_chunks(n, self.row_start, rev_start, rev_pair)
        listed = n if npair else 0  # with an empty list the passes skip the pair sums
        self._pairs = Pairs(self.row_start, self.nbr, rev_start, rev_pair, pair_chunks[2], pair_chunks[1],
                            pair_chunks[0], self.hist, self.hist_normal, np.zeros((listed, 3)),
                            np.zeros((listed, 3)), np.zeros(listed), np.zeros((npair, 3)), np.zeros((npair, 3)),
                            np.zeros(npair), self.table,
                            np.ones(npair, np.bool_))  # all "touching": the first pass clears those apart
        chunk_particles, chunk_bonds, cross_end = sum_chunks(n, bond_start, bond_rev_start, bond_rev)
        summed = n if nbond else 0  # without bonds the gather skips the bond sums
        self._bonds = Bonds(bond_rev_start, bond_rev, cross_end, chunk_bonds, chunk_particles,
                            self.bond_i, self.bond_j, self.bond_state, self.bond_fn, self.bond_fs, self.bond_mn,
                            self.bond_mb, self.bond_normal, self.bond_radius, self.bond_kn, self.bond_kt,
                            self.bond_sigma_max, self.bond_tau_max, self.bond_reach, np.zeros((nbond, 3)),
                            np.zeros((summed, 3)), np.zeros((summed, 3)), np.zeros(summed), np.zeros((nbond, 3)),
                            np.zeros((nbond, 3)), np.zeros(nbond), self.bond_event_step, self.bond_event_sigma,
                            self.bond_event_tau, self.bond_event_pos, self.bond_damping,
                            pair_effective(self.inv_mass, self.bond_i, self.bond_j),
                            pair_effective(self.inv_inertia, self.bond_i, self.bond_j), np.zeros((summed, 3)),
                            np.zeros((summed, 3)), self.bond_hist,
                            self.bond_law if self.kernel_flags[FLAG_BOND_ARRAYS] == 0 else self.bond_law[:0])
        self._walls = Walls(self.wall_motion, self.wall_p0, self.wall_v, self.wall_amp, self.wall_param,
                            self.wall_kind, self.wall_normal, self.wall_radius, self.wall_length, np.zeros((nw, 3)),
                            np.zeros((nw, 3)), np.zeros((nw, 3)),
                            self.wall_table, self.wall_hist, self.wall_hist_normal, self.wall_force,
                            self.wall_moment, self.wall_work, np.ones((n, nw), np.bool_))
        self._work = Work(blocks, np.zeros(nb), np.zeros((nb, nw, 3)), np.zeros((nb, nw, 3)),
                          np.array([0, -1, -1], np.int64), self.kernel_flags)
        if nw:
            place_walls(self.time, self.dt, self._walls)
            near_walls(self.x_ref, self.radius, self.skin, bool(self.kernel_flags[FLAG_EVERY_WALL]), self._walls)

    def adopt_bonds(self):
        """After new bonds replaced the bond arrays: their pairs' contact springs move from the
        contact list to the bonds, and the list is rebuilt without them."""
        m = self.bond_i.shape[0]
        self.bond_hist = np.zeros((m, 3))
        if self.row_start is None:  # before initialise(): nothing to carry
            return
        if self.bonded_contacts_with_bonds:
            where = find_pairs(self.row_start, self.nbr, self.bond_i, self.bond_j)
            found = where >= 0
            self.bond_hist[found] = self.hist[where[found]]  # its normal: the new bond's, at the same positions
            self.rebuild()
        else:
            self._derive()

    def bonded_contact_pairs(self):
        """(bond_i, bond_j, bond_hist) of the pairs whose contacts live with their bonds (empty when
        bonded pairs are in the contact list), for the observables that sum over contacts."""
        if self.bonded_contacts_with_bonds:
            return self.bond_i, self.bond_j, self.bond_hist
        return self.bond_i[:0], self.bond_j[:0], self.bond_hist[:0]

    def kernel_variant(self):
        """The work this scene skips, in words (for the benchmark table)."""
        from .specialise import skipped_work

        skipped = [f"no {name}" for name in skipped_work(self.kernel_flags)]
        if self.wall_kind.shape[0] == 0:
            skipped.append("no walls")
        return ", ".join(skipped) if skipped else "general"

    @property
    def wall_pos(self):
        return self._walls.pos

    def _advance(self, nsteps, mid_step):
        # Without bonds (none yet, or a deck without any) or walls the kernels get None instead of
        # their bundle: numba then compiles them without the bond passes or the wall contacts (a
        # first run of a small scene compiles in half the time).
        bonds = self._bonds if self.bond_i.shape[0] else None
        walls = self._walls if self.wall_kind.shape[0] else None
        return advance(nsteps, mid_step, self.step, self.dt, 0.5 * self.skin, self.gravity, self.damp_t,
                       self.damp_r, self._particles, self._pairs, bonds, walls, self._work)

    def run(self, nsteps):
        """Advance exactly nsteps whole steps, rebuilding the list whenever the skin is used up."""
        numba.set_num_threads(threads_for(self.n, self.bond_i.shape[0], self.threads))
        left = nsteps
        mid_step = False
        while left > 0:
            done, status = self._advance(left, mid_step)
            left -= done
            if status == STATUS_OK:
                return
            if status == STATUS_UNSTABLE:
                raise UnstableError(self._instability_message())
            assert status == STATUS_REBUILD
            self.rebuild()
            mid_step = True  # the interrupted step completes (and counts) in the next call

    def _instability_message(self):
        diag = self._work.diag
        step = int(self.step[0])
        if diag[0] != 0:
            i = int(diag[0]) - 1
            what = (f"particle {i} moved (or its surface turned) more than half the neighbour skin in one step "
                    f"(or became NaN)")
        elif diag[2] >= 0:
            what = f"particles {int(diag[1])} and {int(diag[2])} overlap by more than half a radius"
        else:
            what = f"particle {int(diag[1])} overlaps wall {-1 - int(diag[2])} by more than half its radius"
        return (f"simulation became unstable at step {step} (t = {self.time:.6g} s): {what}. "
                f"Reduce time.dt (now {self.dt:.4g} s) or time.rayleigh_fraction, or check for "
                f"initial overlaps and excessive velocities or loads.")

    def state_arrays(self):
        return {name: getattr(self, name) for name in STATE_FIELDS}

    def state_scalars(self):
        return {name: getattr(self, name) for name in SCALAR_FIELDS}

    @classmethod
    def from_state(cls, arrays, scalars):
        init_names = {f.name for f in fields(cls) if f.init}
        kwargs = {k: v for k, v in arrays.items() if k in init_names}
        kwargs.update({k: scalars[k] for k in SCALAR_FIELDS})
        if "bond_hist_normal" in arrays:  # checkpoints before 2026-12-15 kept the overlay's normal apart
            springs = np.any(arrays["bond_hist"] != 0.0, axis=1)
            kwargs["bond_normal"] = np.where(springs[:, None], arrays["bond_hist_normal"], arrays["bond_normal"])
        if arrays["energy"].shape[1] < N_ENERGY:  # older checkpoints kept the bond damping's work per bond
            kwargs["energy"] = _with_bond_damping_column(arrays["energy"], arrays["bond_i"], arrays["bond_j"],
                                                         arrays.get("bond_damp_work", np.zeros(0)))
        flags = np.ones(N_FLAGS, np.int8)  # flags added since a checkpoint was written: the general path
        flags[:len(arrays["kernel_flags"])] = arrays["kernel_flags"]
        kwargs["kernel_flags"] = flags
        system = cls(**kwargs)
        system.restore()
        return system
