"""Tests of fftpillar.pairmech: the exact pillar, its base, the symmetric pair solver.

Independent references: the elliptic-integral elastica (written here), the linear
Timoshenko compliance plus the punch tilt, a two-rod solve with the contact point
free (scipy integrator and root finder, written here), energy conservation at
mu = 0, finite differences of the stored energy, and the Coulomb slip identity.
"""

import json
import math

import numpy as np
import pytest
from scipy import integrate, optimize, special

from fftpillar.material import Material
from fftpillar.pairtable import PairTable
from fftpillar.pillars import Pillars
from fftpillar import pairmech as pm

R, HP, G, NU = 5e-6, 16e-6, 0.67e6, 0.5
PIL = Pillars(radius=R, height=HP, shear_modulus=G, poisson=NU)
HALF = Material(shear_modulus=G, poisson=NU)
EXACT = dict(shear=False, base_rotation=False, extension=False)


def _constants():
    E = 2 * G * (1 + NU)
    return E * math.pi * R**4 / 4, 6 * (1 + NU) / (7 + 6 * NU) * G * math.pi * R**2


# ------------------------------------------------------------------ elastica
def elastica(alpha):
    """Tip-loaded inextensible cantilever, load perpendicular to the clamped axis.

    alpha^2 = P l^2 / EI.  With 1 + sin(phi) = 2 k^2 sin^2(theta) (phi the
    section rotation, k^2 = (1 + sin phi_l)/2, sin theta_0 = 1/(k sqrt 2)):
    alpha = K(k) - F(theta_0, k), y_l / l = 1 - 2 (E(k) - E(theta_0, k)) / alpha,
    z_l / l = sqrt(2 sin phi_l) / alpha.  Returns (y_l/l, z_l/l, phi_l).
    """
    def eq(phi_l):
        m = (1 + math.sin(phi_l)) / 2
        t0 = math.asin(1 / math.sqrt(2 * m))
        return special.ellipk(m) - special.ellipkinc(t0, m) - alpha

    phi_l = optimize.brentq(eq, 1e-14, math.pi / 2 - 1e-14, xtol=1e-15, rtol=1e-15)
    m = (1 + math.sin(phi_l)) / 2
    t0 = math.asin(1 / math.sqrt(2 * m))
    y = 1 - 2 * (special.ellipe(m) - special.ellipeinc(t0, m)) / alpha
    return y, math.sqrt(2 * math.sin(phi_l)) / alpha, phi_l


@pytest.mark.parametrize("w_lin", [0.05, 0.3, 0.8, 1.5])
def test_pure_bending_matches_the_elliptic_elastica(w_lin):
    # Load such that the LINEAR deflection P l^3/(3EI) is w_lin * l (an inextensible
    # rod never deflects by more than l: the exact w/l is 0.05 ... 0.75 here).
    # Tolerance 1e-6 (the issue's): the shooting integrates at rtol 1e-13 and the
    # elliptic functions are at double precision, so ~1e-10 is expected.
    EI, _ = _constants()
    ell = 12e-6
    P = 3 * EI * w_lin / ell**2
    r = pm.cantilever(P, ell, PIL, HALF, **EXACT)
    y, z, phi = elastica(math.sqrt(P * ell**2 / EI))
    assert r.deflection / ell == pytest.approx(y, rel=1e-6, abs=1e-9)
    assert (ell - r.shortening) / ell == pytest.approx(z, rel=1e-6)
    assert r.rotation == pytest.approx(phi, rel=1e-6)
    assert r.base_rotation == 0.0


