"""The numba kernels against the slow pure-numpy reference of MODEL.md in reference.py.

Random, seeded configurations throughout. Covered: the Verlet half list (build, reverse index,
history carry-over), the pair contact kernel, the wall contact and the per-particle gather through a
whole System, one and several velocity-Verlet steps, and bitwise chunk independence across
neighbour-list rebuilds.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from dembond.deck import load_deck
from dembond.engine.materials import interaction_tables, rayleigh_time
from dembond.engine.setup import build_system
from dembond.engine.system import System
from dembond.kernels.contacts import WALL_PLANE, WALL_SPHERE, pair_loads
from dembond.kernels.hertz import COL_BETA, COL_ESTAR, COL_GSTAR, COL_MU_R, COL_MU_S
from dembond.kernels.neighbors import build_half_list, carry_history, reverse_index
from dembond.kernels.step import MOTION_FIXED, MOTION_VELOCITY

_spec = importlib.util.spec_from_file_location("dembond_kernel_reference", Path(__file__).with_name("reference.py"))
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)

# ---- materials shared by the tests -------------------------------------------------------------

MATERIALS = [
    dict(name="glass", density=2500.0, youngs_modulus=7.0e10, poisson_ratio=0.22),
    dict(name="steel", density=7850.0, youngs_modulus=2.1e11, poisson_ratio=0.29),
    dict(name="tool", density=8000.0, youngs_modulus=3.0e11, poisson_ratio=0.25),
]
LAWS = {
    frozenset(("glass",)): dict(restitution=0.6, friction=0.5, rolling_friction=0.02),
    frozenset(("glass", "steel")): dict(restitution=0.3, friction=0.3, rolling_friction=0.0),
    frozenset(("steel",)): dict(restitution=0.9, friction=0.0, rolling_friction=0.05),
    frozenset(("glass", "tool")): dict(restitution=0.5, friction=0.4, rolling_friction=0.01),
    frozenset(("steel", "tool")): dict(restitution=1.0, friction=0.2, rolling_friction=0.0),
}
PARTICLE_MATS = (0, 1)
WALL_MAT = 2


def law(a, b):
    return LAWS[frozenset((MATERIALS[a]["name"], MATERIALS[b]["name"]))]


PAIR_CONSTANTS = {(a, b): ref.mixed(MATERIALS[a], MATERIALS[b], law(a, b)) for a in PARTICLE_MATS
                  for b in PARTICLE_MATS}


def wall_constants(nw):
    return {(a, w): ref.mixed(MATERIALS[a], MATERIALS[WALL_MAT], law(a, WALL_MAT)) for a in PARTICLE_MATS
            for w in range(nw)}


def tables(mat, nw):
    return interaction_tables(MATERIALS, LAWS, np.asarray(mat), [WALL_MAT] * nw)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def random_unit(rng):
    return unit(rng.normal(size=3))


def assert_rows_close(actual, expected, rtol, scale=None, what=""):
    """|actual - expected| <= rtol * scale per row; scale defaults to each expected row's norm (0: exact)."""
    actual = np.asarray(actual, float).reshape(len(expected), -1)
    expected = np.asarray(expected, float).reshape(len(expected), -1)
    if scale is None:
        scale = np.linalg.norm(expected, axis=1)
    scale = np.broadcast_to(np.asarray(scale, float), (len(expected),))
    err = np.abs(actual - expected).max(axis=1, initial=0.0)
    bad = np.nonzero(err > rtol * scale)[0]
    assert bad.size == 0, (f"{what}: {bad.size} rows differ, e.g. row {bad[0]}: kernel {actual[bad[0]]} "
                           f"reference {expected[bad[0]]} (|err| {err[bad[0]]:.3e}, scale {scale[bad[0]]:.3e})")


# ---- 1. neighbour list -------------------------------------------------------------------------

def brute_half_list(pos, radius, skin):
    n = len(radius)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    close = np.triu(d < radius[:, None] + radius[None, :] + skin, 1)
    i, j = np.nonzero(close)  # row-major: sorted by i, then j
    row_start = np.zeros(n + 1, np.int64)
    row_start[1:] = np.cumsum(np.bincount(i, minlength=n))
    return row_start, j.astype(np.int64)


def cloud_case(kind, seed):
    """(pos, radius, skin) of a named random cloud."""
    rng = np.random.default_rng(seed)
    if kind == "uniform":
        n = 300
        return rng.uniform(0, 12.0, (n, 3)), rng.uniform(0.9, 1.1, n), 0.2
    if kind == "polydisperse":
        n = 300
        return rng.uniform(0, 10.0, (n, 3)), np.exp(rng.uniform(np.log(0.05), np.log(1.5), n)), 0.1
    if kind == "clustered":
        centres = rng.uniform(-500.0, 500.0, (5, 3))
        pos = np.concatenate([c + rng.normal(0, 1.5, (60, 3)) for c in centres])
        return pos, rng.uniform(0.3, 0.7, len(pos)), 0.05
    if kind == "sparse":
        pos = rng.uniform(0, 1e4, (80, 3))
        pos[1] = pos[0] + [1.0, 0.5, 0.0]  # a few close pairs in a huge empty box
        pos[3] = pos[2] + [0.0, 0.0, 1.2]
        return pos, rng.uniform(0.5, 1.0, 80), 0.3
    if kind == "planar":
        pos = np.column_stack([rng.uniform(0, 15, 200), rng.uniform(0, 15, 200), np.full(200, 3.0)])
        return pos, rng.uniform(0.4, 0.8, 200), 0.0
    if kind == "line_and_duplicates":
        pos = np.column_stack([rng.uniform(0, 50, 60), np.zeros(60), np.zeros(60)])
        pos[10:15] = pos[3]  # coincident particles: distance 0 is a pair
        return pos, rng.uniform(0.4, 0.8, 60), 0.1
    raise ValueError(kind)


