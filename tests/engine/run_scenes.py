"""Small decks and helpers for the run-safety tests: runs of seconds, driven through the CLI in subprocesses."""

import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest


def impact_deck(tmp_path, name, end, dt=None, sample_every=1.0e-6, extra_time=None, checkpoint_every=2.0e-5):
    """Two glass spheres in a head-on impact (configs/two_sphere_impact.yaml): about 5 s per run.
    extra_time: more keys of the time section."""
    keys = ({"dt": dt} if dt is not None else {}) | (extra_time or {})
    time_keys = "".join(f"\n{' ' * 10}{key}: {value!r}" if not isinstance(value, bool) else
                        f"\n{' ' * 10}{key}: {str(value).lower()}" for key, value in keys.items())
    text = textwrap.dedent(f"""\
        name: {name}
        materials:
          glass: {{density: 2800.0, youngs_modulus: 4.8e10, poisson_ratio: 0.20}}
        interactions:
          - {{materials: [glass, glass], restitution: 1.0, friction: 0.0}}
        particles:
          - material: glass
            list:
              - {{position: [0.0, 0.0, 0.0], radius: 0.010, velocity: [10.0, 0.0, 0.0]}}
              - {{position: [0.0201, 0.0, 0.0], radius: 0.010, velocity: [-10.0, 0.0, 0.0]}}
        time:
          end: {end!r}
          rayleigh_fraction: 0.05{time_keys}
        output:
          dir: {tmp_path / name}
          sample_every: {sample_every!r}
          frames_every: 1.0e-5
          checkpoint_every: {checkpoint_every!r}
        """)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def slow_deck(tmp_path, name, steps=40000):
    """A settling bed of ~200 spheres (tests/engine/test_resume.py), long enough (several seconds) for
    a second process to find it running."""
    dt = 2.0e-6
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
        walls:
          - {{name: floor, material: bead, plane: {{point: [0, 0, 0], normal: [0, 0, 1]}}}}
          - {{name: x0, material: bead, plane: {{point: [0, 0, 0], normal: [1, 0, 0]}}}}
          - {{name: x1, material: bead, plane: {{point: [0.0066, 0, 0], normal: [-1, 0, 0]}}}}
          - {{name: y0, material: bead, plane: {{point: [0, 0, 0], normal: [0, 1, 0]}}}}
          - {{name: y1, material: bead, plane: {{point: [0, 0.0066, 0], normal: [0, -1, 0]}}}}
        gravity: [0, 0, -9.81]
        time: {{end: {steps * dt!r}, dt: {dt!r}}}
        output:
          dir: {tmp_path / name}
          sample_every: {100 * dt!r}
          frames_every: {4000 * dt!r}
          checkpoint_every: {1000 * dt!r}
        """)
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def dembond(*args, **kwargs):
    return subprocess.run([sys.executable, "-m", "dembond.cli", *map(str, args)], capture_output=True, text=True,
                          **kwargs)


def start(*args):
    return subprocess.Popen([sys.executable, "-m", "dembond.cli", *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for(predicate, proc=None, timeout=120.0, what="the run to get going"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the process ended (exit {proc.returncode}) before {what}: {proc.stderr.read()}")
        time.sleep(0.02)
    pytest.fail(f"timed out waiting for {what}")


def checkpointed(run_dir):
    """True once the run has written a checkpoint past step 0."""
    info = run_dir / "run_info.json"
    try:
        return '"steps": 0,' not in info.read_text()
    except OSError:
        return False


def h5_contents(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def assert_same_run(dir_a, dir_b, files=("results.h5", "checkpoint.h5")):
    for name in ("timeseries.csv", "bonds_broken.csv"):
        assert (dir_a / name).read_bytes() == (dir_b / name).read_bytes(), name
    for name in files:
        a, b = h5_contents(dir_a / name), h5_contents(dir_b / name)
        assert a.keys() == b.keys(), name
        for key in a:
            assert np.array_equal(a[key], b[key]), f"{name}:{key} differs"


def snapshot(run_dir):
    """Every file of a directory with its bytes and modification time."""
    return {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(run_dir.iterdir()) if p.is_file()}
