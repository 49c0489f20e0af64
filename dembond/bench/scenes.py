"""The benchmark scenes (issue 5): decks under configs/bench/ and how many steps the harness times.

The scenes are those of ../shared/peers (S1 settle, S2 bonded block, S3 free flight), with the same
particles, stiffnesses and time steps as the peers' LAMMPS and LIGGGHTS inputs, so the throughputs
compare pair by pair. S1 starts from an FCC(111) bed that no deck source makes; `ensure_scene_data`
writes it (the same formulas as the peers' gen.py, no random numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

BENCH_DIR = Path(__file__).resolve().parents[2] / "configs" / "bench"
DIAMETER = 1.0e-3


@dataclass(frozen=True)
class BenchScene:
    name: str
    deck: str            # file under configs/bench/
    untimed_steps: int   # run first, not timed (the peers' untimed settling run)
    timed_steps: int
    peer: str | None     # ../shared/peers scene id (s1, s2, s3), None: no peer runs it
    peer_n: int
    kind: str = "run"    # "run": time steps of the deck; "pack": time making its particles

    @property
    def deck_path(self) -> Path:
        return BENCH_DIR / self.deck


SCENES = [
    # The README's first run: what its compile costs (`dembond bench two-sphere --cold`).
    BenchScene("two-sphere-impact", "../two_sphere_impact.yaml", 0, 200, None, 0),
    BenchScene("free-flight-10k", "s3_free_flight_10k.yaml", 100, 10000, "s3", 10000),
    BenchScene("settle-10k", "s1_settle_10k.yaml", 1500, 2500, "s1", 10000),
    BenchScene("settle-40k", "s1_settle_40k.yaml", 1500, 2500, "s1", 40000),
    BenchScene("block-16k", "s2_block_16k.yaml", 0, 600, "s2", 16000),
    BenchScene("block-64k", "s2_block_64k.yaml", 0, 600, "s2", 64000),
    BenchScene("block-unbreakable-16k", "s2_block_unbreakable_16k.yaml", 0, 600, "s2", 16000),
    BenchScene("block-unbreakable-64k", "s2_block_unbreakable_64k.yaml", 0, 600, "s2", 64000),
    BenchScene("pack-50k", "pack_50k.yaml", 0, 0, None, 0, kind="pack"),
]


def scene_by_name(name: str) -> BenchScene:
    for scene in SCENES:
        if scene.name == name:
            return scene
    raise KeyError(name)


def fcc111_bed(nx: int, ny: int, nz: int, eps: float = 1.0e-6) -> np.ndarray:
    """The S1 initial state: hexagonal layers stacked ABC (FCC with (111) horizontal), in-plane
    spacing s = d (1 + eps), a gap eps d to the floor and the x0, y0 walls; x fastest, then y, z
    (../shared/peers/README.md, scene S1)."""
    radius = 0.5 * DIAMETER
    s = DIAMETER * (1.0 + eps)
    gap = eps * DIAMETER
    offsets = [(0.0, 0.0), (0.5 * s, s * math.sqrt(3.0) / 6.0), (0.0, s * math.sqrt(3.0) / 3.0)]
    k, j, i = (a.ravel() for a in np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij"))
    ox = np.array([offsets[m][0] for m in range(3)])[k % 3]
    oy = np.array([offsets[m][1] for m in range(3)])[k % 3]
    x = radius + gap + ox + i * s + (j % 2) * 0.5 * s
    y = radius + gap + oy + j * s * math.sqrt(3.0) / 2.0
    z = radius + gap + k * s * math.sqrt(2.0 / 3.0)
    return np.stack([x, y, z], axis=1)


S1_LAYOUTS = {10000: (25, 20, 20), 40000: (50, 40, 20)}


def ensure_scene_data(directory: Path = BENCH_DIR) -> None:
    """Write data/s1_N*.csv (x, y, z, radius) next to the decks if missing."""
    data = directory / "data"
    data.mkdir(exist_ok=True)
    for n, layout in S1_LAYOUTS.items():
        path = data / f"s1_N{n}.csv"
        if path.is_file():
            continue
        points = fcc111_bed(*layout)
        table = np.column_stack([points, np.full(len(points), 0.5 * DIAMETER)])
        tmp = path.with_suffix(".csv.tmp")
        np.savetxt(tmp, table, delimiter=",", header="x,y,z,radius", comments="", fmt="%.17g")
        tmp.replace(path)
