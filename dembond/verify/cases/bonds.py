"""The bonded-particle model (MODEL.md 2, 4, 5, 6) against closed forms and exact invariances.

Common choices (dembond/verify/bonded.py): spheres R = 0.01 m, density 1000 kg/m^3 (m = 4.19e-3
kg, I_p = 2/5 m R^2), E = 1e8 Pa so that the Rayleigh time stays far above the bond time steps;
bonds S_n = 1e10 N/m^3, S_t = 4e9 N/m^3 (every pair mode distinct), radius_ratio 1 (R_B = R).
Neighbours sit at d = 2R (1 + g) with a small relative gap g, so the Hertz contact never acts
while the contact radii (factor 1.1) still bond them; the lever arms are a = d/2 and the bond
length L = d (MODEL.md 2), and every closed form uses these exact values. Bond damping 0 unless
a case says otherwise.
"""

import math

import numpy as np

from .. import closed_forms as cf
from .. import scenes
from ..bonded import (FrameProbe, GAP, RADIUS, S_N, S_T, bond_deck, bonds_section, compare_in_lockstep, inertia,
                      mass, superpose_spin)
from ..case import CLOSED_FORM, MODEL_IDENTITY, case

M = mass()
I_P = inertia()
AREA, POLAR, BEND = cf.bond_section(RADIUS)

# ---- free vibration of a bonded pair -----------------------------------------------------------

PAIR_GAP = 1.0e-4
PAIR_D = 2.0 * RADIUS * (1.0 + PAIR_GAP)
PAIR_A = 0.5 * PAIR_D
PERIOD_TOL = 0.005          # relative
STEPS_PER_PERIOD = 200      # of the fastest pair mode: Verlet's period error (w dt)^2/24 = 4e-5
PERIODS_MEASURED = 8
PAIR_MODES = ("axial", "shear", "bending", "twist")


def pair_frequencies(s_n=S_N, s_t=S_T, a=PAIR_A):
    return cf.pair_frequencies(M, I_P, RADIUS, a, s_n, s_t)


def pair_mode_spheres(mode, scale=1.0):
    """The antisymmetric initial velocity/spin that excites one mode alone (closed_forms.
    pair_frequencies). Amplitudes are tiny (relative displacement ~1e-9 m against the 2e-6 m
    gap): linear regime."""
    v = np.zeros((2, 3))
    w = np.zeros((2, 3))
    if mode == "axial":
        v[:, 0] = (-1e-5 * scale, 1e-5 * scale)
    elif mode == "shear":
        vy = 1e-5 * scale
        v[:, 1] = (-vy, vy)
        w[:, 2] = -M * PAIR_A * vy / I_P        # zero angular momentum: a pure shear mode
    elif mode == "bending":
        w[:, 2] = (-1e-3 * scale, 1e-3 * scale)
    elif mode == "twist":
        w[:, 0] = (-1e-3 * scale, 1e-3 * scale)
    pos = ((-PAIR_A, 0.0, 0.0), (PAIR_A, 0.0, 0.0))
    return [scenes.sphere(pos[k], RADIUS, velocity=v[k], angular_velocity=w[k]) for k in range(2)]


PAIR_SIGNAL = {   # the stored load that carries each mode, and the loads that must stay zero
    "axial": (lambda s: s.bond_fn[0], ("shear", "bending", "twist")),
    "shear": (lambda s: s.bond_fs[0, 1], ("bending", "twist")),
    "bending": (lambda s: s.bond_mb[0, 2], ("axial", "shear", "twist")),
    "twist": (lambda s: s.bond_mn[0], ("axial", "shear", "bending")),
}
LOAD_OF = {"axial": lambda s: abs(s.bond_fn[0]), "shear": lambda s: np.linalg.norm(s.bond_fs[0]),
           "bending": lambda s: np.linalg.norm(s.bond_mb[0]), "twist": lambda s: abs(s.bond_mn[0])}


def pair_dt():
    return 2.0 * math.pi / max(pair_frequencies().values()) / STEPS_PER_PERIOD


