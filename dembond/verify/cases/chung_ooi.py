"""Chung & Ooi (2011) benchmark tests 1-8 at particle impact level.

Y.C. Chung and J.Y. Ooi, "Benchmark tests for verifying discrete element modelling codes at particle
impact level", Granular Matter 13 (2011) 643-656, doi:10.1007/s10035-011-0277-0.

The paper itself could not be read here. Its inputs are taken from public codes that run the
benchmarks, and each value names which ones agree on it:
  [Yade]   Yade's "Benchmarks from Chung and Ooi (2011)" scripts Test1.py ... Test4.py
  [Kratos] KratosMultiphysics DEMApplication: tests/DEM3D_chung_ooi_tests (Materials*.json),
           python_scripts/Chung_Ooi_class.py (Benchmark1..8: speeds, angles, normalisations) and
           test_examples/basic_benchmarks/benchmark{5,6,7,8}DEM.mdpa (materials, radii)
  [PySPH]  PySPH's DEM examples of Chung & Ooi tests 5 and 7

References per row. Tests 1-3: Hertz closed forms and the restitution the damping law is built
to give. Test 7: the paper's result as tabulated by Kratos (no slip, spins unchanged), which is
also exact kinematics. Tests 4, 5, 6 and 8 at large incidence (the contact point slides during
the whole impact): rigid-body impulse theory (closed_forms.sliding_impact), the theoretical line
of the paper's figures; it depends only on mu, e and I = 2/5 m R^2, not on the elastic constants.
At small incidence (stick and micro-slip, where the tangential compliance matters) the paper
compares codes with each other and with FEM / experiment, with no closed form: there test 4 is
checked against the paper's curve (digitised by Kratos), tests 5, 6 and 8 against the Coulomb
bound on the tangential impulse only, and the figures show the curves with the paper's points.

Every impact runs at a user time step dt = t_c / STEPS_PER_CONTACT (t_c the Hertz contact time),
about 400 velocity-Verlet steps per contact: delta_max and F_max are then within 1e-5 of the
closed forms, t_c within 1e-4 and the restitution within 6e-4 (e = 0.2; the damping uses
half-step velocities), which leaves the tolerances to test the physics. A wrong formula moves
them far more: for a sphere pair R* = R moves delta_max, F_max, t_c by -13 %, +15 %, -13 %, E*
from one material by -24 %, +32 %, -24 %; without the damping term e = 1; clipping the net normal
force at zero gives e = 0.32, 0.47, 0.63, 0.81 for e = 0.2, 0.4, 0.6, 0.8.
"""

import math

import numpy as np

from .. import closed_forms as cf
from .. import scenes
from ..case import MODEL_IDENTITY, PAPER_CURVE, case

SOURCE = "Chung & Ooi (2011), Granular Matter 13:643-656"

# ---- materials ---------------------------------------------------------------------------------
# Test 1: glass and limestone [Yade Test1.py]; glass also [Kratos Materials1.json].
GLASS = dict(density=2800.0, youngs_modulus=4.8e10, poisson_ratio=0.20)
LIMESTONE = dict(density=2500.0, youngs_modulus=2.0e10, poisson_ratio=0.25)
# Test 2: aluminium alloy and magnesium alloy [Yade Test2.py]; Al alloy also [Kratos Materials2.json].
AL_ALLOY_T2 = dict(density=2699.0, youngs_modulus=7.0e10, poisson_ratio=0.30)
MG_ALLOY = dict(density=1800.0, youngs_modulus=4.0e10, poisson_ratio=0.35)
# Tests 3 and 4: alumina (aluminium oxide) and cast iron [Yade Test3.py], alumina also [Kratos
# Materials31.json]; test 4's second material is an Al alloy [Yade Test4.py].
ALUMINA = dict(density=4000.0, youngs_modulus=3.8e11, poisson_ratio=0.23)
CAST_IRON = dict(density=7000.0, youngs_modulus=1.0e11, poisson_ratio=0.25)
# Tests 4, 6, 7, 8: aluminium alloy [Yade Test4.py; Kratos benchmark6/7/8DEM.mdpa]; test 7's
# second material copper [PySPH Test7].
AL_ALLOY = dict(density=2700.0, youngs_modulus=7.0e10, poisson_ratio=0.33)
COPPER = dict(density=8900.0, youngs_modulus=1.2e11, poisson_ratio=0.35)
# Test 5: steel [Kratos benchmark5DEM.mdpa, PySPH Test5] and polyethylene [PySPH Test5].
STEEL = dict(density=7850.0, youngs_modulus=2.08e11, poisson_ratio=0.30)
POLYETHYLENE = dict(density=1400.0, youngs_modulus=1.0e9, poisson_ratio=0.40)
# Tests 6 and 8: the paper's second material is nylon (Kratos' figure legends). Its constants were
# not found in a code read here; these are typical nylon values. The rows checked at large
# incidence do not depend on them (rigid-body theory), only the small-incidence curves do.
NYLON = dict(density=1000.0, youngs_modulus=2.5e9, poisson_ratio=0.40)
# The paper's plane is rigid: E = 1e21 puts (1-nu^2)/E at about 1e-10 of the sphere's share, and
# the expected values use E* of both materials anyway (MODEL.md 3), exact for any wall modulus.
RIGID = dict(density=7800.0, youngs_modulus=1.0e21, poisson_ratio=0.30)

