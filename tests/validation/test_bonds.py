"""Validation of the bonded-particle model (MODEL.md sections 2, 4, 5, 6 and 9) against closed forms.

Every scene is a YAML deck (tests/validation/bond_scenes.py writes it) driven through load_deck /
build_system / System.run, so the tests exercise exactly what a user's run would. Common choices:

* Spheres of radius R = 0.01 m, density 1000 kg/m^3, so m = 4.19e-3 kg and I_p = 2/5 m R^2.
  E = 1e8 Pa keeps the Rayleigh time (1.7e-4 s) far above every bond time step used here.
* Bond stiffnesses S_n = 1e10 N/m^3 and S_t = 4e9 N/m^3 (S_t/S_n = 0.4 makes the four pair
  frequencies distinct), radius_ratio 1 (R_B = R): A = pi R^2, J = pi R^4/2, I = J/2.
* Neighbours sit at the centre distance d = 2R (1 + g) with a small relative gap g, so the Hertz
  contact never acts (delta < 0) while the contact radii (factor 1.1) still bond them. The model's
  lever arms are a = R - delta/2 = d/2 and the bond length is L = d (MODEL.md section 2): every
  closed form below uses these exact values; with L = 2R instead they move by O(g) <= 2e-4.
* Bond damping 0 unless a test says otherwise (the deck default is 0.7/0.1).
* The frame-indifference scenes (section 4) take S_t = S_n and a wider gap; see there.
* Where a check needs a model the engine cannot be switched to (planted errors, projection-only
  carrying, a second-order update), it runs on bond_scenes.BondReplica, a numpy transcription of
  the engine's bond update that test_replica_reproduces_engine holds to the engine's round-off.
* The kernels run on one numba thread here, as engine.threads.choose_threads picks for a run of
  this size: with ~2-30 particles the parallel loops' start-up costs about 15x the work (170 us
  vs 12 us per step on this machine). Results do not depend on the thread count.

These tests found the engine's first bond update objective only to O(dt) (end-of-step normal in
v_n; increments added after the full-step carry); the engine now uses the second-order midpoint
update that the replica calls "midpoint", and the first-order one stays as a negative control.
"""

import math

import numba
import numpy as np
import pytest

from bond_scenes import (
    BondReplica,
    RADIUS,
    S_N,
    S_T,
    Sphere,
    bond_section,
    bonds_section,
    build,
    eigenfrequencies,
    inertia,
    mass,
    period_from_crossings,
    stiffness_matrix,
    superpose_spin,
)
from dembond.verify import scenes as verify_scenes
from dembond.verify.cases.bonds import (  # the scenes and closed forms the verification cases define
    ABOUT_N_KEYS,
    CANT_D,
    FRAME_AMP,
    FRAME_D,
    FRAME_SPP,
    FRAME_TOL,
    PAIR_A,
    PAIR_SIGNAL,
    PERIOD_TOL,
    PERIODS_MEASURED,
    cantilever_deck,
    cantilever_exact,
    cantilever_load,
    frame_frequencies,
    frame_run as _frame_run,
    frame_system,
    pair_dt,
    pair_frame_vibration,
    pair_frequencies,
    pair_mode_spheres,
)
from dembond.verify.cases.convergence import sc_block

M = mass()
I_P = inertia()
AREA, POLAR, BEND = bond_section(RADIUS)  # A, J, I = J/2


@pytest.fixture(autouse=True, scope="module")
def _one_numba_thread():
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(before)


# =============================================================================================
# 1. Free vibration of two bonded equal spheres
# =============================================================================================

# The pair's closed-form periods, its scene and the period measurement are the verification case
# bond-pair-periods (dembond/verify/cases/bonds.py), run by test_verify_cases.py; here the
# negative controls of that measurement.

@pytest.mark.parametrize("mode, mutation", [("shear", "no_wxr"), ("shear", "no_shear_moment"),
                                            ("bending", "bending_J")])
def test_pair_checks_detect_planted_errors(tmp_path, mode, mutation):
    """Negative control for the verification case bond-pair-periods: the same measurement on the numpy
    replica of the bond update (bond_scenes.BondReplica, checked against the engine in
    test_replica_reproduces_engine) with one known error planted must miss the closed form by
    far more than the 0.5 % tolerance.

    no_wxr: centre velocities only (MODEL.md section 2 calls this a bug): omega_shear^2 = 2 S_t A/m
    instead of 7 S_t A/m, the period 1.87 x too long. no_shear_moment: the spins never feel the
    shear force, same 2 S_t A/m. bending_J: k_b = S_n J: omega_bend sqrt(2) too high.
    """
    omega = pair_frequencies()[mode]
    system, _ = build(tmp_path, pair_mode_spheres(mode), bonds=bonds_section(), dt=pair_dt(), name=mode)
    replica = BondReplica.from_system(system, mutations={mutation})
    signal, _ = PAIR_SIGNAL[mode]
    nsteps = int(math.ceil(PERIODS_MEASURED * 2.0 * math.pi / omega / replica.dt * 1.5))
    t, y = [], []
    for _ in range(nsteps):
        replica.run(1)
        t.append(replica.time)
        y.append(float(signal(replica)))
    period, _ = period_from_crossings(t, y)
    miss = period * omega / (2.0 * math.pi) - 1.0
    assert abs(miss) > 20 * PERIOD_TOL, f"{mutation}: the period misses the closed form by only {miss:+.2e}"


# =============================================================================================
# 2. Cantilever of N bonds under a static tip load
# =============================================================================================

# The cantilever's static tip response (closed_forms.cantilever_exact) is the verification case
# bond-cantilever-5 / -10; here the formula against the model's springs and the damping bias.

BIAS_TOL = 0.001                      # "damping must not bias statics": 0.1 %


def build_cantilever(tmp_path, n, load, p, particle_damping=(0.7, 0.7), bond_fraction=None):
    return verify_scenes.build(cantilever_deck(n, load, p, particle_damping, bond_fraction), tmp_path)