def measure_period(sim, mode, omega):
    """Run PERIODS_MEASURED periods step by step; period from the zero crossings of the mode's
    stored load (linear interpolation), the largest |load| of every kind, and the signal."""
    signal, _ = PAIR_SIGNAL[mode]
    nsteps = int(math.ceil(PERIODS_MEASURED * 2.0 * math.pi / omega / sim.dt))
    t, y = [], []
    loads = {k: 0.0 for k in LOAD_OF}
    for _ in range(nsteps):
        sim.run(1)
        t.append(sim.time)
        y.append(float(signal(sim)))
        for k in loads:
            loads[k] = max(loads[k], float(LOAD_OF[k](sim)))
    period, crossings = scenes.period_from_crossings(t, y)
    return period, crossings, loads, (np.array(t), np.array(y))


@case("bond-pair-periods", title="Free vibration of a bonded pair: axial, shear, bending and twist periods",
      group="Bonded particles", source="MODEL.md 4 springs; pair modes derived in closed_forms.pair_frequencies",
      proves="the four bond springs, the shear force's moment and the w x r terms (shear mode)", quick=True)
def pair_periods(rec):
    """Undamped free pair, one antisymmetric mode at a time: period against the closed form within
    0.5 %; the mode stays pure (the other modes' loads below 1e-6 of the excited one, moments
    scaled by R). With S_n = 1e10, S_t = 4e9, R = 0.01, g = 1e-4: omega = 38730 (axial), 45826
    (shear, 7 S_t A/m times 1 + 1.4e-4 for a = d/2), 30619 (bending), 27386 rad/s (twist);
    dt = T_shear / 200, 8 periods (16 zero crossings): discretisation and read-off below 1e-4.
    Without the w x r terms or the shear force's moment the shear mode becomes sqrt(2 S_t A/m)
    (-47 % in omega); J for I in bending or J/2 for J in twist changes omega by sqrt(2)."""
    fig = rec.figure("signals", "Bonded pair: each mode's stored load over two closed-form periods",
                     "t / T (closed form)", "load / its largest value")
    for mode in PAIR_MODES:
        omega = pair_frequencies()[mode]
        system, _ = scenes.build(bond_deck(f"pair-{mode}", pair_mode_spheres(mode), bonds=bonds_section(),
                                           dt=pair_dt()), rec.work_dir)
        period, crossings, loads, (t, y) = measure_period(system, mode, omega)
        expected = 2.0 * math.pi / omega
        rec.rel(f"{mode} period [s] ({crossings} zero crossings)", period, expected, PERIOD_TOL,
                "closed_forms.pair_frequencies")
        excited = loads[mode]
        for other in PAIR_SIGNAL[mode][1]:
            scale = 1.0 if other in ("axial", "shear") else RADIUS
            rec.at_most(f"{mode} mode: {other} load / excited load{' / R' if scale != 1.0 else ''}",
                        loads[other] / (excited * scale), 1e-6, "pure mode (decoupled by symmetry)", MODEL_IDENTITY)
        keep = t <= 2.0 * expected
        fig.add(mode, t[keep] / expected, y[keep] / np.abs(y).max(), "line")
    phase = np.linspace(0.0, 2.0, 201)
    fig.add("-sin(2 pi t / T), closed-form T", phase, -np.sin(2.0 * math.pi * phase), "dashed")


# ---- cantilever --------------------------------------------------------------------------------

CANT_D = 2.0 * RADIUS * (1.0 + GAP)
STATIC_TOL = 0.005
CANTILEVER_STEPS = {("bending", 5): 30000, ("bending", 10): 80000, ("axial", 5): 6000, ("axial", 10): 10000,
                    ("twist", 5): 6000, ("twist", 10): 10000}


def cantilever_exact(n, p, load):
    return cf.cantilever_exact(n, p, CANT_D, RADIUS, S_N, S_T, load)


def cantilever_load(n, load):
    """Loads that keep the response linear: tip deflection 1e-4 L, extension 1e-7 L per bond
    (tension: the gap opens), twist 1e-5 rad per bond."""
    if load == "bending":
        return 1e-4 * CANT_D / (CANT_D ** 2 * (4 * n ** 3 - n) / (12.0 * S_N * BEND) + n / (S_T * AREA))
    if load == "axial":
        return 1e-7 * CANT_D * S_N * AREA
    return 1e-5 * S_T * POLAR


