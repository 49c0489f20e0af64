"""Closed-form results the verification cases, the tests and `dembond bench --accuracy` compare with.

Each function names its source. Units SI; MODEL.md sections are cited as "MODEL.md N".
"""

import math

# Hertz impact: t_c = 2 delta_max / v * int_0^1 dx / sqrt(1 - x^(5/2)) (Johnson 1985, eq. 11.24:
# t_c = 2.94 delta_max / V = 2.87 (m^2 / (R E*^2 V))^(1/5)); the integral is
# sqrt(pi) Gamma(2/5) / ((5/2) Gamma(9/10)) = 1.47164, so t_c = 2.94328 delta_max / v
# = 2.86827 (m*^2 / (R* E*^2 v))^(1/5) (Thornton's and Chung & Ooi's 2.868 to four digits).
HERTZ_TIME_FACTOR = 2.0 * math.sqrt(math.pi) * math.gamma(0.4) / (2.5 * math.gamma(0.9))


# ---- spheres and contacts (MODEL.md 1 and 3) ----------------------------------------------------

def sphere_mass(density, radius):
    return density * 4.0 / 3.0 * math.pi * radius ** 3


def effective_modulus(mat_a, mat_b):
    """E* with 1/E* = (1-nu_a^2)/E_a + (1-nu_b^2)/E_b (materials as deck dicts)."""
    return 1.0 / ((1.0 - mat_a["poisson_ratio"] ** 2) / mat_a["youngs_modulus"]
                  + (1.0 - mat_b["poisson_ratio"] ** 2) / mat_b["youngs_modulus"])