@pytest.mark.parametrize("n", [5, 10])
def test_cantilever_formula_matches_the_model_springs(tmp_path, n):
    """cantilever_exact() against the model itself, without time stepping: the linear stiffness of
    the clamped chain, built by finite differences of the engine's own bond loads
    (stiffness_matrix), solved for the three tip loads, gives the closed forms to 1e-6. This is
    the brief's request to check the formula against MODEL.md's springs (it agrees)."""
    spheres = [Sphere((k * CANT_D, 0.0, 0.0)) for k in range(n + 1)]
    system, _ = build(tmp_path, spheres, bonds=bonds_section(), groups=("{name: root, ids: [0], motion: fixed}",),
                      dt=1e-7, name=f"chain-{n}")
    k = stiffness_matrix(system)
    free = np.arange(6, 6 * (n + 1))
    kf = k[np.ix_(free, free)]
    tip = 6 * (n - 1)           # first free dof of the tip sphere
    for load, dof, answers in (("bending", 1, {"w": 1, "phi": 5}), ("axial", 0, {"u": 0}), ("twist", 3, {"phi": 3})):
        f = np.zeros(free.shape[0])
        f[tip + dof] = 1.0
        u = np.linalg.solve(kf, f)
        exact = cantilever_exact(n, 1.0, load)
        for key, offset in answers.items():
            assert u[tip + offset] == pytest.approx(exact[key], rel=1e-6), f"N={n} {load} {key}"


@pytest.mark.parametrize("n", [5, pytest.param(10, marks=pytest.mark.slow)])
def test_cantilever_bond_damping_does_not_bias_statics(tmp_path, n):
    """With the default bond damping alone (0.7 / 0.1, no particle damping) the cantilever must
    settle to the exact static deflection of cantilever_exact() within 0.1 %: the damping is
    proportional to the pair's unbalanced load and vanishes at equilibrium (MODEL.md section 4).
    (A damping of the stored force itself would settle several per cent away.)

    The bond damping acts on the relative motion of bonded neighbours, which is small in the
    cantilever's fundamental mode, so the decay is slow: about 1.3 % of the amplitude per period
    for N = 5 and 0.4 % for N = 10 (measured; omega_1 = 791 and 218 rad/s). The deck therefore
    takes bond_fraction 0.9 (dt = 0.9 x 2/omega_max, still below the bound's stability limit, and
    the static state does not depend on dt): N = 5 needs ~250 000 steps for a residual
    oscillation below 0.03 %, N = 10 about 2.5 million (slow).
    """
    load = "bending"
    p = cantilever_load(n, load)
    exact = cantilever_exact(n, p, load)["w"]
    system, _ = build_cantilever(tmp_path, n, load, p, particle_damping=None, bond_fraction=0.9)
    assert system.bond_damping.tolist() == [0.7, 0.1]
    y0 = system.pos[n, 1]
    nsteps = {5: 300000, 10: 3000000}[n]
    system.run(nsteps - 10000)
    tail = []
    for _ in range(100):
        system.run(100)
        tail.append(system.pos[n, 1] - y0)
    tail = np.array(tail) / exact - 1.0
    assert np.abs(tail).max() < BIAS_TOL, (
        f"N={n}: with the default bond damping the tip settles at w/w_exact - 1 in "
        f"[{tail.min():+.2e}, {tail.max():+.2e}] over the last 10000 steps (tolerance {BIAS_TOL})")


DECAY_TOL = 0.002           # relative, on the median ratio of successive load peaks (measured: 1e-4)
DECAY_HALF_CYCLES = 8


def load_peaks(system, mode, nsteps):
    """The successive extrema of the mode's stored load (PAIR_SIGNAL), as absolute values."""
    signal, _ = PAIR_SIGNAL[mode]
    y = []
    for _ in range(nsteps):
        system.run(1)
        y.append(float(signal(system)))
    y = np.array(y)
    turning = np.flatnonzero((np.abs(y[1:-1]) >= np.abs(y[:-2])) & (np.abs(y[1:-1]) > np.abs(y[2:]))) + 1
    return np.abs(y[turning])


@pytest.mark.parametrize("mode, damping", [("axial", (0.3, 0.0)), ("twist", (0.3, 0.0)), ("bending", (0.0, 0.3))])
def test_pair_bond_damping_decays_as_local_non_viscous_damping(tmp_path, mode, damping):
    """The bond damping of MODEL.md section 4 on a free equal-sphere pair vibrating in one mode.

    For the antisymmetric axial, twist and bending modes (pair_mode_spheres) the pair's unbalanced
    load is the bond's own load on j: f = m* (F_j/m - F_i/m) = F_j with m* = m/2 and F_i = -F_j
    (likewise t = T_j with I* = I_p/2). The relative coordinate q then obeys
    q'' = -omega^2 (q + alpha |q| sign(q')): Cundall's local damping of one degree of freedom
    (alpha_n for the axial force and the twisting moment, alpha_t for the bending moment). Moving
    away from q = 0 the spring is stiffened by (1 + alpha), moving back softened by (1 - alpha), so
    energy conservation in each quarter gives successive amplitudes in the ratio
    sqrt((1 - alpha) / (1 + alpha)) per half cycle: 0.7338 at alpha = 0.3. Measured: the median
    ratio of successive peaks of the stored load over 8 half cycles, dt = T_shear/200, within 0.2 %
    (it comes within 1e-4).
    Fails with the unbalanced torque taken as T/m instead of T/I (twist and bending nearly undamped)
    and with F/I instead of F/m (axial), both checked. It cannot tell damping of the unbalanced load
    from damping of the stored bond force: in this scene the two are the same load (the cantilever's
    bias test above separates them)."""
    alpha = damping[0] if mode in ("axial", "twist") else damping[1]
    omega = pair_frequencies()[mode]
    system, _ = build(tmp_path, pair_mode_spheres(mode), bonds=bonds_section(damping=damping), dt=pair_dt(),
                      name=f"damped-{mode}")
    nsteps = int(math.ceil((DECAY_HALF_CYCLES + 1) * math.pi / omega / system.dt))
    peaks = load_peaks(system, mode, nsteps)
    assert peaks.shape[0] >= DECAY_HALF_CYCLES, f"{mode}: only {peaks.shape[0]} peaks"
    ratio = float(np.median(peaks[1:] / peaks[:-1]))
    expected = math.sqrt((1.0 - alpha) / (1.0 + alpha))
    assert abs(ratio / expected - 1.0) < DECAY_TOL, (
        f"{mode}: successive peaks in the ratio {ratio:.4f}, local non-viscous damping gives {expected:.4f}")