CLOUD_KINDS = ["uniform", "polydisperse", "clustered", "sparse", "planar", "line_and_duplicates"]


def check_list(pos, radius, skin):
    pos = np.ascontiguousarray(pos, float)
    radius = np.ascontiguousarray(radius, float)
    row_start, nbr = build_half_list(pos, radius, float(skin))
    want_start, want_nbr = brute_half_list(pos, radius, skin)
    assert np.array_equal(row_start, want_start)
    assert np.array_equal(nbr, want_nbr)
    for i in range(len(radius)):  # rows sorted, j > i
        row = nbr[row_start[i]:row_start[i + 1]]
        assert np.all(np.diff(row) > 0) and np.all(row > i)
    return row_start, nbr


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("kind", CLOUD_KINDS)
def test_half_list_matches_brute_force(kind, seed):
    pos, radius, skin = cloud_case(kind, seed)
    row_start, nbr = check_list(pos, radius, skin)
    assert kind == "sparse" or len(nbr) > 10  # the cases are not empty
    if kind == "sparse":
        assert len(nbr) >= 2


def test_half_list_small_n():
    # N = 1: no pairs
    row_start, nbr = check_list(np.array([[0.3, -1.0, 2.0]]), np.array([0.5]), 0.1)
    assert list(row_start) == [0, 0] and len(nbr) == 0
    # N = 2: touching, inside the skin only, outside the skin
    for gap, expected in [(-0.1, 1), (0.05, 1), (0.2, 0)]:
        pos = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.5 + gap]])
        row_start, nbr = check_list(pos, np.array([0.5, 1.0]), 0.1)
        assert len(nbr) == expected
        assert list(row_start) == [0, expected, expected]


@pytest.mark.parametrize("kind", CLOUD_KINDS)
def test_reverse_index(kind):
    pos, radius, skin = cloud_case(kind, 11)
    n = len(radius)
    row_start, nbr = build_half_list(pos, radius, skin)
    rev_start, rev_pair = reverse_index(n, row_start, nbr)
    want_start = np.zeros(n + 1, np.int64)
    want_start[1:] = np.cumsum(np.bincount(nbr, minlength=n))
    assert np.array_equal(rev_start, want_start)
    assert np.array_equal(rev_pair, np.argsort(nbr, kind="stable"))
    pair_i = np.repeat(np.arange(n), np.diff(row_start))
    for j in range(n):
        ps = rev_pair[rev_start[j]:rev_start[j + 1]]
        assert np.all(nbr[ps] == j)
        assert np.all(np.diff(pair_i[ps]) > 0)  # increasing i


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_carry_history(seed):
    rng = np.random.default_rng(seed)
    n = 250
    pos = rng.uniform(0, 10.0, (n, 3))
    radius = rng.uniform(0.4, 0.9, n)
    skin = 0.2
    old_start, old_nbr = build_half_list(pos, radius, skin)
    old_hist = rng.normal(size=(len(old_nbr), 3))
    old_normal = rng.normal(size=(len(old_nbr), 3))
    new_pos = pos + rng.normal(0, 0.15, (n, 3))
    row_start, nbr = build_half_list(new_pos, radius, skin)
    hist = np.full((len(nbr), 3), np.nan)
    normal = np.full((len(nbr), 3), np.nan)
    carry_history(row_start, nbr, old_start, old_nbr, old_hist, old_normal, hist, normal)

    old_index = {(i, int(old_nbr[p])): p for i in range(n) for p in range(old_start[i], old_start[i + 1])}
    survived = new = 0
    for i in range(n):
        for p in range(row_start[i], row_start[i + 1]):
            q = old_index.get((i, int(nbr[p])))
            if q is None:
                new += 1
                assert np.array_equal(hist[p], np.zeros(3)) and np.array_equal(normal[p], np.zeros(3))
            else:
                survived += 1
                assert np.array_equal(hist[p], old_hist[q]) and np.array_equal(normal[p], old_normal[q])
    assert survived > 50 and new > 10

    # from an empty old list (a fresh start) every history is zero
    empty_start = np.zeros(n + 1, np.int64)
    carry_history(row_start, nbr, empty_start, np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)),
                  hist, normal)
    assert not hist.any() and not normal.any()


# ---- 2. pair contact kernel --------------------------------------------------------------------