STEPS_PER_CONTACT = 400
HERTZ_TOL = 0.01             # relative, on delta_max, F_max and t_c
ELASTIC_REBOUND_TOL = 1e-4   # relative, |rebound speed / approach speed - 1| for e = 1
RESTITUTION_TOL = 0.005      # absolute, on a measured restitution coefficient
SLIDING_TOL = 0.01           # relative, on the rigid-body sliding results (lever arm R - delta/2: < 1e-3)
SLIDING_MARGIN = 0.25        # a row only where the predicted final slip is >= 25 % of the initial one
INCIDENCE_DEG = [5.0 * k for k in range(1, 18)]   # 5 ... 85 degrees [Kratos Chung_Ooi_class]


# The paper's published curves, as digitised by Kratos (test_examples/basic_benchmarks/paper_data/
# benchmark{4,5,6}_graph1.dat), rounded to 4 digits. Test 4: tangential restitution v_t'/v_t
# against the incident angle [deg]; test 5: recoil psi_2 against psi_1 (the paper's DEM result and
# its FEM reference); test 6: beta against 7/2 mu (1+e) v_n / V_t.
PAPER_T4 = {
    "alumina": [(5.168, 0.9481), (10.16, 0.6870), (14.99, 0.6244), (20.06, 0.6161), (25.05, 0.6343),
                (30.12, 0.6837), (35.03, 0.7372), (40.02, 0.7809), (50.0, 0.8451), (59.98, 0.8929),
                (69.96, 0.9316), (80.02, 0.9662), (85.01, 0.9827)],
    "Al alloy": [(5.089, 0.8987), (10.0, 0.6713), (15.07, 0.6129), (20.06, 0.6087), (24.97, 0.6334),
                 (30.04, 0.6829), (35.03, 0.7364), (40.02, 0.7801), (49.92, 0.8443), (59.98, 0.8913),
                 (70.04, 0.9325), (80.10, 0.9662), (84.93, 0.9827)],
}
PAPER_T5 = {
    "steel": [(0.0665, -0.08), (0.3323, -0.28), (0.6707, -0.4933), (1.009, -0.7467), (1.335, -1.0),
              (1.662, -1.267), (2.0, -1.533), (2.350, -1.813), (2.991, -2.44), (3.341, -2.693), (4.006, -2.787),
              (4.997, -2.0), (6.0, -1.013), (9.988, 3.013), (12.96, 6.013)],
    "FEM": [(0.0060, -0.0267), (0.2719, -0.0267), (0.5861, -0.0267), (0.8761, -0.08), (1.190, -0.2133),
            (1.553, -0.3733), (1.915, -0.6267), (2.314, -0.9467), (2.785, -1.253), (3.317, -1.52), (3.970, -1.72),
            (4.755, -1.707), (5.758, -1.2), (7.124, 0.1333), (9.118, 2.147), (12.36, 5.427), (12.96, 6.013)],
}
PAPER_T6 = {
    "Al alloy": [(0.1762, -0.8200), (0.3524, -0.6335), (0.5507, -0.4447), (0.7709, -0.2428), (0.9692, -0.0277),
                 (1.189, 0.0974), (1.454, 0.1193), (1.740, 0.0996), (2.093, 0.0579), (2.489, 0.0052),
                 (2.996, -0.0497), (3.634, -0.1001), (4.515, -0.1396), (5.749, -0.1748), (7.819, -0.2077),
                 (11.89, -0.2582), (24.01, -0.3416)],
}
PAPER_CURVE_TOL = 0.03       # absolute, on v_t'/v_t read off a digitised figure (test 4, small angles)


def _paper_points(fig, label, points):
    fig.add(label, [p[0] for p in points], [p[1] for p in points], "paper")


def _hertz_dt(m_star, r_star, e_star, v):
    return cf.hertz_impact(m_star, r_star, e_star, v)[2] / STEPS_PER_CONTACT


def _impact_deck(name, materials, laws, spheres, dt, end, walls=None):
    """spheres: [(material, sphere dict)]; laws: [(a, b, e, mu)]; walls: deck wall dicts."""
    by_material = {}
    for material, item in spheres:
        by_material.setdefault(material, []).append(item)
    return scenes.deck(name, materials, [scenes.interaction(a, b, e, mu) for a, b, e, mu in laws],
                       spheres=by_material, walls=walls, dt=dt, end=end)


