"""Numerical stability guards around the stepping kernels (MODEL.md section 6).

- impact_warnings: at setup, how many steps resolve the fastest Hertz impact the deck can start
  with; fewer than MIN_STEPS_PER_CONTACT gives a warning (stderr, run.log, run_info.json).
- check_state: after every jitted chunk, a non-finite value anywhere in the state stops the run
  (exit 3) before the state reaches an output. The kernels themselves stop, within the step, a
  particle whose centre moves or whose surface turns (|w| R dt) more than half the skin.
- explain_instability: adds to an instability message what the bonds say: the most loaded bond
  and how dt compares with their stability limit 2/omega_max, with the key to change.
- nonfinite_is_unstable: a checkpoint that would hold NaN or an infinity is refused by
  io.checkpoint (the previous one stays on disk); this turns the refusal into the exit-3 path.
"""

import contextlib
import math

import numpy as np

from ..io.checkpoint import NonFiniteStateError, check_finite
from ..kernels.bonds import BOND_INTACT, BOND_LOST, BOND_SHEAR, BOND_TENSILE
from ..kernels.hertz import COL_ESTAR
from ..kernels.step import MOTION_OSCILLATE, MOTION_SERVO, MOTION_VELOCITY
from .system import UnstableError

MIN_STEPS_PER_CONTACT = 10
BOND_STATE_NAMES = {BOND_TENSILE: "broken in tension", BOND_SHEAR: "broken in shear", BOND_LOST: "lost"}
# Hertz contact duration of an elastic impact at relative normal speed v (Johnson 1985, Contact
# Mechanics, ch. 11): t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5), 2.868 = 2.9432 (15/16)^(2/5); the
# same closed form as dembond/verify/closed_forms.py (MODEL.md section 3 for m*, R*, E*).
HERTZ_DURATION = 2.868
EXACT_DIAMETER_LIMIT = 2000  # distinct velocities up to which the largest |v_i - v_j| is exact


def hertz_contact_time(m_star, r_star, e_star, speed):
    """t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5); infinite for v = 0."""
    if speed <= 0.0:
        return math.inf
    return HERTZ_DURATION * (m_star ** 2 / (r_star * e_star ** 2 * speed)) ** 0.2


def _velocity_diameter(vel):
    """max |v_i - v_j| over the particles (exact for up to EXACT_DIAMETER_LIMIT distinct
    velocities, else the upper bound 2 max |v_i - c| about the bounding box centre)."""
    if vel.shape[0] < 2:
        return 0.0
    unique = np.unique(vel, axis=0)
    if unique.shape[0] < 2:
        return 0.0
    if unique.shape[0] > EXACT_DIAMETER_LIMIT:
        centre = 0.5 * (unique.min(axis=0) + unique.max(axis=0))
        return 2.0 * float(np.sqrt(np.max(np.sum((unique - centre) ** 2, axis=1))))
    best = 0.0
    for k in range(0, unique.shape[0], 256):
        d = unique[k:k + 256, None, :] - unique[None, :, :]
        best = max(best, float(np.max(np.sum(d * d, axis=2))))
    return math.sqrt(best)


def _wall_speeds(system):
    """Per wall: (steady velocity vector, extra speed bound from oscillation or servo)."""
    steady, extra = [], []
    for w in range(system.wall_kind.shape[0]):
        motion = int(system.wall_motion[w])
        rate = 2.0 * math.pi * float(system.wall_param[w, 2]) * float(np.linalg.norm(system.wall_amp[w]))
        if motion == MOTION_VELOCITY:
            steady.append(np.asarray(system.wall_v[w], float))
            extra.append(0.0)
        elif motion == MOTION_SERVO:
            steady.append(np.zeros(3))
            extra.append(float(system.wall_param[w, 1]) + rate)
        elif motion == MOTION_OSCILLATE:
            steady.append(np.zeros(3))
            extra.append(rate)
        else:
            steady.append(np.zeros(3))
            extra.append(0.0)
    return steady, extra


