"""Run one benchmark scene in this process and print its measurements as one JSON line.

Invoked by the harness as `python -m dembond.bench.worker SCENE THREADS` so that every run starts
with a fresh numba thread pool and its own memory. Setup (deck, particles, bonds), the first load
evaluation (which loads or compiles the kernels: "compile"), the untimed steps and the timed steps
are timed separately; only the timed steps count in the throughput.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numba

import dembond.kernels  # noqa: F401  (sets the threading-layer priority: before any numba thread starts)
from dembond.deck import load_deck
from dembond.bench.compiletime import CompileTimes
from dembond.bench.harness import GENERAL_ENV
from dembond.bench.scenes import ensure_scene_data, scene_by_name


def measure(scene_name: str, threads: int) -> dict:
    numba.set_num_threads(threads)
    from dembond.engine.setup import build_system
    from dembond.engine.specialise import skipped_work
    from dembond.kernels.observe import count_contacts
    from dembond.kernels.bonds import BOND_INTACT

    scene = scene_by_name(scene_name)
    ensure_scene_data()
    if scene.kind == "pack":
        return measure_pack(scene, threads)
    t0 = time.perf_counter()
    deck = load_deck(scene.deck_path)
    general = os.environ.get(GENERAL_ENV, "")
    system, _ = build_system(deck, general_kernels=True if general == "all" else
                             [name for name in general.split(",") if name])
    system.threads = threads
    t1 = time.perf_counter()
    system.initialise()
    t2 = time.perf_counter()
    if scene.untimed_steps:
        system.run(scene.untimed_steps)
    t3 = time.perf_counter()

    def contacts_per_particle():
        pairs = system.bonded_contact_pairs()[:2]
        return 2.0 * count_contacts(system.pos, system.radius, system.row_start, system.nbr, *pairs) / system.n

    contacts_start = contacts_per_particle()
    bonds_start = int((system.bond_state == BOND_INTACT).sum())
    rebuilds_start = system.rebuilds
    t4 = time.perf_counter()
    system.run(scene.timed_steps)
    t5 = time.perf_counter()
    stepping = t5 - t4
    n, nb = system.n, system.bond_i.shape[0]
    return {
        "scene": scene.name, "deck": str(scene.deck_path.name), "particles": n, "bonds": nb,
        "bonds_broken_in_window": bonds_start - int((system.bond_state == BOND_INTACT).sum()),
        "contacts_per_particle": 0.5 * (contacts_start + contacts_per_particle()),
        "neighbour_pairs_per_particle": system.nbr.shape[0] / n,
        "steps": scene.timed_steps, "untimed_steps": scene.untimed_steps, "dt": system.dt,
        "rebuilds_in_window": system.rebuilds - rebuilds_start, "threads": threads,
        "setup_s": t1 - t0, "compile_s": t2 - t1, "untimed_s": t3 - t2, "stepping_s": stepping,
        "particle_steps_per_s": n * scene.timed_steps / stepping,
        "bond_steps_per_s": nb * scene.timed_steps / stepping,
        "kernels": system.kernel_variant(), "skipped": skipped_work(system.kernel_flags),
        "threading_layer": _threading_layer(),
    }


def measure_pack(scene, threads: int) -> dict:
    """Time what `dembond pack` does for the scene's deck: particles made, packed and relaxed."""
    from dembond.engine.particles import build_particles

    t0 = time.perf_counter()
    deck = load_deck(scene.deck_path)
    reports = []
    particles = build_particles(deck, reports)
    seconds = time.perf_counter() - t0
    report = reports[0]
    return {"scene": scene.name, "deck": scene.deck_path.name, "particles": len(particles), "bonds": 0,
            "threads": threads, "setup_s": seconds, "pack_s": seconds,
            "solid_fraction": report.solid_fraction, "target_fraction": report.target_fraction,
            "coordination": report.coordination, "max_overlap": report.max_overlap,
            "threading_layer": _threading_layer()}


def _threading_layer() -> str:
    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run in this process
        return "none"


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    with CompileTimes() as compiled:
        row = measure(argv[0], int(argv[1]))
    row["compile_by_family"] = compiled.as_dict()
    print(json.dumps(row))


if __name__ == "__main__":
    main()