# =============================================================================================
# 3. Breakage thresholds
# =============================================================================================

STRENGTH = 2.0e5 + 37.0     # Pa; the offset keeps the threshold off an exact multiple of a step
TINY_STRENGTH = 1.0         # Pa: a criterion that must never be triggered
BREAK_DT = 1.0e-6
BREAK_SPEED = 0.02          # m/s, prescribed-velocity group


def sigma_tau(system, b=0):
    """The criterion of MODEL.md section 4 evaluated by the test from the stored elastic state:
    sigma = -F_n/A + 2 |M_b| R_B / J,  tau = |F_s|/A + |M_n| R_B / J."""
    rb = system.bond_radius[b]
    area, polar = math.pi * rb ** 2, 0.5 * math.pi * rb ** 4
    sigma = -system.bond_fn[b] / area + 2.0 * np.linalg.norm(system.bond_mb[b]) * rb / polar
    tau = np.linalg.norm(system.bond_fs[b]) / area + abs(system.bond_mn[b]) * rb / polar
    return float(sigma), float(tau)


def run_until_break(system, max_steps):
    """Step by step; the criterion values after every step (the stored loads are kept at the values
    that broke the bond). Returns (sigma, tau) lists, one entry per completed step."""
    history = []
    for _ in range(max_steps):
        system.run(1)
        history.append(sigma_tau(system))
        if system.bond_state[0] != 0:
            break
    return history


def driven_pair(tmp_path, velocity, sigma_max, tau_max, name):
    """Sphere 0 clamped, sphere 1 moved at a constant velocity (a prescribed group: no rotation)."""
    spheres = [Sphere((0.0, 0.0, 0.0)), Sphere((CANT_D, 0.0, 0.0))]
    groups = ["{name: anchor, ids: [0], motion: fixed}",
              "{name: puller, ids: [1], motion: {velocity: [%r, %r, %r]}}" % tuple(velocity)]
    return build(tmp_path, spheres, bonds=bonds_section(normal_strength=sigma_max, shear_strength=tau_max),
                 groups=groups, dt=BREAK_DT, name=name)[0]


def test_break_pure_tension(tmp_path):
    """Prescribed separation v: dF_n = -v S_n A dt per step (MODEL.md section 4), so after n steps
    sigma = n v S_n dt exactly (F_s = M_b = M_n = 0, so tau = 0). Expected: tensile break (state 1)
    at the first step with n v S_n dt >= sigma_max, i.e. n* = ceil(sigma_max / (v S_n dt)) =
    ceil(1000.185) = 1001, with the recorded sigma in [sigma_max, sigma_max + one increment
    (200 Pa)). tau_max = 1 Pa here: pure tension must never register shear."""
    system = driven_pair(tmp_path, (BREAK_SPEED, 0.0, 0.0), STRENGTH, TINY_STRENGTH, "tension")
    increment = BREAK_SPEED * S_N * BREAK_DT
    expected_step = math.ceil(STRENGTH / increment)
    history = run_until_break(system, 2 * expected_step)
    assert system.bond_state[0] == 1, f"state {system.bond_state[0]} (1 = tensile expected)"
    step = int(system.bond_event_step[0])
    assert abs(step - expected_step) <= 1, f"broke at step {step}, criterion predicts {expected_step}"
    assert history[-2][0] < STRENGTH <= history[-1][0] < STRENGTH + increment * (1 + 1e-9)
    assert system.bond_event_sigma[0] == pytest.approx(history[-1][0], rel=1e-12)
    assert history[-1][1] == 0.0


def test_break_pure_shear(tmp_path):
    """Prescribed transverse motion v (no rotation: a prescribed group): the contact points move
    apart tangentially at v cos(theta), dF_s = -v_t S_t A dt, so tau = |F_s|/A = n v S_t dt up to
    O(theta^2) = 1.6e-6 at the break (theta = y/L = 2.5e-3). Expected: shear break (state 2) at
    n* = ceil(tau_max / (v S_t dt)) = 2501 (+-1), the recorded tau within one increment (80 Pa) of
    tau_max. The geometric tension meanwhile, sigma = S_n L theta^2 / 2 ~ 600 Pa, stays far
    below sigma_max = tau_max: the mode is shear."""
    system = driven_pair(tmp_path, (0.0, BREAK_SPEED, 0.0), STRENGTH, STRENGTH, "shear")
    increment = BREAK_SPEED * S_T * BREAK_DT
    expected_step = math.ceil(STRENGTH / increment)
    history = run_until_break(system, 2 * expected_step)
    assert system.bond_state[0] == 2, f"state {system.bond_state[0]} (2 = shear expected)"
    step = int(system.bond_event_step[0])
    assert abs(step - expected_step) <= 1, f"broke at step {step}, criterion predicts {expected_step}"
    assert history[-2][1] < STRENGTH <= history[-1][1] < STRENGTH + 1.001 * increment
    assert system.bond_event_tau[0] == pytest.approx(history[-1][1], rel=1e-12)
    assert history[-1][0] < 0.01 * STRENGTH