def test_interaction_table_hand_formulas():
    mat = np.array([0, 1, 1, 0], np.int32)
    table, wall_table = interaction_tables(MATERIALS, LAWS, mat, [WALL_MAT, 0])
    # glass-steel by hand
    e1, nu1, e2, nu2 = 7.0e10, 0.22, 2.1e11, 0.29
    g1, g2 = e1 / (2 * (1 + nu1)), e2 / (2 * (1 + nu2))
    e_star = 1.0 / ((1 - nu1 ** 2) / e1 + (1 - nu2 ** 2) / e2)
    g_star = 1.0 / ((2 - nu1) / g1 + (2 - nu2) / g2)
    beta = math.log(0.3) / math.sqrt(math.log(0.3) ** 2 + math.pi ** 2)
    for a, b in [(0, 1), (1, 0)]:
        assert table[a, b, COL_ESTAR] == pytest.approx(e_star, rel=1e-14)
        assert table[a, b, COL_GSTAR] == pytest.approx(g_star, rel=1e-14)
        assert table[a, b, COL_BETA] == pytest.approx(beta, rel=1e-14)
        assert table[a, b, COL_MU_S] == 0.3 and table[a, b, COL_MU_R] == 0.0
    assert beta == pytest.approx(-0.357857, abs=1e-6) and e_star == pytest.approx(5.56926e10, rel=1e-5)
    assert g_star == pytest.approx(1.204032e10, rel=1e-6)
    # restitution 1 (steel on the tool wall): no damping
    assert wall_table[1, 0, COL_BETA] == 0.0
    # walls: steel particle on the tool wall (index 0) and glass on a glass wall (index 1)
    c = ref.mixed(MATERIALS[1], MATERIALS[2], LAWS[frozenset(("steel", "tool"))])
    assert wall_table[1, 0, COL_ESTAR] == pytest.approx(c["e_star"], rel=1e-14)
    assert wall_table[1, 0, COL_GSTAR] == pytest.approx(c["g_star"], rel=1e-14)
    assert wall_table[0, 1, COL_ESTAR] == pytest.approx(e1 / (2 * (1 - nu1 ** 2)), rel=1e-14)
    assert wall_table[0, 1, COL_MU_S] == 0.5 and wall_table[0, 1, COL_MU_R] == 0.02
    # every table entry against the reference mixing
    for a in PARTICLE_MATS:
        for b in PARTICLE_MATS:
            c = PAIR_CONSTANTS[(a, b)]
            np.testing.assert_allclose(table[a, b, [COL_ESTAR, COL_GSTAR, COL_BETA, COL_MU_S, COL_MU_R]],
                                       [c["e_star"], c["g_star"], c["beta"], c["mu_s"], c["mu_r"]], rtol=1e-14)


