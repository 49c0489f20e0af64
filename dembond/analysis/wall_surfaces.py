"""Triangle surfaces of the walls for the pictures (analysis/export.py walls_*.vtp).

One function per wall shape, registered in SURFACES by the shape's name as results.h5 stores it
(walls/shape): `surface(wall, position, box) -> (points [P, 3], triangles [T, 3])`, where `wall` is
the wall's fixed description (shape, axis, radius, length, ...), `position` its point or centre at
the frame, and `box` (lo, hi) the region worth drawing (the particles' bounding box plus a margin).
An infinite plane is drawn as its cut through that box; spheres and finite cylinders whole. A new
wall shape (a triangle mesh, say) plugs in by adding its function here.
"""

from __future__ import annotations

import itertools

import numpy as np

SPHERE_RINGS = 12     # latitude bands of a sphere mesh
ROUND_SEGMENTS = 32   # segments around a sphere or a cylinder


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors that make a right-handed frame with `normal`."""
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = _unit(np.cross(normal, helper))
    return u, np.cross(normal, u)


def _fan(centre_index: int, ring: np.ndarray, flip: bool = False) -> np.ndarray:
    nxt = np.roll(ring, -1)
    tri = np.stack([np.full_like(ring, centre_index), ring, nxt], axis=1)
    return tri[:, [0, 2, 1]] if flip else tri


def _band(ring_a: np.ndarray, ring_b: np.ndarray) -> np.ndarray:
    """Triangles joining two rings of equal length (quads split in two)."""
    a2, b2 = np.roll(ring_a, -1), np.roll(ring_b, -1)
    return np.concatenate([np.stack([ring_a, b2, ring_b], axis=1), np.stack([ring_a, a2, b2], axis=1)])


def plane_patch(wall: dict, position, box) -> tuple[np.ndarray, np.ndarray]:
    """The polygon where the plane cuts the box; a plane that misses the box gets the box's
    cross-section through its centre, moved onto the plane, so that it still shows where it is."""
    n = _unit(wall["axis"])
    p = np.asarray(position, dtype=np.float64)
    lo, hi = (np.asarray(b, dtype=np.float64) for b in box)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    offset = float(np.dot(p - centre, n))
    if abs(offset) >= float(np.dot(np.abs(n), half)):
        lo, hi = lo + offset * n, hi + offset * n
    corners = np.array(list(itertools.product(*zip(lo, hi))))
    side = (corners - p) @ n
    cut = []
    for a, b in itertools.combinations(range(8), 2):
        if np.count_nonzero(corners[a] != corners[b]) != 1:
            continue  # not a box edge
        if side[a] == 0.0:
            cut.append(corners[a])
        elif side[a] * side[b] < 0.0:
            cut.append(corners[a] + (corners[b] - corners[a]) * side[a] / (side[a] - side[b]))
    points = np.unique(np.round(np.array(cut), 12), axis=0)
    u, v = _basis(n)
    mid = points.mean(axis=0)
    points = points[np.argsort(np.arctan2((points - mid) @ v, (points - mid) @ u))]
    k = np.arange(points.shape[0])
    triangles = np.stack([np.zeros(k.size - 2, np.int64), k[1:-1], k[2:]], axis=1)
    return points, triangles


def sphere_mesh(wall: dict, position, box) -> tuple[np.ndarray, np.ndarray]:
    """A latitude-longitude sphere of the wall's radius about `position`."""
    r = wall["radius"]
    theta = np.linspace(0.0, np.pi, SPHERE_RINGS + 1)[1:-1]
    phi = np.linspace(0.0, 2.0 * np.pi, ROUND_SEGMENTS, endpoint=False)
    t, f = np.meshgrid(theta, phi, indexing="ij")
    rings = np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], axis=-1).reshape(-1, 3)
    points = np.asarray(position, dtype=np.float64) + r * np.vstack([[0, 0, 1], rings, [0, 0, -1]])
    ring = [1 + k * ROUND_SEGMENTS + np.arange(ROUND_SEGMENTS) for k in range(theta.size)]
    south = points.shape[0] - 1
    triangles = [_fan(0, ring[0], flip=True)] + [_band(a, b) for a, b in zip(ring[:-1], ring[1:])]
    triangles.append(_fan(south, ring[-1]))
    return points, np.concatenate(triangles)


def cylinder_mesh(wall: dict, position, box) -> tuple[np.ndarray, np.ndarray]:
    """A closed finite cylinder: lateral face and both end caps, `position` its centre."""
    axis = _unit(wall["axis"])
    u, v = _basis(axis)
    phi = np.linspace(0.0, 2.0 * np.pi, ROUND_SEGMENTS, endpoint=False)
    around = wall["radius"] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    c = np.asarray(position, dtype=np.float64)
    half = 0.5 * wall["length"] * axis
    points = np.vstack([c - half + around, c + half + around, c - half, c + half])
    bottom, top = np.arange(ROUND_SEGMENTS), ROUND_SEGMENTS + np.arange(ROUND_SEGMENTS)
    triangles = np.concatenate([_band(bottom, top), _fan(2 * ROUND_SEGMENTS, bottom, flip=True),
                                _fan(2 * ROUND_SEGMENTS + 1, top)])
    return points, triangles


SURFACES = {"plane": plane_patch, "sphere": sphere_mesh, "cylinder": cylinder_mesh}


def wall_surface(wall: dict, position, box) -> tuple[np.ndarray, np.ndarray]:
    try:
        surface = SURFACES[wall["shape"]]
    except KeyError:
        raise ValueError(f"no surface for wall shape {wall['shape']!r} (known: {sorted(SURFACES)})") from None
    return surface(wall, position, box)


def drawing_box(position: np.ndarray, radius: np.ndarray, margin: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """The particles' bounding box (spheres whole) grown by `margin` times its largest side."""
    lo = (position - radius[:, None]).min(axis=0)
    hi = (position + radius[:, None]).max(axis=0)
    pad = margin * float(np.max(hi - lo))
    return lo - pad, hi + pad
