"""Bonded scenes shared by the bond verification cases and the bond validation tests.

One soft material for all of them: only m = rho 4/3 pi R^3 and I = 2/5 m R^2 matter, the Hertz
contact never acts (spheres sit at a small gap). E is low so that the Rayleigh time (about
1.7e-4 s at R = 0.01 m) stays far above the bond time steps used.
"""

from __future__ import annotations

import math

import numpy as np

from . import scenes

DENSITY = 1000.0
YOUNGS = 1.0e8
POISSON = 0.25
RADIUS = 0.01
S_N = 1.0e10          # bond normal stiffness per area [N/m^3]
S_T = 4.0e9           # bond shear stiffness per area [N/m^3] (S_t/S_n = 0.4: every mode distinct)
GAP = 1.0e-6          # relative gap: neighbours at centre distance 2R (1 + GAP), no Hertz force
MATERIAL = {"density": DENSITY, "youngs_modulus": YOUNGS, "poisson_ratio": POISSON}


def mass(radius=RADIUS):
    return DENSITY * 4.0 / 3.0 * math.pi * radius ** 3


def inertia(radius=RADIUS):
    return 0.4 * mass(radius) * radius ** 2


def bonds_section(s_n=S_N, s_t=S_T, normal_strength=math.inf, shear_strength=math.inf, damping=(0.0, 0.0)):
    """The deck's `bonds` mapping; damping=None leaves the defaults (0.7, 0.1) to the deck."""
    out = {"normal_stiffness": s_n, "shear_stiffness": s_t, "normal_strength": normal_strength,
           "shear_strength": shear_strength, "radius_ratio": 1.0}
    if damping is not None:
        out["damping"] = {"normal": damping[0], "tangential": damping[1]}
    return out


def bond_deck(name, spheres, bonds=None, groups=None, dt="auto", end=1.0, particle_damping=None,
              bond_fraction=None, restitution=1.0, friction=0.0):
    """One material `a`, one interaction, a `list` source (spheres: scenes.sphere dicts)."""
    extra = {}
    if particle_damping is not None:
        extra["particle_damping"] = {"translational": particle_damping[0], "rotational": particle_damping[1]}
    if bond_fraction is not None:
        extra["time"] = {"bond_fraction": bond_fraction}
    return scenes.deck(name, {"a": MATERIAL}, [scenes.interaction("a", "a", restitution, friction)],
                       spheres={"a": spheres}, bonds=bonds, groups=groups, dt=dt, end=end, **extra)


# ---- frame indifference (MODEL.md 5) ------------------------------------------------------------

def rotation_matrix(axis, angle):
    """Right-handed rotation by `angle` about the unit vector `axis` (Rodrigues)."""
    ax = np.asarray(axis, float)
    k = np.array([[0.0, -ax[2], ax[1]], [ax[2], 0.0, -ax[0]], [-ax[1], ax[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def superpose_spin(pos, vel, omega, axis, rate):
    """Add the rigid rotation `rate` about `axis` through the centroid: v += Omega x (x - x_c),
    w += Omega (all spheres equal, so the centroid is the centre of mass)."""
    big = rate * np.asarray(axis, float)
    centre = pos.mean(axis=0)
    return vel + np.cross(big, pos - centre), omega + big


class FrameProbe:
    """The state of one run seen in the frame co-rotating at `rate` about `axis` (rate 0: the
    rest run). sample() returns a dict of 1-d arrays:
      length  bonded-pair centre distances minus d0 (frame invariant)
      F_n, M_n, |F_s|, |M_b|   the stored bond loads and magnitudes (frame invariant)
      F_s', M_b'   the stored tangential vectors rotated back into the co-rotating frame, [M, 3]
      spin'        omega_k - Omega of every sphere in the co-rotating frame, [N, 3]
      |sym|, |anti|   |(w_i + w_j)/2 - Omega| and |(w_j - w_i)/2| of the first bond (invariant)
    """

    def __init__(self, sim, axis, rate, pairs, d0):
        self.sim, self.axis, self.rate, self.d0 = sim, np.asarray(axis, float), float(rate), d0
        self.i, self.j = np.asarray(pairs).T

    def sample(self):
        sim, i, j = self.sim, self.i, self.j
        back = rotation_matrix(self.axis, -self.rate * sim.time)
        spin = sim.omega - self.rate * self.axis
        return {
            "length": np.linalg.norm(sim.pos[j] - sim.pos[i], axis=1) - self.d0,
            "F_n": np.array(sim.bond_fn),
            "M_n": np.array(sim.bond_mn),
            "|F_s|": np.linalg.norm(sim.bond_fs, axis=1),
            "|M_b|": np.linalg.norm(sim.bond_mb, axis=1),
            "F_s'": sim.bond_fs @ back.T,
            "M_b'": sim.bond_mb @ back.T,
            "spin'": spin @ back.T,
            "|sym|": np.array([np.linalg.norm(0.5 * (spin[i[0]] + spin[j[0]]))]),
            "|anti|": np.array([np.linalg.norm(0.5 * (spin[j[0]] - spin[i[0]]))]),
        }


# which amplitude each compared quantity is measured against: the rest run's largest value of
# that kind of quantity (lengths, forces, moments, spins), 'X % of the vibration amplitude'
FRAME_SCALE = {"length": ("length",), "F_n": ("F_n", "|F_s|"), "|F_s|": ("F_n", "|F_s|"),
               "F_s'": ("F_n", "|F_s|"), "M_n": ("M_n", "|M_b|"), "|M_b|": ("M_n", "|M_b|"),
               "M_b'": ("M_n", "|M_b|"), "spin'": ("spin'",), "|sym|": ("spin'",), "|anti|": ("spin'",)}


def _size(value):
    """|x| per entry; vectors ([k, 3]) by their length."""
    return np.linalg.norm(value, axis=1) if value.ndim == 2 else np.abs(value)


def compare_in_lockstep(rest, spun, nsteps, every, keys, tol, check_every=100, warmup=100):
    """Advance two FrameProbes side by side, `every` steps at a time, and keep for each key the
    running max |spun - rest| relative to the rest run's amplitude of that kind (FRAME_SCALE).
    Stop at the first check (every `check_every` samples, after `warmup` samples so that the rest
    run's amplitude is established) where a deviation exceeds tol.
    Returns ({key: deviation}, steps run)."""
    kinds = {k for key in keys for k in FRAME_SCALE[key]}
    amplitude = dict.fromkeys(kinds, 0.0)
    worst = dict.fromkeys(keys, 0.0)
    done = 0
    dev = {}
    for k in range(nsteps // every):
        rest.sim.run(every)
        spun.sim.run(every)
        done += every
        a, b = rest.sample(), spun.sample()
        for kind in kinds:
            amplitude[kind] = max(amplitude[kind], float(_size(a[kind]).max()))
        for key in keys:
            worst[key] = max(worst[key], float(_size(b[key] - a[key]).max()))
        if (k + 1) % check_every == 0 or k + 1 == nsteps // every:
            dev = {key: worst[key] / max(amplitude[kind] for kind in FRAME_SCALE[key]) for key in keys}
            if k + 1 >= warmup and max(dev.values()) > tol:
                break
    return dev, done