def pair_scene(seed, npairs=30, dt=1e-6):
    """Isolated random overlapping pairs (2k, 2k+1), plus listed pairs that do not touch."""
    rng = np.random.default_rng(seed)
    n = 2 * npairs
    radius = rng.uniform(0.5e-3, 1.5e-3, n)
    mat = rng.integers(0, 2, n).astype(np.int32)
    mat[:6] = [0, 0, 0, 1, 1, 1]  # every material pair occurs
    density = np.array([MATERIALS[m]["density"] for m in mat])
    inv_mass = 1.0 / (density * 4.0 / 3.0 * math.pi * radius ** 3)
    inv_mass[[1, 8]] = 0.0  # driven particles (one in pair 0, one in pair 4)
    pos = np.zeros((n, 3))
    vel = rng.normal(0, 0.3, (n, 3))
    omega = np.zeros((n, 3))
    normals = []
    for k in range(npairs):
        i, j = 2 * k, 2 * k + 1
        nv = random_unit(rng)
        normals.append(nv)
        delta = rng.uniform(0.002, 0.03) * min(radius[i], radius[j])
        if k == npairs - 1:
            delta = -1e-3 * min(radius[i], radius[j])  # just separated, still listed
        pos[i] = [k * 10e-3, rng.uniform(-1e-3, 1e-3), 0.0]
        pos[j] = pos[i] + (radius[i] + radius[j] - delta) * nv
        # large spins about n (history rotation of ~0.02 rad per step) plus transverse spin
        omega[i] = rng.normal(0, 2e4) * nv + rng.normal(0, 300, 3)
        omega[j] = rng.normal(0, 2e4) * nv + rng.normal(0, 300, 3)
    omega[5] = 0.0  # |w| = 0: no rolling torque on it
    pairs = [(2 * k, 2 * k + 1) for k in range(npairs)]
    pairs += [(2 * k, 2 * k + 2) for k in range(0, npairs - 1, 3)]  # far apart: listed, not touching
    pairs += [(2 * k + 1, 2 * k + 2) for k in range(1, npairs - 1, 4)]
    pairs.sort()
    nbr = np.array([j for _, j in pairs], np.int64)
    row_start = np.zeros(n + 1, np.int64)
    row_start[1:] = np.cumsum(np.bincount([i for i, _ in pairs], minlength=n))

    # histories: in an old contact plane whose normal differs slightly from n; some sliding, some not
    hist = np.zeros((len(pairs), 3))
    hist_normal = np.zeros((len(pairs), 3))
    for p, (i, j) in enumerate(pairs):
        if j == i + 1 and i % 2 == 0:
            nv = normals[i // 2]
            if i // 2 % 7 == 3:
                continue  # a new contact: s = 0, no old normal
            n_old = unit(nv + rng.normal(0, 0.05, 3))
            c = PAIR_CONSTANTS[(mat[i], mat[j])]
            delta = max(radius[i] + radius[j] - np.linalg.norm(pos[j] - pos[i]), 1e-9)
            r_star = radius[i] * radius[j] / (radius[i] + radius[j])
            f_nh = 4.0 / 3.0 * c["e_star"] * math.sqrt(r_star) * delta ** 1.5
            s_t = 8.0 * c["g_star"] * math.sqrt(r_star * delta)
            s_max = max(c["mu_s"], 0.3) * f_nh / s_t
        else:
            n_old = random_unit(rng)
            s_max = 1e-6
        t = rng.normal(size=3)
        t -= np.dot(t, n_old) * n_old
        hist[p] = rng.uniform(0.0, 2.5) * s_max * unit(t)
        hist_normal[p] = n_old
    return dict(pos=pos, vel=vel, omega=omega, radius=radius, inv_mass=inv_mass, mat=mat, row_start=row_start,
                nbr=nbr, hist=hist, hist_normal=hist_normal, dt=dt, pairs=pairs)


@pytest.mark.parametrize("seed", [21, 22, 23, 24])
def test_pair_loads_against_reference(seed):
    sc = pair_scene(seed)
    table, _ = tables(sc["mat"], 0)
    npair = len(sc["pairs"])
    hist = sc["hist"].copy()
    hist_normal = sc["hist_normal"].copy()
    n = len(sc["pos"])
    # every particle its own chunk: every pair crosses, so each pair's loads on j stay per pair and
    # the particles' sums hold only their loads as the pair's first body
    pf, ptj = np.full((npair, 3), np.nan), np.full((npair, 3), np.nan)
    sum_f, sum_t = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    touching = np.ones(npair, np.bool_)  # all touched last step: the ones now apart must be cleared
    diag = np.array([0, -1, -1], np.int64)
    pair_loads(sc["pos"], sc["vel"], sc["omega"], sc["radius"], sc["inv_mass"], sc["mat"], sc["row_start"],
               sc["nbr"], np.arange(n + 1), sc["row_start"], hist, hist_normal, table, sc["dt"], sum_f, sum_t,
               np.zeros(n), pf, ptj, np.zeros(npair), touching, diag, True)
    assert list(diag) == [0, -1, -1]

    want = {k: np.zeros((npair, 3)) for k in ("f", "ti", "tj", "s", "n")}
    s_scale = np.zeros(npair)
    touching_rows = []
    seen = dict(sliding=0, sticking=0, frictionless=0, driven=0, new=0, not_touching=0, rolling=0)
    for p, (i, j) in enumerate(sc["pairs"]):
        s_old = sc["hist"][p]
        history = (s_old, sc["hist_normal"][p]) if s_old.any() else None
        c = PAIR_CONSTANTS[(sc["mat"][i], sc["mat"][j])]
        res = ref.pair(sc["pos"][i], sc["pos"][j], sc["vel"][i], sc["vel"][j], sc["omega"][i], sc["omega"][j],
                       sc["radius"][i], sc["radius"][j], sc["inv_mass"][i], sc["inv_mass"][j], c, history,
                       sc["dt"])
        if res is None:
            seen["not_touching"] += 1
            assert s_old.any()  # a history that must be dropped
            continue
        touching_rows.append(p)
        want["f"][p], want["ti"][p], want["tj"][p] = res["force_j"], res["torque_i"], res["torque_j"]
        want["n"][p] = res["n"]
        want["s"][p] = res["s"] if c["mu_s"] != 0.0 else 0.0
        s_scale[p] = history_scale(res, sc["dt"]) if c["mu_s"] != 0.0 else 0.0
        if c["mu_s"] == 0.0:
            seen["frictionless"] += 1
        else:
            seen["sliding" if res["sliding"] else "sticking"] += 1
        seen["driven"] += (sc["inv_mass"][i] == 0.0) or (sc["inv_mass"][j] == 0.0)
        seen["new"] += history is None
        seen["rolling"] += c["mu_r"] != 0.0
    assert all(v >= 2 for v in seen.values()), seen

    rows = np.array(touching_rows)
    assert touching.tolist() == [p in touching_rows for p in range(npair)]
    assert_rows_close(pf[rows], want["f"][rows], 1e-12, what="pair force (on j)")
    assert_rows_close(ptj[rows], want["tj"][rows], 1e-12, what="pair torque on j")
    first = np.repeat(np.arange(n), np.diff(sc["row_start"]))  # each pair's i
    want_sum_f, want_sum_t, scale_f, scale_t = (np.zeros((n, 3)) for _ in range(4))
    np.add.at(want_sum_f, first, -want["f"])
    np.add.at(want_sum_t, first, want["ti"])
    np.add.at(scale_f, first, np.linalg.norm(want["f"], axis=1)[:, None])
    np.add.at(scale_t, first, np.linalg.norm(want["ti"], axis=1)[:, None])
    assert_rows_close(sum_f, want_sum_f, 1e-12, scale_f[:, 0], what="pair forces summed on i")
    assert_rows_close(sum_t, want_sum_t, 1e-12, scale_t[:, 0], what="pair torques summed on i")
    assert_rows_close(hist, want["s"], 1e-12, s_scale, what="tangential history")
    assert_rows_close(hist_normal[rows], want["n"][rows], 1e-14, what="history normal")
    # the tangential history lies in the current contact plane
    assert np.all(np.abs(np.einsum("pd,pd->p", hist[rows], want["n"][rows]))
                  <= 1e-12 * np.linalg.norm(hist[rows], axis=1))


def test_pair_loads_rotation_is_objective():
    """A sticking contact of a rigidly rotating pair: the carried history rotates with the pair."""
    rng = np.random.default_rng(3)
    radius = np.array([1e-3, 0.7e-3])
    nv = random_unit(rng)
    delta = 1e-5
    pos = np.array([np.zeros(3), (radius.sum() - delta) * nv])
    # rigid rotation with spin W about the pair's midpoint-ish axis: both spins equal, velocities of a
    # rigid body rotating about particle 0's centre
    spin = 3e4 * nv + 500.0 * random_unit(rng)
    vel = np.array([np.zeros(3), np.cross(spin, pos[1])])
    omega = np.array([spin, spin])
    dt = 1e-6
    t = unit(np.cross(nv, random_unit(rng)))
    s0 = 1e-8 * t
    mat = np.array([0, 0], np.int32)
    table, _ = tables(mat, 0)
    density = MATERIALS[0]["density"]
    inv_mass = 1.0 / (density * 4.0 / 3.0 * math.pi * radius ** 3)
    # the old normal: the pair direction one step ago under the same rotation
    n_old = ref.rotation_matrix(unit(spin), -np.linalg.norm(spin) * dt) @ nv
    s_old = ref.rotation_matrix(unit(spin), -np.linalg.norm(spin) * dt) @ s0
    hist, hist_normal = s_old[None, :].copy(), n_old[None, :].copy()
    sums = (np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2))
    crossing = (np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1))
    row_start = np.array([0, 1, 1], np.int64)
    pair_loads(pos, vel, omega, radius, inv_mass, mat, row_start, np.array([1], np.int64), np.array([0, 2]),
               row_start[[0, 2]], hist, hist_normal, table, dt, *sums, *crossing, np.zeros(1, np.bool_),
               np.array([0, -1, -1], np.int64), True)
    # a rigid rotation has v_rel = 0 at the contact point, so the spring is just carried: it must equal
    # s0 (the rotation across n is exact, the spin about n is the mean spin); up to O(dt^2) of the split
    # rotation, which is ~ (|spin| dt)^2 relative
    tol = (np.linalg.norm(spin) * dt) ** 2
    assert np.linalg.norm(hist[0] - s0) <= 2 * tol * np.linalg.norm(s0)
    # and exactly equal to the reference's carried vector
    res = ref.pair(pos[0], pos[1], vel[0], vel[1], omega[0], omega[1], radius[0], radius[1], inv_mass[0],
                   inv_mass[1], PAIR_CONSTANTS[(0, 0)], (s_old, n_old), dt)
    assert np.linalg.norm(res["v_rel"]) <= 1e-12 * np.linalg.norm(vel[1])
    assert_rows_close(hist, res["s"][None], 1e-12, what="carried history")


