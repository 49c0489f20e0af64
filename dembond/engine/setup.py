"""Build the simulated system from a validated deck: particles, groups, walls, tables, time step."""

import math
from dataclasses import dataclass

import numpy as np

from ..kernels.contacts import WALL_CYLINDER, WALL_PLANE, WALL_SPHERE
from ..kernels.step import MOTION_FIXED, MOTION_OSCILLATE, MOTION_SERVO, MOTION_VELOCITY
from .bonding import bond_time_limit, form_bonds
from .materials import interaction_tables, rayleigh_time
from .particles import build_particles, select_group
from ..deck.errors import dotted
from ..deck.plausible import suspect_hint
from .stability import impact_warnings
from .specialise import scene_flags
from .system import System

# Verlet skin as a fraction of the mean particle radius (0.1 d, as the peer codes use).
SKIN_FRACTION_OF_RADIUS = 0.2

GROUP_PRESCRIBED = 0
GROUP_LOADED = 1


@dataclass
class Scene:
    """What the outputs need to know beyond the arrays: names, groups and how dt was chosen."""
    wall_names: list
    group_names: list
    group_kind: np.ndarray   # GROUP_PRESCRIBED or GROUP_LOADED
    group_start: np.ndarray  # CSR into group_members
    group_members: np.ndarray
    group_ref_pos: np.ndarray  # mean position of each group at t = 0 (for displacements)
    dt_info: dict

    def group(self, k):
        return self.group_members[self.group_start[k]:self.group_start[k + 1]]


def choose_time_step(deck, rayleigh, bond_limit, bond_particle):
    """dt = min(rayleigh_fraction T_R, bond_fraction 2/omega_max) (MODEL.md section 6).

    A user dt above either stability limit (T_R itself, or 2/omega_max) is refused unless the deck
    says time.allow_unstable.

    Local particle damping alpha (MODEL.md section 8) adds up to alpha |F| to a restoring force F,
    so it can stiffen an oscillator by up to (1 + alpha): the bond limit becomes
    2 / (omega_max sqrt(1 + alpha)) (measured: a cantilever with alpha = 0.7 is unstable from
    0.8 x 2/omega_max, against the predicted 1/sqrt(1.7) = 0.77; README, Run time against error)."""
    time = deck.time
    damping = max(deck.particle_damping.translational, deck.particle_damping.rotational)
    if bond_limit is not None:
        bond_limit = bond_limit / math.sqrt(1.0 + damping)
    info = {"rayleigh_time": rayleigh, "bond_limit": bond_limit, "bond_limit_particle": bond_particle}
    auto = time.rayleigh_fraction * rayleigh
    source = "rayleigh"
    if bond_limit is not None and time.bond_fraction * bond_limit < auto:
        auto, source = time.bond_fraction * bond_limit, "bond"
    if time.dt == "auto":
        info.update(dt=auto, dt_source=source)
        return info
    limits = [(rayleigh, f"the Rayleigh time T_R = {rayleigh:.4g} s")]
    if bond_limit is not None:
        damped = f" / sqrt(1 + particle damping {damping:g})" if damping else ""
        limits.append((bond_limit, f"the bonds' stability limit 2/omega_max{damped} = {bond_limit:.4g} s "
                                   f"(stiffest at particle {bond_particle})"))
    for limit, what in limits:
        if time.dt > limit and not time.allow_unstable:
            raise deck.error_at(
                ("time", "dt"),
                f"dt = {time.dt:.4g} s is above {what} and would be unstable; use dt <= {auto:.4g} s "
                f"(or 'auto'), or set time.allow_unstable: true"
                + suspect_hint([dotted(i.key_path) for i in deck.unit_warnings]))
    info.update(dt=float(time.dt), dt_source="user")
    return info


def _material_list(deck):
    return [dict(name=name, density=m.density, youngs_modulus=m.youngs_modulus, poisson_ratio=m.poisson_ratio)
            for name, m in deck.materials.items()]


def _interaction_laws(deck):
    return {frozenset(law.materials): dict(restitution=law.restitution, friction=law.friction,
                                           rolling_friction=law.rolling_friction)
            for law in deck.interactions}


def _walls(deck, material_index):
    nw = len(deck.walls)
    kind = np.zeros(nw, np.int64)
    motion = np.zeros(nw, np.int64)
    p0 = np.zeros((nw, 3))
    normal = np.zeros((nw, 3))
    wall_radius = np.zeros(nw)
    length = np.zeros(nw)
    vector = np.zeros((nw, 3))
    amplitude = np.zeros((nw, 3))
    param = np.zeros((nw, 3))
    wall_mat = []
    for w, wall in enumerate(deck.walls):
        wall_mat.append(material_index[wall.material])
        if wall.plane is not None:
            kind[w] = WALL_PLANE
            p0[w] = wall.plane.point
            normal[w] = wall.plane.normal
        elif wall.sphere is not None:
            kind[w] = WALL_SPHERE
            p0[w] = wall.sphere.center
            wall_radius[w] = wall.sphere.radius
        else:
            kind[w] = WALL_CYLINDER
            p0[w] = wall.cylinder.center
            normal[w] = wall.cylinder.axis
            wall_radius[w] = wall.cylinder.radius
            length[w] = wall.cylinder.length
        motion[w], vector[w], amplitude[w], param[w] = _wall_motion(wall.motion)
    return dict(wall_kind=kind, wall_motion=motion, wall_p0=p0, wall_normal=normal, wall_radius=wall_radius,
                wall_length=length, wall_v=vector, wall_amp=amplitude, wall_param=param), wall_mat


