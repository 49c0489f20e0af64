"""What a frame of results.h5 records beyond positions and velocities, and the fixed properties of
the particles, bonds and walls the pictures need (docs/visualisation.md, dembond/analysis/frames.py).

A frame is a snapshot of arrays the step has already computed (loads, the bonds' stored elastic
state, the walls' positions and forces) plus one pass over the contact pairs to count each
particle's contacts: cheap beside a step, so frames stay as frequent as the deck asks.
"""

import json

import numpy as np

from ..kernels.contacts import WALL_CYLINDER, WALL_PLANE, WALL_SPHERE
from ..kernels.observe import contacts_per_particle

WALL_SHAPES = {WALL_PLANE: "plane", WALL_SPHERE: "sphere", WALL_CYLINDER: "cylinder"}
NO_GROUP = -1


def frame_record(system, bonds_formed):
    """Dataset name -> this frame's value, for ResultsWriter.write_frame(extra=...)."""
    s = system
    record = {
        "particles/all/force": s.force,
        "particles/all/torque": s.torque,
        "particles/all/contacts": contacts_per_particle(s.pos, s.radius, s.row_start, s.nbr,
                                                        *s.bonded_contact_pairs()[:2]),
    }
    if bonds_formed:  # the stored elastic state of MODEL.md section 4 (zero once a bond has gone)
        record.update({"bonds/normal_force": s.bond_fn, "bonds/shear_force": s.bond_fs,
                       "bonds/twisting_moment": s.bond_mn, "bonds/bending_moment": s.bond_mb})
    if s.wall_kind.shape[0]:
        record.update({"walls/position": s.wall_pos, "walls/force": s.wall_force, "walls/moment": s.wall_moment})
    return record


def _names(names):
    return {"names": json.dumps(list(names))}


def scene_properties(system, scene, material_names):
    """Fixed per-particle and per-wall datasets: name -> (array, attributes)."""
    s = system
    group = np.full(s.n, NO_GROUP, np.int32)
    for k in reversed(range(len(scene.group_names))):  # a particle in several groups: the first listed
        group[scene.group(k)] = k
    shapes = [WALL_SHAPES[int(kind)] for kind in s.wall_kind]
    return {
        "particles/all/material": (s.mat.astype(np.int32), _names(material_names)),
        "particles/all/group": (group, _names(scene.group_names)),
        "walls/name": (np.array(scene.wall_names, dtype=object), {}),
        "walls/shape": (np.array(shapes, dtype=object), {}),
        "walls/axis": (s.wall_normal, {}),  # a plane's normal, a cylinder's axis
        "walls/radius": (s.wall_radius, {}),
        "walls/length": (s.wall_length, {}),
    }


def bond_properties(system):
    """Fixed per-bond datasets the stresses need (MODEL.md section 4): name -> (array, attributes)."""
    s = system
    return {"bonds/radius": (s.bond_radius, {}), "bonds/normal_strength": (s.bond_sigma_max, {}),
            "bonds/shear_strength": (s.bond_tau_max, {})}
