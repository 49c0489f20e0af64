"""Resume identity (ARCHITECTURE.md, issue 2): a run of 2N steps equals N steps, a kill, and a resume.

A settling bed with friction, walls and neighbour rebuilds, so the contact histories, the Verlet
list and the output files all have to survive the interruption exactly. Comparisons are exact:
every array of the final checkpoint, every dataset of results.h5 and every byte of
timeseries.csv.
"""

import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

DT = 2.0e-6
N_STEPS = 1500  # the uninterrupted run has 2N


def _deck(tmp_path, name, end_steps):
    text = textwrap.dedent(f"""\
        name: {name}
        materials:
          bead: {{density: 2500.0, youngs_modulus: 5.0e7, poisson_ratio: 0.25}}
        interactions:
          - {{materials: [bead, bead], restitution: 0.5, friction: 0.5, rolling_friction: 0.02}}
        particles:
          - material: bead
            lattice:
              kind: hcp
              region: {{box: {{min: [0, 0, 0.0012], max: [0.0066, 0.0066, 0.012]}}}}
              radius: 5.0e-4
              spacing: 1.05e-3
          - material: bead
            list:
              - {{position: [0.0033, 0.0033, 0.0135], radius: 6.0e-4, velocity: [0.3, -0.2, -1.0],
                  angular_velocity: [0, 50, 0]}}
        walls:
          - {{name: floor, material: bead, plane: {{point: [0, 0, 0], normal: [0, 0, 1]}}}}
          - {{name: x0, material: bead, plane: {{point: [0, 0, 0], normal: [1, 0, 0]}}}}
          - {{name: x1, material: bead, plane: {{point: [0.0066, 0, 0], normal: [-1, 0, 0]}}}}
          - {{name: y0, material: bead, plane: {{point: [0, 0, 0], normal: [0, 1, 0]}}}}
          - {{name: y1, material: bead, plane: {{point: [0, 0.0066, 0], normal: [0, -1, 0]}}}}
        gravity: [0, 0, -9.81]
        time: {{end: {end_steps * DT!r}, dt: {DT!r}}}
        output:
          dir: {tmp_path / name}
          sample_every: {25 * DT!r}
          frames_every: {500 * DT!r}
          checkpoint_every: {250 * DT!r}
        """)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def _bonded_deck(tmp_path, name, end_steps):
    """A bonded FCC cluster thrown at a plate: bonds break in tension and shear during the run."""
    dt = 1.0e-8
    text = textwrap.dedent(f"""\
        name: {name}
        materials:
          glass: {{density: 2500.0, youngs_modulus: 7.0e10, poisson_ratio: 0.25}}
        interactions:
          - {{materials: [glass, glass], restitution: 0.5, friction: 0.5}}
        particles:
          - material: glass
            lattice:
              kind: fcc
              region: {{box: {{min: [0, 0, 0.56e-3], max: [4.0e-3, 4.0e-3, 4.5e-3]}}}}
              radius: 5.0e-4
              spacing: 1.0e-3
            velocity: [0.5, 0.0, -10.0]
        bonds:
          normal_stiffness: 1.0e13
          shear_stiffness: 4.0e12
          normal_strength: 5.0e6
          shear_strength: 5.0e6
          damping: {{normal: 0.05, tangential: 0.05}}
          scatter: {{strength: {{distribution: weibull, modulus: 5}}}}
        walls:
          - {{name: plate, material: glass, plane: {{point: [0, 0, 0], normal: [0, 0, 1]}}}}
        time: {{end: {end_steps * dt!r}, dt: {dt!r}}}
        output:
          dir: {tmp_path / name}
          sample_every: {200 * dt!r}
          frames_every: {2000 * dt!r}
          checkpoint_every: {1000 * dt!r}
        """)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


BONDED_STEPS = 12000


def _dembond(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "dembond.cli", *map(str, args)], capture_output=True, text=True,
                          **kwargs)