def cantilever_deck(n, load, p, particle_damping=(0.7, 0.7), bond_fraction=None):
    """Root sphere 0 clamped (`motion: fixed`), tip sphere N in a load group; default bond damping
    (0.7, 0.1); dt auto."""
    vec = {"bending": {"force": [0.0, p, 0.0]}, "axial": {"force": [p, 0.0, 0.0]},
           "twist": {"torque": [p, 0.0, 0.0]}}[load]
    spheres = [scenes.sphere((k * CANT_D, 0.0, 0.0), RADIUS) for k in range(n + 1)]
    groups = [{"name": "root", "ids": [0], "motion": "fixed"}, {"name": "tip", "ids": [n], "load": vec}]
    return bond_deck(f"cantilever-{load}-{n}", spheres, bonds=bonds_section(damping=None), groups=groups,
                     particle_damping=particle_damping, bond_fraction=bond_fraction)


def cantilever_static(rec, n, load):
    """Run the cantilever to rest and record its rows: tip response against cantilever_exact
    within 0.5 %, settled (the last 2000 steps move it by < 1e-6 of the response), and every
    bond's internal load (|F_s| = P and |M_b| = P L (N - k - 1/2); F_n = -P; M_n = -T) within
    0.5 %. Returns the final system."""
    p = cantilever_load(n, load)
    exact = cantilever_exact(n, p, load)
    system, _ = scenes.build(cantilever_deck(n, load, p), rec.work_dir)
    x0 = np.array(system.pos)
    axis = {"bending": 2, "twist": 0, "axial": None}[load]
    nsteps = CANTILEVER_STEPS[(load, n)]
    phi = 0.0
    late = None
    if axis is None:
        system.run(nsteps - 2000)
        late = system.pos[n].copy()
        system.run(2000)
    for k in range(nsteps if axis is not None else 0):
        # the engine carries no orientation: integrate the tip's spin as the drift x += v dt does,
        # with the half-step spin w_{n+1/2} = w_n + T_n dt / (2 I_p)
        half = system.omega[n, axis] + system.torque[n, axis] * system.inv_inertia[n] * 0.5 * system.dt
        system.run(1)
        phi += half * system.dt
        if k == nsteps - 2001:
            late = system.pos[n].copy()
    u = system.pos[n] - x0[n]
    moved = np.linalg.norm(system.pos[n] - late)
    if load == "bending":
        measured = {"w": u[1], "phi": phi}
        settled = moved / abs(u[1])
    elif load == "axial":
        measured = {"u": u[0]}
        settled = moved / abs(u[0])
    else:
        measured = {"phi": phi}
        settled = abs(system.omega[n, 0]) * 2000 * system.dt / abs(phi)
    label = f"N = {n}, {load}"
    rec.at_most(f"{label}: tip motion over the last 2000 steps / response", settled, 1e-6, "static state reached",
                MODEL_IDENTITY)
    names = {"w": "tip deflection [m]", "phi": "tip rotation [rad]", "u": "tip extension [m]"}
    for key, value in exact.items():
        rec.rel(f"{label}: {names[key]}", measured[key], value, STATIC_TOL, "exact discrete chain "
                "(closed_forms.cantilever_exact)")
    k = np.arange(n)
    if load == "bending":
        internal = {"|F_s| / P": (np.linalg.norm(system.bond_fs, axis=1), np.full(n, p)),
                    "|M_b| / (P L (N - k - 1/2))": (np.linalg.norm(system.bond_mb, axis=1), p * CANT_D * (n - k - 0.5))}
    elif load == "axial":
        internal = {"F_n / -P": (system.bond_fn, np.full(n, -p))}
    else:
        internal = {"M_n / -T": (system.bond_mn, np.full(n, -p))}
    for what, (got, want) in internal.items():
        worst = int(np.argmax(np.abs(got / want - 1.0)))
        rec.rel(f"{label}: bond loads {what} (worst bond, {worst})", got[worst] / want[worst], 1.0, STATIC_TOL,
                "statics of the chain")
    return system


CANTILEVER_SOURCE = "exact discrete solution of MODEL.md 4's springs (closed_forms.cantilever_exact)"


@case("bond-cantilever-5", title="Clamped chain of 5 bonds under a static tip force or torque",
      group="Bonded particles", source=CANTILEVER_SOURCE, quick=True,
      proves="bending, shear, axial and twist stiffness of a bond chain, the shear force's moment, and that "
             "damping does not bias statics")
def cantilever_5(rec):
    """Chain of N = 5 bonds, root clamped, constant tip force (transverse, axial) or torque, default
    bond damping plus Cundall particle damping 0.7 (both vanish at equilibrium, so neither can shift
    the static answer)."""
    for load in ("bending", "axial", "twist"):
        cantilever_static(rec, 5, load)


