"""Deck builders and small measurement helpers shared by the bond validation tests (test_bonds.py).

Every scene is written as a YAML deck into a test's tmp_path and driven from Python through
load_deck / build_system, exactly as the CLI would build it.
"""

import math
from dataclasses import dataclass

import numpy as np

from dembond.deck import load_deck
from dembond.engine.setup import build_system
from dembond.verify.bonded import (DENSITY, FRAME_SCALE, GAP, POISSON, RADIUS, S_N, S_T, YOUNGS,  # noqa: F401
                                   FrameProbe, compare_in_lockstep, inertia, mass, rotation_matrix, superpose_spin)
from dembond.verify.closed_forms import bond_section  # noqa: F401
from dembond.verify.scenes import period_from_crossings, zero_crossings  # noqa: F401


def num(x):
    x = float(x)
    if math.isinf(x):
        return ".inf" if x > 0 else "-.inf"
    return repr(x)


def vec(v):
    return "[" + ", ".join(num(c) for c in v) + "]"


@dataclass
class Sphere:
    position: tuple
    radius: float = RADIUS
    velocity: tuple = (0.0, 0.0, 0.0)
    angular_velocity: tuple = (0.0, 0.0, 0.0)
    force: tuple = (0.0, 0.0, 0.0)
    torque: tuple = (0.0, 0.0, 0.0)

    def yaml(self):
        return ("{position: %s, radius: %s, velocity: %s, angular_velocity: %s, force: %s, torque: %s}"
                % (vec(self.position), num(self.radius), vec(self.velocity), vec(self.angular_velocity),
                   vec(self.force), vec(self.torque)))


def _sphere_yaml(s):
    """A Sphere, or a sphere dict of dembond.verify.scenes.sphere, as a YAML flow mapping."""
    if isinstance(s, dict):
        s = Sphere(tuple(s["position"]), s["radius"], tuple(s["velocity"]), tuple(s["angular_velocity"]),
                   tuple(s["force"]), tuple(s["torque"]))
    return s.yaml()


def bonds_section(s_n=S_N, s_t=S_T, normal_strength=math.inf, shear_strength=math.inf, damping=(0.0, 0.0)):
    """The deck's `bonds` mapping; damping=None leaves the defaults (0.7, 0.1) to the deck."""
    text = ("{normal_stiffness: %s, shear_stiffness: %s, normal_strength: %s, shear_strength: %s, "
            "radius_ratio: 1.0" % (num(s_n), num(s_t), num(normal_strength), num(shear_strength)))
    if damping is not None:
        text += ", damping: {normal: %s, tangential: %s}" % (num(damping[0]), num(damping[1]))
    return text + "}"


def deck_text(spheres, bonds=None, groups=(), dt="auto", end=1.0, restitution=1.0, friction=0.0,
              rolling_friction=0.0, particle_damping=None, bond_fraction=None, name="bonds"):
    """A deck: one material, one interaction, a `list` source, optional bonds and groups.

    groups: YAML flow mappings, e.g. "{name: root, ids: [0], motion: fixed}";
    particle_damping: (translational, rotational) Cundall damping (MODEL.md section 8)."""
    lines = [f"name: {name}",
             "materials:",
             f"  a: {{density: {num(DENSITY)}, youngs_modulus: {num(YOUNGS)}, poisson_ratio: {num(POISSON)}}}",
             "interactions:",
             f"  - {{materials: [a, a], restitution: {num(restitution)}, friction: {num(friction)}, "
             f"rolling_friction: {num(rolling_friction)}}}",
             "particles:",
             "  - material: a",
             "    list:"]
    lines += [f"      - {_sphere_yaml(s)}" for s in spheres]
    if bonds is not None:
        lines.append(f"bonds: {bonds}")
    if groups:
        lines.append("groups:")
        lines += [f"  - {g}" for g in groups]
    if particle_damping is not None:
        lines.append("particle_damping: {translational: %s, rotational: %s}" % tuple(map(num, particle_damping)))
    fraction = "" if bond_fraction is None else f", bond_fraction: {num(bond_fraction)}"
    lines.append(f"time: {{end: {num(end)}, dt: {dt if dt == 'auto' else num(dt)}{fraction}}}")
    return "\n".join(lines) + "\n"


