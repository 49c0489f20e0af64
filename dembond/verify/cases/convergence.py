"""Orders of convergence in dt, each measured from runs at three time steps (dt, dt/2, dt/4).

The observed order between two runs is log2(e(dt) / e(dt/2)) (closed_forms.convergence_order).
Expected (MODEL.md 6 and 9, dembond/engine/ledger.py): velocity Verlet conserves the energy of an
elastic scene to O(dt^2), and resolves a Hertz contact's duration to O(dt^2); once damping acts
its work is taken with half-step velocities and the ledger balances to O(dt).
"""

import math

import numpy as np

from .. import closed_forms as cf
from .. import scenes
from ..bonded import RADIUS, bond_deck, bonds_section, inertia, mass
from ..case import MODEL_IDENTITY, ORDER, case
from .chung_ooi import GLASS

ORDER_2 = (math.log2(3.0), math.log2(5.0))   # error ratio 3 ... 5 per halving
ORDER_1 = (0.7, 1.3)


def _order_rows(rec, label, dts, errors, expected, band, source):
    for dt, err in zip(dts, errors):
        rec.note(f"{label}: dt = {dt:.4g} s, error {err:.4g}")
    orders = cf.convergence_order(errors)
    for k, p in enumerate(orders):
        rec.within(f"{label}: order between dt/{2 ** k} and dt/{2 ** (k + 1)}", p, band[0], band[1], source, ORDER,
                   expected=expected)
    return orders


def _order_figure(rec, name, title, ylabel, dts, errors, expected):
    fig = rec.figure(name, title, "dt [s]", ylabel, logx=True, logy=True)
    fig.add("dembond", dts, errors, "points")
    fig.add(f"slope {expected}", dts, [errors[0] * (dt / dts[0]) ** expected for dt in dts], "dashed")


# ---- elastic energy: an undamped bonded block, from the run's ledger ----------------------------

def sc_block(n=3, gap=1.0e-3, seed=11, speed=1e-3, spin=0.3):
    """n x n x n simple cubic block, neighbours at 2R (1 + gap) (bonded; the diagonals are outside
    the contact radii), random velocities and spins with no net momentum or angular momentum."""
    d = 2.0 * RADIUS * (1.0 + gap)
    pos = np.array([(i * d, j * d, k * d) for i in range(n) for j in range(n) for k in range(n)], float)
    rng = np.random.default_rng(seed)
    vel = rng.normal(0.0, speed, pos.shape)
    omega = rng.normal(0.0, spin, pos.shape)
    vel -= vel.mean(axis=0)
    r = pos - pos.mean(axis=0)
    m, i_p = mass(), inertia()
    momentum = m * np.cross(r, vel).sum(axis=0) + i_p * omega.sum(axis=0)
    tensor = m * (np.sum(r * r) * np.eye(3) - r.T @ r) + pos.shape[0] * i_p * np.eye(3)
    rate = np.linalg.solve(tensor, momentum)
    vel -= np.cross(rate, r)
    omega -= rate
    return [scenes.sphere(p, RADIUS, velocity=v, angular_velocity=w) for p, v, w in zip(pos, vel, omega)]


def ledger_drift(run_dir):
    """Largest |balance - balance_0| over the run, relative to the largest ledger term (summary.json's
    energy.balance_drift_relative, recomputed here from timeseries.csv)."""
    series = scenes.timeseries(run_dir)
    balance = series["energy_balance"]
    terms = ("kinetic_energy", "contact_energy", "bond_energy", "dissipated_energy", "work_in")
    scale = max(float(np.max(np.abs(series[t]))) for t in terms)
    return float(np.max(np.abs(balance - balance[0]))) / scale, series


@case("energy-order-elastic", title="Energy ledger of an undamped bonded block: order of convergence in dt",
      group="Convergence", source="MODEL.md 9: elastic scenes conserve the total to O(dt^2) (velocity Verlet)",
      proves="the bond loads derive from the bond energy (conservative, objective update) and the ledger "
             "has every term", quick=True)