def _wall_motion(motion):
    """(kind, vector, amplitude, params) in the layout of kernels/layout.py Walls."""
    zero = (0.0, 0.0, 0.0)
    if motion == "fixed":
        return MOTION_FIXED, zero, zero, zero
    if hasattr(motion, "velocity"):
        return MOTION_VELOCITY, motion.velocity, zero, (motion.start, 0.0, 0.0)
    wave = motion.oscillate
    amplitude, frequency = (wave.amplitude, wave.frequency) if wave is not None else (zero, 0.0)
    if hasattr(motion, "servo"):
        return MOTION_SERVO, motion.servo.axis, amplitude, (motion.servo.force, motion.servo.max_speed, frequency)
    return MOTION_OSCILLATE, zero, amplitude, (0.0, 0.0, frequency)


def _groups(deck, ps, driven, drive_vel, f_ext, t_ext):
    names, kinds, members = [], [], []
    for k, group in enumerate(deck.groups):
        idx = select_group(group, ps.position, ps.radius)
        names.append(group.name)
        members.append(idx)
        if group.motion is not None:
            kinds.append(GROUP_PRESCRIBED)
            driven[idx] = True
            drive_vel[idx] = 0.0 if group.motion == "fixed" else np.asarray(group.motion.velocity)
        else:
            kinds.append(GROUP_LOADED)
            f_ext[idx] += np.asarray(group.load.force) / len(idx)
            t_ext[idx] += np.asarray(group.load.torque) / len(idx)
    start = np.zeros(len(members) + 1, np.int64)
    start[1:] = np.cumsum([len(m) for m in members])
    flat = np.concatenate(members).astype(np.int64) if members else np.zeros(0, np.int64)
    ref = np.array([ps.position[m].mean(axis=0) for m in members]).reshape(-1, 3)
    return names, np.array(kinds, np.int64), start, flat, ref


def build_system(deck, general_kernels=False):
    """Return (System, Scene) at t = 0 (bonds formed if formation_time is 0), ready for initialise().

    general_kernels: True runs every kernel in full, skipping nothing; a collection of flag names
    switches only those specialisations off (engine/specialise.py)."""
    ps = build_particles(deck)
    materials = _material_list(deck)
    material_index = {m["name"]: k for k, m in enumerate(materials)}
    n = ps.radius.shape[0]
    density = np.array([m["density"] for m in materials])[ps.material]
    mass = density * (4.0 / 3.0) * math.pi * ps.radius ** 3
    inertia = 0.4 * mass * ps.radius ** 2

    driven = np.zeros(n, np.bool_)
    drive_vel = np.zeros((n, 3))
    f_ext = ps.force.astype(float).copy()
    t_ext = ps.torque.astype(float).copy()
    group_names, group_kind, group_start, group_members, group_ref = _groups(deck, ps, driven, drive_vel,
                                                                            f_ext, t_ext)
    walls, wall_mat = _walls(deck, material_index)
    table, wall_table = interaction_tables(materials, _interaction_laws(deck), ps.material, wall_mat)
    inv_mass = np.where(driven, 0.0, 1.0 / mass)
    inv_inertia = np.where(driven, 0.0, 1.0 / inertia)
    bond_spec = deck.bonds.model_dump() if deck.bonds is not None else None
    bond_limit, bond_particle = bond_time_limit(ps.position, ps.radius, ps.material, inv_mass, inv_inertia,
                                                bond_spec, list(deck.materials), deck.seed)
    dt_info = choose_time_step(deck, rayleigh_time(materials, ps.material, ps.radius), bond_limit, bond_particle)

    vel = ps.velocity.astype(float).copy()
    omega = ps.angular_velocity.astype(float).copy()
    vel[driven] = drive_vel[driven]
    omega[driven] = 0.0
    system = System(
        pos=ps.position.astype(float).copy(), vel=vel, omega=omega, force=np.zeros((n, 3)), torque=np.zeros((n, 3)),
        radius=ps.radius.astype(float).copy(), mass=mass, inv_mass=inv_mass,
        inv_inertia=inv_inertia, mat=ps.material.astype(np.int32), driven=driven,
        drive_vel=drive_vel, f_ext=f_ext, t_ext=t_ext, table=table,
        gravity=np.asarray(deck.gravity, float), wall_table=wall_table, dt=dt_info["dt"],
        skin=SKIN_FRACTION_OF_RADIUS * float(ps.radius.mean()),
        damp_t=deck.particle_damping.translational, damp_r=deck.particle_damping.rotational, **walls)
    system.kernel_flags = scene_flags(deck, system, general=general_kernels)
    dt_info["warnings"] = [issue.format() for issue in deck.unit_warnings] + impact_warnings(
        system, dt_info, list(deck.materials), [w.name for w in deck.walls])
    dt_info["suspect_keys"] = [dotted(issue.key_path) for issue in deck.unit_warnings]
    scene = Scene(wall_names=[w.name for w in deck.walls], group_names=group_names, group_kind=group_kind,
                  group_start=group_start, group_members=group_members, group_ref_pos=group_ref, dt_info=dt_info)
    if bond_spec is not None and bond_spec["formation_time"] == 0.0:
        form_bonds(system, bond_spec, list(deck.materials), deck.seed)
    return system, scene
