"""The initial particles of a deck (lattices, lists, packings, files) and the selection of particle groups."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from dembond.deck import Deck
from dembond.deck.models import Group, Lattice, ListItem, Region

# Points within this fraction of a region's size from its boundary count as inside: lattice sites
# computed in floating point land on the boundary of a region that fits them exactly.
BOUNDARY_TOLERANCE = 1e-9
# Centres closer than this fraction of the scene's extent from the origin count as one centre.
COINCIDENT_TOLERANCE = 1e-12
# Grid points a lattice source may try (the sites kept are fewer): beyond it the spacing is a mistake.
MAX_LATTICE_SITES = 2e7

VECTOR_FIELDS = ("velocity", "angular_velocity", "force", "torque")
CSV_REQUIRED = ("x", "y", "z", "radius")
CSV_OPTIONAL = {"velocity": ("vx", "vy", "vz"), "angular_velocity": ("wx", "wy", "wz")}


@dataclass(frozen=True)
class ParticleSet:
    """Particles in deck order (sources in order, items in order); index = particle id.

    `material` indexes list(deck.materials); `force` and `torque` are constant external loads.
    """

    position: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    radius: np.ndarray
    material: np.ndarray
    force: np.ndarray
    torque: np.ndarray

    def __len__(self) -> int:
        return len(self.radius)


def build_particles(deck: Deck, reports: list | None = None) -> ParticleSet:
    """The deck's particles; the PackReport of each `pack` source is appended to `reports` if given."""
    chunks = []
    for k, source in enumerate(deck.particles):
        path = ("particles", k, source.kind)
        if source.list is not None:
            chunk = _from_list(source.list)
        elif source.lattice is not None:
            candidates = int(np.prod(lattice_counts(source.lattice), dtype=np.float64))
            if candidates > MAX_LATTICE_SITES:
                raise deck.error_at(path, f"the lattice would have about {candidates:.3g} sites, over the limit of "
                                          f"{MAX_LATTICE_SITES:.0e}: is the spacing ({source.lattice.spacing!r} m) "
                                          f"meant for this region?")
            chunk = {"position": lattice_sites(source.lattice)}
            chunk["radius"] = np.full(len(chunk["position"]), source.lattice.radius)
        elif source.file is not None:
            chunk = _from_file(deck, path, source.file)
        else:
            from .packing import pack_source

            position, radius, report = pack_source(deck, k)
            chunk = {"position": position, "radius": radius}
            if reports is not None:
                reports.append(report)
        if len(chunk["radius"]) == 0:
            raise deck.error_at(path, "makes no particles (is the region smaller than one sphere?)")
        chunk["material"] = np.full(len(chunk["radius"]), deck.material_index(source.material), np.int32)
        chunk["velocity"] = chunk.get("velocity", np.zeros((len(chunk["radius"]), 3))) + np.asarray(source.velocity)
        chunks.append(chunk)

    def joined(name, width):
        parts = [c.get(name, np.zeros((len(c["radius"]), width))) for c in chunks]
        return np.ascontiguousarray(np.concatenate(parts).astype(np.float64))

    _refuse_coincident(deck, joined("position", 3), [len(c["radius"]) for c in chunks])
    return ParticleSet(
        position=joined("position", 3),
        velocity=joined("velocity", 3),
        angular_velocity=joined("angular_velocity", 3),
        radius=np.concatenate([c["radius"] for c in chunks]).astype(np.float64),
        material=np.concatenate([c["material"] for c in chunks]),
        force=joined("force", 3),
        torque=joined("torque", 3),
    )


def _refuse_coincident(deck: Deck, position: np.ndarray, counts: list[int]) -> None:
    """Two particles at the same centre have no contact normal: the first force would be NaN. Refuse
    them as an input error naming both (centres equal to within COINCIDENT_TOLERANCE of the
    smallest scale of the scene)."""
    if len(position) < 2:
        return
    scale = max(float(np.max(np.abs(position))), 1e-300)
    cells = np.round(position / (COINCIDENT_TOLERANCE * scale)).astype(np.int64)
    _, first, inverse, count = np.unique(cells, axis=0, return_index=True, return_inverse=True,
                                         return_counts=True)
    inverse = inverse.reshape(-1)
    if count.max() < 2:
        return
    cell = int(np.argmax(count >= 2))
    i = int(first[cell])
    j = int(np.flatnonzero(inverse == cell)[1])
    source = int(np.searchsorted(np.cumsum(counts), j, side="right"))
    raise deck.error_at(("particles", source),
                        f"particles {i} and {j} are at the same position {position[j].tolist()}: two spheres "
                        f"with one centre have no contact normal; move or remove one of them")


def _from_list(items: list[ListItem]) -> dict:
    chunk = {"position": np.array([item.position for item in items], dtype=float),
             "radius": np.array([item.radius for item in items], dtype=float)}
    for name in VECTOR_FIELDS:
        chunk[name] = np.array([getattr(item, name) for item in items], dtype=float)
    return chunk