def fastest_impacts(system, material_names=None, wall_names=None):
    """The most demanding Hertz impacts the initial state can produce, gravity-free.

    Speeds: between particles, the largest |v_i - v_j| of the initial velocities (prescribed
    group velocities included); against wall w, max_i |v_i - u_w| plus the wall's oscillation
    rate 2 pi f |A| or servo max_speed. Spin adds no normal approach speed on a sphere. Speeds
    that gravity, loads or breakage add later are not predicted. The contact time falls with the
    size (t_c ~ R for a given material and speed), so for each material pair (and each material
    against each wall) the pair of its smallest spheres is the most demanding one. Returns a list
    of dicts (kind, what, speed, t_c), one per particle material pair and per material and wall."""
    n = system.n
    names = material_names or [f"material {k}" for k in range(system.table.shape[0])]
    walls = wall_names or [f"wall {w}" for w in range(system.wall_kind.shape[0])]
    smallest = {}
    for m in np.unique(system.mat):
        idx = np.flatnonzero(system.mat == m)
        k = idx[np.argmin(system.radius[idx])]
        smallest[int(m)] = (float(system.radius[k]), float(system.mass[k]), idx.shape[0])
    impacts = []
    v_pp = _velocity_diameter(system.vel) if n > 1 else 0.0
    mats = sorted(smallest)
    for ia, a in enumerate(mats):
        for b in mats[ia:]:
            ra, ma, count = smallest[a]
            rb, mb, _ = smallest[b]
            if v_pp <= 0.0 or (a == b and count < 2):
                continue
            m_star = ma * mb / (ma + mb)
            r_star = ra * rb / (ra + rb)
            t_c = hertz_contact_time(m_star, r_star, float(system.table[a, b, COL_ESTAR]), v_pp)
            what = (f"two spheres of radius {ra:.3g} m ({names[a]})" if a == b else
                    f"spheres of radius {ra:.3g} m ({names[a]}) and {rb:.3g} m ({names[b]})")
            impacts.append(dict(kind="particle-particle", what=what, speed=v_pp, t_c=t_c))
    steady, extra = _wall_speeds(system)
    for w in range(system.wall_kind.shape[0]):
        speed = float(np.sqrt(np.max(np.sum((system.vel - steady[w]) ** 2, axis=1)))) + extra[w] if n else 0.0
        if speed <= 0.0:
            continue
        for a in mats:
            ra, ma, _ = smallest[a]
            r_wall = float(system.wall_radius[w])
            r_star = ra * r_wall / (ra + r_wall) if r_wall > 0.0 else ra  # plane: R* = R
            t_c = hertz_contact_time(ma, r_star, float(system.wall_table[a, w, COL_ESTAR]), speed)
            impacts.append(dict(kind="particle-wall", what=f"a sphere of radius {ra:.3g} m ({names[a]}) and "
                                f"wall '{walls[w]}'", speed=speed, t_c=t_c))
    return impacts


def _round_down(x, digits=3):
    """x rounded down to `digits` significant digits: a suggested limit that is safe as printed."""
    scale = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.floor(x / scale * (1.0 + 1e-12)) * scale


def impact_warnings(system, dt_info, material_names=None, wall_names=None):
    """Warnings for the most demanding particle-particle and particle-wall impact when it is
    resolved by fewer than MIN_STEPS_PER_CONTACT steps of dt (see fastest_impacts)."""
    dt = float(dt_info["dt"])
    warnings = []
    impacts = fastest_impacts(system, material_names, wall_names)
    for kind in ("particle-particle", "particle-wall"):
        group = [i for i in impacts if i["kind"] == kind]
        if not group:
            continue
        worst = min(group, key=lambda i: i["t_c"])
        steps = worst["t_c"] / dt
        if steps >= MIN_STEPS_PER_CONTACT:
            continue
        target = _round_down(worst["t_c"] / MIN_STEPS_PER_CONTACT)
        fix = f"set time.dt <= {target:.3g} s"
        fraction = _round_down(target / dt_info["rayleigh_time"])
        if dt_info.get("dt_source") != "user" and fraction <= 1.0:
            fix += f" or time.rayleigh_fraction <= {fraction:.3g}"
        warnings.append(
            f"{kind} impacts at up to {worst['speed']:.4g} m/s between {worst['what']} last "
            f"t_c = {worst['t_c']:.4g} s (Hertz, Johnson 1985), only {steps:.3g} steps of dt = {dt:.4g} s; "
            f"resolve a contact with at least {MIN_STEPS_PER_CONTACT} steps: {fix}")
    return warnings