def test_cantilever_beyond_its_reach_raises_instead_of_answering():
    # The secant from the straight rod reaches the loaded branch of the pure-bending
    # elastica up to a linear deflection of ~1.9 l (exact w/l 0.74).  Beyond, it
    # either fails (2 l, 3 l) or stalls on a looped equilibrium with the load point
    # moved against the load (6 l: w/l = -0.35 before this check).  Either way the
    # answer must be an error, not a number.
    EI, _ = _constants()
    ell = 12e-6
    for w_lin in (2.0, 3.0, 6.0):
        with pytest.raises(RuntimeError, match="cantilever: the shooting"):
            pm.cantilever(3 * EI * w_lin / ell**2, ell, PIL, HALF, **EXACT)
    # up to there it is exact (the elastica test above, to linear 1.5 l)
    P = 3 * EI * 1.9 / ell**2
    y, _, _ = elastica(math.sqrt(P * ell**2 / EI))
    assert pm.cantilever(P, ell, PIL, HALF, **EXACT).deflection / ell == \
        pytest.approx(y, rel=1e-6)


def test_small_load_compliance_each_term_and_all():
    # P such that the exact response is linear to ~1e-9 (the nonlinear correction is
    # O((w/l)^2) = 1e-8 here); the tolerance is 1e-3, we hold 1e-6.
    EI, GAs = _constants()
    c_r = 3 * (1 - NU) / (8 * G * R**3)
    ell = 12e-6
    P = 1e-9
    terms = {"bending": ell**3 / (3 * EI), "shear": ell / GAs, "base": c_r * ell**2}
    cases = [(dict(shear=False, base_rotation=False), ("bending",)),
             (dict(shear=True, base_rotation=False), ("bending", "shear")),
             (dict(shear=False, base_rotation=True), ("bending", "base")),
             (dict(shear=True, base_rotation=True), ("bending", "shear", "base"))]
    for kw, names in cases:
        r = pm.cantilever(P, ell, PIL, HALF, extension=False, **kw)
        expect = P * sum(terms[n] for n in names)
        assert r.deflection == pytest.approx(expect, rel=1e-6), names
        # each term alone, by difference from pure bending
    base_only = (pm.cantilever(P, ell, PIL, HALF, shear=False, extension=False).deflection
                 - pm.cantilever(P, ell, PIL, HALF, **EXACT).deflection)
    assert base_only == pytest.approx(P * terms["base"], rel=1e-5)
    shear_only = (pm.cantilever(P, ell, PIL, HALF, base_rotation=False,
                                extension=False).deflection
                  - pm.cantilever(P, ell, PIL, HALF, **EXACT).deflection)
    assert shear_only == pytest.approx(P * terms["shear"], rel=1e-5)
    # extension on: at a perpendicular load the axial force is second order
    full = pm.cantilever(P, ell, PIL, HALF)
    assert full.deflection == pytest.approx(P * sum(terms.values()), rel=1e-6)


def test_cantilever_energy_is_the_work_of_the_load():
    # The rod is elastic: the stored energy equals int P dw along the load history
    # (Simpson on 41 loads; its error ~1e-8 of U for this smooth curve).
    ell = 12e-6
    loads = np.linspace(0, 8e-6, 41)
    w = np.array([pm.cantilever(p, ell, PIL, HALF).deflection for p in loads])
    top = pm.cantilever(loads[-1], ell, PIL, HALF)
    work = integrate.simpson(loads, x=w)
    assert work == pytest.approx(top.energy, rel=1e-6)


# ------------------------------------------------------------------- the base
def test_base_rotation_compliance_half_space_and_layer():
    c_hs = pm.base_rotation_compliance(HALF, R)
    assert c_hs == pytest.approx(3 * (1 - NU) / (8 * G * R**3), rel=1e-15)
    values = [pm.base_rotation_compliance(Material(G, NU, h), R)
              for h in (1e-2, 1e-4, 2e-5, 1e-5, 5e-6, 2e-6)]
    # thick layer -> half space (S - 1 ~ exp(-2qh): the deficit at h = 2000 R is
    # ~(R/h)^3, < 1e-9)
    assert values[0] == pytest.approx(c_hs, rel=1e-9)
    assert np.all(np.diff(values) < 0) and values[-1] < 0.5 * c_hs


