"""Tests of fftpillar.greens: point kernels, layer kernels, Hankel and lattice sums.

Every test is an independent check: analytic limits, a high-precision evaluation of a
different algebraic form, a numerical solution of the Navier equations, adaptive
quadrature, a second (brute-force) lattice-sum route.  Tolerances are justified
next to each assertion.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from scipy import integrate, linalg, special

from fftpillar import greens as gr

from lattice_sums import BETA_HALF, ZETA_HALF, uniform_force_c1

G = 0.67e6        # Pa (paper)
R = 5e-6          # m
A = 20e-6         # m, lattice spacing
NUS = (0.0, 0.25, 0.5)


def rotation(t):
    return np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])


# ----------------------------------------------------------------------- Cerruti

def test_cerruti_symmetry_isotropy_scaling():
    rng = np.random.default_rng(0)
    r = rng.normal(size=(50, 2)) * 1e-5
    for nu in NUS:
        c = gr.cerruti(r, G, nu)
        # symmetric by construction up to rounding
        assert np.allclose(c, np.swapaxes(c, -1, -2), rtol=0, atol=1e-15 * np.abs(c).max())
        for t in (0.3, 1.7, -2.2):
            q = rotation(t)
            lhs = gr.cerruti(r @ q.T, G, nu)
            rhs = q @ c @ q.T
            # rotation of a tensor: a few rounding errors of the entries
            assert np.abs(lhs - rhs).max() <= 1e-14 * np.abs(c).max()
        # homogeneous of degree -1
        assert np.allclose(gr.cerruti(3.0 * r, G, nu), c / 3.0, rtol=1e-14, atol=0)
        # trace: [(1-nu)*2 + nu] / (2 pi G r)
        rr = np.linalg.norm(r, axis=-1)
        tr = np.trace(c, axis1=-2, axis2=-1)
        assert np.allclose(tr, (2.0 - nu) / (2 * math.pi * G * rr), rtol=1e-14, atol=0)


def test_punch_self_value():
    k = 1.0 / gr.punch_self_compliance(R, G, 0.5)
    assert k == pytest.approx(8 * G * R / 1.5, rel=1e-15)
    assert round(k, 1) == 17.9           # paper value, N/m


# ------------------------------------------------------------------ layer, Fourier

def _decimal_layer(s, nu, digits=60):
    """C_L G q and C_T G q at s = q h from the cosh/sinh form of docs: model-substrate-layer, in Decimal."""
    with localcontext() as ctx:
        ctx.prec = digits
        ctx.Emax = 10**8
        ctx.Emin = -10**8
        s = Decimal(repr(float(s)))
        nu = Decimal(repr(float(nu)))
        kap = 3 - 4 * nu
        e2p, e2m = (2 * s).exp(), (-2 * s).exp()
        sh2, ch2 = (e2p - e2m) / 2, (e2p + e2m) / 2
        d = kap * ch2 + (1 + kap * kap) / 2 + 2 * s * s
        cl = (1 - nu) * (kap * sh2 + 2 * s) / d
        ct = (e2p - 1) / (e2p + 1)
        return float(cl), float(ct)


@pytest.mark.parametrize("nu", NUS)
def test_layer_high_precision_reference(nu):
    """Overflow-free forms vs 60-digit cosh/sinh forms, qh in [1e-8, 1e6]."""
    h = 1e-3
    s = np.logspace(-8, 6, 141)
    cl, ct = gr.layer_compliance(s / h, h, G, nu)
    ref = np.array([_decimal_layer(x, nu) for x in s])
    gq = G * s / h
    err_l = np.abs(cl * gq - ref[:, 0]) / ref[:, 0]
    err_t = np.abs(ct * gq - ref[:, 1]) / ref[:, 1]
    # ratio of non-negative sums with expm1: a handful of ulp
    assert err_l.max() < 1e-14 and err_t.max() < 1e-14
    assert np.all(np.isfinite(cl)) and np.all(cl > 0) and np.all(ct > 0)
    # smooth: C G / h decreases monotonically from 1 (q -> 0) to 0 (up to 1-ulp
    # rounding where C is flat at h/G)
    assert np.all(np.diff(cl) <= 3e-16 * cl[:-1]) and np.all(np.diff(ct) <= 3e-16 * ct[:-1])


@pytest.mark.parametrize("nu", NUS)
def test_layer_limits(nu):
    q = np.logspace(2, 8, 25)                              # 1/m
    # thickness = inf is exactly the Cerruti form
    cl, ct = gr.layer_compliance(q, math.inf, G, nu)
    assert np.array_equal(cl, (1 - nu) / (G * q)) and np.array_equal(ct, 1 / (G * q))
    # very thick layer: relative deviation is O(s^2 exp(-2 s)) = 0 for qh >= 50
    cl2, ct2 = gr.layer_compliance(q, 50.0 / q[0], G, nu)
    assert np.allclose(cl2, cl, rtol=2e-15, atol=0) and np.allclose(ct2, ct, rtol=2e-15, atol=0)
    # q = 0 gives h/G exactly, and q -> 0 approaches it like 1 + O(s^2)
    h = 1e-3
    c0 = gr.layer_compliance(np.array([0.0, 1e-12, 1e-5]), h, G, nu)
    assert c0[0][0] == h / G and c0[1][0] == h / G
    assert abs(c0[0][2] * G / h - 1) < 1e-15 and abs(c0[1][2] * G / h - 1) < 1e-15
    with pytest.raises(ValueError, match="k = 0"):
        gr.layer_compliance(0.0, math.inf, G, nu)


@pytest.mark.parametrize("nu", NUS)
def test_layer_difference_forms(nu):
    h = 1e-4
    s = np.linspace(0.01, 3.0, 120)
    q = s / h
    cl, ct = gr.layer_compliance(q, h, G, nu)
    dl, dt = gr.layer_compliance_difference(q, h, G, nu)
    hl, ht = (1 - nu) / (G * q), 1 / (G * q)
    # the direct subtraction loses ~eps * |C_hs|; the difference forms are exact
    assert np.all(np.abs(dl - (cl - hl)) <= 2e-15 * hl)
    assert np.all(np.abs(dt - (ct - ht)) <= 2e-15 * ht)
    # decay like exp(-2 s) s^2, finite q -> 0 limits of q dC
    dl0, dt0 = gr.layer_compliance_difference(np.array([1e-6, 40.0]) / h, h, G, nu)
    assert dl0[0] * G * 1e-6 / h == pytest.approx(-(1 - nu), rel=1e-5)
    assert dt0[0] * G * 1e-6 / h == pytest.approx(-1.0, rel=1e-5)
    assert abs(dl0[1] * G * 40 / h) < 1e-30 and abs(dt0[1] * G * 40 / h) < 1e-30
    z = gr.layer_compliance_difference(q, math.inf, G, nu)
    assert not np.any(z[0]) and not np.any(z[1])


def _navier_surface_compliance(s, nu, n_sub=None):
    """G q C_L and G q C_T of a layer bonded at z = -h, by propagating the Navier
    equations in z (dimensionless: G = 1, q = 1, layer thickness s).

    State (U_x, V_z, T_x, S_z) for u_x = U_x e^{iqx}, u_z = i V_z e^{iqx},
    sigma_xz = T_x e^{iqx}, sigma_zz = i S_z e^{iqx}.  The displacement-traction
    (mixed) form contains no lambda: the pressure sits in sigma_zz and the
    coefficient (1 - 2 nu)/(2 G (1 - nu)) of div u simply vanishes at nu = 1/2.
    The surface impedance U = Z T starts at Z = 0 on the rigid base and is carried
    up through sublayers of thickness <= 0.25 (well-conditioned expm blocks).
    """
    c = 1.0 / (1.0 - nu)
    a_l = np.array([[0.0, 1.0, 1.0, 0.0],
                    [-nu * c, 0.0, 0.0, (1 - 2 * nu) * c / 2],
                    [2.0 * c, 0.0, 0.0, nu * c],
                    [0.0, 0.0, -1.0, 0.0]])
    a_t = np.array([[0.0, 1.0], [1.0, 0.0]])
    n_sub = n_sub or max(1, math.ceil(s / 0.25))
    d = s / n_sub
    p = linalg.expm(a_l * d)
    puu, put, ptu, ptt = p[:2, :2], p[:2, 2:], p[2:, :2], p[2:, 2:]
    pt = linalg.expm(a_t * d)
    z = np.zeros((2, 2))
    zt = 0.0
    for _ in range(n_sub):
        z = np.linalg.solve((ptu @ z + ptt).T, (puu @ z + put).T).T
        zt = (pt[0, 0] * zt + pt[0, 1]) / (pt[1, 0] * zt + pt[1, 1])
    return z[0, 0], zt


@pytest.mark.parametrize("nu", NUS)
def test_layer_vs_navier_propagator(nu):
    h = 2e-4
    s = np.logspace(-2, 1, 31)
    cl, ct = gr.layer_compliance(s / h, h, G, nu)
    gq = G * s / h
    errs = []
    for x, l_, t_ in zip(s, cl * gq, ct * gq):
        nl, nt = _navier_surface_compliance(x, nu)
        errs.append(max(abs(l_ - nl) / nl, abs(t_ - nt) / nt))
    # independent numerical solution; expm + <= 40 well-conditioned steps: ~1e-14
    assert max(errs) <= 1e-10, max(errs)


# ----------------------------------------------------------- layer, real space

def _quad_hankel(order, r, h, nu):
    """Adaptive-quadrature Hankel integral of the layer difference (independent route)."""
    def g(q):
        dl, dt = gr.layer_compliance_difference(np.array([q]), h, G, nu)
        return (q * (dl[0] + dt[0]) if order == 0 else q * (dl[0] - dt[0])) / 2
    jn = special.j0 if order == 0 else (lambda x: special.jv(2, x))
    # split at the zeros-ish spacing of the Bessel function, up to qh = 40
    top = 40.0 / h
    n_int = max(8, int(top * r / math.pi) + 8)
    edges = np.linspace(0.0, top, n_int + 1)     # quad never evaluates endpoints
    tot = 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        # absolute target 1e-17 of the integrals' natural size 1/(G h) per piece
        v, _ = integrate.quad(lambda q: g(q) * jn(q * r), lo, hi, epsabs=1e-17 / (G * h),
                              epsrel=1e-13, limit=200)
        tot += v
    return tot


@pytest.mark.parametrize("nu", NUS)
def test_origin_difference(nu):
    h = 1e-3
    d0 = gr.layer_origin_difference(h, G, nu)
    # (1/4 pi) int (q dC_L + q dC_T) dq by adaptive quadrature (integrand ~ e^{-2qh})
    f = lambda q: sum(x[0] for x in gr.layer_compliance_difference(np.array([q]), h, G, nu)) * q
    val, _ = integrate.quad(f, 0, 60 / h, epsabs=1e-18 / (G * h), epsrel=1e-13, limit=400, points=[1 / h, 5 / h])
    assert d0 == pytest.approx(val / (4 * math.pi), rel=1e-12)
    # the library's own Hankel quadrature at r = 0
    i0, i2 = gr._hankel_difference(np.array([0.0]), h, G, nu)
    assert i0[0] / (2 * math.pi) == pytest.approx(d0, rel=1e-13) and i2[0] == 0
    assert gr.layer_origin_difference(math.inf, G, nu) == 0.0
    if nu == 0.5:
        assert d0 == pytest.approx(-3 * math.log(2) / (8 * math.pi * G * h), rel=1e-15)


@pytest.mark.parametrize("nu", NUS)
def test_real_space_hankel_vs_adaptive_quadrature(nu):
    h = 1e-4
    for t in (0.05, 0.7, 3.0, 12.0):
        i0, i2 = gr._hankel_difference(np.array([t * h]), h, G, nu)
        q0, q2 = _quad_hankel(0, t * h, h, nu), _quad_hankel(2, t * h, h, nu)
        scale = 1.0 / (G * h)        # size of the integrals (ln 2 / (G h) at r = 0)
        # two independent quadratures: agreement at ~1e-14 of the natural scale
        assert abs(i0[0] - q0) <= 1e-13 * scale and abs(i2[0] - q2) <= 1e-13 * scale


@pytest.mark.parametrize("nu", NUS)
def test_real_space_near_and_far(nu):
    h = 1e-4
    # r << h: Cerruti + Delta_C(0) I + O(r^2 / h^3)
    r = np.array([[1e-3 * h, 0.0], [0.0, 1e-2 * h], [3e-3 * h, -4e-3 * h]])
    c = gr.layer_real_space(r, h, G, nu)
    hs = gr.cerruti(r, G, nu)
    d0 = gr.layer_origin_difference(h, G, nu)
    rel = np.abs(c - hs - d0 * np.eye(2)).max(axis=(1, 2)) / np.abs(hs).max(axis=(1, 2))
    rr = np.linalg.norm(r, axis=-1) / h
    assert np.all(rel <= 0.5 * rr**3 + 1e-14)
    # symmetric and isotropic
    rng = np.random.default_rng(1)
    v = rng.normal(size=(6, 2)) * h
    cv = gr.layer_real_space(v, h, G, nu)
    q = rotation(0.9)
    assert np.abs(gr.layer_real_space(v @ q.T, h, G, nu) - q @ cv @ q.T).max() <= 1e-14 * np.abs(cv).max()
    assert np.array_equal(cv, np.swapaxes(cv, -1, -2))
    # r >> h: decays exponentially.  At nu = 1/2 the slowest rate is 0.739/h
    # (LAYER_DECAY_RATE); a fit between 14 h and 22 h must find it to within the
    # algebraic prefactor's contribution (~1/r).
    x = np.array([14.0, 18.0, 22.0]) * h
    cx = gr.layer_real_space(np.stack([x, 0 * x], -1), h, G, nu)
    hx = gr.cerruti(np.stack([x, 0 * x], -1), G, nu)
    assert np.all(np.abs(cx).max(axis=(1, 2)) < 1e-4 * np.abs(hx).max(axis=(1, 2)))
    if nu == 0.5:
        amp = np.abs(cx[:, 0, 0])
        rate = -np.diff(np.log(amp)) / np.diff(x / h)
        assert np.all(np.abs(rate - gr.LAYER_DECAY_RATE) < 0.05), rate
    # infinite thickness is Cerruti
    assert np.array_equal(gr.layer_real_space(v, math.inf, G, nu), gr.cerruti(v, G, nu))


def test_gauss_legendre_rule_exact():
    """The quadrature rule behind layer_real_space integrates x^(2j), j < n, to
    ~1 ulp; numpy's leggauss misses by 2e-15 (enough to bias image sums)."""
    x, w = gr._gauss_legendre(24)
    err = max(abs(np.sum(w * x ** (2 * j)) - 2.0 / (2 * j + 1)) for j in range(24))
    assert err < 3e-16


