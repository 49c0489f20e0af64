"""Hertz-Mindlin (no slip) contact law with restitution damping and Coulomb friction (MODEL.md section 3).

One function serves sphere-sphere and sphere-wall contacts: the caller supplies the pair geometry
(MODEL.md section 2) and the mixed material constants, and gets back the forces on the second body.
"""

import math

from numba import njit

# Columns of the mixed interaction tables built at setup (engine/materials.py).
COL_ESTAR = 0
COL_GSTAR = 1
COL_BETA = 2
COL_MU_S = 3
COL_MU_R = 4
N_COLS = 5

DAMP = 2.0 * math.sqrt(5.0 / 6.0)


@njit(cache=True, error_model="numpy", inline="always")
def hertz_mindlin(delta, n, v_rel, r_star, m_star, e_star, g_star, beta, mu_s, s, dt):
    """Forces on body j of a touching pair (delta > 0).

    n: unit normal from i to j; v_rel: contact-point velocity of j relative to i; s: tangential
    spring already carried into the current contact plane; m_star = 0 means both bodies are
    kinematically driven (no damping). Returns (normal force along n, elastic Hertz force F_nH,
    tangential force vector, updated spring s, tangential stiffness S_t).
    """
    sqrt_rd = math.sqrt(r_star * delta)
    s_n = 2.0 * e_star * sqrt_rd
    f_nh = (2.0 / 3.0) * s_n * delta  # = 4/3 E* sqrt(R*) delta^(3/2)
    v_n = v_rel[0] * n[0] + v_rel[1] * n[1] + v_rel[2] * n[2]
    f_n = f_nh + DAMP * beta * math.sqrt(s_n * m_star) * v_n

    if mu_s == 0.0:
        return f_n, f_nh, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0
    s_t = 8.0 * g_star * sqrt_rd
    v_t = (v_rel[0] - v_n * n[0], v_rel[1] - v_n * n[1], v_rel[2] - v_n * n[2])
    s = (s[0] + v_t[0] * dt, s[1] + v_t[1] * dt, s[2] + v_t[2] * dt)
    c_t = DAMP * beta * math.sqrt(s_t * m_star)
    f_t = (-s_t * s[0] + c_t * v_t[0], -s_t * s[1] + c_t * v_t[1], -s_t * s[2] + c_t * v_t[2])
    f_t_mag2 = f_t[0] * f_t[0] + f_t[1] * f_t[1] + f_t[2] * f_t[2]
    f_max = mu_s * f_nh
    if f_t_mag2 > f_max * f_max:  # sliding (compared squared: the root only when it slides)
        # Coulomb cap (MODEL.md section 3): force f_t f_max / |f_t| and the spring that holds it,
        # -f_t f_max / (|f_t| S_t), with one division for both (a vectorised block computes this
        # branch for every pair, sliding or not)
        spring_per_force = f_max / (math.sqrt(f_t_mag2) * s_t)
        scale = spring_per_force * s_t
        s = (-f_t[0] * spring_per_force, -f_t[1] * spring_per_force, -f_t[2] * spring_per_force)
        f_t = (f_t[0] * scale, f_t[1] * scale, f_t[2] * scale)
    return f_n, f_nh, f_t, s, s_t


@njit(cache=True, error_model="numpy", inline="always")
def rolling_torque(mu_r, f_nh, lever, w):
    """Type A rolling resistance: constant torque opposing the body's own spin (MODEL.md section 3)."""
    if mu_r == 0.0:
        return (0.0, 0.0, 0.0)
    w_mag = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if w_mag == 0.0:
        return (0.0, 0.0, 0.0)
    c = -mu_r * f_nh * lever / w_mag
    return (c * w[0], c * w[1], c * w[2])