def test_layer_normal_ratio_limits():
    # half-space limit, compressible uniaxial-strain limit, incompressible
    # squeeze-film limit (series; relative error of the leading term ~ s^2 at s=1e-3)
    assert pm.layer_normal_ratio(np.array([30.0]), 0.3)[0] == 1.0
    s = np.array([1e-3])
    nu = 0.3
    assert pm.layer_normal_ratio(s, nu)[0] == pytest.approx(
        s[0] * (1 - 2 * nu) / (2 * (1 - nu) ** 2), rel=1e-5)
    assert pm.layer_normal_ratio(s, 0.5)[0] == pytest.approx(2 * s[0] ** 3 / 3, rel=1e-5)
    # continuity across the series switch at s = 1e-3
    a, b = pm.layer_normal_ratio(np.array([1e-3 * (1 - 1e-9), 1e-3 * (1 + 1e-9)]), 0.4)
    assert a == pytest.approx(b, rel=1e-7)


# ------------------------------------------------------------------- the pair
def test_mu0_drive_work_equals_stored_energy():
    # Frictionless: int P d(delta_y) = U (both rods, both base springs).  The work is
    # a trapezoid sum, error ~ (2c/n_path)^2: measured 1.3e-6 ... 2.3e-6 of U at
    # n_path = 400 (and 4x less at 800), the rods' RK4 error is 1e-9.  Tolerance 1e-5.
    for h_c in (4e-6, 16e-6):
        for kw in (dict(), dict(shear=False)):
            p = pm.pair_path(PIL, HALF, h_c, 0.0, mu=0.0, n_path=400, **kw)
            assert p.energy[-1] > 0
            np.testing.assert_allclose(p.work, p.energy, rtol=0,
                                       atol=1e-5 * p.energy[-1])


def test_force_is_the_derivative_of_the_stored_energy():
    # Finite-difference check of P(delta_y) (mu = 0, smooth everywhere): central
    # differences of U on the path, error (Delta^2/6) U''' ~ 1e-5 of P at n_path=400.
    p = pm.pair_path(PIL, HALF, 8e-6, 2e-6, mu=0.0, n_path=400)
    d, U = p.delta_y[2:-2], p.energy
    fd = (U[3:-1] - U[1:-3]) / (p.delta_y[3:-1] - p.delta_y[1:-3])
    np.testing.assert_allclose(fd, p.force[2:-2], rtol=0, atol=1e-4 * p.force.max())
    assert d.size > 100


def test_slip_identity_for_the_normal_force():
    # In slip f_t = sigma mu f_n on the face tangent (angle a from the vertical), so
    # N = P (tan a - sigma mu) / (1 + sigma mu tan a); sigma = +1 when the contact
    # moves towards the tips, the formula.  Exact up to Newton's residual.
    mu = 0.4
    p = pm.pair_path(PIL, HALF, 12e-6, 1e-6, mu=mu)
    slip = ~p.stick
    slip[0] = False
    ds = np.gradient(p.contact_arc)
    sigma = np.sign(ds)
    sel = slip & (np.abs(ds) > 1e-12)
    assert sel.sum() > 20 and np.any(sigma[sel] > 0) and np.any(sigma[sel] < 0)
    t = np.tan(p.face_angle[sel])
    s = sigma[sel]
    expect = p.force[sel] * (t - s * mu) / (1 + s * mu * t)
    np.testing.assert_allclose(p.normal[sel], expect, rtol=1e-8,
                               atol=1e-10 * p.force.max())


def test_stick_obeys_coulomb_and_keeps_its_material_point():
    mu = 0.4
    p = pm.pair_path(PIL, HALF, 8e-6, 0.0, mu=mu)
    st = p.stick.copy()
    st[0] = False
    assert st.sum() > 20
    # contact state: stick runs keep s_c fixed
    runs = np.flatnonzero(np.diff(st.astype(int)) != 0)
    assert runs.size >= 1
    k = np.flatnonzero(st)
    blocks = np.split(k, np.flatnonzero(np.diff(k) > 1) + 1)
    for b in blocks:
        assert np.ptp(p.contact_arc[b]) < 1e-12 * HP
    # |f_t| <= mu f_n: N/P lies between the two slip lines
    t = np.tan(p.face_angle[k])
    lo = (t - mu) / (1 + mu * t)
    hi = (t + mu) / (1 - mu * t)
    ratio = p.normal[k] / p.force[k]
    assert np.all(ratio >= lo - 1e-9) and np.all(ratio <= hi + 1e-9)