def test_layer_tensor():
    rng = np.random.default_rng(2)
    qv = rng.normal(size=(20, 2)) * 1e4
    h = 1e-4
    c = gr.layer_tensor(qv, h, G, 0.3)
    cl, ct = gr.layer_compliance(np.linalg.norm(qv, axis=-1), h, G, 0.3)
    qh = qv / np.linalg.norm(qv, axis=-1, keepdims=True)
    # eigen-decomposition: C qh = C_L qh, C qh_perp = C_T qh_perp
    assert np.allclose(np.einsum("nab,nb->na", c, qh), cl[:, None] * qh, rtol=1e-14, atol=0)
    perp = np.stack([-qh[:, 1], qh[:, 0]], -1)
    assert np.allclose(np.einsum("nab,nb->na", c, perp), ct[:, None] * perp, rtol=1e-14, atol=0)
    assert np.array_equal(gr.layer_tensor([0.0, 0.0], h, G, 0.3), h / G * np.eye(2))
    # half-space: (I - nu qh qh) / (G q)
    chs = gr.layer_tensor(qv, math.inf, G, 0.3)
    ref = (np.eye(2) - 0.3 * np.einsum("na,nb->nab", qh, qh)) / (G * np.linalg.norm(qv, axis=-1))[:, None, None]
    assert np.allclose(chs, ref, rtol=1e-14, atol=0)


