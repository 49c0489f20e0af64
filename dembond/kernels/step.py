"""Velocity Verlet time stepping in jitted chunks (MODEL.md sections 4, 6, 7 and 8).

The canonical state between calls is a full step: x_n, v_n, w_n and the loads F_n, T_n that were
used for the second half kick. A step is: half kick with F_n, drift, (rebuild if the skin is
used up), loads at x_{n+1} from the half-step velocities, damping, half kick with F_{n+1}. Each
half kick is its own addition, so splitting a run into chunks never changes a bit of the result.
"""

import math

import numpy as np
from numba import njit, prange

from .bonds import bond_damping, bond_loads
from .contacts import STATUS_OK, STATUS_REBUILD, STATUS_UNSTABLE, pair_loads, wall_contact, wall_geometry
from .layout import (ENERGY_BOND_DAMPING, ENERGY_CONTACT, ENERGY_DRIVE, ENERGY_LOAD, ENERGY_PARTICLE_DAMPING,
                     FLAG_BONDED_IN_LIST, FLAG_BREAKAGE, FLAG_GRAVITY, FLAG_ROLLING, FLAG_SPIN)

# wall motion kinds (MODEL.md section 7)
MOTION_FIXED = 0
MOTION_VELOCITY = 1
MOTION_OSCILLATE = 2
MOTION_SERVO = 3