def test_offset_sign_and_release_bounds():
    a = pm.pair_path(PIL, HALF, 8e-6, 3e-6)
    b = pm.pair_path(PIL, HALF, 8e-6, -3e-6)
    np.testing.assert_array_equal(a.force, b.force)
    c = math.sqrt(4 * R * R - 9e-12)
    assert 0 < a.release <= 2 * c * (1 + 1e-12)
    assert a.force[0] == 0 and np.all(a.force >= 0)
    assert a.reason in ("tip", "parted")


def test_release_at_the_tip_beyond_the_pair_search():
    p = pm.pair_path(PIL, HALF, 4e-6, 0.0, max_delta=60e-6)
    assert p.reason == "tip"
    assert p.contact_arc[-1] == pytest.approx(HP, rel=1e-12)
    assert 4 * R < p.release < 60e-6


# ------------------------------------------------- the two-rod reference solve
def _rod_end(F, Q, s, c_r, b):
    """Independent integration (scipy DOP853) of one rod in its own frame (base at
    the origin, axis +z, force F at the point Q, shear off, extension on): returns
    its face point at s and its rotation there."""
    EI, _ = _constants()
    EA = 2 * G * (1 + NU) * math.pi * R**2

    def rhs(S, u):
        y, z, phi = u
        d1 = (math.sin(phi), math.cos(phi))
        eps = (F[0] * d1[0] + F[1] * d1[1]) / EA
        m = (Q[1] - z) * F[0] - (Q[0] - y) * F[1]
        return [(1 + eps) * d1[0], (1 + eps) * d1[1], m / EI]

    m0 = Q[1] * F[0] - Q[0] * F[1]
    sol = integrate.solve_ivp(rhs, (0, s), [0.0, 0.0, c_r * m0], method="DOP853",
                              rtol=1e-12, atol=1e-20)
    y, z, phi = sol.y[:, -1]
    return np.array([y - b * math.cos(phi), z + b * math.sin(phi)]), phi


@pytest.mark.parametrize("mu,which", [(0.0, 60), (0.4, 30), (0.4, "late slip")])
def test_symmetric_reduction_against_a_two_rod_solve(mu, which):
    # Both rods solved, each from its own base, contact point Q free: Q on both
    # faces, faces tangent (shear off: the faces are smooth), Coulomb slip.  The
    # solution must put Q at the midpoint M and s_b = s_t = s_c, with the symmetric
    # solver's force.  Tolerance 1e-6: RK4 (64 steps, 1e-9) against DOP853.
    h_c, dx = 8e-6, 2e-6
    p = pm.pair_path(PIL, HALF, h_c, dx, mu=mu, shear=False)
    # early slip (the contact moving towards the bases) or the last slip before
    # the release (towards the tips)
    index = which if isinstance(which, int) else np.flatnonzero(~p.stick)[-3]
    assert not p.stick[index] and not p.stick[index - 1] and not p.stick[index + 1]
    sigma = np.sign(p.contact_arc[index + 1] - p.contact_arc[index - 1])
    c = math.sqrt(4 * R * R - dx * dx)
    b = c / 2
    H = 2 * HP - h_c
    Yt = p.delta_y[index] - c
    base_t = np.array([Yt, H])
    c_r = pm.base_rotation_compliance(HALF, R)
    fs = G * R * R

    def residual(v):
        F = v[:2] * fs
        sb, st = v[2] * R, v[3] * R
        Q = v[4:6] * R
        fb, phib = _rod_end(F, Q, sb, c_r, b)
        # top rod in its own frame: rotated 180 degrees about its base (the force on
        # it, -F, becomes +F; its contact point base_t - Q)
        ft, phit = _rod_end(F, base_t - Q, st, c_r, b)
        tb = np.array([math.sin(phib), math.cos(phib)])
        nb = np.array([tb[1], -tb[0]])
        f_n, f_t = F @ nb, F @ tb
        return [(fb[0] - Q[0]) / R, (fb[1] - Q[1]) / R,
                (base_t[0] - ft[0] - Q[0]) / R, (base_t[1] - ft[1] - Q[1]) / R,
                phib - phit, (f_t - sigma * mu * f_n) / fs]

    M = np.array([Yt / 2, H / 2])
    guess = np.array([p.force[index] * 1.05 / fs, -p.normal[index] * 0.95 / fs,
                      p.contact_arc[index] / R * 0.98, p.contact_arc[index] / R * 1.02,
                      M[0] / R + 0.05, M[1] / R - 0.05])
    sol = optimize.fsolve(residual, guess, xtol=1e-13, full_output=True)
    v = sol[0]
    assert sol[2] == 1
    assert v[0] * fs == pytest.approx(p.force[index], rel=1e-6)
    assert -v[1] * fs == pytest.approx(p.normal[index], rel=1e-6,
                                       abs=1e-6 * p.force[index])
    assert v[2] * R == pytest.approx(p.contact_arc[index], rel=1e-6)
    assert v[3] * R == pytest.approx(p.contact_arc[index], rel=1e-6)
    np.testing.assert_allclose(v[4:6] * R, M, rtol=0, atol=1e-6 * R)