def energy_elastic(rec):
    """3 x 3 x 3 block, 54 bonds, no damping, no friction, no contact, random velocities and spins.
    `dembond run` at dt = 0.1, 0.05, 0.025 x 2/omega_max for the same simulated time (4000 steps of
    the coarsest), ledger sampled every coarse step: the largest drift of energy_balance (relative
    to the largest term) must fall 3-5 x per halving (order 2) and stay below 1e-2. A
    non-conservative bond law (F_s not carried consistently, a torque that is not the derivative
    of the energy) adds a drift that does not scale as dt^2."""
    spheres = sc_block()
    probe, scene = scenes.build(bond_deck("probe", spheres, bonds=bonds_section()), rec.work_dir)
    dt0 = 0.1 * scene.dt_info["bond_limit"]
    duration = 4000 * dt0
    dts = [dt0, dt0 / 2.0, dt0 / 4.0]
    errors = []
    for k, dt in enumerate(dts):
        deck = bond_deck(f"block-{k}", spheres, bonds=bonds_section(), dt=dt, end=duration)
        deck["output"] = {"sample_every": dt0, "frames_every": 0, "checkpoint_every": duration}
        run_dir, _ = scenes.run(deck, rec.work_dir)
        drift, series = ledger_drift(run_dir)
        errors.append(drift)
        # the scene must stay what it claims: every bond intact, no Hertz contact
        rec.abs(f"bonds intact at the end, dt/{2 ** k}", series["bonds_intact"][-1], 54, 0, "3 x 3 x 3 block",
                MODEL_IDENTITY)
        rec.at_most(f"largest contact energy, dt/{2 ** k} [J]", float(np.max(series["contact_energy"])), 0.0,
                    "gaps stay open", MODEL_IDENTITY)
        if k == 0:
            rec.at_most("energy drift at dt = 0.1 x 2/omega_max", drift, 1e-2, "MODEL.md 9", ORDER)
            balance = series["energy_balance"]
            rec.figure("balance", "Undamped block: ledger balance against time (coarsest dt)", "time [ms]",
                       "(balance - balance_0) / largest kinetic energy").add(
                "dembond (timeseries.csv)", series["time"] * 1e3, (balance - balance[0]) / max(
                    float(np.max(np.abs(series["kinetic_energy"]))), 1e-300), "line")
    _order_rows(rec, "energy drift", dts, errors, 2, ORDER_2, "MODEL.md 9: O(dt^2)")
    _order_figure(rec, "order", "Undamped block: energy drift against dt", "largest relative drift", dts, errors, 2)


# ---- damped energy: an impact with restitution 0.5 ----------------------------------------------

@case("energy-order-damped", title="Energy ledger of a damped impact: order of convergence in dt",
      group="Convergence", source="dembond/engine/ledger.py and MODEL.md 9: damping work with half-step "
      "velocities, O(dt)", proves="the damping work is booked in the ledger (a missing term would not converge)",
      quick=True)
