"""Single-pair mechanics: geometrically exact pillars with shear on tilting bases.

One pillar is a planar Reissner (Simo) rod: reference axis along the arc length S
from the base (``0 <= S <= h_p``), cross-section rotation ``phi(S)`` (positive
towards the load), directors ``d1 = (sin phi, cos phi)`` (the section normal) and
``d2 = (cos phi, -sin phi)`` (the section direction) in the (y, z) plane of the
load, and

    x'(S) = (1 + eps) d1 + gamma d2,   phi'(S) = m / (E I),
    N = E A eps = n . d1,              V = kappa_s G A gamma = n . d2,

with the internal force ``n`` and moment ``m`` (the model document, page on the
pair mechanics).  ``E = 2 G (1 + nu)``, ``A = pi R^2``, ``I = pi R^4 / 4``,
``kappa_s = 6 (1 + nu) / (7 + 6 nu)`` (Cowper, as :func:`fftpillar.laws.timoshenko`).
The base is clamped to a rotational spring of the substrate: ``phi(0) = c_r m(0)``
with ``c_r`` from :func:`base_rotation_compliance`.

The pair (top pillar i hanging from the upper substrate, bottom pillar j standing on
the lower one, substrate surfaces ``H = 2 h_p - h_c`` apart) is point-symmetric about
the midpoint ``M`` between the two bases, so its contact is at ``M`` and one rod is
solved (:func:`pair_path`); :func:`pair_table` tabulates it for a tabulated pair law
(:class:`fftpillar.pairtable.PairTable`).

Conventions
-----------
SI units: m, N, N m, rad.  In the plane of sliding, y is along the sliding
direction e_s (sense s = +1) and z is vertical, up from the lower substrate.
``delta_y = s dy + sqrt(4 R^2 - dx^2)`` as in :mod:`fftpillar.laws`.  The contact force
``F = (F_y, F_z)`` acts on the bottom pillar (the top pillar receives ``-F``);
``P = F_y >= 0`` resists the sliding, and the normal force ``N = -F_z`` is positive
where it pushes the two substrates apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from ._validate import finite, nonnegative, positive
from .material import Material
from .pairtable import PairTable
from .pillars import Pillars

__all__ = ["CantileverResult", "PairPath", "base_rotation_compliance", "table_offsets",
           "layer_normal_ratio", "cantilever", "pair_path", "pair_table",
           "section_constants"]

_JIT = dict(nogil=True, cache=True, fastmath=False)


# ---------------------------------------------------------------- checks
def _check_pillars(pillars):
    if not isinstance(pillars, Pillars):
        raise ValueError(f"pillars: got {type(pillars).__name__}; expected "
                         "fftpillar.pillars.Pillars")
    return pillars


def _check_material(material):
    if not isinstance(material, Material):
        raise ValueError(f"material: got {type(material).__name__}; expected "
                         "fftpillar.material.Material")
    return material


def _flag(name, value):
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: got {value!r}; expected True or False")
    return bool(value)


def _int(name, value, low):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < low:
        raise ValueError(f"{name}: got {value!r}; expected an integer >= {low}")
    return int(value)


def _check_h_c(h_c, pillars):
    h_c = positive("h_c", h_c, " m")
    if h_c > pillars.height:
        raise ValueError(f"h_c: got {h_c!r} m; expected a value in (0, h_p] = "
                         f"(0, {pillars.height!r}] m")
    return h_c


def _check_offset(offset, pillars):
    dx = finite("offset", offset, " m")
    if not abs(dx) < 2 * pillars.radius:
        raise ValueError(f"offset: got {offset!r} m; expected |dx| < 2R = "
                         f"{2 * pillars.radius!r} m")
    return abs(dx)


# --------------------------------------------------------- section and base
def section_constants(pillars: Pillars) -> dict:
    """Stiffnesses of the pillar's circular section.

    Returns
    -------
    dict
        ``EI`` (N m^2), ``EA`` (N), ``GAs = kappa_s G A`` (N), ``E`` (Pa),
        ``kappa_s`` (-).
    """
    _check_pillars(pillars)
    R, G, nu = pillars.radius, pillars.shear_modulus, pillars.poisson
    E = 2.0 * G * (1.0 + nu)
    kappa_s = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu)
    return dict(E=E, kappa_s=kappa_s, EI=E * math.pi * R**4 / 4.0,
                EA=E * math.pi * R**2, GAs=kappa_s * G * math.pi * R**2)


def layer_normal_ratio(s, poisson: float):
    """Normal surface compliance of a bonded layer over the half-space value.

    For a layer of thickness h bonded to a rigid base, the surface displacement
    under a normal pressure of wavenumber q is ``w_hat = (1 - nu)/(G q) S(qh) p_hat``
    with (``kappa = 3 - 4 nu``)

        S(s) = (kappa sinh 2s - 2s) / (kappa cosh 2s + 2 s^2 + (1 + kappa^2) / 2),

    which tends to 1 (half-space) for ``s -> inf``, to ``s (1 - 2nu) / (2 (1-nu)^2)``
    (``h / (lambda + 2G)``, uniaxial strain) for a thin compressible layer and to
    ``2 s^3 / 3`` (``q^2 h^3 / (3G)``, the squeeze-film limit) for nu = 1/2.

    Parameters
    ----------
    s : array_like
        ``q h >= 0``, dimensionless.
    poisson : float
        Poisson's ratio nu in (-1, 0.5].

    Returns
    -------
    ndarray
        S(s), same shape as s.
    """
    s = np.asarray(s, dtype=float)
    kap = 3.0 - 4.0 * poisson
    out = np.ones_like(s)
    big = s > 20.0                     # e^{-40}: S = 1 to double precision
    sm = s[~big]
    # (kap sinh 2s - 2s) / (kap cosh 2s + ...), with the small-s series where the
    # difference cancels (s < 1e-3: relative error of the series < 1e-12).
    num = np.where(sm < 1e-3,
                   2 * sm * (kap - 1) + kap * (2 * sm) ** 3 / 6 + kap * (2 * sm) ** 5 / 120,
                   kap * np.sinh(2 * sm) - 2 * sm)
    den = kap * np.cosh(2 * sm) + 2 * sm * sm + 0.5 * (1 + kap * kap)
    out[~big] = num / den
    return out


def base_rotation_compliance(material: Material, radius: float) -> float:
    """Rotation of a pillar base per unit moment on its substrate, rad/(N m).

    Half-space: the rigid circular punch under a tilting moment (Johnson, *Contact
    Mechanics*, section 5.2), ``c_r = 3 (1 - nu) / (8 G R^3)`` with the substrate's
    G and nu.  Finite layer (``material.thickness = h`` bonded to a rigid backing):
    the punch's tilting pressure ``p ~ r cos(theta) / sqrt(R^2 - r^2)`` is kept and
    its work computed with the layer's normal compliance (:func:`layer_normal_ratio`)
    in a Hankel transform of order 1, whose transform is ``~ j1(qR)`` (spherical
    Bessel):

        c_r(h) = c_r(inf) * (6/pi) * int_0^inf j1(x)^2 S(x h / R) dx,

    since ``int_0^inf j1(x)^2 dx = pi/6``.  With the half-space pressure as a trial
    field this is the complementary-energy estimate, an upper bound of the layer's
    exact value, equal to it for ``h >> R`` (the pressure shape of a thin layer
    differs, so the bound loosens as h/R falls); it decreases with h.

    Parameters
    ----------
    material : Material
        Substrate (G, nu, thickness).
    radius : float
        Base (punch) radius R, m.

    Returns
    -------
    float
        c_r, rad/(N m).
    """
    _check_material(material)
    R = positive("radius", radius, " m")
    G, nu = material.shear_modulus, material.poisson
    c_hs = 3.0 * (1.0 - nu) / (8.0 * G * R**3)
    if material.half_space:
        return c_hs
    from scipy import integrate
    beta = material.thickness / R

    def j1sq(x):
        if x < 1e-3:
            return (x / 3.0 - x**3 / 30.0) ** 2
        return (math.sin(x) / x**2 - math.cos(x) / x) ** 2

    # int j1^2 (S - 1) dx: S - 1 decays like exp(-2 x beta), so the integrand is
    # negligible (< 1e-30) beyond x beta = 40.
    upper = 40.0 / beta
    f = lambda x: j1sq(x) * (float(layer_normal_ratio(x * beta, nu)) - 1.0)  # noqa: E731
    pts = np.linspace(0.0, upper, 2 + int(min(2000, upper / math.pi)))
    total = 0.0
    for a, b in zip(pts[:-1], pts[1:]):
        total += integrate.quad(f, a, b, epsabs=1e-15, epsrel=1e-12, limit=200)[0]
    return c_hs * (1.0 + total * 6.0 / math.pi)


# ---------------------------------------------------------------- cantilever
@dataclass(frozen=True)
class CantileverResult:
    """One pillar under a dead load perpendicular to its undeformed axis.

    Attributes
    ----------
    load : float
        Load magnitude, N (along +y, perpendicular to the undeformed axis z).
    lever_arm : float
        Arc length of the load point from the base, m.
    deflection : float
        Load-point displacement along the load, m.
    shortening : float
        Load-point displacement towards the base along the undeformed axis,
        ``lever_arm - z``, m.
    rotation : float
        Cross-section rotation at the load point, rad (positive towards the load).
    base_rotation : float
        Rotation of the base on the substrate, rad.
    base_moment : float
        Moment at the base, N m.
    energy : float
        Stored energy (bending + shear + axial + base spring), J.
    """

    load: float
    lever_arm: float
    deflection: float
    shortening: float
    rotation: float
    base_rotation: float
    base_moment: float
    energy: float


#: Largest mismatch of the load point's axial position, relative to the lever arm,
#: that :func:`cantilever` accepts as converged (its secant stops at 1e-14).
_SHOOT_TOL = 1e-9


def cantilever(load, lever_arm, pillars: Pillars, material: Material, *, shear=True,
               base_rotation=True, extension=True, rtol=1e-13) -> CantileverResult:
    """Geometrically exact cantilever with a perpendicular dead load.

    The rod of :mod:`fftpillar.pairmech` (planar Reissner rod with shear and
    extension) of the pillar ``pillars``, clamped at its base to the rotational
    spring :func:`base_rotation_compliance` of ``material``, loaded by a dead force of
    magnitude ``load`` along +y (perpendicular to the undeformed axis) at arc length
    ``lever_arm``.  Solved by shooting on the base moment ``m0 = P z(l)`` with an
    8th-order Dormand-Prince integrator (relative tolerance ``rtol``) and a secant
    iteration to ~1e-13 relative.  ``shear=False`` sets gamma = 0, ``extension=False``
    eps = 0, ``base_rotation=False`` clamps rigidly; with all three off it is the
    classical elastica.

    Parameters
    ----------
    load : float
        Load P >= 0, N.
    lever_arm : float
        Arc length l of the load point, m, in (0, h_p].
    pillars : Pillars
    material : Material
        The substrate (for the base rotation).
    shear, base_rotation, extension : bool
    rtol : float
        Integrator tolerance (relative).

    Returns
    -------
    CantileverResult
    """
    from scipy import integrate

    _check_pillars(pillars)
    _check_material(material)
    P = nonnegative("load", load, " N")
    ell = positive("lever_arm", lever_arm, " m")
    if ell > pillars.height * (1 + 1e-12):
        raise ValueError(f"lever_arm: got {lever_arm!r} m; expected a value in "
                         f"(0, h_p] = (0, {pillars.height!r}] m")
    shear = _flag("shear", shear)
    base_rotation = _flag("base_rotation", base_rotation)
    extension = _flag("extension", extension)
    k = section_constants(pillars)
    EI, EA, GAs = k["EI"], k["EA"], k["GAs"]
    c_r = base_rotation_compliance(material, pillars.radius) if base_rotation else 0.0
    if P == 0:
        return CantileverResult(0.0, ell, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def rhs(S, u, z_l):
        y, z, phi, _ = u
        s, c = math.sin(phi), math.cos(phi)
        nax = P * s if extension else 0.0     # n . d1, n = (P, 0)
        v = P * c if shear else 0.0           # n . d2
        eps, gam = nax / EA, v / GAs
        m = P * (z_l - z)
        return [(1 + eps) * s + gam * c, (1 + eps) * c - gam * s, m / EI,
                m * m / (2 * EI) + nax * nax / (2 * EA) + v * v / (2 * GAs)]

    def shoot(z_l):
        phi0 = c_r * P * z_l
        sol = integrate.solve_ivp(rhs, (0.0, ell), [0.0, 0.0, phi0, 0.0],
                                  args=(z_l,), method="DOP853", rtol=rtol,
                                  atol=1e-30)
        return sol.y[:, -1]

    # secant on g(z_l) = z(l; z_l) - z_l, from the straight rod
    z0, z1 = ell, ell * 0.999
    g0 = shoot(z0)[1] - z0
    for _ in range(100):
        g1 = shoot(z1)[1] - z1
        if g1 == g0:
            break
        z2 = z1 - g1 * (z1 - z0) / (g1 - g0)
        z0, g0, z1 = z1, g1, z2
        if abs(z1 - z0) <= 1e-14 * ell:
            break
    else:  # pragma: no cover - the secant converges in ~10 steps for w/l < 1
        raise RuntimeError("cantilever: the shooting did not converge")
    y, z, phi, u_rod = shoot(z1)
    # a stalled secant (g1 == g0) leaves the loop too: only a consistent load
    # point is an answer (at larger loads the secant from the straight rod stalls
    # or runs to another branch)
    if not abs(z - z1) <= _SHOOT_TOL * ell:
        raise RuntimeError(f"cantilever: the shooting did not converge (load {P!r} N, "
                           f"lever arm {ell!r} m: load point inconsistent by "
                           f"{abs(z - z1) / ell:.1e} of the lever arm)")
    # ... and only the loaded branch: a positive load moves its point along itself
    if not y > 0:
        raise RuntimeError(f"cantilever: the shooting found an equilibrium off the "
                           f"loaded branch (load {P!r} N, lever arm {ell!r} m: "
                           f"deflection {float(y)!r} m against the load)")
    m0 = P * z1
    return CantileverResult(load=P, lever_arm=ell, deflection=float(y),
                            shortening=float(ell - z), rotation=float(phi),
                            base_rotation=float(c_r * m0), base_moment=float(m0),
                            energy=float(u_rod + 0.5 * c_r * m0 * m0))


# ------------------------------------------------------- compiled pair rod
# Dimensionless units inside the kernels: lengths / R, forces / (G R^2), moments /
# (G R^3); p = (EI, EA, GAs, c_r, shear, extension, b, L, H_half, chord, mu, n_steps).

@numba.njit(**_JIT)
def _deriv(y, z, phi, fy, fz, my, mz, ei, ea, gas, shear, ext):  # pragma: no cover
    s = math.sin(phi)
    c = math.cos(phi)
    nax = fy * s + fz * c
    v = fy * c - fz * s
    eps = nax / ea if ext else 0.0
    gam = v / gas if shear else 0.0
    m = (mz - z) * fy - (my - y) * fz
    du = m * m / (2.0 * ei)
    if ext:
        du += nax * nax / (2.0 * ea)
    if shear:
        du += v * v / (2.0 * gas)
    return (1.0 + eps) * s + gam * c, (1.0 + eps) * c - gam * s, m / ei, du


@numba.njit(**_JIT)
def _rod(fy, fz, sc, my, mz, p):  # pragma: no cover - compiled
    """Integrate the bottom rod from its base to the contact arc length sc (RK4).

    Returns (y, z, phi, U_rod, m0) at sc: centre-line point, rotation, stored
    energy of the rod (without the base spring), base moment.
    """
    ei, ea, gas, c_r = p[0], p[1], p[2], p[3]
    shear, ext = p[4] > 0.5, p[5] > 0.5
    n = int(p[11])
    m0 = mz * fy - my * fz
    y, z, phi, u = 0.0, 0.0, c_r * m0, 0.0
    h = sc / n
    for _ in range(n):
        a1, b1, c1, e1 = _deriv(y, z, phi, fy, fz, my, mz, ei, ea, gas, shear, ext)
        a2, b2, c2, e2 = _deriv(y + 0.5 * h * a1, z + 0.5 * h * b1, phi + 0.5 * h * c1,
                                fy, fz, my, mz, ei, ea, gas, shear, ext)
        a3, b3, c3, e3 = _deriv(y + 0.5 * h * a2, z + 0.5 * h * b2, phi + 0.5 * h * c2,
                                fy, fz, my, mz, ei, ea, gas, shear, ext)
        a4, b4, c4, e4 = _deriv(y + h * a3, z + h * b3, phi + h * c3,
                                fy, fz, my, mz, ei, ea, gas, shear, ext)
        y += h * (a1 + 2 * a2 + 2 * a3 + a4) / 6.0
        z += h * (b1 + 2 * b2 + 2 * b3 + b4) / 6.0
        phi += h * (c1 + 2 * c2 + 2 * c3 + c4) / 6.0
        u += h * (e1 + 2 * e2 + 2 * e3 + e4) / 6.0
    return y, z, phi, u, m0


@numba.njit(**_JIT)
def _contact(fy, fz, sc, delta, p):  # pragma: no cover - compiled
    """Face residual and contact decomposition of one state.

    Returns (r_y, r_z, f_n, f_t, face_angle, U_total, phi_c, m0): the face point at
    sc minus M; the normal (into the bottom rod) and tangential (along increasing S)
    components of F on the face tangent at sc (the mean of the one-sided tangents,
    the loaded side's with shear and b times the curvature); the angle of that
    tangent from the vertical; the stored energy of
    both rods and both base springs.
    """
    ei, ea, gas, c_r = p[0], p[1], p[2], p[3]
    shear, ext = p[4] > 0.5, p[5] > 0.5
    b, hh, chord = p[6], p[8], p[9]
    my = 0.5 * (delta - chord)
    mz = hh
    y, z, phi, u, m0 = _rod(fy, fz, sc, my, mz, p)
    s = math.sin(phi)
    c = math.cos(phi)
    fyp = y - b * c                 # face point x - b d2
    fzp = z + b * s
    nax = fy * s + fz * c
    v = fy * c - fz * s
    eps = nax / ea if ext else 0.0
    gam = v / gas if shear else 0.0
    m = (mz - z) * fy - (my - y) * fz
    # face tangent: the mean of the one-sided tangents x' - b d2' at sc (loaded
    # side sc-: (1 + eps + b m/EI) d1 + gam d2, with shear and b times the
    # curvature; unloaded side sc+: d1), i.e. (1 + (eps + b m/EI)/2) d1 + (gam/2) d2
    a1 = 1.0 + 0.5 * (eps + b * m / ei)
    g2 = 0.5 * gam
    ty = a1 * s + g2 * c
    tz = a1 * c - g2 * s
    tn = math.hypot(ty, tz)
    ty /= tn
    tz /= tn
    f_t = fy * ty + fz * tz
    f_n = fy * tz - fz * ty         # along n = (t_z, -t_y), into the bottom rod
    angle = math.atan2(ty, tz)
    return (fyp - my, fzp - mz, f_n, f_t, angle, 2.0 * (u + 0.5 * c_r * m0 * m0),
            phi, m0)


@numba.njit(**_JIT)
def _residual(x, mode, sfix, delta, sigma, p):  # pragma: no cover - compiled
    """Residual of the three equations.

    mode 0 (stick): unknowns (F_y, F_z, s_c), s_c = sfix.
    mode 1 (slip):  unknowns (F_y, F_z, s_c), f_t = sigma mu f_n.
    mode 2 (slip at a given s_c = sfix, e.g. the tip): unknowns (F_y, F_z, delta).
    """
    mu = p[10]
    if mode == 2:
        sc, dl = sfix, x[2]
    else:
        sc, dl = x[2], delta
    ry, rz, fn, ft, _, _, _, _ = _contact(x[0], x[1], sc, dl, p)
    if mode == 0:
        r2 = x[2] - sfix
    else:
        r2 = ft - sigma * mu * fn
    return ry, rz, r2


@numba.njit(**_JIT)
def _newton(x0, mode, sfix, delta, sigma, p, tol, maxit):  # pragma: no cover
    """Damped Newton with a forward-difference Jacobian; returns (x, ok, iters)."""
    x = x0.copy()
    r = np.empty(3)
    J = np.empty((3, 3))
    r[0], r[1], r[2] = _residual(x, mode, sfix, delta, sigma, p)
    norm = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    for it in range(maxit):
        for j in range(3):
            hj = 1e-7 * max(abs(x[j]), 1e-3)
            xp = x.copy()
            xp[j] += hj
            a, bb, cc = _residual(xp, mode, sfix, delta, sigma, p)
            J[0, j] = (a - r[0]) / hj
            J[1, j] = (bb - r[1]) / hj
            J[2, j] = (cc - r[2]) / hj
        dx = np.linalg.solve(J, -r)
        step = 1.0
        for _ in range(30):
            xn = x + step * dx
            rn0, rn1, rn2 = _residual(xn, mode, sfix, delta, sigma, p)
            nn = math.sqrt(rn0 ** 2 + rn1 ** 2 + rn2 ** 2)
            if nn < norm or nn < tol:
                break
            step *= 0.5
        x = xn
        r[0], r[1], r[2] = rn0, rn1, rn2
        norm = nn
        if norm < tol or np.max(np.abs(step * dx)) < 1e-15 * (1.0 + np.max(np.abs(x))):
            return x, norm < 1e-9, it + 1
    return x, norm < 1e-9, maxit


# ------------------------------------------------------------------ the pair
@dataclass(frozen=True, eq=False)
class PairPath:
    """One pillar pair along its path of delta_y, up to the release (arrays (n,)).

    Attributes
    ----------
    delta_y : ndarray
        Shear displacement, m (0 first, ``release`` last).
    force : ndarray
        In-plane force P = F_y >= 0 that resists the sliding (on the top pillar it
        acts along ``-s e_s``), N.
    normal : ndarray
        Normal force N = -F_z, N; positive pushes the substrates apart.
    stick : ndarray of bool
        True where the contact sticks.
    contact_arc : ndarray
        Arc length s_c of the contact on each pillar, m.
    face_angle : ndarray
        Angle a of the bottom pillar's face tangent at the contact from the
        vertical, rad (tilted towards the sliding direction when > 0).
    chord_angle : ndarray
        ``atan(delta_y / (2 h_p - h_c))``, rad (the rigid-tilt angle of the bending
        law's normal balance).
    base_rotation : ndarray
        Base rotation of each pillar, rad.
    energy : ndarray
        Stored energy of both pillars and both base springs, J.
    work : ndarray
        Drive work ``int_0^delta_y P d(delta_y)`` (trapezoid), J.
    release : float
        delta_rel, m: where the contact slides off the tip, or where the path was
        stopped (see ``reason``).
    reason : str
        ``"tip"`` (the contact reached the tip), ``"parted"`` (delta_y reached
        ``2 sqrt(4R^2 - dx^2)``, where the bases are 2R apart), ``"separation"``
        (the normal contact force would become tensile) or ``"no convergence"``.
    parameters : dict
        What made the path (JSON-able).
    """

    delta_y: np.ndarray
    force: np.ndarray
    normal: np.ndarray
    stick: np.ndarray
    contact_arc: np.ndarray
    face_angle: np.ndarray
    chord_angle: np.ndarray
    base_rotation: np.ndarray
    energy: np.ndarray
    work: np.ndarray
    release: float
    reason: str
    parameters: dict = field(default_factory=dict)


def _params(pillars, material, h_c, dx, mu, shear, base_rotation, extension, n_steps,
            base_compliance):
    R, G = pillars.radius, pillars.shear_modulus
    k = section_constants(pillars)
    fu, lu = G * R * R, R          # force and length units
    if base_compliance is None:
        c_r = base_rotation_compliance(material, R) if base_rotation else 0.0
    else:
        c_r = nonnegative("base_compliance", base_compliance, " rad/(N m)")
    chord = math.sqrt(4 * R * R - dx * dx)
    p = np.array([k["EI"] / (fu * lu * lu), k["EA"] / fu, k["GAs"] / fu,
                  c_r * fu * lu, float(shear), float(extension), 0.5 * chord / lu,
                  pillars.height / lu, 0.5 * (2 * pillars.height - h_c) / lu,
                  chord / lu, mu, float(n_steps)])
    return p, fu, lu, c_r, chord


def pair_path(pillars: Pillars, material: Material, h_c, offset=0.0, *, mu=0.4,
              shear=True, base_rotation=True, extension=True, n_path=200,
              n_steps=64, base_compliance=None, max_delta=None) -> PairPath:
    """Force, normal force and contact state of one pillar pair along delta_y.

    The symmetric reduction (the model document, page on the pair mechanics): the
    bottom pillar, a rod of length h_p on its base spring, whose face at the offset
    ``b = sqrt(4R^2 - dx^2) / 2`` from the centre line passes through the midpoint
    ``M = ((delta_y - c)/2, (2 h_p - h_c)/2)`` between the two bases, loaded there by
    the contact force F; the internal force is F between the base and the contact
    arc length s_c and zero beyond.  Coulomb friction mu at the contact, stick and
    slip resolved along the path (stick: s_c fixed; slip: ``f_t = sign(ds_c) mu
    f_n`` on the face tangent at s_c, the mean of its two one-sided tangents, which
    makes the frictionless pair conserve energy); the path runs from delta_y = 0 in
    ``n_path`` equal steps of ``2c / n_path`` until the contact reaches the tip
    (s_c = h_p; the release is solved for exactly), the bases part
    (delta_y = 2c) or the contact would open.

    Parameters
    ----------
    pillars : Pillars
        Both pillars (identical).
    material : Material
        The substrate of both bases (base rotation).
    h_c : float
        Height of contact, m, in (0, h_p].
    offset : float
        Lateral offset dx across the sliding direction, m, ``|dx| < 2R``.
    mu : float
        Coulomb friction coefficient at the contact, >= 0.
    shear, base_rotation, extension : bool
        Switch the rod's shear strain, the base spring and the axial strain.
    n_path : int
        Drive steps over ``2 sqrt(4R^2 - dx^2)``.
    n_steps : int
        RK4 steps of the rod integration (error ~ n_steps^-4; measured against 1024
        steps at h_c = 4 and 16 um: 1e-8 of the peak force at 32 steps, 9e-10 at 64,
        5e-11 at 128).
    base_compliance : float or None
        Override of the base rotation compliance, rad/(N m).
    max_delta : float or None
        Largest delta_y of the path, m; None: ``2 sqrt(4R^2 - dx^2)``, where the bases
        are 2R apart and the pair search of a slide drops the pair.  A larger value
        follows the bent pillars beyond it, to the tip release.

    Returns
    -------
    PairPath
    """
    _check_pillars(pillars)
    _check_material(material)
    h_c = _check_h_c(h_c, pillars)
    dx = _check_offset(offset, pillars)
    mu = nonnegative("mu", mu)
    shear = _flag("shear", shear)
    base_rotation = _flag("base_rotation", base_rotation)
    extension = _flag("extension", extension)
    n_path = _int("n_path", n_path, 4)
    n_steps = _int("n_steps", n_steps, 8)
    p, fu, lu, c_r, chord = _params(pillars, material, h_c, dx, mu, shear,
                                    base_rotation, extension, n_steps, base_compliance)
    dmax = 2.0 * chord if max_delta is None else positive("max_delta", max_delta, " m")
    out = _path(p, n_path, dmax / lu)
    L = p[7]
    H = 2 * pillars.height - h_c
    rec = {k: np.array(v) for k, v in out.items() if k not in ("release", "reason")}
    d = rec["delta"] * lu
    force = rec["fy"] * fu
    work = np.concatenate([[0.0], np.cumsum(0.5 * (force[1:] + force[:-1]) * np.diff(d))])
    params = dict(solver="fftpillar.pairmech.pair_path", h_c=h_c, offset=dx, mu=mu,
                  shear=shear, base_rotation=base_rotation, extension=extension,
                  n_path=n_path, n_steps=n_steps, base_compliance=c_r,
                  max_delta=dmax,
                  radius=pillars.radius, height=pillars.height,
                  pillar_shear_modulus=pillars.shear_modulus,
                  pillar_poisson=pillars.poisson,
                  substrate_shear_modulus=material.shear_modulus,
                  substrate_poisson=material.poisson,
                  substrate_thickness=(None if material.half_space
                                       else material.thickness))
    del L
    return PairPath(delta_y=d, force=force, normal=-rec["fz"] * fu,
                    stick=rec["stick"].astype(bool), contact_arc=rec["sc"] * lu,
                    face_angle=rec["angle"], chord_angle=np.arctan(d / H),
                    base_rotation=c_r * rec["m0"] * fu * lu,
                    energy=rec["energy"] * fu * lu, work=work,
                    release=float(out["release"] * lu), reason=out["reason"],
                    parameters=params)


_TOL, _MAXIT = 1e-13, 60   # Newton: residual norm (dimensionless), iterations
_FIELDS = ("delta", "fy", "fz", "sc", "stick", "angle", "energy", "m0")


def _coulomb(p, x, delta, sc):
    """(f_n, f_t) of a state."""
    _, _, fn, ft, _, _, _, _ = _contact(x[0], x[1], sc, delta, p)
    return fn, ft


def _record(rec, p, x, delta, sc, stick):
    _, _, _, _, ang, en, _, m0 = _contact(x[0], x[1], sc, delta, p)
    for k, v in zip(_FIELDS, (delta, x[0], x[1], sc, stick, ang, en, m0)):
        rec[k].append(v)


def _start(p, d):
    """The first state just after contact, from the linear solution: stick tried
    first.  Returns (x, ok, stick, sigma)."""
    ei, gas, c_r, hh, mu = p[0], p[2], p[3], p[8], p[10]
    cp = hh**3 / (3 * ei) + hh / gas + c_r * hh * hh     # linear, lever arm H/2
    x, ok, _ = _newton(np.array([d / (2 * cp), 0.0, hh]), 0, hh, d, 0.0, p, _TOL, _MAXIT)
    fn, ft = _coulomb(p, x, d, hh)
    if not abs(ft) > mu * fn:
        return x, ok, True, 0.0
    sigma = 1.0 if ft > 0 else -1.0
    x, ok, _ = _newton(np.array([x[0], sigma * mu * x[0], hh]), 1, 0.0, d, sigma, p,
                       _TOL, _MAXIT)
    return x, ok, False, sigma


def _stick_step(p, rec, prev, pred, sfix, dn):
    """One drive step from a sticking state.  Returns (x, ok, stick, sigma); where
    stick fails inside the step the onset of slip is solved for and recorded."""
    mu = p[10]
    d1, x1 = prev[-1]
    pred[2] = sfix
    xn, ok, _ = _newton(pred, 0, sfix, dn, 0.0, p, _TOL, _MAXIT)
    fn, ft = _coulomb(p, xn, dn, sfix)
    if not (ok and abs(ft) > mu * fn):
        return xn, ok, True, 0.0
    sg = 1.0 if ft > 0 else -1.0
    fn1, ft1 = _coulomb(p, x1, d1, sfix)
    g1, g2 = abs(ft1) - mu * fn1, abs(ft) - mu * fn
    dt = d1 + (dn - d1) * (-g1) / (g2 - g1) if g2 != g1 else dn
    gx = x1 + (xn - x1) * (dt - d1) / (dn - d1)
    gx[2] = dt
    xt, okt, _ = _newton(gx, 2, sfix, 0.0, sg, p, _TOL, _MAXIT)
    if okt and d1 < xt[2] < dn:
        xs = np.array([xt[0], xt[1], sfix])
        _record(rec, p, xs, xt[2], sfix, False)
        prev.append((xt[2], xs))
        x1 = xs
    xn, ok, _ = _newton(x1.copy(), 1, 0.0, dn, sg, p, _TOL, _MAXIT)
    return xn, ok, False, sg


def _slip_step(p, prev, pred, sigma, dn):
    """One drive step from a slipping state.  Returns (x, ok, stick, sigma, sfix):
    where s_c would reverse, the contact sticks at its last position (or slips on
    in the other sense if that violates Coulomb)."""
    mu = p[10]
    x1 = prev[-1][1]
    xn, ok, _ = _newton(pred, 1, 0.0, dn, sigma, p, _TOL, _MAXIT)
    if not (ok and (xn[2] - x1[2]) * sigma < 0):
        return xn, ok, False, sigma, 0.0
    sfix = x1[2]
    ps = pred.copy()
    ps[2] = sfix
    xs, oks, _ = _newton(ps, 0, sfix, dn, 0.0, p, _TOL, _MAXIT)
    fn, ft = _coulomb(p, xs, dn, sfix)
    if oks and abs(ft) <= mu * fn:
        return xs, oks, True, 0.0, sfix
    if not oks:
        return xs, oks, True, 0.0, sfix
    sigma = 1.0 if ft > 0 else -1.0
    xn, ok, _ = _newton(ps, 1, 0.0, dn, sigma, p, _TOL, _MAXIT)
    return xn, ok, False, sigma, 0.0


def _tip(p, prev, xn, dn, sigma):
    """The release inside the last step, where s_c = h_p: (x, delta) or None."""
    L = p[7]
    d1, x1 = prev[-1]
    frac = (L - x1[2]) / (xn[2] - x1[2])
    gx = x1 + (xn - x1) * frac
    gx[2] = d1 + (dn - d1) * frac
    xr, okr, _ = _newton(gx, 2, L, 0.0, sigma, p, _TOL, _MAXIT)
    if okr and d1 <= xr[2] <= dn * (1 + 1e-12):
        return np.array([xr[0], xr[1], L]), xr[2]
    return None


def _path(p, n_path, dmax):
    """The incremental stick/slip path (dimensionless); a dict of lists."""
    L, hh, chord = p[7], p[8], p[9]
    step = 2.0 * chord / n_path
    rec = {k: [] for k in _FIELDS}
    # delta_y = 0: straight rods touching along the overlap, no force
    _record(rec, p, np.zeros(3), 0.0, hh, True)
    d = 1e-3 * step
    x, ok, stick, sigma = _start(p, d)
    if not ok:
        return dict(rec, release=0.0, reason="no convergence")
    sfix = hh
    prev = [(0.0, np.array([0.0, 0.0, hh])), (d, x.copy())]
    _record(rec, p, x, d, x[2], stick)
    delta = d
    while True:
        dn = min(step * (math.floor(delta / step + 1e-9) + 1), dmax)
        (d0, x0), (d1, x1) = prev[-2], prev[-1]     # secant predictor
        pred = x1 + (x1 - x0) * ((dn - d1) / (d1 - d0)) if d1 > d0 else x1.copy()
        if stick:
            xn, ok, stick, sigma = _stick_step(p, rec, prev, pred, sfix, dn)
        else:
            xn, ok, stick, sigma, sf = _slip_step(p, prev, pred, sigma, dn)
            sfix = sf if stick else sfix
        if not ok:
            return dict(rec, release=delta, reason="no convergence")
        if _coulomb(p, xn, dn, xn[2])[0] < 0:
            return dict(rec, release=delta, reason="separation")
        if xn[2] >= L:
            hit = _tip(p, prev, xn, dn, sigma)
            if hit is None:
                return dict(rec, release=delta, reason="no convergence")
            _record(rec, p, hit[0], hit[1], L, False)
            return dict(rec, release=hit[1], reason="tip")
        _record(rec, p, xn, dn, xn[2], stick)
        prev.append((dn, xn.copy()))
        delta = dn
        if dn >= dmax:
            return dict(rec, release=dmax, reason="parted")


def table_offsets(radius, n_offsets, *, top=0.98):
    """The table's offsets ``|dx| = 2R sin(pi u / 2)``, u uniform in [0, top], m.

    Uniform in the angle of the contact normal (``c = 2R cos(pi u / 2)``), so that
    they crowd towards 2R, where the chord ``c`` changes fastest; the last one is just
    below 2R (``top < 1``).
    """
    u = np.linspace(0.0, top, n_offsets)
    return 2.0 * radius * np.sin(0.5 * math.pi * u)


def pair_table(pillars: Pillars, material: Material, h_c, *, mu=0.4, n_offsets=81,
               n_fractions=201, n_path=200, n_steps=32, shear=True,
               base_rotation=True, extension=True, top=0.98) -> PairTable:
    """Tabulate :func:`pair_path` over offsets and engagement fractions.

    One path per offset ``|dx|`` (:func:`table_offsets`: from 0 to just below 2R),
    resampled at ``t = delta_y / delta_rel`` uniform in [0, 1] by linear
    interpolation along the path (whose steps are ``2c / n_path``).  The release
    ``delta_rel`` is where the contact slides off the tip or, when that lies beyond,
    ``2 sqrt(4R^2 - dx^2)`` where the bases are 2R apart and the pair leaves the
    pair search of a slide (``parameters["reasons"]`` says which, per offset).

    Parameters
    ----------
    pillars : Pillars
    material : Material
        Substrate of both bases.
    h_c : float
        Height of contact, m.
    mu : float
        Coulomb friction coefficient at the contact.
    n_offsets, n_fractions : int
        Grid sizes (K, M).  The defaults 81 x 201 reproduce pair_path by bilinear
        interpolation to 9e-4 of the path's peak force for t < 0.85 and
        |dx| <= 2R sin(0.45 pi), 4e-3 to 5e-3 for t >= 0.85, where the late
        stick -> slip kink moves with dx (validation study 13); ~3 s per h_c.
    n_path, n_steps : int
        Passed to :func:`pair_path`.
    shear, base_rotation, extension : bool
        Passed to :func:`pair_path`.
    top : float
        Largest offset ``2R sin(pi top / 2)``, in (0, 1).

    Returns
    -------
    PairTable
        ``force`` (P, N), ``normal`` (N, N), ``stick`` on the (K, M) grid,
        ``release`` (m); ``parameters`` records every input and the solver.
    """
    _check_pillars(pillars)
    _check_material(material)
    h_c = _check_h_c(h_c, pillars)
    mu = nonnegative("mu", mu)
    K = _int("n_offsets", n_offsets, 2)
    M = _int("n_fractions", n_fractions, 2)
    top = positive("top", top)
    if not top < 1:
        raise ValueError(f"top: got {top!r}; expected a value in (0, 1)")
    offsets = table_offsets(pillars.radius, K, top=top)
    fractions = np.linspace(0.0, 1.0, M)
    release = np.empty(K)
    force = np.empty((K, M))
    normal = np.empty((K, M))
    stick = np.empty((K, M), dtype=bool)
    reasons = []
    for k, dx in enumerate(offsets):
        path = pair_path(pillars, material, h_c, dx, mu=mu, shear=shear,
                         base_rotation=base_rotation, extension=extension,
                         n_path=n_path, n_steps=n_steps)
        release[k] = path.release
        reasons.append(path.reason)
        d = fractions * path.release
        force[k] = np.maximum(np.interp(d, path.delta_y, path.force), 0.0)
        normal[k] = np.interp(d, path.delta_y, path.normal)
        idx = np.clip(np.searchsorted(path.delta_y, d, side="left"), 0,
                      path.delta_y.size - 1)
        stick[k] = path.stick[idx]
    params = dict(solver="fftpillar.pairmech.pair_table", mu=mu, n_offsets=K,
                  n_fractions=M, n_path=n_path, n_steps=n_steps, shear=shear,
                  base_rotation=base_rotation, extension=extension, top=top,
                  offsets_rule="2R sin(pi u/2), u uniform in [0, top]",
                  radius=pillars.radius, height=pillars.height,
                  pillar_shear_modulus=pillars.shear_modulus,
                  pillar_poisson=pillars.poisson,
                  substrate_shear_modulus=material.shear_modulus,
                  substrate_poisson=material.poisson,
                  substrate_thickness=(None if material.half_space
                                       else material.thickness),
                  base_compliance=(base_rotation_compliance(material, pillars.radius)
                                   if base_rotation else 0.0),
                  reasons=reasons)
    return PairTable(h_c=h_c, radius=pillars.radius, offsets=offsets,
                     fractions=fractions, release=release, force=force,
                     normal=normal, stick=stick, parameters=params)