def make_blocks(n):
    """Fixed particle blocks for the per-particle passes; depend on N only (bitwise reproducible)."""
    nblocks = max(1, min(256, n // 64))
    return np.linspace(0, n, nblocks + 1).astype(np.int64)


@njit(cache=True, error_model="numpy")
def place_walls(t, dt, W):
    """Wall positions at time t and their velocities over the half step before t (idempotent:
    a servo wall keeps the position and velocity its controller gave it)."""
    t_mid = t - 0.5 * dt
    for w in range(W.motion.shape[0]):
        kind = W.motion[w]
        omega = 2.0 * math.pi * W.param[w, 2]
        wave = math.sin(omega * t)
        rate = omega * math.cos(omega * t_mid)
        moved = max(0.0, t - W.param[w, 0]) if kind == MOTION_VELOCITY else 0.0
        moving = 1.0 if kind == MOTION_VELOCITY and t_mid >= W.param[w, 0] else 0.0
        for d in range(3):
            base_vel = W.servo_vel[w, d] if kind == MOTION_SERVO else W.v[w, d] * moving
            W.pos[w, d] = W.p0[w, d] + W.v[w, d] * moved + W.amp[w, d] * wave
            W.vel[w, d] = base_vel + W.amp[w, d] * rate


@njit(cache=True, error_model="numpy")
def servo_walls(dt, W):
    """Move each servo wall one step along its axis towards its target force.

    The load is the force the particles push back with along the axis, -F_wall . axis; the speed
    is max_speed * clip((target - load) / |target|, -1, 1): full speed while far from the target,
    proportional near it (MODEL.md section 7: hold a target force with a bounded speed)."""
    for w in range(W.motion.shape[0]):
        if W.motion[w] != MOTION_SERVO:
            continue
        target = W.param[w, 0]
        load = -(W.force[w, 0] * W.v[w, 0] + W.force[w, 1] * W.v[w, 1] + W.force[w, 2] * W.v[w, 2])
        scale = abs(target) if target != 0.0 else 1.0
        speed = W.param[w, 1] * min(1.0, max(-1.0, (target - load) / scale))
        for d in range(3):
            W.servo_vel[w, d] = W.v[w, d] * speed
            W.p0[w, d] += W.servo_vel[w, d] * dt


@njit(cache=True, error_model="numpy", parallel=True)
def near_walls(x_ref, radius, skin, every_wall, W):
    """W.near[i, w]: whether wall w may touch particle i before the list is rebuilt. A particle
    moves less than half the skin from x_ref before a rebuild, so a fixed wall farther than
    R_i + skin from x_ref cannot touch it (and its contact spring is already zero); moving walls
    are always tested."""
    near = W.near
    for i in prange(x_ref.shape[0]):
        for w in range(W.kind.shape[0]):
            if every_wall or W.motion[w] != MOTION_FIXED:
                near[i, w] = True
                continue
            delta, _, _ = wall_geometry((x_ref[i, 0], x_ref[i, 1], x_ref[i, 2]), radius[i] + skin, W.kind[w],
                                        (W.pos[w, 0], W.pos[w, 1], W.pos[w, 2]),
                                        (W.normal[w, 0], W.normal[w, 1], W.normal[w, 2]), W.radius[w], W.length[w])
            near[i, w] = delta > 0.0


@njit(cache=True, error_model="numpy")
def _move_walls(step, dt, W):
    servo_walls(dt, W)
    place_walls(step * dt, dt, W)


# Parallel kernels unpack the bundles before their prange loop: numba (0.6x) loses writes made
# through a namedtuple's attributes inside a parallel loop body.


@njit(cache=True, error_model="numpy", inline="always")
def _half_kick(i, dt, vel, omega, force, torque, inv_mass, inv_inertia, driven, drive_vel, spin):
    """Half kick of particle i; a driven particle keeps its prescribed velocity and no spin."""
    if driven[i]:
        for d in range(3):
            vel[i, d] = drive_vel[i, d]
            omega[i, d] = 0.0
        return
    half_dt = 0.5 * dt
    for d in range(3):
        vel[i, d] += force[i, d] * inv_mass[i] * half_dt
    if spin:  # without anything that makes a torque, every spin keeps its value
        for d in range(3):
            omega[i, d] += torque[i, d] * inv_inertia[i] * half_dt


@njit(cache=True, error_model="numpy", inline="always")
def _kick_drift(i, dt, pos, vel, omega, force, torque, inv_mass, inv_inertia, radius, driven, drive_vel, x_ref,
                max_step2, spin):
    """First half kick and drift of particle i; returns (displacement^2 since list build, flag).

    The flag says the step is far too large: the centre, or a point on the surface through the
    spin, moves more than half the skin in one step (or the state became NaN)."""
    _half_kick(i, dt, vel, omega, force, torque, inv_mass, inv_inertia, driven, drive_vel, spin)
    step2 = 0.0
    disp2 = 0.0
    for d in range(3):
        dx = vel[i, d] * dt
        step2 += dx * dx
        pos[i, d] += dx
        r = pos[i, d] - x_ref[i, d]
        disp2 += r * r
    turn2 = (omega[i, 0] ** 2 + omega[i, 1] ** 2 + omega[i, 2] ** 2) * (radius[i] * dt) ** 2
    bad = not (step2 <= max_step2) or not (turn2 <= max_step2)  # also catches NaN
    return disp2, bad


@njit(cache=True, error_model="numpy", parallel=True)
def kick_drift(dt, half_skin, P, K):
    pos, vel, omega, force, torque, radius = P.pos, P.vel, P.omega, P.force, P.torque, P.radius
    inv_mass, inv_inertia, driven, drive_vel, x_ref = P.inv_mass, P.inv_inertia, P.driven, P.drive_vel, P.x_ref
    blocks, blk_max, diag = K.blocks, K.blk_max, K.diag
    spin = K.flags[FLAG_SPIN] != 0
    for b in prange(blocks.shape[0] - 1):
        m = 0.0
        for i in range(blocks[b], blocks[b + 1]):
            disp2, bad = _kick_drift(i, dt, pos, vel, omega, force, torque, inv_mass, inv_inertia, radius,
                                     driven, drive_vel, x_ref, half_skin * half_skin, spin)
            if bad:
                diag[0] = i + 1
            m = max(m, disp2)
        blk_max[b] = m


ZERO6 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, error_model="numpy", inline="always")
def _chunk_sums(i, sum_force, sum_torque, sum_work, rev_start, cross_end, rev, cross_force, cross_torque,
                cross_work, active, ledger, taken):
    """Particle i's loads from a chunked pass (pairs or bonds, kernels/layout.py): its chunk's sums
    plus the crossing entries on it (those with active[p] False skipped; an empty `active`: all
    count). With `ledger`, the pass's work is added to `taken`."""
    every = active.shape[0] == 0
    fx, fy, fz = sum_force[i, 0], sum_force[i, 1], sum_force[i, 2]
    tx, ty, tz = sum_torque[i, 0], sum_torque[i, 1], sum_torque[i, 2]
    if ledger:
        taken += sum_work[i]
    for q in range(rev_start[i], cross_end[i]):
        p = rev[q]
        if not (every or active[p]):
            continue
        fx += cross_force[p, 0]
        fy += cross_force[p, 1]
        fz += cross_force[p, 2]
        tx += cross_torque[p, 0]
        ty += cross_torque[p, 1]
        tz += cross_torque[p, 2]
        if ledger:
            taken += cross_work[p]
    return fx, fy, fz, tx, ty, tz, taken


@njit(cache=True, error_model="numpy", inline="always")
def _finish_particle(i, dt, half_skin, damp_t, damp_r, kick, drift_next, spin, pos, vel, omega, force, torque,
                     radius, inv_mass, inv_inertia, driven, drive_vel, x_ref, f_ext, t_ext, energy, diag):
    """Particle damping of particle i's total load (its bond damping, if any, already added), then
    (kick) its second half kick and (drift_next) the next step's first half kick and drift. Returns
    the displacement^2 since the list was built (0 without drift)."""
    if not driven[i]:
        taken = 0.0
        if damp_t != 0.0:  # Cundall local damping per component (MODEL.md section 8)
            for d in range(3):
                c = damp_t * abs(force[i, d]) * np.sign(vel[i, d])
                force[i, d] -= c
                taken += c * vel[i, d]
        if damp_r != 0.0:
            for d in range(3):
                c = damp_r * abs(torque[i, d]) * np.sign(omega[i, d])
                torque[i, d] -= c
                taken += c * omega[i, d]
        if kick:
            energy[i, ENERGY_PARTICLE_DAMPING] += taken * dt
            if f_ext.shape[0] != 0:
                energy[i, ENERGY_LOAD] += dt * (f_ext[i, 0] * vel[i, 0] + f_ext[i, 1] * vel[i, 1]
                                                + f_ext[i, 2] * vel[i, 2] + t_ext[i, 0] * omega[i, 0]
                                                + t_ext[i, 1] * omega[i, 1] + t_ext[i, 2] * omega[i, 2])
    elif kick:  # the drive holds the velocity against the loads: it does -F.v of work
        energy[i, ENERGY_DRIVE] -= dt * (force[i, 0] * vel[i, 0] + force[i, 1] * vel[i, 1]
                                         + force[i, 2] * vel[i, 2])
    if not kick:
        return 0.0
    _half_kick(i, dt, vel, omega, force, torque, inv_mass, inv_inertia, driven, drive_vel, spin)
    if not drift_next:
        return 0.0
    disp2, bad = _kick_drift(i, dt, pos, vel, omega, force, torque, inv_mass, inv_inertia, radius, driven,
                             drive_vel, x_ref, half_skin * half_skin, spin)
    if bad:
        diag[0] = i + 1
    return disp2


@njit(cache=True, error_model="numpy", parallel=True)
def gather_loads(dt, gravity, kick, finish, drift_next, half_skin, damp_t, damp_r, P, C, B, W, K):
    """Total undamped load on every particle: external, contacts, bonds, walls and gravity; with
    `kick` (the ledger is kept), each particle's share of the work its contacts took out this step.
    With `finish` (no bond damping, which needs every particle's total first), each particle is
    also finished here as finish_step would: one pass over the particles instead of two. Without it
    (bond damping), B.acc and B.ang_acc get each particle's F/m and T/I for the damping pass."""
    pos, vel, omega, force, torque, radius = P.pos, P.vel, P.omega, P.force, P.torque, P.radius
    mass, inv_mass, mat, driven, f_ext, t_ext, energy = P.mass, P.inv_mass, P.mat, P.driven, P.f_ext, P.t_ext, P.energy
    c_sum_f, c_sum_t, c_sum_w, c_rev_start, c_cross_end, c_rev = (C.sum_force, C.sum_torque, C.sum_work, C.rev_start,
                                                                  C.cross_end, C.rev_pair)
    c_cross_f, c_cross_t, c_cross_w, c_touching = C.cross_force, C.cross_torque, C.cross_work, C.touching
    if B is None:  # a scene without bonds: no bond sums (empty arrays of the same kinds)
        b_sum_f, b_sum_t, b_sum_w, b_rev_start, b_cross_end, b_rev = (c_sum_f[:0], c_sum_t[:0], c_sum_w[:0],
                                                                      c_rev_start[:0], c_cross_end[:0], c_rev[:0])
        b_cross_f, b_cross_t, b_cross_w = c_cross_f[:0], c_cross_t[:0], c_cross_w[:0]
        acc, ang_acc = force[:0], torque[:0]
    else:
        b_sum_f, b_sum_t, b_sum_w, b_rev_start, b_cross_end, b_rev = (B.sum_force, B.sum_torque, B.sum_work,
                                                                      B.rev_start, B.cross_end, B.rev_bond)
        b_cross_f, b_cross_t, b_cross_w = B.cross_force, B.cross_torque, B.cross_work
        acc, ang_acc = B.acc, B.ang_acc
    every = C.touching[:0]  # no mask: every bond counts (its crossing entries are written every step)
    listed = c_sum_f.shape[0] != 0
    loaded = f_ext.shape[0] != 0  # applied loads (empty arrays: none)
    bonded = b_sum_f.shape[0] != 0
    damped = bonded and not finish
    gravity_on = K.flags[FLAG_GRAVITY] != 0
    nw = 0
    if W is not None:  # W None (no walls): the wall contacts below are not even compiled
        w_kind, w_pos, w_normal, w_radius, w_length, w_vel = W.kind, W.pos, W.normal, W.radius, W.length, W.vel
        w_table, w_hist, w_hist_normal, w_near = W.table, W.hist, W.hist_normal, W.near
        nw = w_kind.shape[0]
    blocks, blk_wf, blk_wm, diag = K.blocks, K.blk_wf, K.blk_wm, K.diag
    blk_max = K.blk_max  # on its own: unpacked with the four above, numba lost the writes to it
    inv_inertia, drive_vel, x_ref = P.inv_inertia, P.drive_vel, P.x_ref
    spin = K.flags[FLAG_SPIN] != 0
    ledger = kick
    for b in prange(blocks.shape[0] - 1):
        disp2_max = 0.0
        for w in range(nw):
            for d in range(3):
                blk_wf[b, w, d] = 0.0
                blk_wm[b, w, d] = 0.0
        for i in range(blocks[b], blocks[b + 1]):
            fx = fy = fz = tx = ty = tz = taken = 0.0
            if listed:
                fx, fy, fz, tx, ty, tz, taken = _chunk_sums(i, c_sum_f, c_sum_t, c_sum_w, c_rev_start, c_cross_end,
                                                            c_rev, c_cross_f, c_cross_t, c_cross_w, c_touching, ledger,
                                                            0.0)
            bfx = bfy = bfz = btx = bty = btz = 0.0
            if bonded:
                bfx, bfy, bfz, btx, bty, btz, taken = _chunk_sums(i, b_sum_f, b_sum_t, b_sum_w, b_rev_start,
                                                                  b_cross_end, b_rev, b_cross_f, b_cross_t, b_cross_w,
                                                                  every, ledger, taken)
            ex = (f_ext[i, 0], f_ext[i, 1], f_ext[i, 2], t_ext[i, 0], t_ext[i, 1], t_ext[i, 2]) if loaded else ZERO6
            fx += ex[0] + bfx
            fy += ex[1] + bfy
            fz += ex[2] + bfz
            tx += ex[3] + btx
            ty += ex[4] + bty
            tz += ex[5] + btz
            if ledger:
                energy[i, ENERGY_CONTACT] += 0.5 * taken  # each pair's work is shared by its two bodies
            if W is not None:
                for w in range(nw):
                    if not w_near[i, w]:
                        continue
                    f, t, fw, mw, work = wall_contact(i, w, pos, vel, omega, radius, inv_mass, mat, w_kind, w_pos,
                                                      w_normal, w_radius, w_length, w_vel, w_table, w_hist,
                                                      w_hist_normal, dt, diag)
                    if ledger:
                        energy[i, ENERGY_CONTACT] += work
                    fx += f[0]
                    fy += f[1]
                    fz += f[2]
                    tx += t[0]
                    ty += t[1]
                    tz += t[2]
                    for d in range(3):
                        blk_wf[b, w, d] += fw[d]
                        blk_wm[b, w, d] += mw[d]
            if gravity_on and not driven[i]:
                fx += mass[i] * gravity[0]
                fy += mass[i] * gravity[1]
                fz += mass[i] * gravity[2]
            force[i, 0] = fx
            force[i, 1] = fy
            force[i, 2] = fz
            torque[i, 0] = tx
            torque[i, 1] = ty
            torque[i, 2] = tz
            if damped:
                for d in range(3):
                    acc[i, d] = force[i, d] * inv_mass[i]
                    ang_acc[i, d] = torque[i, d] * inv_inertia[i]
            if finish:
                disp2_max = max(disp2_max, _finish_particle(
                    i, dt, half_skin, damp_t, damp_r, kick, drift_next, spin, pos, vel, omega, force, torque, radius,
                    inv_mass, inv_inertia, driven, drive_vel, x_ref, f_ext, t_ext, energy, diag))
        blk_max[b] = disp2_max  # 0 unless finishing with a drift (finish_step writes it otherwise)


@njit(cache=True, error_model="numpy", parallel=True)
def finish_step(dt, half_skin, damp_t, damp_r, kick, drift_next, P, B, K):
    """Add bond damping and particle damping to the loads, then (kick) the second half kick and
    (drift_next) the next step's first half kick and drift. Only scenes with bond damping need this
    pass: the others finish each particle in gather_loads (the bond damping needs every total first).
    With `kick`, the work the bond damping loads on a particle take out of it, -(F_d . v + T_d . w) dt
    at the half-step velocities, goes to its ENERGY_BOND_DAMPING (summed over both bodies, each
    bond's -(f . (v_j - v_i) + m . (w_j - w_i)) dt)."""
    pos, vel, omega, force, torque, radius = P.pos, P.vel, P.omega, P.force, P.torque, P.radius
    inv_mass, inv_inertia, driven, drive_vel, x_ref = P.inv_mass, P.inv_inertia, P.driven, P.drive_vel, P.x_ref
    f_ext, t_ext, energy = P.f_ext, P.t_ext, P.energy
    blocks, blk_max, diag = K.blocks, K.blk_max, K.diag
    spin = K.flags[FLAG_SPIN] != 0
    b_sum_f, b_sum_t, b_rev_start, b_cross_end, b_rev = B.sum_force, B.sum_torque, B.rev_start, B.cross_end, B.rev_bond
    b_cross_f, b_cross_t, no_work = B.cross_force, B.cross_torque, B.cross_work[:0]
    every = np.zeros(0, np.bool_)  # no mask: every bond counts (a broken one's damping is zero)
    bonded = b_sum_f.shape[0] != 0
    for b in prange(blocks.shape[0] - 1):
        m = 0.0
        for i in range(blocks[b], blocks[b + 1]):
            if bonded:
                fx, fy, fz, tx, ty, tz, _ = _chunk_sums(i, b_sum_f, b_sum_t, no_work, b_rev_start, b_cross_end, b_rev,
                                                        b_cross_f, b_cross_t, no_work, every, False, 0.0)
                if kick:
                    energy[i, ENERGY_BOND_DAMPING] -= dt * (fx * vel[i, 0] + fy * vel[i, 1] + fz * vel[i, 2]
                                                            + tx * omega[i, 0] + ty * omega[i, 1] + tz * omega[i, 2])
                force[i, 0] += fx
                force[i, 1] += fy
                force[i, 2] += fz
                torque[i, 0] += tx
                torque[i, 1] += ty
                torque[i, 2] += tz
            m = max(m, _finish_particle(i, dt, half_skin, damp_t, damp_r, kick, drift_next, spin, pos, vel, omega,
                                        force, torque, radius, inv_mass, inv_inertia, driven, drive_vel, x_ref,
                                        f_ext, t_ext, energy, diag))
        blk_max[b] = m


@njit(cache=True, error_model="numpy")
def _sum_blocks(blk, out):
    for w in range(out.shape[0]):
        for d in range(3):
            s = 0.0
            for b in range(blk.shape[0]):
                s += blk[b, w, d]
            out[w, d] = s


@njit(cache=True, error_model="numpy")
def _status(half_skin, K):
    if K.diag[0] != 0 or K.diag[1] != -1:
        return STATUS_UNSTABLE
    m = 0.0
    for b in range(K.blk_max.shape[0]):
        m = max(m, K.blk_max[b])
    if not (m <= half_skin * half_skin):
        return STATUS_REBUILD
    return STATUS_OK


@njit(cache=True, error_model="numpy")
def _loads(dt, step, gravity, damp_t, damp_r, half_skin, kick, drift_next, P, C, B, W, K):
    """Loads at the current positions (half-step velocities), damping, and the kicks."""
    pair_loads(P.pos, P.vel, P.omega, P.radius, P.inv_mass, P.mat, C.row_start, C.nbr, C.chunk_particles,
               C.chunk_pairs, C.hist, C.hist_normal, C.table, dt, C.sum_force, C.sum_torque, C.sum_work,
               C.cross_force, C.cross_torque, C.cross_work, C.touching, K.diag, K.flags[FLAG_ROLLING] != 0)
    bond_damped = False
    if B is not None:  # B None (no bonds): numba compiles this without the bond passes
        if B.i.shape[0] > 0:  # the start of a run (no kick) sees the bonded pairs' contacts only
            bond_loads(dt, step, kick, K.flags[FLAG_BONDED_IN_LIST] == 0, K.flags[FLAG_BREAKAGE] != 0,
                       K.flags[FLAG_ROLLING] != 0, P, B, B.state, C.table, K.diag)
            bond_damped = B.damping[0] != 0.0 or B.damping[1] != 0.0
    gather_loads(dt, gravity, kick, not bond_damped, drift_next, half_skin, damp_t, damp_r, P, C, B, W, K)
    if W is not None:
        _sum_blocks(K.blk_wf, W.force)
        _sum_blocks(K.blk_wm, W.moment)
        if kick:  # a moving wall does work -F_wall . v_wall on the particles
            for w in range(W.force.shape[0]):
                W.work[w] -= dt * (W.force[w, 0] * W.vel[w, 0] + W.force[w, 1] * W.vel[w, 1]
                                   + W.force[w, 2] * W.vel[w, 2])
    if B is not None:
        if bond_damped:
            bond_damping(P.omega, B, B.damping[0], B.damping[1])
            finish_step(dt, half_skin, damp_t, damp_r, kick, drift_next, P, B, K)


@njit(cache=True, error_model="numpy")
def advance(nsteps, mid_step, step, dt, half_skin, gravity, damp_t, damp_r, P, C, B, W, K):
    """Run up to nsteps whole steps. step[0] is the step counter (time = step * dt).

    nsteps = 0 with mid_step=True only computes the loads at the current state (the start of a run).
    Returns (steps completed, status). STATUS_REBUILD returns mid-step, after the drift of step
    step[0]: rebuild the list and call again with mid_step=True. STATUS_UNSTABLE: diag[0] = 1 +
    particle that moved more than half the skin in one step (or became NaN); diag[1], diag[2] =
    a pair (or particle, -1 - wall) that overlaps by more than half a radius.
    """
    done = 0
    if not mid_step:
        step[0] += 1
        if W is not None:
            _move_walls(step[0], dt, W)
        kick_drift(dt, half_skin, P, K)
        status = _status(half_skin, K)
        if status != STATUS_OK:
            return done, status
    while True:
        drift_next = done + 1 < nsteps
        _loads(dt, step[0], gravity, damp_t, damp_r, half_skin, nsteps > 0, drift_next, P, C, B, W, K)
        if nsteps == 0:
            return done, STATUS_OK
        done += 1
        if not drift_next:
            return done, STATUS_OK
        step[0] += 1
        if W is not None:
            _move_walls(step[0], dt, W)
        status = _status(half_skin, K)
        if status != STATUS_OK:
            return done, status