def energy_damped(rec):
    """Two glass spheres (Chung & Ooi test 1: R = 0.01 m, 10 m/s each) with e = 0.5, frictionless,
    `dembond run` at dt = t_c/25, t_c/50, t_c/100 (t_c the elastic Hertz time) through the impact:
    the final ledger imbalance (relative to the initial kinetic energy) must fall by 2^(0.7 ... 1.3)
    per halving. The dissipated energy itself is half the kinetic energy times 1 - e^2 = 0.75, so a
    ledger without the damping work would be off by 75 % at every dt."""
    radius, speed, e = 0.010, 10.0, 0.5
    m = cf.sphere_mass(GLASS["density"], radius)
    t_c = cf.hertz_impact(m / 2.0, radius / 2.0, cf.effective_modulus(GLASS, GLASS), 2.0 * speed)[2]
    dts = [t_c / 25.0, t_c / 50.0, t_c / 100.0]
    gap = 0.3 * speed * t_c
    errors = []
    for k, dt in enumerate(dts):
        deck = scenes.deck(f"impact-{k}", {"glass": GLASS}, [scenes.interaction("glass", "glass", e, 0.0)],
                           spheres={"glass": [scenes.sphere([0.0, 0.0, 0.0], radius, velocity=[speed, 0.0, 0.0]),
                                              scenes.sphere([2.0 * radius + gap, 0.0, 0.0], radius,
                                                            velocity=[-speed, 0.0, 0.0])]},
                           dt=dt, end=2.5 * t_c)
        deck["output"] = {"sample_every": dts[0], "frames_every": 0, "checkpoint_every": 1.0}
        run_dir, _ = scenes.run(deck, rec.work_dir)
        series = scenes.timeseries(run_dir)
        ke0 = float(series["kinetic_energy"][0])
        errors.append(abs(float(series["energy_balance"][-1] - series["energy_balance"][0])) / ke0)
        if k == len(dts) - 1:
            rec.rel("dissipated / initial kinetic energy (finest dt)", float(series["dissipated_energy"][-1]) / ke0,
                    1.0 - e * e, 0.01, "1 - e^2 (MODEL.md 3: the rebound speed is e times the approach)")
    _order_rows(rec, "ledger imbalance", dts, errors, 1, ORDER_1, "ledger.py: O(dt) with damping")
    _order_figure(rec, "order", "Damped impact: ledger imbalance against dt", "imbalance / initial KE", dts, errors,
                  1)


# ---- contact time ------------------------------------------------------------------------------

@case("contact-time-order", title="Hertz contact time: order of convergence in dt", group="Convergence",
      source="Hertz t_c (Johnson 1985, section 11.4); velocity Verlet is second order (MODEL.md 6)",
      proves="the contact is integrated to the order of the scheme (no first-order switching error)", quick=True)
def contact_time(rec):
    """Chung & Ooi test 1 (glass spheres, 10 m/s each, e = 1) at dt = t_c/20, t_c/40, t_c/80: the
    error of the contact time (zero crossings of the overlap, interpolated) against the Hertz value
    must fall 3-5 x per halving (order 2)."""
    radius, speed = 0.010, 10.0
    m = cf.sphere_mass(GLASS["density"], radius)
    t_c = cf.hertz_impact(m / 2.0, radius / 2.0, cf.effective_modulus(GLASS, GLASS), 2.0 * speed)[2]
    dts = [t_c / 20.0, t_c / 40.0, t_c / 80.0]
    errors = []
    for k, dt in enumerate(dts):
        # the first touch at the same phase of a step for every dt: 2.5 steps of approach
        gap = 2.5 * 2.0 * speed * dt
        deck = scenes.deck(f"contact-{k}", {"glass": GLASS}, [scenes.interaction("glass", "glass", 1.0, 0.0)],
                           spheres={"glass": [scenes.sphere([0.0, 0.0, 0.0], radius, velocity=[speed, 0.0, 0.0]),
                                              scenes.sphere([2.0 * radius + gap, 0.0, 0.0], radius,
                                                            velocity=[-speed, 0.0, 0.0])]},
                           dt=dt, end=3.0 * t_c)
        system, _ = scenes.build(deck, rec.work_dir)
        t, delta, _ = scenes.step_through_contact(
            system, lambda s: 2.0 * radius - np.linalg.norm(s.pos[1] - s.pos[0]), {}, 400)
        errors.append(abs(scenes.contact_duration(t, delta) / t_c - 1.0))
    _order_rows(rec, "contact time error", dts, errors, 2, ORDER_2, "velocity Verlet: O(dt^2)")
    _order_figure(rec, "order", "Contact time: error against dt", "|t_c / t_c,Hertz - 1|", dts, errors, 2)