# ---- system construction helpers ----------------------------------------------------------------

def wall_arrays(walls):
    nw = len(walls)
    arrays = dict(wall_kind=np.zeros(nw, np.int64), wall_motion=np.zeros(nw, np.int64), wall_p0=np.zeros((nw, 3)),
                  wall_v=np.zeros((nw, 3)), wall_param=np.zeros((nw, 3)), wall_amp=np.zeros((nw, 3)),
                  wall_normal=np.zeros((nw, 3)),
                  wall_radius=np.zeros(nw), wall_length=np.zeros(nw))
    for w, spec in enumerate(walls):
        arrays["wall_p0"][w] = spec["point"]
        if spec["kind"] == ref.PLANE:
            arrays["wall_kind"][w] = WALL_PLANE
            arrays["wall_normal"][w] = spec["normal"]
        else:
            arrays["wall_kind"][w] = WALL_SPHERE
            arrays["wall_radius"][w] = spec["radius"]
        if spec.get("velocity") is None:
            arrays["wall_motion"][w] = MOTION_FIXED
        else:
            arrays["wall_motion"][w] = MOTION_VELOCITY
            arrays["wall_v"][w] = spec["velocity"]
            arrays["wall_param"][w, 0] = spec["start"]
    return arrays


def make_system(model, pos, vel, omega, skin):
    """A System with exactly the reference model's particles, walls and loads."""
    table, wall_table = tables(model.mat, len(model.walls))
    vel = np.where(model.driven[:, None], model.drive_vel, vel)
    omega = np.where(model.driven[:, None], 0.0, omega)
    n = model.n
    return System(
        pos=np.array(pos, float), vel=np.array(vel, float), omega=np.array(omega, float), force=np.zeros((n, 3)),
        torque=np.zeros((n, 3)), radius=model.radius.copy(), mass=model.mass.copy(),
        inv_mass=model.inv_mass.copy(), inv_inertia=model.inv_inertia.copy(), mat=model.mat.astype(np.int32),
        driven=model.driven.copy(), drive_vel=model.drive_vel.copy(), f_ext=model.f_ext.copy(),
        t_ext=model.t_ext.copy(), table=table, gravity=model.gravity.copy(), wall_table=wall_table, dt=model.dt,
        skin=float(skin), damp_t=model.damp_t, damp_r=model.damp_r, **wall_arrays(model.walls))


