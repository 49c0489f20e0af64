"""Without bond damping, gather_loads finishes each particle itself (kernels/step.py): one pass
instead of gather_loads then finish_step. Both orders must give the same state bit for bit: the
particle damping, the ledger terms, the kicks, the drift and the list-displacement maxima.

The scene has what the finishing touches: particle damping (translational and rotational),
gravity, walls (one of them moving), friction and rolling resistance (spins and torques), a driven
group and an externally loaded one, and spheres in contact when the step is evaluated.
"""

import numpy as np
import pytest

from dembond.deck import load_deck
from dembond.engine.setup import build_system
from dembond.kernels.step import finish_step, gather_loads

DECK = """\
name: fused-finish
materials:
  glass: {density: 2500.0, youngs_modulus: 7.0e10, poisson_ratio: 0.25}
interactions:
  - {materials: [glass, glass], restitution: 0.5, friction: 0.5, rolling_friction: 0.02}
particles:
  - material: glass
    lattice: {kind: fcc, region: {box: {min: [0, 0, 0], max: [4.0e-3, 4.0e-3, 4.0e-3]}}, radius: 5.0e-4}
walls:
  - {name: floor, material: glass, plane: {point: [0, 0, 1.0e-4], normal: [0, 0, 1]}}
  - {name: top, material: glass, plane: {point: [0, 0, 3.6e-3], normal: [0, 0, -1]},
     motion: {velocity: [0, 0, -0.5]}}
groups:
  - {name: pushed, ids: [0, 1], motion: {velocity: [0.1, 0.0, 0.2]}}
  - {name: loaded, ids: [5], load: {force: [0, 0.3, -0.5], torque: [1.0e-5, 0, 0]}}
gravity: [0, 0, -9.81]
particle_damping: {translational: 0.3, rotational: 0.2}
time: {end: 1.0e-5, dt: 2.0e-8}
"""

STATE = ("pos", "vel", "omega", "force", "torque", "energy")


def _system(tmp_path):
    path = tmp_path / "deck.yaml"
    path.write_text(DECK)
    system, _ = build_system(load_deck(path))
    system.initialise()
    system.run(200)  # walls pressed in, contacts formed, springs loaded
    assert system.bond_i.shape[0] == 0
    return system


@pytest.mark.parametrize("kick, drift_next", [(True, True), (True, False), (False, False)])
def test_one_pass_finish_equals_two_passes(tmp_path, kick, drift_next):
    system = _system(tmp_path)
    P, C, B, W, K = system._particles, system._pairs, system._bonds, system._walls, system._work
    half_skin = 0.5 * system.skin
    args = (system.dt, system.gravity, kick)
    saved = {name: getattr(P, name).copy() for name in STATE}
    wall_hist = W.hist.copy()

    gather_loads(*args, True, drift_next, half_skin, system.damp_t, system.damp_r, P, C, B, W, K)
    fused = {name: getattr(P, name).copy() for name in STATE}
    fused_max = K.blk_max.copy()

    for name in STATE:
        getattr(P, name)[:] = saved[name]
    W.hist[:] = wall_hist
    K.blk_max[:] = -1.0
    gather_loads(*args, False, drift_next, half_skin, system.damp_t, system.damp_r, P, C, B, W, K)
    finish_step(system.dt, half_skin, system.damp_t, system.damp_r, kick, drift_next, P, B, K)

    assert system.damp_t != 0.0 and system.damp_r != 0.0
    assert np.any(C.touching) and np.any(np.abs(fused["torque"]) > 0.0)
    for name in STATE:
        assert np.array_equal(fused[name], getattr(P, name)), name
    assert np.array_equal(fused_max, K.blk_max)
    if drift_next:
        assert np.max(fused_max) > 0.0