@case("bond-cantilever-10", title="Clamped chain of 10 bonds under a static tip force or torque",
      group="Bonded particles", source=CANTILEVER_SOURCE, quick=False,
      proves="as bond-cantilever-5 for a longer chain, where bending dominates (99.5 % of the deflection)")
def cantilever_10(rec):
    """As bond-cantilever-5 with N = 10. Without the shear force's moment (or the w x r terms) the
    chain deflects in shear only: 0.5 % of the exact value (MODEL.md 2: a bonded chain "barely
    bends"); J for I halves the bending term."""
    n = 10
    for load in ("bending", "axial", "twist"):
        system = cantilever_static(rec, n, load)
        if load == "bending":
            p = cantilever_load(n, load)
            # the exact deflection of every sphere k, from the derivation of cantilever_exact
            k_b, l = S_N * BEND, CANT_D
            phi = [(p * l / k_b) * (j * n - j * j / 2.0) for j in range(n + 1)]
            w = [0.0]
            for j in range(n):
                w.append(w[-1] + p / (S_T * AREA) + 0.5 * l * (phi[j] + phi[j + 1]))
            xs = np.arange(n + 1)
            rec.figure("deflection", "Cantilever (N = 10): deflection along the chain", "sphere",
                       "deflection [um]").add("exact discrete chain", xs, np.array(w) * 1e6, "line").add(
                "dembond", xs, system.pos[:, 1] * 1e6, "points")


# ---- lattice modulus (run outputs) -------------------------------------------------------------

LATTICE_N = 4
LATTICE_D = 2.0 * RADIUS * (1.0 + 1.0e-3)


@case("bond-lattice-modulus", title="Young's modulus of a simple cubic bonded block", group="Bonded particles",
      source="E = S_n A / L (closed_forms.lattice_modulus: springs in series and parallel)",
      proves="a bonded specimen's modulus from the run's own outputs (timeseries.csv group displacement)",
      quick=True)
def lattice_modulus(rec):
    """A 4 x 4 x 4 simple cubic block of bonded spheres (spacing L = 2R (1 + 1e-3)), bottom layer
    fixed, a constant total force F along z shared by the top layer, particle damping 0.7 to reach
    the static state; `dembond run` writes the top group's mean displacement (tip_uz). Stress
    F / (n L)^2 over strain u / ((n - 1) L) must equal S_n A / L within 0.5 %: each of the n^2
    columns is a chain of n - 1 axial springs S_n A, and the transverse bonds carry nothing."""
    n, d = LATTICE_N, LATTICE_D
    spheres, top = [], []
    for i in range(n):
        for j in range(n):
            for k in range(n):
                if k == n - 1:
                    top.append(len(spheres))
                spheres.append(scenes.sphere((i * d, j * d, k * d), RADIUS))
    bottom = [idx for idx in range(len(spheres)) if idx % n == 0]
    expected = cf.lattice_modulus(S_N, RADIUS, d)
    force = 1.0e-6 * expected * (n * d) ** 2     # strain 1e-6: linear, the gaps stay open
    deck = bond_deck("lattice", spheres, bonds=bonds_section(damping=None), end=0.02, particle_damping=(0.7, 0.7),
                     groups=[{"name": "base", "ids": bottom, "motion": "fixed"},
                             {"name": "tip", "ids": top, "load": {"force": [0.0, 0.0, force]}}])
    deck["output"] = {"sample_every": 1.0e-4, "frames_every": 0, "checkpoint_every": 1.0}
    run_dir, _ = scenes.run(deck, rec.work_dir)
    series = scenes.timeseries(run_dir)
    strain = series["tip_uz"] / ((n - 1) * d)
    stress = force / (n * d) ** 2
    rec.rel("lattice modulus [Pa]", stress / strain[-1], expected, STATIC_TOL, "S_n A / L")
    tail = strain[-20:]
    rec.at_most("strain change over the last 2 ms / strain", (tail.max() - tail.min()) / abs(tail[-1]), 1e-4,
                "static state reached", MODEL_IDENTITY)
    keep = series["time"] > 0.0
    rec.figure("settling", "Lattice block: apparent modulus while settling", "time [ms]", "stress / strain [GPa]").add(
        "dembond (timeseries.csv)", series["time"][keep] * 1e3, stress / strain[keep] * 1e-9, "line").add(
        "S_n A / L", [0.0, series["time"][-1] * 1e3], [expected * 1e-9] * 2, "dashed")