R0 = 1e-3


def lattice_scene(seed, damping=(0.0, 0.0), moving_wall=False, shape=(4, 4, 4)):
    """A jittered simple-cubic cloud with overlapping neighbours, a tilted floor, a sphere wall touching
    one corner, two materials, a driven particle, external loads, gravity and three isolated particles."""
    rng = np.random.default_rng(seed)
    idx = np.indices(shape).reshape(3, -1).T.astype(float)
    pos = idx * 2.0 * R0 * (1.0 - 0.002) + rng.uniform(-1, 1, idx.shape) * 0.001 * R0
    nl = len(pos)
    pos = np.concatenate([pos, [[20 * R0, 0, 5 * R0], [0, 20 * R0, 5 * R0], [20 * R0, 20 * R0, 5 * R0]]])
    n = len(pos)
    radius = R0 * (1.0 + rng.uniform(-0.003, 0.003, n))
    mat = rng.integers(0, 2, n)
    density = np.array([MATERIALS[m]["density"] for m in mat])
    floor_normal = unit([3e-4, -2e-4, 1.0])
    # the floor touches the bottom layer (z index 0) with overlaps of up to ~0.8% R
    bottom = np.nonzero(idx[:, 2] == 0)[0]
    floor_point = pos[bottom[0]] - (radius[bottom[0]] * (1 - 0.004)) * floor_normal
    corner = nl - 1
    diag_dir = unit([1.0, 1.0, 1.0])
    rw = 3.0 * R0
    centre = pos[corner] + (rw + radius[corner] - 0.006 * R0) * diag_dir
    walls = [dict(kind=ref.PLANE, point=floor_point, normal=floor_normal),
             dict(kind=ref.SPHERE, point=centre, radius=rw)]
    if moving_wall:
        walls[1].update(velocity=np.array([-0.4, 0.3, -0.2]), start=0.0)
    driven = np.zeros(n, bool)
    driven[21] = True  # inside the cloud
    drive_vel = np.zeros((n, 3))
    drive_vel[21] = [0.2, -0.1, 0.05]
    f_ext = rng.normal(0, 0.5, (n, 3))
    t_ext = rng.normal(0, 5e-4, (n, 3))
    vel = rng.normal(0, 0.5, (n, 3))
    omega = rng.normal(0, 300.0, (n, 3))
    vel[-1, 1] = 0.0  # an isolated particle with a zero velocity component: sign(0) = 0, no damping
    vel[-2] = [4.0, 0.0, 0.0]  # a fast free flier: uses up a small skin within a few steps
    omega[-1, 2] = 0.0
    # dt from the Rayleigh time (MODEL.md section 6), 0.2 T_R
    dt = 0.2 * rayleigh_time(MATERIALS, mat, radius)
    model = ref.Model(radius, density, mat, PAIR_CONSTANTS, walls, wall_constants(len(walls)),
                      gravity=(0.0, 0.0, -9.81), f_ext=f_ext, t_ext=t_ext, driven=driven, drive_vel=drive_vel,
                      damp_t=damping[0], damp_r=damping[1], dt=dt)
    return model, pos, vel, omega


def hist_of(system):
    """The kernel's pair histories as {(i, j): (s, n)} over listed pairs, plus the pair id map."""
    out = {}
    for i in range(system.n):
        for p in range(system.row_start[i], system.row_start[i + 1]):
            out[(i, int(system.nbr[p]))] = p
    return out


def history_scale(details, dt):
    """Size of the terms a spring is made of: |s|, the carried |s_old| and |v_rel| dt (v_t = v_rel - v_n n
    cancels when the contact moves mostly along n, so |s| alone can be far below the round-off)."""
    if details is None:
        return 0.0
    return (np.linalg.norm(details["s"]) + np.linalg.norm(details["s_carried"])
            + np.linalg.norm(details["v_rel"]) * dt)