def _plane(material):
    return {"name": "floor", "material": material, "plane": {"point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}}


# ---- Test 1 ------------------------------------------------------------------------------------

@case("chung-ooi-1", title="Elastic normal impact of two identical spheres", group="Chung & Ooi (2011)",
      source=f"{SOURCE}, test 1; Hertz (Johnson 1985, section 11.4)",
      proves="Hertz normal force with R* = R/2, m* = m/2 and E* of both spheres; e = 1 conserves energy",
      quick=True)
def test_1(rec):
    """R = 0.010 m, each sphere at 10 m/s towards the other (v = 20 m/s relative) [Yade Test1.py,
    Kratos Benchmark1]; glass and limestone. Expected: delta_max, F_max and t_c of the Hertz impact
    with R* = R/2, m* = m/2, 1/E* = 2 (1-nu^2)/E within 1 %; rebound speed = approach speed within
    1e-4; no motion off the line of centres. Measured: overlap 2R - |x_2 - x_1| and the contact
    force on sphere 2 after every step; t_c from the interpolated zero crossings."""
    radius, speed = 0.010, 10.0
    for name, material in (("glass", GLASS), ("limestone", LIMESTONE)):
        m = cf.sphere_mass(material["density"], radius)
        e_star = cf.effective_modulus(material, material)
        delta_th, f_th, tc_th = cf.hertz_impact(m / 2.0, radius / 2.0, e_star, 2.0 * speed)
        dt = tc_th / STEPS_PER_CONTACT
        gap = 5.5 * 2.0 * speed * dt
        deck = _impact_deck(f"co1-{name}", {name: material}, [(name, name, 1.0, 0.0)],
                            [(name, scenes.sphere([0.0, 0.0, 0.0], radius, velocity=[speed, 0.0, 0.0])),
                             (name, scenes.sphere([2.0 * radius + gap, 0.0, 0.0], radius,
                                                  velocity=[-speed, 0.0, 0.0]))], dt, 3.0 * tc_th)
        system, _ = scenes.build(deck, rec.work_dir)

        def overlap(s):
            return 2.0 * radius - np.linalg.norm(s.pos[1] - s.pos[0])

        t, delta, probe = scenes.step_through_contact(system, overlap, {"force": lambda s: s.force[1, 0]},
                                                      3 * STEPS_PER_CONTACT)
        hertz = "Hertz, R* = R/2, m* = m/2"
        rec.rel(f"{name}: delta_max [m]", delta.max(), delta_th, HERTZ_TOL, hertz)
        rec.rel(f"{name}: F_max [N]", probe["force"].max(), f_th, HERTZ_TOL, hertz)
        rec.rel(f"{name}: contact time t_c [s]", scenes.contact_duration(t, delta), tc_th, HERTZ_TOL, hertz)
        for k, sign in ((0, -1.0), (1, 1.0)):
            rec.rel(f"{name}: rebound / approach speed, sphere {k + 1}", sign * system.vel[k, 0] / speed, 1.0,
                    ELASTIC_REBOUND_TOL, "e = 1: energy conserved")
        rec.at_most(f"{name}: off-axis speed / approach speed", np.abs(system.vel[:, 1:]).max() / speed, 1e-12,
                    "symmetry (head-on, frictionless)", MODEL_IDENTITY)
        rec.at_most(f"{name}: spin [rad/s]", np.abs(system.omega).max(), 0.0, "no torque without friction",
                    MODEL_IDENTITY)
        if name == "glass":
            ref_t, ref_d = cf.hertz_overlap_curve(m / 2.0, radius / 2.0, e_star, 2.0 * speed)
            t0 = t[np.flatnonzero(delta > 0.0)[0] - 1] - delta[np.flatnonzero(delta > 0.0)[0] - 1] / (2.0 * speed)
            inside = delta > -0.02 * delta_th
            rec.figure("overlap", "Test 1 (glass): overlap against time", "time since first touch [us]",
                       "overlap [um]").add("dembond", (t[inside] - t0) * 1e6, delta[inside] * 1e6, "points").add(
                           "Hertz", np.array(ref_t) * 1e6, np.array(ref_d) * 1e6, "line")


# ---- Test 2 ------------------------------------------------------------------------------------

@case("chung-ooi-2", title="Elastic normal impact of a sphere with a rigid plane", group="Chung & Ooi (2011)",
      source=f"{SOURCE}, test 2; Hertz (Johnson 1985, section 11.4)",
      proves="the sphere-plane contact: R* = R, m* = m, E* including the wall's material; action = reaction",
      quick=True)
def test_2(rec):
    """R = 0.10 m at 0.2 m/s [Yade Test2.py, Kratos Benchmark2]; aluminium alloy and magnesium alloy
    on the rigid plane, plus (not in the paper) the Al alloy on an Al alloy plane, where E* halves:
    a code ignoring the wall's material fails it. Expected: delta_max, F_max, t_c within 1 %, rebound
    speed = impact speed within 1e-4, and the force on the wall equals the force on the sphere."""
    radius, speed = 0.10, 0.2
    for label, name, material, wall_material in (("Al alloy", "al_alloy", AL_ALLOY_T2, RIGID),
                                                ("Mg alloy", "mg_alloy", MG_ALLOY, RIGID),
                                                ("Al alloy on Al alloy plane", "al_alloy", AL_ALLOY_T2, None)):
        m = cf.sphere_mass(material["density"], radius)
        e_star = cf.effective_modulus(material, wall_material or material)
        delta_th, f_th, tc_th = cf.hertz_impact(m, radius, e_star, speed)
        dt = tc_th / STEPS_PER_CONTACT
        materials = {name: material}
        laws = [(name, name, 1.0, 0.0)]
        wall_name = name
        if wall_material is not None:
            materials["rigid"], wall_name = RIGID, "rigid"
            laws.append((name, "rigid", 1.0, 0.0))
        deck = _impact_deck(f"co2-{label.replace(' ', '-')}", materials, laws,
                            [(name, scenes.sphere([0.0, 0.0, radius + 5.5 * speed * dt], radius,
                                                  velocity=[0.0, 0.0, -speed]))],
                            dt, 3.0 * tc_th, walls=[_plane(wall_name)])
        system, _ = scenes.build(deck, rec.work_dir)
        t, delta, probe = scenes.step_through_contact(
            system, lambda s: radius - s.pos[0, 2],
            {"wall": lambda s: -s.wall_force[0, 2], "sphere": lambda s: s.force[0, 2]}, 3 * STEPS_PER_CONTACT)
        hertz = "Hertz, R* = R, m* = m"
        rec.rel(f"{label}: delta_max [m]", delta.max(), delta_th, HERTZ_TOL, hertz)
        rec.rel(f"{label}: F_max [N]", probe["wall"].max(), f_th, HERTZ_TOL, hertz)
        rec.rel(f"{label}: contact time t_c [s]", scenes.contact_duration(t, delta), tc_th, HERTZ_TOL, hertz)
        rec.rel(f"{label}: rebound / impact speed", system.vel[0, 2] / speed, 1.0, ELASTIC_REBOUND_TOL,
                "e = 1: energy conserved")
        mismatch = np.abs(probe["wall"] - probe["sphere"]) - 1e-12 * np.abs(probe["sphere"])
        rec.at_most(f"{label}: |wall force - sphere force| / F_max", max(mismatch.max(), 0.0) / f_th, 1e-9,
                    "action = reaction", MODEL_IDENTITY)
        if label == "Al alloy":
            ref_t, ref_d = cf.hertz_overlap_curve(m, radius, e_star, speed)
            first = np.flatnonzero(delta > 0.0)[0] - 1
            t0 = t[first] - delta[first] / speed
            force_ref = 4.0 / 3.0 * e_star * math.sqrt(radius) * np.array(ref_d) ** 1.5
            inside = delta > 0.0
            rec.figure("force", "Test 2 (Al alloy on the rigid plane): contact force against time",
                       "time since first touch [ms]", "force [kN]").add(
                "dembond", (t[inside] - t0) * 1e3, probe["wall"][inside] * 1e-3, "points").add(
                "Hertz", np.array(ref_t) * 1e3, force_ref * 1e-3, "line")


# ---- Test 3 ------------------------------------------------------------------------------------

def _restitution_system(rec, name, material, restitution):
    radius, speed = 0.0025, 3.9
    m = cf.sphere_mass(material["density"], radius)
    tc_th = cf.hertz_impact(m, radius, cf.effective_modulus(material, RIGID), speed)[2]
    dt = tc_th / STEPS_PER_CONTACT
    deck = _impact_deck(f"co3-{name}-{restitution:g}", {name: material, "rigid": RIGID},
                        [(name, name, restitution, 0.0), (name, "rigid", restitution, 0.0)],
                        [(name, scenes.sphere([0.0, 0.0, radius + 5.5 * speed * dt], radius,
                                              velocity=[0.0, 0.0, -speed]))],
                        dt, 30.0 * tc_th, walls=[_plane("rigid")])
    system, _ = scenes.build(deck, rec.work_dir)
    return system, radius, speed


@case("chung-ooi-3", title="Normal impact on a rigid plane at different restitution coefficients",
      group="Chung & Ooi (2011)", source=f"{SOURCE}, test 3",
      proves="the damping law gives the input restitution exactly, the net normal force is not clipped",
      quick=True)
def test_3(rec):
    """R = 0.0025 m at 3.9 m/s, frictionless, e = 0, 0.2, ..., 1.0 [Yade Test3.py; Kratos
    Chung_Ooi_test_3.py, which also runs e = 0]; alumina and cast iron. Expected (MODEL.md 3: with
    beta = ln e / sqrt(ln^2 e + pi^2) and the net normal force not clipped, the rebound speed is e
    times the impact speed at any speed; an accurate ODE solution gives e to 1e-11): measured
    restitution = e within 0.005. At e = 0 (beta = -1, critical damping) the sphere never leaves:
    after 20 contact times its normal speed is below 0.005 of the impact speed, and the largest
    separating speed on the way is e^-2 = 0.1353 of it (the critically damped oscillator's value;
    a clipped force would release the sphere at about that speed)."""
    points = {}
    for name, material in (("alumina", ALUMINA), ("cast_iron", CAST_IRON)):
        for e in (0.2, 0.4, 0.6, 0.8, 1.0):
            system, radius, speed = _restitution_system(rec, name, material, e)
            scenes.step_through_contact(system, lambda s, r=radius: r - s.pos[0, 2], {}, 3 * STEPS_PER_CONTACT)
            measured = system.vel[0, 2] / speed
            rec.abs(f"{name}: restitution at e = {e:g}", measured, e, RESTITUTION_TOL, "input e (MODEL.md 3)")
            points.setdefault(name, []).append((e, measured))
        system, radius, speed = _restitution_system(rec, name, material, 0.0)
        peak_up = 0.0
        for _ in range(20 * STEPS_PER_CONTACT):
            system.run(1)
            peak_up = max(peak_up, system.vel[0, 2])
        rec.abs(f"{name}: normal speed / impact speed 20 t_c after impact, e = 0", system.vel[0, 2] / speed, 0.0,
                RESTITUTION_TOL, "input e = 0")
        rec.abs(f"{name}: largest separating speed / impact speed, e = 0", peak_up / speed, math.exp(-2.0),
                RESTITUTION_TOL, "critically damped oscillator: e^-2")
        points[name].insert(0, (0.0, system.vel[0, 2] / speed))
    fig = rec.figure("restitution", "Test 3: measured against input restitution", "input e", "measured e")
    fig.add("input = measured", [0.0, 1.0], [0.0, 1.0], "line")
    for name, pts in points.items():
        fig.add(name.replace("_", " "), [p[0] for p in pts], [p[1] for p in pts], "points")


# ---- Tests 4, 5, 6, 8: oblique impacts ---------------------------------------------------------

def _oblique(rec, tag, material, radius, v_n, v_t, spin_y, e, mu, wall="plane", wall_radius=None):
    """A sphere of `material` hits a rigid body (plane z = 0, or a rigid sphere wall whose top is at
    z = 0) with centre velocity (v_t, 0, -v_n) and spin (0, spin_y, 0). Returns (final velocity,
    final spin, slip before, slip after): the slip is the contact point's tangential velocity
    along x, v_x - R w_y (contact point at -R z from the centre), and the rigid-body sliding
    result (closed_forms.sliding_impact, with the model's lever arm R - delta/2)."""
    m = cf.sphere_mass(material["density"], radius)
    r_star = radius if wall == "plane" else radius * wall_radius / (radius + wall_radius)
    delta_max, _, t_c = cf.hertz_impact(m, r_star, cf.effective_modulus(material, RIGID), v_n)
    dt = t_c / STEPS_PER_CONTACT
    if wall == "plane":
        walls = [_plane("rigid")]
    else:
        walls = [{"name": "ball", "material": "rigid", "sphere": {"center": [0.0, 0.0, -wall_radius],
                                                                "radius": wall_radius}}]
    deck = _impact_deck(f"{tag}", {"s": material, "rigid": RIGID}, [("s", "s", e, mu), ("s", "rigid", e, mu)],
                        [("s", scenes.sphere([0.0, 0.0, radius + 5.5 * v_n * dt], radius, velocity=[v_t, 0.0, -v_n],
                                             angular_velocity=[0.0, spin_y, 0.0]))],
                        dt, 1.0, walls=walls)
    system, _ = scenes.build(deck, rec.work_dir)

    def overlap(s):
        if wall == "plane":
            return radius - s.pos[0, 2]
        return radius + wall_radius - np.linalg.norm(s.pos[0] - np.array([0.0, 0.0, -wall_radius]))

    scenes.step_through_contact(system, overlap, {}, 4 * STEPS_PER_CONTACT)
    v, w = np.array(system.vel[0]), np.array(system.omega[0])
    theory = cf.sliding_impact(v_n, v_t - radius * spin_y, e, mu, cf.hertz_lever_factor(delta_max, radius))
    return v, w, v_t - radius * spin_y, v[0] - radius * w[1], theory


def _coulomb_row(rec, label, dv, bound):
    rec.at_most(f"{label}: tangential impulse / Coulomb bound mu m (1+e) v_n", abs(dv) / bound, 1.0 + 1e-3,
                "Coulomb: |F_t| <= mu F_nH and int F_nH dt = m (1+e) v_n", MODEL_IDENTITY, ideal=None)


@case("chung-ooi-4", title="Oblique impact on a rigid plane: constant speed, different incident angles",
      group="Chung & Ooi (2011)", source=f"{SOURCE}, test 4; Maw, Barber & Fawcett (1976)",
      proves="tangential force, Coulomb limit and the spin it drives (plane, sliding regime)", quick=True)
def test_4(rec):
    """R = 0.0025 m, speed 3.9 m/s at incidence 5 ... 85 degrees from the normal, no spin, e = 0.98,
    mu = 0.092 [Yade Test4.py, Kratos Benchmark4]; alumina and Al alloy on the rigid plane.
    Expected: normal restitution 0.98 at every angle (the normal force does not depend on the
    tangential motion); where the contact slides throughout (tan(theta) > 7/2 mu (1+e) = 0.638, with
    margin: theta >= 45 deg), the tangential restitution v_t'/v_t = 1 - mu (1+e) / tan(theta) and
    the spin R w' = 5/2 mu (1+e) v_n (rigid-body theory, the paper's theoretical line); at 5 ... 30
    deg, where no closed form exists, the tangential restitution within 0.03 of the paper's curve
    (PAPER_T4; dembond comes within 0.015); and the tangential impulse within the Coulomb bound."""
    speed, radius, e, mu = 3.9, 0.0025, 0.98, 0.092
    curves = {}
    for name, material in (("alumina", ALUMINA), ("Al alloy", AL_ALLOY)):
        for deg in INCIDENCE_DEG:
            th = math.radians(deg)
            v_n, v_t = speed * math.cos(th), speed * math.sin(th)
            v, w, _, _, theory = _oblique(rec, f"co4-{name[:2]}-{deg:g}", material, radius, v_n, v_t, 0.0, e, mu)
            e_t = v[0] / v_t
            curves.setdefault(name, []).append((deg, e_t, radius * w[1] / speed))
            label = f"{name}, {deg:g} deg"
            if deg in (15.0, 45.0, 65.0, 85.0):
                rec.abs(f"{label}: normal restitution", v[2] / v_n, e, RESTITUTION_TOL, "input e")
                _coulomb_row(rec, label, v_t - v[0], mu * (1.0 + e) * v_n)
            if deg <= 30.0:
                paper = PAPER_T4[name]
                rec.abs(f"{label}: tangential restitution v_t'/v_t", e_t,
                        float(np.interp(deg, [p[0] for p in paper], [p[1] for p in paper])), PAPER_CURVE_TOL,
                        "paper's curve (digitised by Kratos)", PAPER_CURVE)
            if theory["final_slip"] >= SLIDING_MARGIN * v_t and deg in (45.0, 65.0, 85.0):
                rec.rel(f"{label}: tangential restitution v_t'/v_t", e_t, 1.0 - theory["dv_t"] / v_t, SLIDING_TOL,
                        "rigid-body sliding: 1 - mu (1+e)/tan(theta)")
                rec.rel(f"{label}: R w' [m/s]", radius * w[1], theory["d_rw"], SLIDING_TOL,
                        "rigid-body sliding: 5/2 mu (1+e) v_n")
    degs = np.linspace(1.0, 89.0, 177)
    tan_c = 3.5 * mu * (1.0 + e)
    line = [1.0 - mu * (1.0 + e) / math.tan(math.radians(d)) if math.tan(math.radians(d)) >= tan_c else 5.0 / 7.0
            for d in degs]
    fig = rec.figure("tangential-restitution", "Test 4: tangential restitution against incident angle",
                     "incident angle [deg]", "v_t' / v_t")
    fig.add("rigid body (sliding; 5/7 rolling)", degs, line, "dashed")
    for name, points in PAPER_T4.items():
        _paper_points(fig, f"paper, {name}", points)
    for name, pts in curves.items():
        fig.add(f"dembond, {name}", [p[0] for p in pts], [p[1] for p in pts], "points")


@case("chung-ooi-5", title="Oblique impact on a rigid plane: constant normal, different tangential velocities",
      group="Chung & Ooi (2011)", source=f"{SOURCE}, test 5; Maw, Barber & Fawcett (1976)",
      proves="the normalised recoil and spin of Maw et al.'s theory in the sliding regime", quick=True)
def test_5(rec):
    """R = 1e-5 m, normal speed 5 m/s, tangential speed 5 tan(theta), theta = 5 ... 85 deg, no spin,
    e = 1, mu = 0.3 [Kratos Benchmark5 and benchmark5DEM.mdpa; PySPH Test5]; steel and polyethylene.
    In the paper's normalisation psi_1 = V_t / (mu v_n) (incident) and psi_2 = V_t' / (mu v_n')
    (recoil, V the contact point's tangential velocity), sliding throughout for psi_1 > 7/2 (1+e)
    = 7 gives psi_2 = (psi_1 - 7)/e and R w' / (mu v_n) = 5/2 (1+e) = 5 (rigid-body theory)."""
    v_n, radius, e, mu = 5.0, 1.0e-5, 1.0, 0.3
    curves = {}
    for name, material in (("steel", STEEL), ("polyethylene", POLYETHYLENE)):
        for deg in INCIDENCE_DEG:
            v_t = v_n * math.tan(math.radians(deg))
            v, w, slip0, slip1, theory = _oblique(rec, f"co5-{name[:2]}-{deg:g}", material, radius, v_n, v_t, 0.0,
                                                  e, mu)
            psi1, psi2 = slip0 / (mu * v_n), slip1 / (mu * v[2])
            spin = radius * w[1] / (mu * v_n)
            curves.setdefault(name, []).append((psi1, psi2, spin))
            label = f"{name}, psi_1 = {psi1:.2f}"
            if deg in (20.0, 50.0):
                _coulomb_row(rec, label, v_t - v[0], mu * (1.0 + e) * v_n)
            if theory["final_slip"] >= SLIDING_MARGIN * slip0 and deg in (75.0, 85.0):
                src = "rigid-body sliding (Maw et al. 1976)"
                rec.rel(f"{label}: recoil psi_2 = V_t'/(mu v_n')", psi2, theory["final_slip"] / (mu * e * v_n),
                        SLIDING_TOL, src + ": (psi_1 - 7/2 (1+e))/e")
                rec.rel(f"{label}: R w'/(mu v_n)", spin, theory["d_rw"] / (mu * v_n), SLIDING_TOL,
                        src + ": 5/2 (1+e)")
    x = np.linspace(0.0, 14.0, 141)
    line = np.where(x >= 3.5 * (1.0 + e), (x - 3.5 * (1.0 + e)) / e, np.nan)
    fig = rec.figure("recoil", "Test 5: normalised recoil against normalised incident angle",
                     "psi_1 = V_t / (mu v_n)", "psi_2 = V_t' / (mu v_n')")
    fig.add("rigid body, sliding", x, line, "dashed")
    _paper_points(fig, "paper, steel (DEM)", PAPER_T5["steel"])
    _paper_points(fig, "paper, FEM", PAPER_T5["FEM"])
    for name, pts in curves.items():
        pts = [p for p in pts if p[0] <= 14.0]   # the paper's range
        fig.add(f"dembond, {name}", [p[0] for p in pts], [p[1] for p in pts], "points")


def _spin_impact_case(rec, test, wall, wall_radius=None):
    """Tests 6 and 8: R = 0.1 m at 0.2 m/s normal, no tangential centre velocity, a spin whose
    contact-point speed is v_n tan(theta), e = 0.5, mu = 0.4."""
    v_n, radius, e, mu = 0.2, 0.1, 0.5, 0.4
    curves = {}
    for name, material in (("Al alloy", AL_ALLOY), ("nylon", NYLON)):
        for deg in INCIDENCE_DEG:
            slip = v_n * math.tan(math.radians(deg))
            v, w, slip0, slip1, theory = _oblique(rec, f"co{test}-{name[:2]}-{deg:g}", material, radius, v_n, 0.0,
                                                  -slip / radius, e, mu, wall=wall, wall_radius=wall_radius)
            x = 3.5 * mu * (1.0 + e) * v_n / slip0
            beta = -slip1 / slip0
            curves.setdefault(name, []).append((x, beta, slip0 / v_n, slip1 / v[2]))
            label = f"{name}, {deg:g} deg"
            if deg in (20.0, 50.0):
                _coulomb_row(rec, label, v[0], mu * (1.0 + e) * v_n)
            if theory["final_slip"] >= SLIDING_MARGIN * slip0 and deg in (75.0, 85.0):
                src = "rigid-body sliding (Maw et al. 1976)"
                rec.rel(f"{label}: contact-point restitution beta = -V_t'/V_t", beta, -theory["final_slip"] / slip0,
                        SLIDING_TOL,
                        src + ": 7/2 mu (1+e) v_n / V_t - 1")
                rec.rel(f"{label}: tangential centre speed gained / (mu (1+e) v_n)", -v[0] / theory["dv_t"], 1.0,
                        SLIDING_TOL, src)
                rec.abs(f"{label}: normal restitution", v[2] / v_n, e, RESTITUTION_TOL, "input e")
    xs = np.linspace(0.0, 1.0, 51)
    fig = rec.figure("beta", f"Test {test}: contact-point restitution against 7/2 mu (1+e) v_n / V_t",
                     "7/2 mu (1+e) v_n / V_t", "beta = -V_t' / V_t")
    fig.add("rigid body, sliding", xs, xs - 1.0, "dashed")
    if test == 6:
        _paper_points(fig, "paper, Al alloy", PAPER_T6["Al alloy"])
    for name, pts in curves.items():
        fig.add(f"dembond, {name}", [p[0] for p in pts], [p[1] for p in pts], "points")


@case("chung-ooi-6", title="Impact on a rigid plane: constant normal velocity, different angular velocities",
      group="Chung & Ooi (2011)", source=f"{SOURCE}, test 6; Maw, Barber & Fawcett (1976)",
      proves="the w x r term of the contact velocity and the spin-driven tangential force (plane)", quick=True)
def test_6(rec):
    """Sphere R = 0.1 m at 0.2 m/s normal, no tangential centre velocity, spin w with contact-point
    speed R w = v_n tan(theta), theta = 5 ... 85 deg [Kratos Benchmark6, benchmark6DEM.mdpa];
    e = 0.5, mu = 0.4; Al alloy and nylon on the rigid plane. Expected where the contact slides
    throughout (tan(theta) > 7/2 mu (1+e) = 2.1, with margin: 75 and 85 deg): beta = -V_t'/V_t =
    7/2 mu (1+e) v_n / V_t - 1 and a tangential centre speed mu (1+e) v_n (rigid-body theory)."""
    _spin_impact_case(rec, 6, "plane")


@case("chung-ooi-7", title="Two identical spheres: constant normal velocity, varying angular velocities",
      group="Chung & Ooi (2011)", source=f"{SOURCE}, test 7 (the paper's result as tabulated by Kratos)",
      proves="the contact-point velocity uses w x r with the right lever arms on both spheres", quick=True)
def test_7(rec):
    """R = 0.10 m, each sphere at 0.2 m/s towards the other, spins +w and -w about the same axis
    across the line of centres, w = (v/R) tan(theta) for theta = 5, 45, 85 deg (0.175 ... 22.86
    rad/s); e = 0.5, mu = 0.4; Al alloy [Kratos benchmark7DEM.mdpa] and copper [PySPH Test7]. Both
    contact surfaces move at w a there, so nothing loads the tangential spring: the paper's result
    (Kratos' paper_data/benchmark7_graph{1,2}.dat) is a final tangential centre velocity 0 and
    unchanged spins. Asserted: slip < 1e-9 w R and tangential force < 1e-9 F_n during the contact,
    spins unchanged within 1e-9, normal restitution 0.5 within 0.005. Control (not in the paper):
    equal spins +w (a code without the w x r terms passes the first part): the spheres slide, and
    rigid-body theory gives dv_t = mu (1+e) v = 0.12 m/s and dw = 5/2 dv_t / R = 3 rad/s (1 %)."""
    speed, radius, e, mu = 0.2, 0.10, 0.5, 0.4
    omegas = [speed / radius * math.tan(math.radians(d)) for d in (5.0, 45.0, 85.0)]
    for name, material in (("Al alloy", AL_ALLOY), ("copper", COPPER)):
        m = cf.sphere_mass(material["density"], radius)
        dt = _hertz_dt(m / 2.0, radius / 2.0, cf.effective_modulus(material, material), 2.0 * speed)
        for omega, spin_1 in [(w, -w) for w in omegas] + [(omegas[-1], omegas[-1])]:
            deck = _impact_deck(f"co7-{name[:2]}-{omega:.3f}-{spin_1 > 0}", {"s": material}, [("s", "s", e, mu)],
                                [("s", scenes.sphere([0.0, 0.0, 0.0], radius, velocity=[speed, 0.0, 0.0],
                                                     angular_velocity=[0.0, 0.0, omega])),
                                 ("s", scenes.sphere([2.0 * radius + 5.5 * 2.0 * speed * dt, 0.0, 0.0], radius,
                                                     velocity=[-speed, 0.0, 0.0],
                                                     angular_velocity=[0.0, 0.0, spin_1]))], dt, 1.0)
            system, _ = scenes.build(deck, rec.work_dir)

            def slip(s):
                d = s.pos[1] - s.pos[0]
                dist = np.linalg.norm(d)
                n = d / dist
                a = radius - 0.5 * (2.0 * radius - dist)
                v_rel = (s.vel[1] + np.cross(s.omega[1], -a * n)) - (s.vel[0] + np.cross(s.omega[0], a * n))
                return np.linalg.norm(v_rel - np.dot(v_rel, n) * n)

            def tangential_force(s):
                n = (s.pos[1] - s.pos[0]) / np.linalg.norm(s.pos[1] - s.pos[0])
                return np.linalg.norm(s.force[1] - np.dot(s.force[1], n) * n)

            _, delta, probe = scenes.step_through_contact(
                system, lambda s: 2.0 * radius - np.linalg.norm(s.pos[1] - s.pos[0]),
                {"slip": slip, "f_t": tangential_force, "f_n": lambda s: s.force[1, 0]}, 3 * STEPS_PER_CONTACT)
            inside = delta > 0.0
            if spin_1 < 0:
                label = f"{name}, w = {omega:.3f} rad/s"
                paper = "paper: no slip, spins unchanged"
                rec.at_most(f"{label}: largest slip / (w R)", probe["slip"][inside].max() / (omega * radius), 1e-9,
                            paper, PAPER_CURVE)
                rec.at_most(f"{label}: largest tangential / normal force", probe["f_t"][inside].max()
                            / probe["f_n"].max(), 1e-9, paper, PAPER_CURVE)
                for k, w0 in ((0, omega), (1, -omega)):
                    rec.rel(f"{label}: final / initial spin, sphere {k + 1}", system.omega[k, 2] / w0, 1.0, 1e-9,
                            paper, PAPER_CURVE)
                    rec.abs(f"{label}: normal restitution, sphere {k + 1}", (2 * k - 1) * system.vel[k, 0] / speed,
                            e, RESTITUTION_TOL, "input e (pair damping, m* = m/2)")
                rec.at_most(f"{label}: spin off the initial axis / w", np.abs(system.omega[:, :2]).max() / omega,
                            1e-9, paper, PAPER_CURVE)
                rec.at_most(f"{label}: tangential centre speed / (w R)",
                            np.abs(system.vel[:, 1:]).max() / (omega * radius), 1e-9, paper, PAPER_CURVE)
            else:
                label = f"{name}, control: equal spins {omega:.2f} rad/s"
                dv_th = mu * (1.0 + e) * speed
                src = "rigid-body sliding: mu (1+e) v, 5/2 mu (1+e) v / R"
                rec.rel(f"{label}: tangential speed change [m/s]", system.vel[1, 1], dv_th, 0.01, src)
                rec.rel(f"{label}: spin change [rad/s]", omega - system.omega[1, 2], 2.5 * dv_th / radius, 0.01, src)
                rec.at_most(f"{label}: mirror symmetry |v_y,0 + v_y,1| / dv_t",
                            abs(system.vel[0, 1] + system.vel[1, 1]) / dv_th, 1e-9, "symmetry", MODEL_IDENTITY)
                rec.at_most(f"{label}: mirror symmetry |w_0 - w_1| / w", abs(system.omega[0, 2] - system.omega[1, 2])
                            / omega, 1e-9, "symmetry", MODEL_IDENTITY)


@case("chung-ooi-8", title="Impact of a sphere on a larger rigid sphere: constant normal, varying angular velocity",
      group="Chung & Ooi (2011)", source=f"{SOURCE}, test 8; Maw, Barber & Fawcett (1976)",
      proves="the same as test 6 through the curved (sphere-wall) contact, R* = R R_w / (R + R_w)", quick=True)
def test_8(rec):
    """Test 6's sphere (R = 0.1 m, 0.2 m/s normal, spin with contact-point speed v_n tan(theta),
    e = 0.5, mu = 0.4; Al alloy and nylon) hits a sphere of radius 0.5 m at rest. Kratos
    (benchmark8DEM.mdpa) gives that sphere 1000 times the density and modulus, i.e. it stands for
    a rigid body of infinite mass; here it is a rigid sphere wall. Expected as in test 6 (the
    rigid-body result does not depend on the curvature)."""
    _spin_impact_case(rec, 8, "sphere", wall_radius=0.5)