# ---------------------------------------------------------------- lattice kernel

def _k_set(a):
    b = 2 * math.pi / a
    return np.array([[0, 0], [b / 2, 0], [0, b / 2], [b / 2, b / 2], [-b / 2, b / 2],
                     [0.13 * b, 0.02 * b], [0.31 * b, -0.44 * b], [1e-3 * b, 0],
                     [1.37 * b, 0.8 * b]])


def _rel(x, y):
    return np.abs(x - y).max() / np.abs(y).max()


@pytest.mark.parametrize("h_over_a", [0.5, 3.0, 50.0, math.inf])
def test_lattice_kernel_eta_independence(h_over_a):
    h = h_over_a * A
    kw = {}
    ks = _k_set(A)
    if math.isinf(h):
        kw["k0_compliance"] = 1.0
        ks = ks[1:]
    eta0 = math.sqrt(math.pi) / A
    k1 = gr.lattice_kernel(ks, A, h, G, 0.5, R, **kw)
    for f in (0.6, 1.6):
        k2 = gr.lattice_kernel(ks, A, h, G, 0.5, R, eta=f * eta0, **kw)
        # only rounding in sums of O(100) terms differs: ~1e-15; allow 1e-13
        assert _rel(k2, k1) <= 1e-13
    # chunking does not change the result (same operations, different blocking)
    k3 = gr.lattice_kernel(ks, A, h, G, 0.5, R, chunk=1, **kw)
    assert _rel(k3, k1) <= 1e-15