def check_against_state(system, model, state, rtol, what):
    free = ~model.driven
    fscale = np.linalg.norm(state["force"], axis=1)
    tscale = np.linalg.norm(state["torque"], axis=1)
    assert_rows_close(system.force[free], state["force"][free], rtol, fscale[free], what=f"{what}: force")
    assert_rows_close(system.torque[free], state["torque"][free], rtol, tscale[free], what=f"{what}: torque")
    assert_rows_close(system.wall_force, state["wall_force"], rtol, what=f"{what}: wall force")
    assert_rows_close(system.wall_moment, state["wall_moment"], rtol, what=f"{what}: wall moment")
    # histories: every reference contact is listed and carries the same spring
    listed = hist_of(system)
    for key, (s, nv) in state["hist"].items():
        assert key in listed, f"{what}: touching pair {key} missing from the neighbour list"
    for key, p in listed.items():
        s_want = state["hist"].get(key, (np.zeros(3), None))[0]
        scale = history_scale(state["details"].get(key), model.dt)
        assert_rows_close(system.hist[p][None], s_want[None], rtol, scale, what=f"{what}: history of pair {key}")
        if key in state["hist"]:
            assert_rows_close(system.hist_normal[p][None], state["hist"][key][1][None], rtol,
                              what=f"{what}: normal of pair {key}")
    for i in range(model.n):
        for w in range(len(model.walls)):
            s_want = state["whist"].get((i, w), (np.zeros(3), None))[0]
            scale = history_scale(state["details"].get((i, -1 - w)), model.dt)
            assert_rows_close(system.wall_hist[i, w][None], s_want[None], rtol, scale,
                              what=f"{what}: wall history of particle {i} on wall {w}")


# ---- 3. walls through a deck -------------------------------------------------------------------

