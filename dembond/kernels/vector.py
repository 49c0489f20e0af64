"""Small 3-vector helpers on tuples, so the hot kernels never allocate arrays per pair."""

import math

from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, error_model="numpy", inline="always")
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True, error_model="numpy", inline="always")
def carry_tangential(s, n_old, n, spin_n, dt):
    """Carry a stored tangential vector with the pair (MODEL.md section 5).

    First the rotation that takes n_old onto n (about n_old x n), then the rotation about n by the
    pair's mean spin (w_i + w_j)/2 . n over dt. Any normal component left by round-off is removed.
    """
    if s[0] == 0.0 and s[1] == 0.0 and s[2] == 0.0:
        return s
    phi = spin_n * dt
    cos_phi, sin_phi = cos_sin(phi)
    c = dot(n_old, n)
    return carry_by(s, c, cross(n_old, n), 1.0 / (1.0 + c), n, phi, cos_phi, sin_phi)


SERIES_LIMIT = 1.0e-3  # cos_sin's series below this angle


@njit(cache=True, error_model="numpy", inline="always")
def cos_sin(phi):
    """(cos phi, sin phi); below SERIES_LIMIT by their Taylor series to phi^5, whose first
    omitted terms (phi^6/720, phi^7/5040 < 1.4e-21) lie below the last bit: spring carry angles
    are spin * dt, typically 1e-7 to 1e-4 rad, and the series is several times cheaper."""
    if abs(phi) < SERIES_LIMIT:
        return cos_sin_series(phi)
    return math.cos(phi), math.sin(phi)


@njit(cache=True, error_model="numpy", inline="always")
def cos_sin_series(phi):
    """cos_sin below SERIES_LIMIT."""
    p2 = phi * phi
    return 1.0 - p2 * (0.5 - p2 / 24.0), phi * (1.0 - p2 * (1.0 / 6.0 - p2 / 120.0))


@njit(cache=True, error_model="numpy", inline="always")
def carry_by(s, c, k, inv_1pc, n, phi, cos_phi, sin_phi):
    """carry_tangential with the tilt from n_old to n (c = n_old . n, k = n_old x n, inv_1pc =
    1 / (1 + c)) and the spin angle's cosine and sine computed by the caller: once per pair for
    all the vectors it carries."""
    if s[0] == 0.0 and s[1] == 0.0 and s[2] == 0.0:
        return s
    if c > -0.9:  # Rodrigues for the unit vector pair n_old -> n; k = n_old x n, |k| = sin
        ks = cross(k, s)
        kdots = dot(k, s) * inv_1pc
        s = (c * s[0] + ks[0] + k[0] * kdots,
             c * s[1] + ks[1] + k[1] * kdots,
             c * s[2] + ks[2] + k[2] * kdots)
    if phi != 0.0:
        ns = cross(n, s)
        s = (s[0] * cos_phi + ns[0] * sin_phi, s[1] * cos_phi + ns[1] * sin_phi, s[2] * cos_phi + ns[2] * sin_phi)
    sn = dot(s, n)
    return (s[0] - sn * n[0], s[1] - sn * n[1], s[2] - sn * n[2])