@pytest.mark.parametrize("nu,h_over_a", [(0.5, 1.0), (0.5, 2.0), (0.5, 3.0), (0.0, 1.0),
                                         (0.25, 1.0), (0.25, 2.5), (0.0, 3.0)])
def test_lattice_kernel_vs_bruteforce(nu, h_over_a):
    h = h_over_a * A
    ks = _k_set(A)
    ke = gr.lattice_kernel(ks, A, h, G, nu, R)
    kb = gr.lattice_kernel_bruteforce(ks, A, h, G, nu, R)
    # Ewald vs direct image sum (up to ~8e4 images of an eps/(G h)-accurate kernel):
    # measured <= 1e-14.  The contract is 1e-10; 1e-12 is asserted so that a
    # coherent quadrature bias (e.g. inexact Gauss weights gave 1e-13) is caught.
    err = np.abs(ke - kb).max(axis=(1, 2)) / np.abs(ke).max(axis=(1, 2))
    assert err.max() <= 1e-12, err


@pytest.mark.parametrize("h_over_a", [0.7, 20.0, math.inf])
def test_lattice_kernel_properties(h_over_a):
    h = h_over_a * A
    kw = {"k0_compliance": 1e-3} if math.isinf(h) else {}
    b = 2 * math.pi / A
    j = (np.arange(-8, 8) + 0.5) / 16.0            # symmetric; avoids k = 0
    ks = b * np.stack(np.meshgrid(j, j, indexing="ij"), -1)
    kk = gr.lattice_kernel(ks, A, h, G, 0.3, R, **kw)
    assert kk.dtype == np.float64 and np.all(np.isfinite(kk))
    scale = np.abs(kk).max()
    assert np.abs(kk - np.swapaxes(kk, -1, -2)).max() == 0.0       # built symmetric
    # even in k: the grid is symmetric under j -> -j (index reversal)
    assert np.abs(kk - kk[::-1, ::-1]).max() <= 1e-14 * scale
    # square-lattice symmetry: swapping k_x, k_y swaps the axes
    sw = kk.transpose(1, 0, 2, 3)[..., ::-1, ::-1]
    assert np.abs(kk - sw).max() <= 1e-14 * scale
    # reciprocal-lattice periodic
    kp = gr.lattice_kernel(ks + np.array([b, -2 * b]), A, h, G, 0.3, R, **kw)
    assert np.abs(kp - kk).max() <= 1e-14 * scale
    # positive definite (a sum of positive-definite terms)
    assert np.linalg.eigvalsh(kk).min() > 0