def _advice(system):
    return (f"Reduce time.dt (now {system.dt:.4g} s) or time.rayleigh_fraction / time.bond_fraction, or check "
            f"for initial overlaps and excessive velocities or loads.")


def check_state(system):
    """Raise UnstableError when a particle's position, velocity or spin, or any other state array
    (io.checkpoint.check_finite), is not finite: a last guard before outputs (the kernels stop a
    particle whose centre moves, or whose surface turns, more than half the skin in one step)."""
    step = int(system.step[0])
    where = f"simulation became unstable by step {step} (t = {system.time:.6g} s)"
    for name, label in (("pos", "position"), ("vel", "velocity"), ("omega", "angular velocity")):
        bad = ~np.all(np.isfinite(getattr(system, name)), axis=1)
        if bad.any():
            raise UnstableError(f"{where}: particle {int(np.argmax(bad))} has a non-finite {label}. "
                                + _advice(system))
    try:  # every other state array (bond loads, contact springs, ledger): NaN or inf never reaches an output
        check_finite(system.state_arrays())
    except NonFiniteStateError as err:
        raise UnstableError(f"{where}: {err.name}{list(err.index)} = {err.value!r}. " + _advice(system)) from None


def _bond_energy(system):
    """Elastic energy of each bond from its stored loads (MODEL.md section 9); inf where overflowed."""
    rb = system.bond_radius
    area = math.pi * rb ** 2
    polar = 0.5 * math.pi * rb ** 4
    with np.errstate(all="ignore"):
        e = (system.bond_fn ** 2 / (2 * system.bond_kn * area)
             + np.sum(system.bond_fs ** 2, axis=1) / (2 * system.bond_kt * area)
             + system.bond_mn ** 2 / (2 * system.bond_kt * polar)
             + np.sum(system.bond_mb ** 2, axis=1) / (system.bond_kn * polar))
    return np.where(np.isnan(e), np.inf, e)


def explain_instability(message, system, scene, time_section):
    """The instability message plus what the bonds say (nothing to add without bonds): the bond
    holding the most elastic energy (broken or not: a blow-up breaks bonds), how dt compares
    with 2/omega_max, and which key to change."""
    if system.bond_i.shape[0] == 0 or "2/omega_max" in message:
        return message
    parts = [message]
    energy = _bond_energy(system)  # a broken bond keeps the loads it broke with
    b = int(np.argmax(energy))
    if energy[b] > 0.0:
        state = "" if system.bond_state[b] == BOND_INTACT else f", {BOND_STATE_NAMES[int(system.bond_state[b])]}"
        parts.append(f"The most loaded bond is bond {b} (particles {int(system.bond_i[b])} and "
                     f"{int(system.bond_j[b])}, elastic energy {energy[b]:.3g} J{state}).")
    info = scene.dt_info
    limit = info.get("bond_limit")
    if limit:
        auto = min(time_section["rayleigh_fraction"] * info["rayleigh_time"], time_section["bond_fraction"] * limit)
        ratio = system.dt / limit
        if ratio > 1.0:
            parts.append(
                f"dt = {system.dt:.4g} s is {ratio:.3g} times the bonds' stability limit 2/omega_max = {limit:.4g} s "
                f"(stiffest at particle {info.get('bond_limit_particle')}): set time.dt below {limit:.4g} s "
                f"(time.dt: auto takes {auto:.4g} s), or soften bonds.normal_stiffness / shear_stiffness.")
        else:
            parts.append(
                f"dt = {system.dt:.4g} s is {ratio:.3g} of the bonds' stability limit 2/omega_max = {limit:.4g} s, so "
                f"the bonds alone are stable: lower time.bond_fraction (now {time_section['bond_fraction']:g}) and "
                f"time.rayleigh_fraction (now {time_section['rayleigh_fraction']:g}), or check the contacts "
                f"(speeds, overlaps) and loads.")
    return " ".join(parts)


@contextlib.contextmanager
def nonfinite_is_unstable(system):
    """Turn a refused checkpoint (NaN or infinity in the state) into UnstableError (exit 3)."""
    try:
        yield
    except NonFiniteStateError as err:
        raise UnstableError(
            f"simulation became unstable by step {int(system.step[0])} (t = {system.time:.6g} s): the state holds "
            f"{err.value!r} in {err.name}{list(err.index)}; the checkpoint was not written (the previous one is "
            f"kept). " + _advice(system)) from None
