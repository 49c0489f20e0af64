"""System and scene to and from checkpoint.h5 (DECK.md: the complete state, resumable exactly)."""

import json

import numpy as np

from ..io.checkpoint import read_checkpoint, write_checkpoint
from .setup import Scene
from .system import System

SCENE_ARRAYS = ("group_kind", "group_start", "group_members", "group_ref_pos")


def save_checkpoint(path, system, scene, attrs):
    arrays = {f"system/{k}": np.asarray(v) for k, v in system.state_arrays().items()}
    arrays.update({f"scene/{k}": getattr(scene, k) for k in SCENE_ARRAYS})
    meta = dict(attrs)
    meta["system_scalars"] = json.dumps(system.state_scalars())
    meta["scene_names"] = json.dumps(dict(wall_names=scene.wall_names, group_names=scene.group_names,
                                          dt_info=scene.dt_info))
    write_checkpoint(path, arrays, meta)


def load_checkpoint(path, notes=None):
    """Return (system, scene, attrs) exactly as they were saved (io.checkpoint.read_checkpoint
    verifies the checksums; `notes` collects its warnings)."""
    arrays, attrs = read_checkpoint(path, notes)
    system_arrays = {k.split("/", 1)[1]: v for k, v in arrays.items() if k.startswith("system/")}
    system = System.from_state(system_arrays, json.loads(attrs.pop("system_scalars")))
    names = json.loads(attrs.pop("scene_names"))
    scene = Scene(wall_names=names["wall_names"], group_names=names["group_names"], dt_info=names["dt_info"],
                  **{k: arrays[f"scene/{k}"] for k in SCENE_ARRAYS})
    return system, scene, attrs