def spinning_pair(tmp_path, axis, rate, sigma_max, tau_max, dt, name):
    """A free pair with antisymmetric spins -rate, +rate about `axis` (z: bending, x: twist)."""
    w = np.zeros(3)
    w["xyz".index(axis)] = rate
    spheres = [Sphere((-PAIR_A, 0.0, 0.0), angular_velocity=tuple(-w)),
               Sphere((PAIR_A, 0.0, 0.0), angular_velocity=tuple(w))]
    return build(tmp_path, spheres, bonds=bonds_section(normal_strength=sigma_max, shear_strength=tau_max),
                 dt=dt, name=name)[0]


@pytest.mark.parametrize("mode", ["bending", "twist"])
@pytest.mark.parametrize("peak", [1.5, 0.98])
def test_break_pure_bending_and_twist(tmp_path, mode, peak):
    """Moments cannot be prescribed, so the free pair of test 1 is spun antisymmetrically
    (w_j = -w_i = w0 about z for bending, about x for twist) and left to load its own bond.

    Closed form (pair_frequencies): the relative rotation is 2 theta(t) = 2 (w0/Omega) sin(Omega t),
    bending: M_b = -k_b 2 theta, sigma(t) = 2 |M_b| R_B/J = 4 k_b (w0/Omega) (R_B/J) |sin Omega t|;
    twist:   M_n = -k_tw 2 theta, tau(t) = |M_n| R_B/J. Everything else stays exactly 0, so the
    other criterion is 0 (its strength is set to 1 Pa to prove it). w0 is chosen so that the peak
    is `peak` x strength. peak 1.5: break in the right mode (bending -> tensile 1, twist -> shear 2)
    at t* = asin(1/1.5)/Omega, predicted step ceil(t*/dt) +- 1 (dt = T/2000: the Verlet phase
    error is 4e-7), the stored value at the break within one increment of the strength. peak 0.98:
    no break over 1.5 periods.
    A wrong J or I moves sigma by 2x and the break time by far more than a step.
    """
    omega = pair_frequencies()[mode]
    dt = 2.0 * math.pi / omega / 2000
    if mode == "bending":
        per_rate = 4.0 * S_N * BEND / omega * RADIUS / POLAR      # sigma peak per unit w0
        axis, sigma_max, tau_max, state, index = "z", STRENGTH, TINY_STRENGTH, 1, 0
    else:
        per_rate = 2.0 * S_T * POLAR / omega * RADIUS / POLAR     # tau peak per unit w0
        axis, sigma_max, tau_max, state, index = "x", TINY_STRENGTH, STRENGTH, 2, 1
    w0 = peak * STRENGTH / per_rate
    system = spinning_pair(tmp_path, axis, w0, sigma_max, tau_max, dt, f"{mode}-{peak}")
    history = run_until_break(system, 3000)
    if peak < 1.0:
        assert system.bond_state[0] == 0, f"{mode}: broke at a peak of {peak} x strength"
        reached = max(h[index] for h in history)
        assert reached == pytest.approx(peak * STRENGTH, rel=1e-3), "the load did not reach the closed-form peak"
        return
    assert system.bond_state[0] == state, f"{mode}: state {system.bond_state[0]}, expected {state}"
    t_star = math.asin(1.0 / peak) / omega
    expected_step = math.ceil(t_star / dt)
    step = int(system.bond_event_step[0])
    assert abs(step - expected_step) <= 1, f"{mode}: broke at step {step}, closed form predicts {expected_step}"
    before, at = history[-2][index], history[-1][index]
    assert before < STRENGTH <= at <= STRENGTH + 1.01 * (at - before)
    assert history[-1][1 - index] == 0.0


def test_pure_compression_breaks_nothing(tmp_path):
    """Prescribed approach: F_n = +n v S_n A dt > 0 and no moments, so sigma = -F_n/A < 0 and
    tau = 0 for ever: with both strengths 1 Pa the bond must survive a compression of 1e-3 L
    (1000 steps; the Hertz contact also engages, which does not matter for the bond). The same
    pair pulled apart instead breaks (tensile) at step 1."""
    system = driven_pair(tmp_path, (-BREAK_SPEED, 0.0, 0.0), TINY_STRENGTH, TINY_STRENGTH, "compression")
    system.run(1000)
    assert system.bond_state[0] == 0
    assert system.bond_fn[0] == pytest.approx(1000 * BREAK_SPEED * S_N * AREA * BREAK_DT, rel=1e-9)
    sigma, tau = sigma_tau(system)
    assert sigma < 0 and tau == 0.0
    pulled = driven_pair(tmp_path, (BREAK_SPEED, 0.0, 0.0), TINY_STRENGTH, TINY_STRENGTH, "pulled")
    pulled.run(1)
    assert pulled.bond_state[0] == 1 and pulled.bond_event_step[0] == 1


