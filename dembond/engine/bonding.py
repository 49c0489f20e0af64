"""Bond formation (MODEL.md section 4) and the bonds' time-step limit (MODEL.md section 6).

`spec` is the deck's resolved `bonds` section as a plain dict (deck.bonds.model_dump(), or the
section of resolved.yaml that a checkpoint carries), so formation works the same on resume."""

import math

import numpy as np

from ..kernels.bonds import bond_frequency_bound
from ..kernels.layout import LAW_KN, LAW_KT, LAW_RADIUS, LAW_RATIO, LAW_REACH, LAW_SIGMA, LAW_TAU, N_LAW
from ..kernels.neighbors import build_half_list


def allowed_pairs(spec, names):
    """allowed[m_a, m_b]: which material pairs may bond (bonds.materials, default every pair)."""
    nm = len(names)
    if spec.get("materials") is None:
        return np.ones((nm, nm), np.bool_)
    allowed = np.zeros((nm, nm), np.bool_)
    for a, b in spec["materials"]:
        allowed[names.index(a), names.index(b)] = allowed[names.index(b), names.index(a)] = True
    return allowed


def candidate_pairs(pos, radius, mat, factor, allowed):
    """Pairs (i < j, sorted) whose contact radii overlap: d < factor (R_i + R_j), material allowed."""
    row_start, nbr = build_half_list(pos, radius * factor, 0.0)
    i = np.repeat(np.arange(pos.shape[0], dtype=np.int64), np.diff(row_start))
    keep = allowed[mat[i], mat[nbr]]
    return i[keep], nbr[keep]


def _bond_radius(spec, radius, i, j):
    if spec.get("radius") is not None:
        return np.full(i.shape[0], float(spec["radius"]))
    return spec["radius_ratio"] * np.minimum(radius[i], radius[j])


def _scatter(dist, rng, m):
    """Multiplicative scatter factors: uniform in [1 - r, 1 + r], or Weibull with the deck value as
    its scale (the characteristic value, exceeded by exp(-1) = 37 % of the bonds)."""
    if dist is None:
        return np.ones(m)
    if dist["distribution"] == "uniform":
        return rng.uniform(1.0 - dist["range"], 1.0 + dist["range"], m)
    return rng.weibull(dist["modulus"], m)


def bond_properties(spec, radius, i, j, seed):
    """Per-bond radius, stiffnesses, strengths and reach, with the deck's seeded scatter."""
    m = i.shape[0]
    rng = np.random.default_rng(seed)
    scatter = spec.get("scatter") or {}
    stiffness = _scatter(scatter.get("stiffness"), rng, m)
    strength = _scatter(scatter.get("strength"), rng, m)
    return dict(
        radius=_bond_radius(spec, radius, i, j),
        kn=spec["normal_stiffness"] * stiffness,
        kt=spec["shear_stiffness"] * stiffness,
        sigma_max=spec["normal_strength"] * strength,
        tau_max=spec["shear_strength"] * strength,
        reach=spec["contact_radius_factor"] * (radius[i] + radius[j]),
    )


def bond_law(spec):
    """The properties every bond shares when none is scattered (kernels/layout.py LAW_*), else an
    empty array. The bond pass derives each bond's values from it with the operations of
    bond_properties (LAW_RATIO 0: the fixed LAW_RADIUS), so they are the same bits."""
    scatter = spec.get("scatter") or {}
    if scatter.get("stiffness") is not None or scatter.get("strength") is not None:
        return np.zeros(0)
    law = np.zeros(N_LAW)
    if spec.get("radius") is not None:
        law[LAW_RADIUS] = float(spec["radius"])
    else:
        law[LAW_RATIO] = spec["radius_ratio"]
    law[LAW_KN] = spec["normal_stiffness"]
    law[LAW_KT] = spec["shear_stiffness"]
    law[LAW_SIGMA] = spec["normal_strength"]
    law[LAW_TAU] = spec["shear_strength"]
    law[LAW_REACH] = spec["contact_radius_factor"]
    return law


def form_bonds(system, spec, names, seed):
    """Bond every allowed pair whose contact radii overlap now; loads start at zero. Returns M."""
    i, j = candidate_pairs(system.pos, system.radius, system.mat, spec["contact_radius_factor"],
                           allowed_pairs(spec, names))
    props = bond_properties(spec, system.radius, i, j, seed)
    m = i.shape[0]
    d = system.pos[j] - system.pos[i]
    system.bond_i, system.bond_j = i, j
    system.bond_state = np.zeros(m, np.int8)
    system.bond_fn = np.zeros(m)
    system.bond_fs = np.zeros((m, 3))
    system.bond_mn = np.zeros(m)
    system.bond_mb = np.zeros((m, 3))
    system.bond_normal = d / np.linalg.norm(d, axis=1)[:, None] if m else np.zeros((0, 3))
    for name, values in props.items():
        setattr(system, f"bond_{name}", np.ascontiguousarray(values, dtype=float))
    system.bond_event_step = np.full(m, -1, np.int64)
    system.bond_event_sigma = np.zeros(m)
    system.bond_event_tau = np.zeros(m)
    system.bond_event_pos = np.zeros((m, 3))
    system.bond_damping = np.array([spec["damping"]["normal"], spec["damping"]["tangential"]])
    system.bond_law = bond_law(spec)
    system.adopt_bonds()
    return m


def bond_time_limit(pos, radius, mat, inv_mass, inv_inertia, spec, names, seed):
    """2 / omega_max of the bonds that would form at these positions (None without bonds), and the
    particle where the bound is highest.

    omega_max is the bound of kernels.bonds.bond_frequency_bound: stable for any coordination."""
    if spec is None:
        return None, -1
    i, j = candidate_pairs(pos, radius, mat, spec["contact_radius_factor"], allowed_pairs(spec, names))
    if i.shape[0] == 0:
        return None, -1
    props = bond_properties(spec, radius, i, j, seed)
    omega, particle = bond_frequency_bound(pos.shape[0], i, j, radius, pos, inv_mass, inv_inertia,
                                           props["radius"], props["kn"], props["kt"])
    return (2.0 / omega if omega > 0 else math.inf), int(particle)