def _h5_contents(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def _assert_same_run(dir_a, dir_b):
    for name in ("timeseries.csv", "bonds_broken.csv"):
        assert (dir_a / name).read_bytes() == (dir_b / name).read_bytes(), name
    for name in ("results.h5", "checkpoint.h5"):
        a, b = _h5_contents(dir_a / name), _h5_contents(dir_b / name)
        assert a.keys() == b.keys(), name
        for key in a:
            assert np.array_equal(a[key], b[key]), f"{name}:{key} differs"
    paraview = sorted(p.relative_to(dir_a) for p in (dir_a / "paraview").rglob("*.*"))
    assert paraview and paraview == sorted(p.relative_to(dir_b) for p in (dir_b / "paraview").rglob("*.*"))
    for name in paraview:  # the ParaView files the resumed run wrote after its checkpoint too
        assert (dir_a / name).read_bytes() == (dir_b / name).read_bytes(), name


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The uninterrupted 2N-step run."""
    tmp = tmp_path_factory.mktemp("ref")
    result = _dembond("run", _deck(tmp, "full", 2 * N_STEPS), "--quiet")
    assert result.returncode == 0, result.stderr
    return tmp / "full"


def test_run_then_resume_until_equals_uninterrupted(tmp_path, reference):
    assert _dembond("run", _deck(tmp_path, "half", N_STEPS), "-q").returncode == 0
    result = _dembond("resume", tmp_path / "half" / "checkpoint.h5", "--until", 2 * N_STEPS * DT, "-q")
    assert result.returncode == 0, result.stderr
    _assert_same_run(reference, tmp_path / "half")


def _start_and_wait_for_checkpoint(deck):
    """Start a run and return the process once it has written a checkpoint past step 0."""
    proc = subprocess.Popen([sys.executable, "-m", "dembond.cli", "run", str(deck), "-q"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    info = deck.parent / deck.stem / "run_info.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if info.exists() and '"steps": 0,' not in info.read_text():
            return proc
        time.sleep(0.02)
    proc.kill()
    pytest.fail("the run wrote no checkpoint in time")


def test_sigkill_then_resume_equals_uninterrupted(tmp_path, reference):
    deck = _deck(tmp_path, "killed", 2 * N_STEPS)
    proc = _start_and_wait_for_checkpoint(deck)
    time.sleep(0.15)  # kill somewhere past the checkpoint, with rows written after it
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL, "the run finished before it could be killed"
    result = _dembond("resume", tmp_path / "killed" / "checkpoint.h5", "-q")
    assert result.returncode == 0, result.stderr
    _assert_same_run(reference, tmp_path / "killed")


def test_sigterm_checkpoints_and_says_how_to_resume(tmp_path, reference):
    deck = _deck(tmp_path, "stopped", 2 * N_STEPS)
    proc = _start_and_wait_for_checkpoint(deck)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run finished before the signal arrived")
    assert proc.returncode == 1
    assert "SIGTERM received" in err and "dembond resume" in err and "Traceback" not in err
    result = _dembond("resume", tmp_path / "stopped" / "checkpoint.h5", "-q")
    assert result.returncode == 0, result.stderr
    _assert_same_run(reference, tmp_path / "stopped")


def test_second_run_into_same_directory_is_refused(tmp_path):
    deck = _deck(tmp_path, "twice", 50)
    assert _dembond("run", deck, "-q").returncode == 0
    again = _dembond("run", deck, "-q")
    assert again.returncode == 2 and "--overwrite" in again.stderr
    assert _dembond("run", deck, "-q", "--overwrite").returncode == 0


@pytest.fixture(scope="module")
def bonded_reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bonded-ref")
    result = _dembond("run", _bonded_deck(tmp, "full", BONDED_STEPS), "--quiet")
    assert result.returncode == 0, result.stderr
    steps = [int(row.split(",")[1]) for row in (tmp / "full" / "bonds_broken.csv").read_text().splitlines()[1:]]
    half = BONDED_STEPS // 2
    assert sum(s <= half for s in steps) > 50 and sum(s > half for s in steps) > 5, \
        "bonds must break both before and after the interruption"
    return tmp / "full"


def test_bonded_run_with_breakage_resumes_exactly(tmp_path, bonded_reference):
    """Resume identity with bonds breaking during the run (issue 3): stored bond loads, states,
    events and the breakage log survive the interruption bit for bit."""
    assert _dembond("run", _bonded_deck(tmp_path, "half", BONDED_STEPS // 2), "-q").returncode == 0
    result = _dembond("resume", tmp_path / "half" / "checkpoint.h5", "--until", BONDED_STEPS * 1.0e-8, "-q")
    assert result.returncode == 0, result.stderr
    _assert_same_run(bonded_reference, tmp_path / "half")