# ---- pull-apart break (run outputs) ------------------------------------------------------------

STRENGTH = 2.0e5 + 37.0     # Pa; the offset keeps the threshold off an exact multiple of a step
BREAK_DT = 1.0e-6
BREAK_SPEED = 0.02          # m/s


@case("bond-break-time", title="Pull-apart of a bonded pair: time and mode of the break", group="Bonded particles",
      source="MODEL.md 4: dF_n = -v_n S_n A dt, tensile break at sigma >= sigma_max",
      proves="the tensile criterion and the break event the run writes (bonds_broken.csv)", quick=True)
def break_time(rec):
    """Sphere 0 clamped, sphere 1 pulled along the bond at v = 0.02 m/s (a prescribed group),
    dt = 1e-6 s: sigma grows by v S_n dt = 200 Pa a step, so the bond breaks in tension at step
    n* = ceil(sigma_max / (v S_n dt)) = 1001, i.e. at t = n* dt (within one step, 1e-3), with the
    recorded sigma in [sigma_max, sigma_max + 200 Pa]; shear strength 1 Pa: pure tension must
    never register shear. Read from the run's bonds_broken.csv."""
    spheres = [scenes.sphere((0.0, 0.0, 0.0), RADIUS), scenes.sphere((CANT_D, 0.0, 0.0), RADIUS)]
    groups = [{"name": "anchor", "ids": [0], "motion": "fixed"},
              {"name": "puller", "ids": [1], "motion": {"velocity": [BREAK_SPEED, 0.0, 0.0]}}]
    deck = bond_deck("pull-apart", spheres, bonds=bonds_section(normal_strength=STRENGTH, shear_strength=1.0),
                     groups=groups, dt=BREAK_DT, end=2.0e-3)
    deck["output"] = {"sample_every": 1.0e-5, "frames_every": 0, "checkpoint_every": 1.0}
    run_dir, _ = scenes.run(deck, rec.work_dir)
    events = scenes.break_events(run_dir)
    expected_step = cf.tensile_break_step(STRENGTH, BREAK_SPEED, S_N, BREAK_DT)
    first = events[0] if events else {"time": "nan", "mode": "none", "sigma": "nan"}
    rec.rel("break time [s]", float(first["time"]), expected_step * BREAK_DT, 1.0 / expected_step,
            "n* dt, n* = ceil(sigma_max / (v S_n dt))")
    rec.abs("break mode is tensile (1 = yes)", float(first["mode"] == "tensile"), 1.0, 0.0, "pure tension",
            MODEL_IDENTITY)
    rec.within("recorded sigma [Pa]", float(first["sigma"]), STRENGTH, STRENGTH + BREAK_SPEED * S_N * BREAK_DT,
               "[sigma_max, sigma_max + one increment]", expected=STRENGTH)
    rec.abs("break events", len(events), 1, 0, "one bond, one break", MODEL_IDENTITY)


# ---- frame indifference ------------------------------------------------------------------------

FRAME_GAP = 2.0e-3
FRAME_D = 2.0 * RADIUS * (1.0 + FRAME_GAP)
FRAME_A = 0.5 * FRAME_D
FRAME_AMP = 1.0e-5          # m: vibration amplitude (rotations: FRAME_AMP / R rad)
FRAME_S_T = S_N
FRAME_SPP = 20              # steps per period of the fastest mode
FRAME_EVERY = 10            # steps between comparisons
FRAME_TOL = 0.01            # 1 % of the vibration amplitude
FRAME_REVOLUTIONS = 2.0
ABOUT_N_KEYS = ("length", "F_n", "M_n", "|F_s|", "|M_b|", "|sym|", "|anti|")
ACROSS_N_KEYS = ("length", "F_n", "M_n", "F_s'", "M_b'", "spin'")


def frame_frequencies():
    return pair_frequencies(s_n=S_N, s_t=FRAME_S_T, a=FRAME_A)