def hertz_impact(m_star, r_star, e_star, v):
    """(delta_max, F_max, t_c) of an elastic Hertz impact at relative normal approach speed v:
    delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), F_max = 4/3 E* sqrt(R*) delta_max^(3/2),
    t_c = HERTZ_TIME_FACTOR delta_max / v (Johnson 1985, section 11.4)."""
    delta_max = (15.0 * m_star * v ** 2 / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    f_max = 4.0 / 3.0 * e_star * math.sqrt(r_star) * delta_max ** 1.5
    return delta_max, f_max, HERTZ_TIME_FACTOR * delta_max / v


def hertz_overlap_curve(m_star, r_star, e_star, v, points=400):
    """(t, delta) of the elastic Hertz impact from first touch to separation: the energy integral
    t(delta) = (delta_max / v) int_0^(delta/delta_max) dx / sqrt(1 - x^(5/2)) (MODEL.md 3 with
    beta = 0), on the way in and, mirrored, on the way out. For figures."""
    delta_max, _, t_c = hertz_impact(m_star, r_star, e_star, v)
    # x = 1 - u^2 removes the square-root singularity at x = 1: dx / sqrt(1 - x^(5/2)) = 2u du / ...
    n = 4000
    us = [1.0 - k / n for k in range(n + 1)]                  # u from 1 (x = 0) to 0 (x = 1)
    xs = [1.0 - u * u for u in us]
    integrand = [2.0 * u / math.sqrt(max(1.0 - x ** 2.5, 1e-300)) if u > 0 else 2.0 / math.sqrt(2.5)
                 for u, x in zip(us, xs)]
    t_half = [0.0]
    for k in range(n):
        t_half.append(t_half[-1] + 0.5 * (integrand[k] + integrand[k + 1]) / n * delta_max / v)
    scale = 0.5 * t_c / t_half[-1]                              # trapezoid error: rescale to t_c / 2
    step = max(1, n // points)
    t_in = [t * scale for t in t_half[::step]]
    d_in = [x * delta_max for x in xs[::step]]
    t_out = [t_c - t for t in reversed(t_in)]
    return t_in + t_out, d_in + list(reversed(d_in))


def damping_ratio(e):
    """beta = ln e / sqrt(ln^2 e + pi^2), -1 at e = 0 (MODEL.md 3)."""
    if e <= 0.0:
        return -1.0
    return math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi ** 2)


def restitution_ode(m_star, r_star, e_star, v, e):
    """The rebound / approach speed of MODEL.md 3's damped Hertz law, from an accurate ODE
    solution (scipy's DOP853 at rtol 1e-13); None without scipy."""
    try:
        from scipy.integrate import solve_ivp
    except ImportError:
        return None
    damp = 2.0 * math.sqrt(5.0 / 6.0) * (damping_ratio(e) if e < 1.0 else 0.0)

    def rhs(_t, y):
        delta, rate = y
        d = max(delta, 0.0)
        s_n = 2.0 * e_star * math.sqrt(r_star * d)
        force = 4.0 / 3.0 * e_star * math.sqrt(r_star) * d ** 1.5 - damp * math.sqrt(s_n * m_star) * rate
        return [rate, -force / m_star]

    def apart(t, y):
        return y[0] if t > 0.0 else 1.0

    apart.terminal, apart.direction = True, -1
    t_c = hertz_impact(m_star, r_star, e_star, v)[2]
    sol = solve_ivp(rhs, [0.0, 10.0 * t_c], [0.0, v], method="DOP853", rtol=1e-13, atol=[1e-20, 1e-12 * v],
                    events=apart)
    if not sol.t_events[0].size:
        return None
    return float(-sol.y_events[0][0][1] / v)


def hertz_lever_factor(delta_max, radius):
    """Mean lever arm of an impact's contact force over R: MODEL.md 2 puts the contact point at
    a = R - delta/2, so a force history F(t) turns a sphere by int a F dt = R (1 - <delta>/(2R))
    int F dt, with <delta> the force-weighted overlap. Over the elastic Hertz history (energy
    integral, x = delta/delta_max) <delta> = delta_max int x^(5/2) / sqrt(1 - x^(5/2)) dx /
    int x^(3/2) / sqrt(1 - x^(5/2)) dx = delta_max B(7/5, 1/2) / 2 = 0.8176 delta_max (exact for
    e = 1; for e < 1 the overlaps here are below 1e-3 R and the difference is below 1e-4)."""
    mean = 0.5 * math.gamma(1.4) * math.gamma(0.5) / math.gamma(1.9) * delta_max
    return 1.0 - 0.5 * mean / radius


def sliding_impact(v_n, slip, e, mu, lever=1.0):
    """Rigid-body impulse theory of a solid sphere (I = 2/5 m R^2) hitting a body of infinite mass
    while its contact point slides throughout (Maw, Barber & Fawcett 1976; Chung & Ooi 2011, the
    theoretical line of tests 4-6 and 8 at large incidence).

    v_n: normal approach speed; slip: tangential speed of the sphere's contact point relative to
    the body (> 0). The normal impulse is m (1 + e) v_n; the Coulomb force mu F_nH acts against the
    slip throughout, and since the damping force integrates to zero over a contact (it is
    c(delta) d delta / dt), the tangential impulse is mu m (1 + e) v_n. Its moment turns the
    sphere by 5/2 mu (1 + e) v_n / R times `lever` (hertz_lever_factor; 1 for a rigid sphere).
    Returns the changes of the centre's tangential speed and of R times the spin (both against
    the slip), the final slip, and whether the slip lasts (final slip > 0)."""
    dv_t = mu * (1.0 + e) * v_n
    d_rw = 2.5 * dv_t * lever
    final = slip - dv_t - d_rw
    return {"dv_t": dv_t, "d_rw": d_rw, "final_slip": final, "sliding": final > 0.0}


# ---- bonds (MODEL.md 4) -------------------------------------------------------------------------

def bond_section(r_b):
    """(A, J, I) of a bond of radius r_b: A = pi R_B^2, J = pi R_B^4 / 2, I = J / 2."""
    area = math.pi * r_b ** 2
    polar = 0.5 * math.pi * r_b ** 4
    return area, polar, 0.5 * polar


def pair_frequencies(mass, inertia, r_b, a, s_n, s_t):
    """Angular frequencies of the four antisymmetric modes of an equal-sphere bonded pair.

    Springs (MODEL.md 4): k_ax = S_n A, k_sh = S_t A, k_b = S_n I, k_tw = S_t J, I = J/2. Bond
    along x, spheres at -a and +a (a the lever arm), each of mass m and inertia I_p.

    axial:   relative stretch u, reduced mass m/2: omega^2 = 2 S_n A / m.
    bending: antisymmetric spins about z: the contact points do not move (w x r cancels) and
             M_b = -k_b (theta_j - theta_i): omega^2 = 2 S_n I / I_p.
    twist:   the same about x: omega^2 = 2 S_t J / I_p.
    shear:   y_j = -y_i = y with equal spins theta: the contact-point slip is s = 2 (y - a theta)
             (MODEL.md 2), the shear force's moment a k_sh s acts on both spins, so
             q = y - a theta obeys q'' = -2 k_sh (1/m + a^2/I_p) q:
             omega^2 = 2 S_t A (1/m + a^2/I_p) (= 7 S_t A / m at a = R). The pair's angular
             momentum about z, I_p theta' + a m y', is conserved: zero gives a pure mode.
    """
    area, polar, bend = bond_section(r_b)
    return {
        "axial": math.sqrt(2.0 * s_n * area / mass),
        "shear": math.sqrt(2.0 * s_t * area * (1.0 / mass + a * a / inertia)),
        "bending": math.sqrt(2.0 * s_n * bend / inertia),
        "twist": math.sqrt(2.0 * s_t * polar / inertia),
    }


def cantilever_exact(n, p, l, r_b, s_n, s_t, load="bending"):
    """Exact static tip response of the discrete chain of MODEL.md 4's springs (root clamped).

    Spheres 0..N along x at spacing L, bond k joins k and k+1, tip load on sphere N. Per bond:
    shear spring k_s = S_t A on s = w_{k+1} - w_k - a (phi_k + phi_{k+1}) (the contact-point
    displacement, a = L/2), bending spring k_b = S_n I on phi_{k+1} - phi_k, the shear force's
    moment a k_s s on both spheres, axial k_ax = S_n A, twist k_tw = S_t J.

    Transverse force P: every bond carries k_s s_k = P; moment balance sphere by sphere gives
    M_k = P L (N - k - 1/2) at bond k, hence phi_k = (P L / k_b) (k N - k^2/2) and
        w_N = P L^2 (4 N^3 - N) / (12 S_n I) + N P / (S_t A),  phi_N = P L N^2 / (2 S_n I)
    (the continuum limit P (NL)^3 / (3 E I) with E = S_n L is the leading term).
    Axial force P: every bond carries -P, extension N P / (S_n A). Torque T about x: every bond
    carries M_n = -T, twist N T / (S_t J). Returns {"w", "phi"} | {"u"} | {"phi"}.
    """
    area, polar, bend = bond_section(r_b)
    if load == "bending":
        return {"w": p * l ** 2 * (4 * n ** 3 - n) / (12.0 * s_n * bend) + n * p / (s_t * area),
                "phi": p * l * n ** 2 / (2.0 * s_n * bend)}
    if load == "axial":
        return {"u": n * p / (s_n * area)}
    return {"phi": n * p / (s_t * polar)}


def lattice_modulus(s_n, r_b, spacing):
    """Young's modulus of a simple cubic bonded lattice loaded along a lattice axis: each column
    is a chain of axial springs S_n A in series, one column per L^2 of cross-section, and the
    transverse bonds carry nothing (no Poisson effect), so E = S_n A / L."""
    return s_n * math.pi * r_b ** 2 / spacing


def tensile_break_step(strength, speed, s_n, dt):
    """First step at which a bond pulled apart at a constant speed breaks in tension: the stored
    force grows by v S_n A dt a step (MODEL.md 4), so sigma = n v S_n dt reaches sigma_max at
    n* = ceil(sigma_max / (v S_n dt))."""
    return math.ceil(strength / (speed * s_n * dt))


def convergence_order(errors, ratio=2.0):
    """Observed orders log(e_k / e_{k+1}) / log(ratio) of errors at steps dt, dt/ratio, ..."""
    return [math.log(a / b) / math.log(ratio) for a, b in zip(errors, errors[1:])]