def fmt(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


@pytest.mark.parametrize("seed", [31, 32])
def test_wall_contact_via_deck(tmp_path, seed):
    rng = np.random.default_rng(seed)
    normal = unit([0.05, -0.1, 1.0])
    point = np.array([0.0, 0.0, 1e-4])
    centre = point + 0.02 * normal
    rw = 4e-3
    lateral = [unit(np.cross(normal, [1.0, 0, 0])), unit(np.cross(normal, [0, 1.0, 0]))]
    items = []  # (material, position, radius, velocity, omega)
    for k in range(8):  # on the floor, 5 mm apart; two of them just clear of it
        r = rng.uniform(0.6e-3, 1.2e-3)
        delta = rng.uniform(0.001, 0.02) * r if k not in (2, 5) else -0.01 * r
        x = point + 5e-3 * (k % 4 - 1.5) * lateral[0] + 5e-3 * (k // 4 - 0.5) * lateral[1] + (r - delta) * normal
        items.append((k % 2, x, r))
    rot = ref.rotation_matrix(random_unit(rng), rng.uniform(0, math.pi))
    for k, d in enumerate(np.vstack([np.eye(3), -np.eye(3)])):  # around the sphere wall
        r = rng.uniform(0.6e-3, 1.2e-3)
        delta = rng.uniform(0.001, 0.02) * r if k != 4 else -0.005 * r
        items.append(((k + 1) % 2, centre + (rw + r - delta) * (rot @ d), r))
    items.sort(key=lambda it: it[0])  # the deck lists glass, then steel
    vel = rng.normal(0, 0.5, (len(items), 3))
    omega = rng.normal(0, 500.0, (len(items), 3))
    sources = []
    for m in PARTICLE_MATS:
        lines = [f"      - {{position: {fmt(x)}, radius: {r!r}, velocity: {fmt(vel[k])}, "
                 f"angular_velocity: {fmt(omega[k])}}}" for k, (mm, x, r) in enumerate(items) if mm == m]
        sources.append(f"  - material: {MATERIALS[m]['name']}\n    list:\n" + "\n".join(lines))
    mats = "\n".join(f"  {m['name']}: {{density: {m['density']!r}, youngs_modulus: {m['youngs_modulus']!r}, "
                     f"poisson_ratio: {m['poisson_ratio']!r}}}" for m in MATERIALS)
    laws = "\n".join(f"  - {{materials: [{', '.join(sorted(k) * (2 if len(k) == 1 else 1))}], "
                     f"restitution: {v['restitution']!r}, friction: {v['friction']!r}, "
                     f"rolling_friction: {v['rolling_friction']!r}}}" for k, v in LAWS.items())
    deck_text = (f"name: walls\nmaterials:\n{mats}\ninteractions:\n{laws}\nparticles:\n" + "\n".join(sources)
                 + "\nwalls:\n"
                 + f"  - {{name: floor, material: tool, plane: {{point: {fmt(point)}, normal: {fmt(normal)}}}}}"
                 + f"\n  - {{name: ball, material: tool, sphere: {{center: {fmt(centre)}, radius: {rw!r}}}}}"
                 + "\ntime: {end: 1.0e-4}\n")
    path = tmp_path / "walls.yaml"
    path.write_text(deck_text)
    system, _ = build_system(load_deck(path))
    system.initialise()

    mat = np.array([it[0] for it in items])
    pos = np.array([it[1] for it in items])
    radius = np.array([it[2] for it in items])
    assert np.array_equal(system.pos, pos) and np.array_equal(system.radius, radius)
    assert np.array_equal(system.mat, mat)
    density = np.array([MATERIALS[m]["density"] for m in mat])
    walls = [dict(kind=ref.PLANE, point=point, normal=normal), dict(kind=ref.SPHERE, point=centre, radius=rw)]
    model = ref.Model(radius, density, mat, PAIR_CONSTANTS, walls, wall_constants(2), dt=system.dt)
    np.testing.assert_allclose(system.mass, model.mass, rtol=1e-15)
    np.testing.assert_allclose(1.0 / system.inv_inertia, model.inertia, rtol=1e-15)
    state = model.start(pos, vel, omega)
    touching = [k for k in state["details"] if k[1] < 0]
    assert len(touching) == 11 and not [k for k in state["details"] if k[1] >= 0]
    check_against_state(system, model, state, 1e-12, "walls at t = 0")


# ---- 4. the gather: totals per particle ---------------------------------------------------------

@pytest.mark.parametrize("seed,damping", [(41, (0.0, 0.0)), (42, (0.3, 0.2)), (43, (0.7, 0.05))])
def test_particle_totals_after_initialise(seed, damping):
    model, pos, vel, omega = lattice_scene(seed, damping)
    system = make_system(model, pos, vel, omega, skin=0.2 * R0)
    system.initialise()
    state = model.start(pos, vel, omega)
    kinds = {"pairs": sum(k[1] >= 0 for k in state["details"]), "walls": sum(k[1] < 0 for k in state["details"])}
    assert kinds["pairs"] > 50 and kinds["walls"] >= 5, kinds
    check_against_state(system, model, state, 1e-12, "loads at t = 0")
    # the isolated particles: gravity + external load, damped per component (exact arithmetic)
    for i in range(model.n - 3, model.n):
        f = model.f_ext[i] + model.mass[i] * model.gravity
        t = model.t_ext[i].copy()
        f -= damping[0] * np.abs(f) * np.sign(vel[i])
        t -= damping[1] * np.abs(t) * np.sign(omega[i])
        np.testing.assert_allclose(system.force[i], f, rtol=1e-15, atol=0)
        np.testing.assert_allclose(system.torque[i], t, rtol=1e-15, atol=0)


# ---- 5. velocity Verlet ------------------------------------------------------------------------

@pytest.mark.parametrize("seed,skin_fraction", [(51, 0.2), (52, 0.01)])
def test_verlet_steps(seed, skin_fraction):
    model, pos, vel, omega = lattice_scene(seed, damping=(0.2, 0.1), moving_wall=True)
    system = make_system(model, pos, vel, omega, skin=skin_fraction * R0)
    system.initialise()
    state = model.start(pos, vel, omega)
    x0, v0 = system.pos.copy(), system.vel.copy()

    system.run(1)
    state = model.step(state)
    assert system.step[0] == 1
    vscale = np.abs(state["vel"]).max()
    wscale = np.abs(state["omega"]).max()
    assert_rows_close(system.pos, state["pos"], 1e-14, np.abs(state["pos"]).max(), what="x after one step")
    assert_rows_close(system.vel, state["vel"], 1e-12, vscale, what="v after one step")
    assert_rows_close(system.omega, state["omega"], 1e-12, wscale, what="w after one step")
    check_against_state(system, model, state, 1e-11, "loads after one step")
    # the driven particle moves with its prescribed velocity
    np.testing.assert_array_equal(system.vel[21], model.drive_vel[21])
    np.testing.assert_allclose(system.pos[21], x0[21] + model.drive_vel[21] * model.dt, rtol=1e-15)
    free = ~model.driven
    assert np.all(system.pos != x0) and np.all(system.vel[free] != v0[free])

    rebuilds = system.rebuilds
    system.run(9)
    for _ in range(9):
        state = model.step(state)
    assert system.step[0] == 10
    assert_rows_close(system.pos, state["pos"], 1e-13, np.abs(state["pos"]).max(), what="x after ten steps")
    assert_rows_close(system.vel, state["vel"], 1e-9, vscale, what="v after ten steps")
    assert_rows_close(system.omega, state["omega"], 1e-9, wscale, what="w after ten steps")
    check_against_state(system, model, state, 1e-9, "loads after ten steps")
    if skin_fraction < 0.1:
        assert system.rebuilds > rebuilds  # histories carried across rebuilds


# ---- 6. chunk independence ---------------------------------------------------------------------

def _state(system):
    return {k: np.array(v, copy=True) for k, v in system.state_arrays().items()}


@pytest.mark.parametrize("seed", [61, 62])
def test_chunks_are_bitwise_identical(seed):
    model, pos, vel, omega = lattice_scene(seed, damping=(0.1, 0.1), moving_wall=True, shape=(5, 5, 4))
    vel = vel * 4.0
    a = make_system(model, pos, vel, omega, skin=0.01 * R0)
    b = make_system(model, pos, vel, omega, skin=0.01 * R0)
    a.initialise()
    b.initialise()
    start = a.rebuilds
    a.run(7)
    mid = a.rebuilds
    a.run(13)
    b.run(20)
    assert a.rebuilds > mid > start and a.rebuilds == b.rebuilds
    sa, sb = _state(a), _state(b)
    for name in sa:
        assert np.array_equal(sa[name], sb[name]), name
    # with a larger skin the list is rebuilt at other times (or not at all): same trajectory, bit for bit
    c = make_system(model, pos, vel, omega, skin=0.3 * R0)
    c.initialise()
    c.run(20)
    assert c.rebuilds < a.rebuilds
    sc = _state(c)
    for name in ("pos", "vel", "omega", "force", "torque", "wall_hist", "wall_force", "wall_moment"):
        assert np.array_equal(sa[name], sc[name]), name