def pair_frame_vibration():
    """Bond along x through the origin; all six modes of the pair at once (the antisymmetric
    initial conditions of pair_mode_spheres, shear in y and z with zero angular momentum)."""
    f = frame_frequencies()
    pos = np.array([[-FRAME_A, 0.0, 0.0], [FRAME_A, 0.0, 0.0]])
    v = np.zeros((2, 3))
    w = np.zeros((2, 3))
    v[:, 0] = np.array([-0.5, 0.5]) * FRAME_AMP * f["axial"]
    for comp, share, spin_comp, sign in ((1, 0.5, 2, -1.0), (2, 0.3, 1, 1.0)):
        vt = share * FRAME_AMP * f["shear"] / 3.5
        v[:, comp] = (-vt, vt)
        w[:, spin_comp] += sign * M * FRAME_A * vt / I_P
    theta = FRAME_AMP / RADIUS
    for comp, share, mode in ((2, 0.7, "bending"), (1, 0.4, "bending"), (0, 0.6, "twist")):
        w[:, comp] += np.array([-1.0, 1.0]) * share * theta * f[mode]
    return pos, v, w


def frame_system(directory, pos, vel, omega, dt, name):
    spheres = [scenes.sphere(p, RADIUS, velocity=v, angular_velocity=w) for p, v, w in zip(pos, vel, omega)]
    return scenes.build(bond_deck(name, spheres, bonds=bonds_section(s_t=FRAME_S_T), dt=dt), directory)[0]