# ---- regions and lattices ----------------------------------------------------------------------

def region_bounds(region: Region) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box of a region."""
    if region.box is not None:
        return np.array(region.box.min, float), np.array(region.box.max, float)
    if region.sphere is not None:
        center, r = np.array(region.sphere.center, float), float(region.sphere.radius)
        return center - r, center + r
    cyl = region.cylinder
    axis, base = np.array(cyl.axis, float), np.array(cyl.base, float)
    ends = np.stack([base, base + cyl.height * axis])
    # A disc of radius R with normal a reaches R * sqrt(1 - a_d^2) along axis d.
    reach = cyl.radius * np.sqrt(np.clip(1.0 - axis**2, 0.0, None))
    return ends.min(axis=0) - reach, ends.max(axis=0) + reach


def inside_region(region: Region, points: np.ndarray, clearance: float = 0.0) -> np.ndarray:
    """Mask of points at least `clearance` inside the region (clearance = radius: whole sphere inside)."""
    lo, hi = region_bounds(region)
    tol = BOUNDARY_TOLERANCE * float(np.linalg.norm(hi - lo))
    if region.box is not None:
        return np.all((points - clearance >= lo - tol) & (points + clearance <= hi + tol), axis=1)
    if region.sphere is not None:
        dist = np.linalg.norm(points - np.array(region.sphere.center, float), axis=1)
        return dist <= region.sphere.radius - clearance + tol
    cyl = region.cylinder
    axis = np.array(cyl.axis, float)
    rel = points - np.array(cyl.base, float)
    along = rel @ axis
    across = np.linalg.norm(rel - np.outer(along, axis), axis=1)
    return ((along >= clearance - tol) & (along <= cyl.height - clearance + tol)
            & (across <= cyl.radius - clearance + tol))


def _lattice_step(lattice: Lattice) -> np.ndarray:
    """Integer steps along x, y, z; hcp/fcc need finer steps than the spacing."""
    s = lattice.spacing
    return {"sc": np.array([s, s, s]),
            "fcc": np.full(3, s / np.sqrt(2.0)),
            "hcp": np.array([s, s * np.sqrt(3.0) / 2.0, s * np.sqrt(2.0 / 3.0)])}[lattice.kind]


def lattice_counts(lattice: Lattice) -> np.ndarray:
    """Grid points along x, y, z that lattice_sites tries (as floats: a mistaken spacing overflows ints)."""
    lo, hi = region_bounds(lattice.region)
    return np.floor(np.maximum(hi - lo - 2 * lattice.radius, 0.0) / _lattice_step(lattice)) + 2


def lattice_sites(lattice: Lattice) -> np.ndarray:
    """Sites of an sc, fcc or hcp lattice (nearest-neighbour distance = spacing) whose spheres lie
    inside the region; the lattice starts at the region's lower corner + radius; x fastest, then y, z."""
    lo, hi = region_bounds(lattice.region)
    origin = lo + lattice.radius
    step = _lattice_step(lattice)
    counts = lattice_counts(lattice).astype(int)
    k, j, i = (a.ravel() for a in np.meshgrid(*(np.arange(n) for n in counts[::-1]), indexing="ij"))
    offset = np.zeros((len(i), 3))
    if lattice.kind == "fcc":
        # fcc = points of a cubic grid of half the cell size with an even index sum.
        keep = (i + j + k) % 2 == 0
        i, j, k, offset = i[keep], j[keep], k[keep], offset[keep]
    elif lattice.kind == "hcp":
        # Triangular layers; odd rows shift half a spacing; B layers sit over triangle centroids.
        offset[:, 0] = 0.5 * (j % 2) + 0.5 * (k % 2)
        offset[:, 1] = (k % 2) / 3.0
    points = origin + (np.stack([i, j, k], axis=1) + offset) * step
    return points[inside_region(lattice.region, points, clearance=lattice.radius)]


# ---- files -------------------------------------------------------------------------------------

class _FileProblem(ValueError):
    """A particle file that cannot be used; the message starts with file[:line]."""


def _from_file(deck: Deck, path: tuple, file: Path) -> dict:
    """A file source's particles, checked like a deck: every value finite, radii > 0, at least one
    particle; problems name the file and its line (CSV) or row (HDF5)."""
    try:
        if file.suffix.lower() == ".csv":
            chunk = _read_csv(file)
        elif file.suffix.lower() in (".h5", ".hdf5"):
            chunk = _read_h5(file)
            _check_values(chunk, file, lambda k: f"{file}: particle {k}")
        else:
            raise _FileProblem(f"{file}: expected a .csv or .h5 file")
    except FileNotFoundError:
        raise deck.error_at(path, f"file not found: {file}") from None
    except _FileProblem as err:
        raise deck.error_at(path, str(err)) from None
    except (OSError, KeyError, ValueError, TypeError) as err:
        raise deck.error_at(path, f"cannot read {file}: {err}") from None
    return chunk