# =============================================================================================
# 4. Frame indifference (MODEL.md section 5)
# =============================================================================================
#
# A rest run and the same run superposed on a slow rigid spin are compared in the co-rotating
# frame, side by side (compare_in_lockstep), every FRAME_EVERY steps; a deviation is measured
# against the rest run's amplitude of the same kind (lengths, forces, moments, spins). What the
# exact (objective) physics allows, from the linearised equations in the rotating frame
# (M q'' + G q' + K q = f_centrifugal, G the Coriolis terms: 2 m Omega x for translations and
# I_p Omega x for the spins, whose angular momentum is inertial; solved exactly offline):
#   * spin ACROSS the bond: Coriolis mixes modes of different frequency, a bounded O(Omega/omega)
#     effect (0.12 % at Omega/omega_min = 2e-4 for the pair, 0.3 % for the tetrahedron), plus a
#     centrifugal stretch ~ 2 (Omega/omega_axial)^2 d/2, here 5e-5 of the amplitude. Vectors in the
#     co-rotating frame are compared.
#   * spin ABOUT the bond: the two transverse polarisations of each mode are degenerate and the
#     Coriolis terms split them (forward/backward whirl): the vibration pattern itself precesses
#     relative to the co-rotating frame, a real effect of order one after a revolution, while
#     every magnitude (|F_s|, |M_b|, |(w_i + w_j)/2 - Omega|, |(w_j - w_i)/2|, F_n, M_n, d) is
#     preserved to O(Omega/omega). So magnitudes are compared there.
# S_t = S_n in these scenes: it separates the Coriolis-coupled pairs (twist/bending, shear/axial),
# which keeps the physical floor small; the vibration (all six pair modes, amplitudes 1e-5 m and
# 1e-3 rad) stays linear and clear of the 4e-5 m gap.
#
# FINDING (engine): the bond update is objective only to first order in dt: rest and spun runs
# separate by ~ (revolutions) x (omega dt) instead of staying within the physical floor.
#  (a) dF_n = -v_n S_n A dt with v_n = v_rel . n taken with the END-of-step normal (bonds.py,
#      `v_n = dot(v_rel, nv)` before `f_n = fn[b] - v_n * kn[b] * area * dt`): for a pair turning by
#      theta = Omega dt per step, (x_j - x_i)_{n+1} - (x_j - x_i)_n projected on n_{n+1} exceeds the
#      true change of length by d (1 - cos theta) ~ d theta^2 / 2, always as a stretch. A rigidly
#      rotating pair therefore contracts by pi d Omega dt per revolution (measured: 3.80e-6 m in
#      half a revolution at Omega = 27 rad/s, dt = 4.57e-6 s, d = 0.02002 m; pi d Omega dt / 2 =
#      3.88e-6 m; halving dt halves it) while its stored F_n keeps the centripetal tension.
#      Projecting on the mid-step normal (n_old + n)/|n_old + n| makes the increment
#      |d_{n+1}| - |d_n| (times cos(theta/2)): no drift.
#  (b) F_s and M_b are carried by the full step's rotation (n_old -> n, mean spin dt) and THEN
#      incremented by -v_t S_t A dt, -w_t S_n J/2 dt from half-step velocities expressed in the
#      end-of-step frame: the increment lags the carried vector by half the step's rotation. In a
#      spin about the bond this is a circulatory term: the vibration's phase drifts by ~ Omega t x
#      omega dt and its amplitude grows (S_t = 0.4 S_n, 30 steps per period, half a revolution:
#      |M_b| +0.6 %, |F_s| +2.2 %, and a 10 % / 21 % deviation from the rest run; with dt/2 and
#      dt/4 the deviation halves each time, the growth drops 4x). Carrying half-way, adding the
#      increment (projected on the mid-step plane), then carrying the other half is second-order.
#      (kernels/contacts.py updates the Hertz tangential spring in the same carry-then-add order.)
# The numpy replica (bond_scenes.BondReplica) reproduces the engine to round-off with the
# engine's update, and with that second-order "midpoint" update passes the same criteria at the
# same dt (test_frame_criterion_discriminates, test_rigid_rotation_criterion_is_attainable);
# the projection-only carrying fails them.

FRAME_S_T = S_N
CLUSTER_KEYS = ("length", "F_n", "M_n", "|F_s|", "|M_b|", "spin'")


def tetrahedron(d=FRAME_D):
    """Regular tetrahedron of edge d centred at the origin (every pair bonded: 6 bonds)."""
    return np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) * d / (2.0 * math.sqrt(2.0))


def tetrahedron_frame_vibration(omega_scale):
    """The two non-degenerate modes of the regular tetrahedron: breathing (A1, radial
    velocities) and the radial-spin mode (A2: every sphere spinning about its own radius, which
    twists and shears every bond). By symmetry each is an eigenmode on its own, and neither
    shares a frequency with a Coriolis partner, so the spun run must stay close to the rest run
    (the degenerate E and T modes would precess like the pair's transverse modes)."""
    pos = tetrahedron()
    radial = pos / np.linalg.norm(pos, axis=1, keepdims=True)
    return pos, 0.5 * FRAME_AMP * omega_scale * radial, 0.5 * FRAME_AMP / RADIUS * omega_scale * radial


def frame_engine(tmp_path, pos, vel, omega, dt, name):
    return frame_system(tmp_path, pos, vel, omega, dt, name)


def frame_run(tmp_path, pos, vel, omega, axis, ratio, omega_min, omega_max, keys, variant=None, revolutions=2.0,
              name="frame"):
    """The verification cases' rest-vs-spun comparison, on the engine or on a replica variant."""
    wrap = None if variant is None else (lambda system: BondReplica.from_system(system, update=variant))
    return _frame_run(tmp_path, pos, vel, omega, axis, ratio, omega_min, omega_max, keys, wrap=wrap,
                      revolutions=revolutions, name=name)


def _frame_message(dev, done, nsteps, revs):
    worst = max(dev, key=dev.get)
    table = ", ".join(f"{k} {v:.2%}" for k, v in dev.items())
    return (f"co-rotating deviation {dev[worst]:.2%} ({worst}) vs tolerance {FRAME_TOL:.0%} after {done} of "
            f"{nsteps} steps ({revs:.2f} rev): {table}")


# The pair spinning about and across its bond are the verification cases bond-frame-about and
# bond-frame-across (dembond/verify/cases/bonds.py, run by test_verify_cases.py).


def tetrahedron_frequencies(tmp_path):
    system = frame_engine(tmp_path, tetrahedron(), np.zeros((4, 3)), np.zeros((4, 3)), 1e-7, "tet-k")
    freqs = eigenfrequencies(stiffness_matrix(system), system.mass, 0.4 * system.mass * system.radius ** 2)
    vib = freqs[freqs > 1e-3 * freqs.max()]
    assert vib.shape[0] == 18, "a free tetrahedron has 24 - 6 vibration modes"
    return vib.min(), vib.max()