# -------------------------------------------------------------------- the table
def test_pair_table_reproduces_its_paths_and_records_its_inputs():
    tab = pm.pair_table(PIL, HALF, 8e-6, n_offsets=5, n_fractions=11)
    assert isinstance(tab, PairTable) and tab.shape == (5, 11)
    json.dumps(tab.parameters)
    assert tab.parameters["mu"] == 0.4 and len(tab.parameters["reasons"]) == 5
    k = 2
    p = pm.pair_path(PIL, HALF, 8e-6, tab.offsets[k], n_steps=32)
    assert tab.release[k] == p.release
    np.testing.assert_allclose(
        tab.force[k], np.interp(tab.fractions * p.release, p.delta_y, p.force),
        rtol=0, atol=1e-15)
    assert tab.force[k, 0] == 0 and tab.offsets[-1] < 2 * R


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("call,name", [
    (lambda: pm.cantilever(-1.0, 1e-5, PIL, HALF), "load"),
    (lambda: pm.cantilever(1e-6, 2e-5, PIL, HALF), "lever_arm"),
    (lambda: pm.cantilever(1e-6, 1e-5, "pillar", HALF), "pillars"),
    (lambda: pm.cantilever(1e-6, 1e-5, PIL, None), "material"),
    (lambda: pm.cantilever(1e-6, 1e-5, PIL, HALF, shear=1), "shear"),
    (lambda: pm.pair_path(PIL, HALF, 0.0, 0.0), "h_c"),
    (lambda: pm.pair_path(PIL, HALF, 2e-5, 0.0), "h_c"),
    (lambda: pm.pair_path(PIL, HALF, 8e-6, 1e-5), "offset"),
    (lambda: pm.pair_path(PIL, HALF, 8e-6, 0.0, mu=-0.1), "mu"),
    (lambda: pm.pair_path(PIL, HALF, 8e-6, 0.0, n_path=2), "n_path"),
    (lambda: pm.pair_path(PIL, HALF, 8e-6, 0.0, max_delta=0.0), "max_delta"),
    (lambda: pm.pair_table(PIL, HALF, 8e-6, n_offsets=1), "n_offsets"),
    (lambda: pm.pair_table(PIL, HALF, 8e-6, top=1.0), "top"),
    (lambda: pm.base_rotation_compliance(HALF, -1.0), "radius"),
])
def test_bad_input_names_the_parameter(call, name):
    with pytest.raises(ValueError, match=rf"^{name}: got"):
        call()