def test_lattice_sum_constants_are_the_known_values():
    # the independent series of tests/lattice_sums.py against published digits
    # (zeta(1/2) = -1.4603545088095868..., beta(1/2) = 0.6676914571896091...) and
    # scipy's zeta: the references of the c1 tests are right to rounding
    from scipy.special import zeta
    assert ZETA_HALF == pytest.approx(-1.4603545088095868, rel=1e-15)
    assert ZETA_HALF == pytest.approx(zeta(0.5), rel=1e-15)
    assert BETA_HALF == pytest.approx(0.6676914571896091, rel=1e-15)
    assert uniform_force_c1(0.5, A, R) == pytest.approx(0.284440169, abs=1e-9)


@pytest.mark.parametrize("nu", [0.5, 0.25])
def test_lattice_kernel_uniform_shear_limit(nu):
    """K_hat(0) = h/(G a^2) + c1/(G a) + O(exp(-4 pi h/a)) (docs: model-known-answers): the G = 0 term
    of the Ewald sum is exactly h/G and the layer enters the G != 0 terms only
    through exp(-2 |G| h) = exp(-4 pi h / a).  c1 is the closed form of
    tests/lattice_sums.py (punch self term plus 4 zeta(1/2) beta(1/2) times the
    Cerruti prefactor), exactly, from h = 3 a on."""
    c1 = uniform_force_c1(nu, A, R)
    rem = []
    hs = np.array([0.5, 1.0, 3.0, 10.0, 30.0, 100.0, 1000.0])
    for t in hs:
        k0 = gr.lattice_kernel([0.0, 0.0], A, t * A, G, nu, R)
        # isotropic at k = 0 by square symmetry (rounding only)
        assert abs(k0[0, 1]) < 1e-15 * k0[0, 0] and k0[0, 0] == pytest.approx(k0[1, 1], rel=1e-14)
        rem.append((k0[0, 0] - t * A / (G * A * A)) * G * A)
    rem = np.array(rem)
    # |rem - c1| <= the layer's exp(-4 pi h/a) (prefactor bounded generously by 10)
    # plus the rounding of K_hat(0) ~ (h/a + c1)/(G a) before subtracting h/(G a^2):
    # ~1e-16 (h/a + 1) per operation, a few tens of them (measured 2e-14 at h = 80 a)
    bound = 10 * np.exp(-4 * math.pi * hs) + 1e-14 * (hs + 1)
    assert np.all(np.abs(rem - c1)[2:] <= bound[2:]), (rem - c1, bound)
    assert abs(rem[0] - c1) > 1e-6           # ...and thin layers do differ