@pytest.mark.slow
def test_frame_indifference_tetrahedron(tmp_path):
    """Four spheres in a regular tetrahedron (6 bonds, 3 per sphere) vibrating in its A1 and A2
    modes (tetrahedron_frame_vibration), rest vs superposed on a rigid spin about the generic axis
    (1, 2, 3)/sqrt(14) (the tetrahedron's inertia is isotropic, so any axis is a steady spin),
    Omega = 2e-4 omega_min, 2 revolutions: the six bond lengths, F_n, M_n, |F_s|, |M_b| and every
    sphere's co-rotating spin within 1 % of their amplitudes (physical floor ~0.3 %; the numpy
    replica with the second-order update passes exactly this run at 0.68 %, in M_n)."""
    omega_min, omega_max = tetrahedron_frequencies(tmp_path)
    pos, vel, omega = tetrahedron_frame_vibration(omega_min)
    dev, done, nsteps, revs = frame_run(tmp_path, pos, vel, omega, (1.0, 2.0, 3.0), 2e-4, omega_min, omega_max,
                                        CLUSTER_KEYS, name="tet")
    assert max(dev.values()) <= FRAME_TOL and done == nsteps, _frame_message(dev, done, nsteps, revs)


def test_replica_reproduces_engine(tmp_path):
    """The numpy replica used for the negative controls, with the engine's update, must follow
    the engine to round-off: a vibrating pair and the vibrating tetrahedron, both on a rigid spin
    (0.005 omega_min) about a generic axis (every term of the update active), 2000 steps:
    positions, velocities, spins and stored loads agree to 1e-10 of their ranges. (The replica
    has no contacts: the spin is slow enough that the engine's contraction, finding (a), does not
    close the gap within the run.)"""
    f = frame_frequencies()
    dt = 2.0 * math.pi / max(f.values()) / FRAME_SPP
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for name, (pos, vel, omega) in (("pair", pair_frame_vibration()),
                                    ("tet", tetrahedron_frame_vibration(min(f.values())))):
        vel, omega = superpose_spin(pos, vel, omega, axis, 0.005 * min(f.values()))
        engine = frame_engine(tmp_path, pos, vel, omega, dt, f"replica-{name}")
        replica = BondReplica.from_system(engine)
        engine.run(2000)
        replica.run(2000)
        for field in ("pos", "vel", "omega", "bond_fn", "bond_fs", "bond_mn", "bond_mb"):
            a, b = np.asarray(getattr(engine, field)), np.asarray(getattr(replica, field))
            assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max(), f"{name}: {field} differs"


@pytest.mark.parametrize("variant, passes", [pytest.param("midpoint", True, marks=pytest.mark.slow),
                                             ("projection", False), ("first_order", False)])
def test_frame_criterion_discriminates(tmp_path, variant, passes):
    """The frame-indifference criterion of the verification case bond-frame-about, run on
    the numpy replica (rest and spun run of the same variant) at a 5x faster spin (Omega = 5e-3
    omega_min) for one revolution to keep numpy's cost down:
      midpoint   (second-order objective update)            must pass: measured 0.36 % (|M_b|);
      projection (stored vectors only projected, not rotated) must fail: 3.0 % in |F_s| at 0.32 rev;
      engine     (the engine's update)                       fails: 4.4 % in |sym| at 0.21 rev.
    This is the negative control the brief asks for: a version that does not rotate the stored
    vectors with the pair fails the test."""
    f = frame_frequencies()
    pos, vel, omega = pair_frame_vibration()
    dev, done, nsteps, revs = frame_run(tmp_path, pos, vel, omega, (1.0, 0.0, 0.0), 5e-3, min(f.values()),
                                        max(f.values()), ABOUT_N_KEYS, variant=variant, revolutions=1.0,
                                        name=variant)
    ok = max(dev.values()) <= FRAME_TOL and done == nsteps
    assert ok == passes, f"{variant}: " + _frame_message(dev, done, nsteps, revs)


# ---- rigid motion ------------------------------------------------------------------------------

RIGID_GAP = 2.0e-2          # wide enough that the engine's contraction does not close it in 1 rev


def rigid_tetrahedron(rate, axis=(1.0, 2.0, 3.0), drift=(0.3, -0.2, 0.1)):
    pos = tetrahedron(2.0 * RADIUS * (1.0 + RIGID_GAP))
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    vel, omega = superpose_spin(pos, np.tile(np.asarray(drift, float), (4, 1)), np.zeros((4, 3)), axis, rate)
    return pos, vel, omega