def frame_run(directory, pos, vel, omega, axis, ratio, omega_min, omega_max, keys, wrap=None,
              revolutions=FRAME_REVOLUTIONS, name="frame"):
    """Rest run vs spun run (rate = ratio x omega_min about axis) compared in lockstep in the
    co-rotating frame. wrap(system) -> stepper replaces the engine by another implementation of
    the same update (the tests' numpy replica). Returns (deviations, steps done, steps, revs)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    rate = ratio * omega_min
    dt = 2.0 * math.pi / omega_max / FRAME_SPP
    rest = frame_system(directory, pos, vel, omega, dt, f"{name}-rest")
    spun_vel, spun_omega = superpose_spin(pos, vel, omega, axis, rate)
    spun = frame_system(directory, pos, spun_vel, spun_omega, dt, f"{name}-spun")
    pairs = list(zip(rest.bond_i, rest.bond_j))
    if wrap is not None:
        rest, spun = wrap(rest), wrap(spun)
    nsteps = int(revolutions * 2.0 * math.pi / (rate * dt)) // FRAME_EVERY * FRAME_EVERY
    dev, done = compare_in_lockstep(FrameProbe(rest, axis, 0.0, pairs, FRAME_D),
                                    FrameProbe(spun, axis, rate, pairs, FRAME_D),
                                    nsteps, FRAME_EVERY, keys, FRAME_TOL)
    return dev, done, nsteps, done * rate * dt / (2.0 * math.pi)


def _frame_rows(rec, label, dev, done, nsteps, revs):
    src = "MODEL.md 5: a superposed rigid spin leaves the vibration unchanged"
    for key, value in dev.items():
        rec.at_most(f"{label}: co-rotating deviation of {key} / amplitude", value, FRAME_TOL, src, MODEL_IDENTITY)
    rec.abs(f"{label}: steps compared / steps of {revs:.2f} revolutions", done / nsteps, 1.0, 0.0,
            "the whole run (the comparison stops early on failure)", MODEL_IDENTITY)


@case("bond-frame-about", title="Frame indifference: vibrating pair spinning about its bond", group="Bonded particles",
      source="MODEL.md 5 (objectivity); rigid-body kinematics", quick=True,
      proves="stored shear force and bending moment are carried with the spin about n (not just projected)")
def frame_about(rec):
    """Bonded pair vibrating in all six modes, at rest and superposed on a rigid spin about the bond
    axis, Omega = 1e-3 omega_min (31 rad/s), 2 revolutions (95 000 steps): every frame-invariant
    magnitude (d, F_n, M_n, |F_s|, |M_b|, |sym|, |anti|) within 1 % of its vibration amplitude. A
    code that only projects the stored vectors onto the new plane exceeds 1 % within 0.06 rev."""
    f = frame_frequencies()
    pos, vel, omega = pair_frame_vibration()
    result = frame_run(rec.work_dir, pos, vel, omega, (1.0, 0.0, 0.0), 1e-3, min(f.values()), max(f.values()),
                       ABOUT_N_KEYS, name="about")
    _frame_rows(rec, "spin about the bond", *result)


@case("bond-frame-across", title="Frame indifference: vibrating pair spinning across its bond",
      group="Bonded particles", source="MODEL.md 5 (objectivity); rigid-body kinematics", quick=False, slow=True,
      proves="the bond update is objective to second order when the bond axis itself rotates")
def frame_across(rec):
    """The same vibrating pair superposed on a rigid spin about z (across the bond), Omega =
    2e-4 omega_min, 2 revolutions (~470 000 steps): d, F_n, M_n and the co-rotating vectors F_s',
    M_b' and every sphere's spin' within 1 % of their vibration amplitudes (physical floor 0.12 %;
    a first-order update contracts the pair by 17 % of the amplitude per revolution)."""
    f = frame_frequencies()
    pos, vel, omega = pair_frame_vibration()
    result = frame_run(rec.work_dir, pos, vel, omega, (0.0, 0.0, 1.0), 2e-4, min(f.values()), max(f.values()),
                       ACROSS_N_KEYS, name="across")
    _frame_rows(rec, "spin across the bond", *result)


# ---- momentum of a spinning cluster ------------------------------------------------------------

@case("bond-cluster-momentum", title="Momentum and angular momentum of a spinning, vibrating bonded cluster",
      group="Bonded particles", source="Newton's third law and MODEL.md 4's moment balance", quick=True,
      proves="bond loads on i and j are equal and opposite and their moments balance about any point")
def cluster_momentum(rec):
    """Ten spheres in a random bonded cluster (bonded at formation, no damping, no contacts), random
    vibration plus a rigid spin of 50 rad/s about a generic axis, 20 000 steps. Each bond puts
    F on j and -F on i, M on j and -M on i, and the moments r_i x (-F), r_j x F with
    r_i = a_i n, r_j = -a_j n, a_i + a_j = d: the total torque about the origin is
    (d - a_i - a_j) n x F = 0. Velocity Verlet then conserves the linear and the angular momentum
    (sum m x x v + I w) to round-off: both within 1e-10 of their scale."""
    rng = np.random.default_rng(5)
    pos = [np.zeros(3)]
    while len(pos) < 10:     # grow a cluster: each new sphere touches (bonds to) a random earlier one
        base = pos[rng.integers(len(pos))]
        direction = rng.normal(size=3)
        candidate = base + direction / np.linalg.norm(direction) * 2.0 * RADIUS * (1.0 + 1e-3)
        if all(np.linalg.norm(candidate - p) > 2.0 * RADIUS * (1.0 + 1e-4) for p in pos):
            pos.append(candidate)
    pos = np.array(pos)
    pos -= pos.mean(axis=0)
    vel = rng.normal(0.0, 1e-3, pos.shape)
    omega = rng.normal(0.0, 0.3, pos.shape)
    vel, omega = superpose_spin(pos, vel, omega, np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0), 50.0)
    spheres = [scenes.sphere(p, RADIUS, velocity=v, angular_velocity=w) for p, v, w in zip(pos, vel, omega)]
    system, _ = scenes.build(bond_deck("cluster", spheres, bonds=bonds_section()), rec.work_dir)

    def momenta(s):
        p = np.sum(s.mass[:, None] * s.vel, axis=0)
        lin = np.sum(s.mass[:, None] * np.cross(s.pos, s.vel), axis=0) + np.sum(
            (0.4 * s.mass * s.radius ** 2)[:, None] * s.omega, axis=0)
        return p, lin

    p0, l0 = momenta(system)
    p_scale = float(np.sum(system.mass * np.linalg.norm(system.vel, axis=1)))
    l_scale = float(np.linalg.norm(l0))
    worst_p = worst_l = 0.0
    for _ in range(200):
        system.run(100)
        p, lin = momenta(system)
        worst_p = max(worst_p, float(np.linalg.norm(p - p0)) / p_scale)
        worst_l = max(worst_l, float(np.linalg.norm(lin - l0)) / l_scale)
    rec.within("bonds formed", int(system.bond_i.shape[0]), 9, 45, "a connected cluster of 10 spheres",
               MODEL_IDENTITY)
    rec.at_most("largest |P - P_0| / sum m |v|", worst_p, 1e-10, "conservation of momentum", CLOSED_FORM)
    rec.at_most("largest |L - L_0| / |L_0|", worst_l, 1e-10, "conservation of angular momentum", CLOSED_FORM)
    rec.abs("bonds intact", int(np.sum(system.bond_state == 0)), int(system.bond_i.shape[0]), 0,
            "unbreakable bonds", MODEL_IDENTITY)