def test_lattice_kernel_halfspace_small_k():
    """Half-space: K_hat(k) ~ (I - nu kh kh) / (G a^2 |k|) as k -> 0; the k = 0 value
    is the supplied one."""
    b = 2 * math.pi / A
    ks = np.array([[1e-5 * b, 0.0], [0.0, 1e-5 * b], [0.6e-5 * b, 0.8e-5 * b], [0.0, 0.0], [b, b]])
    kk = gr.lattice_kernel(ks, A, math.inf, G, 0.5, R, k0_compliance=7e-3)
    for kv, kmat in zip(ks[:3], kk[:3]):
        kn = np.linalg.norm(kv)
        lead = (np.eye(2) - 0.5 * np.outer(kv, kv) / kn**2) / (G * A * A * kn)
        # next term is O(1/(G a)): relative size ~ a |k| ~ 6e-5
        assert _rel(kmat, lead) < 1e-3
    assert np.array_equal(kk[3], 7e-3 * np.eye(2)) and np.array_equal(kk[4], 7e-3 * np.eye(2))
    with pytest.raises(ValueError, match="k0_compliance"):
        gr.lattice_kernel(ks, A, math.inf, G, 0.5, R)
    with pytest.raises(ValueError, match="k0_compliance"):
        gr.lattice_kernel(ks, A, 1e-3, G, 0.5, R, k0_compliance=1.0)


