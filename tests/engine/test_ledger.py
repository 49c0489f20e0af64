"""The energy ledger (MODEL.md section 9) balances.

kinetic + gravitational + contact + bond + dissipated + released - work_in is constant in time:
to the integrator's O(dt^2) for elastic scenes (every term conservative or external work), and to
O(dt) once damping and friction act (their work is taken with half-step velocities). Each scene
has a term that a missing or mis-signed ledger entry would unbalance by far more than the
tolerance.
"""

import textwrap

import numpy as np

from dembond.deck import load_deck
from dembond.engine.ledger import LEDGER_COLUMNS, ledger
from dembond.engine.setup import build_system
from dembond.engine.system import System
from dembond.kernels.layout import ENERGY_BOND_DAMPING

CHAIN = """\
    materials:
      rock: {{density: 2650.0, youngs_modulus: 5.0e9, poisson_ratio: 0.25}}
    interactions:
      - {{materials: [rock, rock], restitution: 0.5, friction: 0.5}}
    particles:
      - material: rock
        lattice:
          kind: sc
          region: {{box: {{min: [0.0, -1.0e-3, -1.0e-3], max: [0.0122, 1.0e-3, 1.0e-3]}}}}
          radius: 1.0e-3
          spacing: 2.0002e-3
    bonds:
      normal_stiffness: 1.0e13
      shear_stiffness: 4.0e12
      normal_strength: .inf
      shear_strength: .inf
      damping: {{normal: {damping}, tangential: {damping}}}
    groups:
      - {{name: root, ids: [0], motion: fixed}}
      - {{name: tip, ids: [5], load: {{force: [0, 0.003, -0.01], torque: [1.0e-6, 0, 0]}}}}
    time: {{end: 1.0, bond_fraction: {fraction}}}
    """

BED = """\
    materials:
      bead: {{density: 2500.0, youngs_modulus: 5.0e7, poisson_ratio: 0.25}}
    interactions:
      - {{materials: [bead, bead], restitution: 0.4, friction: 0.5, rolling_friction: 0.05}}
    particles:
      - material: bead
        lattice:
          kind: hcp
          region: {{box: {{min: [0, 0, 0], max: [0.0044, 0.0044, 0.0066]}}}}
          radius: 5.0e-4
          spacing: 1.0e-3
    walls:
      - {{name: floor, material: bead, plane: {{point: [0, 0, 0], normal: [0, 0, 1]}}}}
      - {{name: lid, material: bead, plane: {{point: [0, 0, {lid}], normal: [0, 0, -1]}},
         motion: {{velocity: [0, 0, -0.02], start: 0.0}}}}
    gravity: [0, 0, -9.81]
    particle_damping: {{translational: 0.1, rotational: 0.1}}
    time: {{end: 1.0, rayleigh_fraction: {fraction}}}
    """


LID = 0.00592  # 20 um above the top layer: the lid presses on the bed within a few ms


def _system(tmp_path, template, **values):
    path = tmp_path / "deck.yaml"
    path.write_text(textwrap.dedent(template.format(**values)))
    system, _ = build_system(load_deck(path))
    system.initialise()
    return system


def _drift(system, steps, samples=20):
    """Largest change of the balance column, and the largest ledger term seen (the turnover)."""
    balance = LEDGER_COLUMNS.index("energy_balance")
    kinetic, terms = ledger(system)
    start = terms[balance]
    drift, turnover = 0.0, kinetic
    for _ in range(samples):
        system.run(steps // samples)
        kinetic, terms = ledger(system)
        drift = max(drift, abs(terms[balance] - start))
        turnover = max([turnover, kinetic] + [abs(t) for t in terms[:-1]])
    return drift, turnover


def test_undamped_loaded_chain_balances_to_second_order(tmp_path):
    """Elastic bonds, an axial/transverse tip load and a torque: work_in = load work, no dissipation.

    Expected: relative drift below 1e-5 and falling ~4x when dt halves (velocity Verlet)."""
    coarse, turnover = _drift(_system(tmp_path, CHAIN, damping=0.0, fraction=0.2), 4000)
    fine, _ = _drift(_system(tmp_path, CHAIN, damping=0.0, fraction=0.1), 8000)
    assert turnover > 0 and coarse / turnover < 1e-5
    assert 3.0 < coarse / fine < 5.0


def test_damped_chain_accounts_for_bond_damping(tmp_path):
    """With default bond damping the vibration energy goes into dissipated_energy: the balance
    drifts by under 1 % of what was dissipated (leaving the damping work out would drift by 100 %)."""
    system = _system(tmp_path, CHAIN, damping=0.7, fraction=0.2)
    drift, turnover = _drift(system, 20000)
    dissipated = ledger(system)[1][LEDGER_COLUMNS.index("dissipated_energy")]
    assert dissipated > 1e-2 * turnover  # damping did work ...
    assert drift < 0.01 * dissipated  # ... and the ledger has it to O(dt)


def test_settling_bed_with_friction_damping_and_a_moving_lid_balances(tmp_path):
    """Contacts with restitution, friction, rolling resistance, particle damping, gravity and a lid
    doing work: the balance holds to O(dt) (within 1 % of the turnover at 0.2 T_R, ~2x better at
    half the step)."""
    coarse, turnover = _drift(_system(tmp_path, BED, fraction=0.2, lid=LID), 3000)
    fine, _ = _drift(_system(tmp_path, BED, fraction=0.1, lid=LID), 6000)
    assert coarse / turnover < 1e-2
    assert fine < coarse


def test_an_older_checkpoint_resumes_with_its_bond_damping_work(tmp_path):
    """Checkpoints written before the bond damping's work was kept per particle held it per bond
    (bond_damp_work) beside a 4-column energy array. Resumed, each bond's work goes half to each of
    its bodies: the chain's particle p gets (w_{p-1,p} + w_{p,p+1}) / 2, the other terms are kept,
    and the ledger's dissipated energy is the same to rounding (1e-12 of it)."""
    system = _system(tmp_path, CHAIN, damping=0.7, fraction=0.2)
    system.run(2000)
    dissipated = ledger(system)[1][LEDGER_COLUMNS.index("dissipated_energy")]
    total = system.energy[:, ENERGY_BOND_DAMPING].sum()
    assert total > 0.0
    weights = np.arange(1.0, system.bond_i.shape[0] + 1.0)
    per_bond = total * weights / weights.sum()
    old = dict(system.state_arrays(), energy=system.energy[:, :4].copy(), bond_damp_work=per_bond)
    restored = System.from_state(old, system.state_scalars())
    assert list(zip(system.bond_i, system.bond_j)) == [(p, p + 1) for p in range(5)]  # the chain's bonds
    expected = 0.5 * (np.concatenate([[0.0], per_bond]) + np.concatenate([per_bond, [0.0]]))
    np.testing.assert_allclose(restored.energy[:, ENERGY_BOND_DAMPING], expected, rtol=1e-14)
    np.testing.assert_array_equal(restored.energy[:, :4], system.energy[:, :4])
    again = ledger(restored)[1][LEDGER_COLUMNS.index("dissipated_energy")]
    assert abs(again - dissipated) <= 1e-12 * dissipated
    restored.run(10)  # and it steps on