def rigid_loads(sim, nsteps, chunk=20):
    worst_f = worst_m = 0.0
    for _ in range(nsteps // chunk):
        sim.run(chunk)
        worst_f = max(worst_f, np.abs(sim.bond_fn).max(), np.linalg.norm(sim.bond_fs, axis=1).max())
        worst_m = max(worst_m, np.abs(sim.bond_mn).max(), np.linalg.norm(sim.bond_mb, axis=1).max())
    return worst_f, worst_m


def test_rigid_motion_breaks_nothing_and_loads_stay_small(tmp_path):
    """A bonded tetrahedron in pure rigid motion (translation 0.37 m/s plus a spin of 0.02
    omega_min = 708 rad/s about a generic axis through its centre, one revolution, dt auto) must
    break nothing and its bonds may only carry what the rigid rotation needs: the centripetal
    force F_c = m Omega^2 r_c (r_c the circumradius) per sphere, supplied by three bonds (static
    tension F_c / (3 cos 35.26 deg) = 0.41 F_c, up to twice that since the bonds start unloaded).
    Asserted: every |F_n|, |F_s| <= 2 F_c, every moment <= F_c R, no break with both strengths at
    20 F_c / A (measured: 0.88 F_c and 0.17 F_c R). Without the w x r terms the contact points
    of a rotating pair appear to slide at Omega d and the shear force grows by k_s Omega d dt per
    step: the replica with that error
    (mutation no_wxr) exceeds 10 F_c within the revolution (asserted as the negative control;
    measured 36 F_c)."""
    omega_min, _ = tetrahedron_frequencies(tmp_path)
    rate = 0.02 * omega_min
    pos, vel, omega = rigid_tetrahedron(rate)
    f_c = M * rate ** 2 * np.linalg.norm(pos[0])
    strength = 20.0 * f_c / AREA
    spheres = [Sphere(tuple(pos[k]), velocity=tuple(vel[k]), angular_velocity=tuple(omega[k])) for k in range(4)]
    system, _ = build(tmp_path, spheres, bonds=bonds_section(s_t=FRAME_S_T, normal_strength=strength,
                                                             shear_strength=strength), name="rigid")
    nsteps = int(2.0 * math.pi / (rate * system.dt))
    replica = BondReplica.from_system(system, mutations={"no_wxr"})
    worst_f, worst_m = rigid_loads(system, nsteps)
    assert np.all(system.bond_state == 0), f"bonds broke in rigid motion: states {system.bond_state}"
    assert worst_f <= 2.0 * f_c, f"bond force {worst_f:.3e} N > 2 F_c = {2 * f_c:.3e} N in rigid motion"
    assert worst_m <= f_c * RADIUS, f"bond moment {worst_m:.3e} N m > F_c R = {f_c * RADIUS:.3e} N m"
    wrong_f, _ = rigid_loads(replica, nsteps)
    assert wrong_f > 10.0 * f_c, f"negative control: without w x r the force reached only {wrong_f / f_c:.2f} F_c"


def rigid_pair_contraction(tmp_path, variant=None):
    """A bonded pair spinning rigidly about z (across the bond) at 0.02 omega_min for one
    revolution, dt auto: largest |d - d_0| / d_0, and the centrifugal strain to compare it with."""
    f = frame_frequencies()
    rate = 0.02 * min(f.values())
    pos = np.array([[-0.5, 0.0, 0.0], [0.5, 0.0, 0.0]]) * 2.0 * RADIUS * (1.0 + RIGID_GAP)
    vel, omega = superpose_spin(pos, np.zeros((2, 3)), np.zeros((2, 3)), (0.0, 0.0, 1.0), rate)
    spheres = [Sphere(tuple(pos[k]), velocity=tuple(vel[k]), angular_velocity=tuple(omega[k])) for k in range(2)]
    system, _ = build(tmp_path, spheres, bonds=bonds_section(s_t=FRAME_S_T), name=f"rigid-pair-{variant}")
    d0 = np.linalg.norm(pos[1] - pos[0])
    sim = system if variant is None else BondReplica.from_system(system, update=variant)
    nsteps = int(2.0 * math.pi / (rate * system.dt))
    worst = 0.0
    for _ in range(nsteps // 20):
        sim.run(20)
        worst = max(worst, abs(np.linalg.norm(sim.pos[1] - sim.pos[0]) - d0) / d0)
    centrifugal = M * rate ** 2 * (0.5 * d0) / (S_N * AREA) / d0
    return worst, centrifugal, rate * system.dt


def test_rigid_rotation_keeps_bond_length(tmp_path):
    """A rigidly spinning bonded pair keeps its length up to the centrifugal stretch
    m Omega^2 (d/2) / (S_n A) (which the bond supplies; it oscillates up to twice its static value
    since the bond starts unloaded): |d - d_0| / d_0 <= 3x the centrifugal strain (2.5e-4 here).
    Measured: the first-order update contracted by 8.9e-3 in one revolution = pi Omega dt (9.0e-3,
    Omega dt = 2.9e-3 with dt auto); the midpoint update stays at 5.0e-4 (twice the centrifugal strain)."""
    worst, centrifugal, rate_dt = rigid_pair_contraction(tmp_path)
    assert worst <= 3.0 * centrifugal, (
        f"rigid rotation changed the bond length by {worst:.3e} of d0 (centrifugal strain {centrifugal:.2e}, "
        f"pi Omega dt = {math.pi * rate_dt:.3e})")


@pytest.mark.parametrize("variant, passes", [("midpoint", True), ("first_order", False)])
def test_rigid_rotation_criterion_is_attainable(tmp_path, variant, passes):
    """test_rigid_rotation_keeps_bond_length's criterion on the replica: the second-order
    (midpoint-normal) update meets it, the first-order update contracts as predicted."""
    worst, centrifugal, _ = rigid_pair_contraction(tmp_path, variant)
    assert (worst <= 3.0 * centrifugal) == passes, f"{variant}: {worst:.3e} vs centrifugal {centrifugal:.3e}"


# =============================================================================================
# 5. A bond broken at the first step leaves an unbonded pair
# =============================================================================================

def _run_arrays(system, nsteps, chunk=500):
    out = []
    for _ in range(nsteps // chunk):
        system.run(chunk)
        out.append(np.hstack([system.pos, system.vel, system.omega, system.force, system.torque]))
    return np.array(out)


def _oblique_pair():
    """Two spheres 1 % apart (bonded: within the contact radii) approaching obliquely with spins:
    they collide (Hertz, friction, rolling friction) about 1000 steps after the bond broke."""
    d = 2.0 * RADIUS * 1.01
    return [Sphere((0.0, 0.0, 0.0), velocity=(0.1, 0.03, -0.01), angular_velocity=(2.0, -5.0, 3.0)),
            Sphere((d, 0.004, 0.0), velocity=(-0.1, -0.02, 0.0), angular_velocity=(-1.0, 4.0, 0.5))]


def _random_cluster(seed=3):
    """A 2x2x2 block 1 % apart with random velocities and spins: its 12 bonds break at step 1 and
    the spheres then collide with each other repeatedly."""
    rng = np.random.default_rng(seed)
    d = 2.0 * RADIUS * 1.01
    sites = [(i * d, j * d, k * d) for i in range(2) for j in range(2) for k in range(2)]
    return [Sphere(site, velocity=tuple(rng.normal(0.0, 0.1, 3)), angular_velocity=tuple(rng.normal(0.0, 10.0, 3)))
            for site in sites]


@pytest.mark.parametrize("scene", ["pair", "cluster"])
def test_bond_broken_at_step_one_is_an_unbonded_pair(tmp_path, scene):
    """Strengths of 1e-3 Pa: every bond breaks at step 1 (any relative motion loads it above that),
    and from then on carries no load (MODEL.md section 4). The run must be the run of the same
    deck without `bonds` (same user dt; friction 0.3, rolling friction 0.02, restitution 0.5, so
    contacts, histories and damping all take part): positions, velocities, spins, forces and
    torques identical to rounding (np.allclose, rtol 1e-12) through 4000 steps that include the
    collisions."""
    spheres = _oblique_pair() if scene == "pair" else _random_cluster()
    common = dict(dt=1.0e-6, restitution=0.5, friction=0.3, rolling_friction=0.02)
    bonded, _ = build(tmp_path, spheres, bonds=bonds_section(normal_strength=1e-3, shear_strength=1e-3),
                      name=f"{scene}-bonded", **common)
    free, _ = build(tmp_path, spheres, name=f"{scene}-free", **common)
    assert bonded.bond_i.shape[0] == (1 if scene == "pair" else 12)
    bonded.run(1)
    assert np.all(bonded.bond_state != 0) and np.all(bonded.bond_event_step == 1)
    free.run(1)
    a = _run_arrays(bonded, 4000)
    b = _run_arrays(free, 4000)
    assert free.nbr.shape[0] > 0 and np.abs(b[..., 9:12]).max() > 0, "no contact happened: the scene tests nothing"
    scale = np.abs(b).max(axis=(0, 1))
    assert np.allclose(a, b, rtol=1e-12, atol=0.0) or np.all(np.abs(a - b) <= 1e-12 * scale), (
        f"bonded-then-broken differs from unbonded by up to {np.abs(a - b).max():.3e}")


# =============================================================================================
# 6. Energy conservation of an undamped bonded lattice
# =============================================================================================

# The undamped lattice's energy conservation to second order is the verification case
# energy-order-elastic (dembond/verify/cases/convergence.py: three time steps, the run's ledger).


# =============================================================================================
# 7. The automatic time step's bond bound
# =============================================================================================

def _frequency_check(tmp_path, spheres, groups=(), name="bound"):
    system, scene = build(tmp_path, spheres, bonds=bonds_section(), groups=groups, dt="auto", name=name)
    k = stiffness_matrix(system)
    free = np.nonzero(np.repeat(system.inv_mass > 0, 6))[0]
    omega_true = eigenfrequencies(k, system.mass, 0.4 * system.mass * system.radius ** 2, free)[-1]
    return system, scene, k, omega_true


def _assert_bound(scene, omega_true, label):
    limit = scene.dt_info["bond_limit"]
    stable = 2.0 / omega_true
    assert limit <= stable * (1 + 1e-9), (
        f"{label}: bond_limit {limit:.4e} s exceeds the stability limit 2/omega_true = {stable:.4e} s (unsafe)")
    assert limit >= stable / 3.0, (
        f"{label}: bond_limit {limit:.4e} s is more than 3x below 2/omega_true = {stable:.4e} s")


def test_bond_time_step_bound_pair(tmp_path):
    """Two bonded spheres: the exact highest frequency is the largest of the four closed forms of
    pair_frequencies() (here the shear mode, 7 S_t A/m); the stiffness built by finite differences
    of the engine's own loads (stiffness_matrix) must reproduce all of them (eigenvalues to 1e-6)
    and be symmetric (the bond law derives from an energy); then 2/omega_max (the engine's bound,
    dt_info['bond_limit']) must be safe, <= 2/omega_true, and not absurdly conservative, >= 1/3 of
    it. (The brief writes 'bond_limit >= 2/omega_true'; the safe direction is <=: an upper bound
    on omega gives a lower bound on the stable step.)"""
    system, scene, k, omega_true = _frequency_check(tmp_path, pair_mode_spheres("axial", 0.0), name="pair")
    assert np.abs(k - k.T).max() <= 1e-6 * np.abs(k).max(), "bond stiffness not symmetric"
    expected = pair_frequencies()
    freqs = eigenfrequencies(k, system.mass, 0.4 * system.mass * system.radius ** 2)
    vib = np.sort(freqs[freqs > 1.0])
    want = np.sort([expected["axial"], expected["shear"], expected["shear"], expected["bending"],
                    expected["bending"], expected["twist"]])
    np.testing.assert_allclose(vib, want, rtol=1e-6)
    assert omega_true == pytest.approx(expected["shear"], rel=1e-6)
    _assert_bound(scene, omega_true, "pair")


@pytest.mark.parametrize("scene_name", ["sc-block", "cantilever"])
def test_bond_time_step_bound_networks(tmp_path, scene_name):
    """The same bound for a 3x3x3 simple cubic block (27 spheres, 54 bonds, up to 6 per sphere) and
    for the 10-bond cantilever with a clamped root (only the free dofs vibrate): the true highest
    frequency from the numerical stiffness (6N x 6N, finite differences of the engine's loads,
    checked symmetric), 2/omega_true >= bond_limit >= (2/omega_true)/3."""
    if scene_name == "sc-block":
        spheres, groups = sc_block(speed=0.0, spin=0.0), ()
    else:
        spheres = [Sphere((k * CANT_D, 0.0, 0.0)) for k in range(11)]
        groups = ("{name: root, ids: [0], motion: fixed}",)
    system, scene, k, omega_true = _frequency_check(tmp_path, spheres, groups, name=scene_name)
    free = np.nonzero(np.repeat(system.inv_mass > 0, 6))[0]
    kf = k[np.ix_(free, free)]
    assert np.abs(kf - kf.T).max() <= 1e-6 * np.abs(kf).max(), "bond stiffness not symmetric"
    _assert_bound(scene, omega_true, scene_name)