def test_bruteforce_cutoff_converged():
    """Raising the image cutoff by 25 % changes nothing at the 1e-13 level."""
    h = 1.5 * A
    ks = _k_set(A)[:4]
    k1 = gr.lattice_kernel_bruteforce(ks, A, h, G, 0.5, R)
    k2 = gr.lattice_kernel_bruteforce(ks, A, h, G, 0.5, R, cutoff=1.25 * 40 * h / gr.LAYER_DECAY_RATE)
    assert _rel(k2, k1) <= 1e-13
    # and a cutoff of 10 h is visibly not converged (exp(-7.4) tail)
    k3 = gr.lattice_kernel_bruteforce(ks, A, h, G, 0.5, R, cutoff=10 * h)
    assert _rel(k3, k1) > 1e-6


@pytest.mark.slow
def test_lattice_kernel_1024_grid_build_time():
    """A 1024 x 1024 periodic cell (1024 x 513 rfft bins) at the micro-scale default
    geometry builds in well under 60 s (measured ~4 s on one core)."""
    import time
    n = 1024
    j1 = np.fft.fftfreq(n) * n
    j2 = np.arange(n // 2 + 1)
    k = 2 * math.pi / (n * A) * np.stack(np.meshgrid(j1, j2, indexing="ij"), -1)
    t = time.perf_counter()
    kk = gr.lattice_kernel(k, A, 1e-3, G, 0.5, R)
    assert time.perf_counter() - t < 30.0
    assert kk.shape == (n, n // 2 + 1, 2, 2) and np.all(np.isfinite(kk))
    assert np.linalg.eigvalsh(kk[::37, ::29]).min() > 0


# ------------------------------------------------------------------- bad input

@pytest.mark.parametrize("call,name", [
    (lambda: gr.layer_compliance(1.0, -1.0, G, 0.3), "thickness"),
    (lambda: gr.layer_compliance(1.0, 1e-3, 0.0, 0.3), "shear_modulus"),
    (lambda: gr.layer_compliance(1.0, 1e-3, G, 0.6), "poisson"),
    (lambda: gr.layer_compliance(1.0, 1e-3, G, -1.0), "poisson"),
    (lambda: gr.layer_compliance(-1.0, 1e-3, G, 0.3), "q"),
    (lambda: gr.layer_compliance(np.nan, 1e-3, G, 0.3), "q"),
    (lambda: gr.layer_compliance(1.0, np.nan, G, 0.3), "thickness"),
    (lambda: gr.layer_compliance_difference(0.0, 1e-3, G, 0.3), "q"),
    (lambda: gr.layer_origin_difference(0.0, G, 0.3), "thickness"),
    (lambda: gr.layer_tensor([1.0, 2.0, 3.0], 1e-3, G, 0.3), "qvec"),
    (lambda: gr.layer_real_space([[np.inf, 0.0]], 1e-3, G, 0.3), "r"),
    (lambda: gr.layer_real_space([[0.0, 0.0]], 1e-3, G, 0.3), "r"),
    (lambda: gr.lattice_kernel([0.0, 0.0], -A, 1e-3, G, 0.3, R), "spacing"),
    (lambda: gr.lattice_kernel([0.0, 0.0], A, 1e-3, G, 0.3, 0.0), "radius"),
    (lambda: gr.lattice_kernel([0.0, 0.0], A, 1e-3, G, 0.3, R, eta=-1.0), "eta"),
    (lambda: gr.lattice_kernel([0.0, 0.0], A, 1e-3, G, 0.3, R, chunk=0), "chunk"),
    (lambda: gr.lattice_kernel([np.nan, 0.0], A, 1e-3, G, 0.3, R), "k"),
    (lambda: gr.lattice_kernel_bruteforce([0.0, 0.0], A, math.inf, G, 0.3, R), "thickness"),
    (lambda: gr.lattice_kernel_bruteforce([0.0, 0.0], A, 1e-4, G, 0.3, R, cutoff=-1.0), "cutoff"),
])
def test_bad_input_names_parameter(call, name):
    with pytest.raises(ValueError, match=rf"^{name}:"):
        call()