def check_particle_files(deck: Deck) -> None:
    """Read every file source of the deck (DeckError on the first bad one): `validate` reads them."""
    for k, source in enumerate(deck.particles):
        if source.file is not None:
            _from_file(deck, ("particles", k, source.kind), source.file)


def _check_values(chunk: dict, file: Path, where) -> None:
    """where(k) names particle k (its CSV line, or its HDF5 row)."""
    if len(chunk["radius"]) == 0:
        raise _FileProblem(f"{file}: holds no particles")
    for name, values in chunk.items():
        values = np.asarray(values, dtype=float).reshape(len(chunk["radius"]), -1)
        bad = ~np.all(np.isfinite(values), axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise _FileProblem(f"{where(k)}: {name} {values[k].tolist()} is not finite")
    bad = ~(np.asarray(chunk["radius"]) > 0)
    if bad.any():
        k = int(np.argmax(bad))
        raise _FileProblem(f"{where(k)}: radius {float(chunk['radius'][k])!r}: radii > 0 required")


def _read_csv(file: Path) -> dict:
    try:
        with open(file, newline="", encoding="utf-8") as handle:
            rows = [(number, row) for number, row in enumerate(csv.reader(handle), start=1) if row]
    except UnicodeDecodeError as err:
        raise _FileProblem(f"{file}: not UTF-8 text ({err.reason})") from None
    except csv.Error as err:
        raise _FileProblem(f"{file}: not CSV ({err})") from None
    if not rows:
        raise _FileProblem(f"{file}: empty file (expected a header x,y,z,radius[,vx,vy,vz,wx,wy,wz])")
    header = [name.strip() for name in rows[0][1]]
    allowed = set(CSV_REQUIRED).union(*CSV_OPTIONAL.values())
    unknown = [name for name in header if name not in allowed]
    missing = [name for name in CSV_REQUIRED if name not in header]
    if unknown or missing or len(set(header)) != len(header):
        raise _FileProblem(f"{file}:{rows[0][0]}: columns must be x,y,z,radius[,vx,vy,vz,wx,wy,wz]; "
                           f"got {','.join(header)[:80]}")
    values = []
    for number, row in rows[1:]:
        if len(row) != len(header):
            raise _FileProblem(f"{file}:{number}: {len(row)} values for {len(header)} columns")
        try:
            values.append([float(value) for value in row])
        except ValueError:
            bad = next(v for v in row if not _is_float(v))
            raise _FileProblem(f"{file}:{number}: {bad.strip()[:40]!r} is not a number") from None
    table = np.array(values, dtype=float).reshape(-1, len(header))
    column = {name: table[:, index] for index, name in enumerate(header)}
    chunk = {"position": np.stack([column[c] for c in "xyz"], axis=1), "radius": column["radius"]}
    for name, columns in CSV_OPTIONAL.items():
        present = [c in column for c in columns]
        if any(present) and not all(present):
            raise _FileProblem(f"{file}: give all of {','.join(columns)} or none")
        if all(present):
            chunk[name] = np.stack([column[c] for c in columns], axis=1)
    lines = [number for number, _ in rows[1:]]
    _check_values(chunk, file, lambda k: f"{file}:{lines[k]}")
    return chunk


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _h5_array(handle: h5py.File, name: str):
    """An H5MD-style field: a group's last frame of `value`, or a plain dataset; None if absent."""
    key = f"particles/all/{name}"
    if key not in handle:
        return None
    node = handle[key]
    return np.asarray(node["value"][-1] if isinstance(node, h5py.Group) else node[()], dtype=float)


def _read_h5(file: Path) -> dict:
    with h5py.File(file, "r") as handle:
        fields = {name: _h5_array(handle, name)
                  for name in ("position", "radius", "velocity", "angular_velocity")}
    for name in ("position", "radius"):
        if fields[name] is None:
            raise KeyError(f"no /particles/all/{name}")
    n = len(fields["radius"])
    for name, shape in (("position", (n, 3)), ("radius", (n,)), ("velocity", (n, 3)),
                        ("angular_velocity", (n, 3))):
        if fields[name] is not None and fields[name].shape != shape:
            raise ValueError(f"/particles/all/{name} has shape {fields[name].shape}, expected {shape}")
    return {name: value for name, value in fields.items() if value is not None}


# ---- groups ------------------------------------------------------------------------------------

def select_group(group: Group, position: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Ids of the group's particles: those whose centre lies in its region, or its `ids`.

    `radius` only sets the particle count here (selection is by centre, DECK.md).
    """
    count = len(radius)
    if group.ids is not None:
        for index, particle in enumerate(group.ids):
            if particle >= count:
                raise group.error_at(("ids", index), f"particle id {particle} out of range "
                                                     f"(the deck makes {count} particles: 0..{count - 1})")
        if len(set(group.ids)) != len(group.ids):
            raise group.error_at(("ids",), "ids must not repeat")
        return np.array(group.ids, dtype=np.int64)
    selected = np.flatnonzero(inside_region(group.region, position)).astype(np.int64)
    if len(selected) == 0:
        raise group.error_at(("region",), "selects no particles")
    return selected