def build(tmp_path, spheres, name="bonds", **kwargs):
    """(system, scene) from a deck written to tmp_path/<name>.yaml; the system is initialised."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(deck_text(spheres, name=name, **kwargs))
    system, scene = build_system(load_deck(path))
    system.initialise()
    return system, scene


# ---- energy (MODEL.md section 9) ---------------------------------------------------------------

def kinetic_energy(system):
    """Translational + rotational, I = 2/5 m R^2 (MODEL.md section 1)."""
    inertia_ = 0.4 * system.mass * system.radius ** 2
    return float(0.5 * np.sum(system.mass[:, None] * system.vel ** 2)
                 + 0.5 * np.sum(inertia_[:, None] * system.omega ** 2))


def bond_energy(system):
    """F_n^2/(2 S_n A) + |F_s|^2/(2 S_t A) + M_n^2/(2 S_t J) + |M_b|^2/(S_n J), intact bonds."""
    ok = system.bond_state == 0
    area = math.pi * system.bond_radius ** 2
    polar = 0.5 * math.pi * system.bond_radius ** 4
    kn, kt = system.bond_kn, system.bond_kt
    e = (system.bond_fn ** 2 / (2 * kn * area) + np.sum(system.bond_fs ** 2, axis=1) / (2 * kt * area)
         + system.bond_mn ** 2 / (2 * kt * polar) + np.sum(system.bond_mb ** 2, axis=1) / (kn * polar))
    return float(np.sum(e[ok]))


# ---- a pure-numpy replica of the bond update (MODEL.md sections 2, 4, 5, 6) ---------------------
#
# Used where a test needs a model the engine cannot be switched to without editing dembond/: the
# negative controls (projection-only carrying, dropped w x r terms, missing shear-force moment) and
# the first-order variant of the update. With update="midpoint" (the default) it mirrors
# dembond.kernels.bonds.bond_loads line by line, and test_bonds checks that it reproduces the
# engine's trajectories to round-off before any conclusion is drawn from the other variants.

def _unit(v):
    return v / np.sqrt(np.sum(v * v, axis=-1, keepdims=True))


def _cross(a, b):
    """Row-wise a x b (np.cross is slow on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def _rodrigues(s, n_old, n):
    """Rotate rows of s by the rotation that takes n_old onto n (about n_old x n)."""
    c = np.sum(n_old * n, axis=1, keepdims=True)
    k = _cross(n_old, n)
    kdots = np.sum(k * s, axis=1, keepdims=True) / (1.0 + c)
    return c * s + _cross(k, s) + k * kdots


def _spin_about(s, n, phi):
    phi = phi[:, None]
    return s * np.cos(phi) + _cross(n, s) * np.sin(phi)


def _half_rotation_normal(n_old, n):
    return _unit(n_old + n)


def carry_engine(s, n_old, n, spin_n, dt):
    """dembond.kernels.vector.carry_tangential, vectorised."""
    s = _spin_about(_rodrigues(s, n_old, n), n, spin_n * dt)
    return s - np.sum(s * n, axis=1, keepdims=True) * n


def carry_projection(s, n_old, n, spin_n, dt):
    """The non-objective shortcut: only project the stored vector onto the new bond plane."""
    return s - np.sum(s * n, axis=1, keepdims=True) * n


class BondReplica:
    """Velocity Verlet + bond loads for free spheres (no contacts, walls, damping or groups).

    update: "midpoint"   the engine's update, second-order objective: relative velocities projected
                         on the mid-step normal n_mid = (n_old + n)/|n_old + n|, the stored vectors
                         carried half-way (n_old -> n_mid, half the mean spin), incremented, carried
                         the other half (n_mid -> n, the other half spin);
            "first_order" the literal MODEL.md order (end-of-step normal, full carry, then the
                         increment): objective only to O(dt), kept as a negative control;
            "projection" first_order with projection-only carrying.
    mutations: set of {"no_wxr", "no_shear_moment", "bending_J"} to plant known-wrong physics
            (centre velocities only; no moment of the shear force about the centres; bending
            stiffness S_n J instead of S_n J/2).
    """

    def __init__(self, pos, vel, omega, radius, mass_, bond_i, bond_j, bond_radius, kn, kt, dt,
                 update="midpoint", mutations=()):
        self.pos, self.vel, self.omega = (np.array(a, dtype=float) for a in (pos, vel, omega))
        self.radius = np.asarray(radius, float)
        self.mass = np.asarray(mass_, float)
        self.inertia = 0.4 * self.mass * self.radius ** 2
        self.i, self.j = np.asarray(bond_i), np.asarray(bond_j)
        m = self.i.shape[0]
        self.rb = np.asarray(bond_radius, float) * np.ones(m)
        self.kn, self.kt = np.asarray(kn, float) * np.ones(m), np.asarray(kt, float) * np.ones(m)
        self.dt = float(dt)
        self.update, self.mutations = update, set(mutations)
        self.fn = np.zeros(m)
        self.mn = np.zeros(m)
        self.fs = np.zeros((m, 3))
        self.mb = np.zeros((m, 3))
        self.normal = _unit(self.pos[self.j] - self.pos[self.i])
        self.force = np.zeros_like(self.pos)
        self.torque = np.zeros_like(self.pos)
        self.step = 0
        # incidence matrices: per-bond loads -> per-particle sums
        self._to_i = np.zeros((self.pos.shape[0], m))
        self._to_j = np.zeros((self.pos.shape[0], m))
        self._to_i[self.i, np.arange(m)] = 1.0
        self._to_j[self.j, np.arange(m)] = 1.0

    @classmethod
    def from_system(cls, system, **kwargs):
        """Same particles, bonds and dt as an engine System at t = 0 (before any step)."""
        return cls(system.pos, system.vel, system.omega, system.radius, system.mass, system.bond_i,
                   system.bond_j, system.bond_radius, system.bond_kn, system.bond_kt, system.dt, **kwargs)

    def _bond_update(self):
        i, j, dt = self.i, self.j, self.dt
        dx = self.pos[j] - self.pos[i]
        dist = np.linalg.norm(dx, axis=1, keepdims=True)
        n = dx / dist
        n_old = self.normal
        delta = self.radius[i, None] + self.radius[j, None] - dist
        a_i = self.radius[i, None] - 0.5 * delta
        a_j = self.radius[j, None] - 0.5 * delta
        wi, wj = self.omega[i], self.omega[j]
        spin_n = 0.5 * (np.sum(wi * n, axis=1) + np.sum(wj * n, axis=1))
        n_v = _half_rotation_normal(n_old, n) if self.update == "midpoint" else n
        v_rel = self.vel[j] - self.vel[i]
        if "no_wxr" not in self.mutations:
            v_rel = v_rel - a_j * _cross(wj, n_v) - a_i * _cross(wi, n_v)
        w_rel = wj - wi
        v_n = np.sum(v_rel * n_v, axis=1)
        w_n = np.sum(w_rel * n_v, axis=1)
        v_t = v_rel - v_n[:, None] * n_v
        w_t = w_rel - w_n[:, None] * n_v
        area = math.pi * self.rb ** 2
        polar = 0.5 * math.pi * self.rb ** 4
        c_s = (self.kt * area * dt)[:, None]
        bending = polar if "bending_J" in self.mutations else 0.5 * polar
        c_b = (self.kn * bending * dt)[:, None]
        if self.update == "midpoint":
            half = 0.5 * spin_n
            s = carry_engine(self.fs, n_old, n_v, half, dt) - v_t * c_s
            mb = carry_engine(self.mb, n_old, n_v, half, dt) - w_t * c_b
            s = carry_engine(s, n_v, n, half, dt)
            mb = carry_engine(mb, n_v, n, half, dt)
        else:
            carry = carry_projection if self.update == "projection" else carry_engine
            s = carry(self.fs, n_old, n, spin_n, dt) - v_t * c_s
            mb = carry(self.mb, n_old, n, spin_n, dt) - w_t * c_b
        self.fn = self.fn - v_n * self.kn * area * dt
        self.mn = self.mn - w_n * self.kt * polar * dt
        self.fs, self.mb, self.normal = s, mb, n
        f = self.fn[:, None] * n + s
        couple = self.mn[:, None] * n + mb
        nxs = _cross(n, s)
        if "no_shear_moment" in self.mutations:
            nxs = np.zeros_like(nxs)
        self.force = self._to_j @ f - self._to_i @ f
        self.torque = self._to_j @ (couple - a_j * nxs) - self._to_i @ (couple + a_i * nxs)

    def run(self, nsteps):
        h = 0.5 * self.dt
        for _ in range(nsteps):
            self.vel += self.force / self.mass[:, None] * h
            self.omega += self.torque / self.inertia[:, None] * h
            self.pos += self.vel * self.dt
            self._bond_update()
            self.vel += self.force / self.mass[:, None] * h
            self.omega += self.torque / self.inertia[:, None] * h
            self.step += 1

    @property
    def time(self):
        return self.step * self.dt

    # the attribute names of an engine System, so measurement code serves both
    @property
    def bond_fn(self):
        return self.fn

    @property
    def bond_fs(self):
        return self.fs

    @property
    def bond_mn(self):
        return self.mn

    @property
    def bond_mb(self):
        return self.mb


# ---- linearised stiffness by finite differences of the engine's own loads ----------------------

def stiffness_matrix(system, eps=1.0e-10):
    """K [6N x 6N] of the bond network at the current (unloaded) state: column c is -(F, T)/eps
    after one step from rest with the single velocity (or spin) eps/dt in dof c, i.e. a
    displacement (rotation) eps of that dof. dof order: particle-major, (x, y, z, wx, wy, wz).

    The first half kick sees the stored loads (zero), so the bonds are updated from exactly that
    velocity; the state is restored in place after each column."""
    saved = {name: np.array(arr, copy=True) for name, arr in system.state_arrays().items()}
    n = system.n
    k = np.zeros((6 * n, 6 * n))
    for c in range(6 * n):
        p, d = divmod(c, 6)
        if d < 3:
            system.vel[p, d] = eps / system.dt
        else:
            system.omega[p, d - 3] = eps / system.dt
        system.run(1)
        k[:, c] = -np.hstack([system.force, system.torque]).ravel() / eps
        for name, arr in system.state_arrays().items():
            np.copyto(arr, saved[name])
    return k


def eigenfrequencies(k, mass_, inertia_, free=None):
    """Angular eigenfrequencies of M q'' = -K q over the free dofs (sorted; rigid modes ~ 0)."""
    m = np.stack([mass_, mass_, mass_, inertia_, inertia_, inertia_], axis=1).ravel()
    idx = np.arange(k.shape[0]) if free is None else np.asarray(free)
    s = 1.0 / np.sqrt(m[idx])
    a = k[np.ix_(idx, idx)] * s[:, None] * s[None, :]
    return np.sqrt(np.clip(np.linalg.eigvalsh(0.5 * (a + a.T)), 0.0, None))
