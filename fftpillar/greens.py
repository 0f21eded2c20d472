"""Elastic kernels of the substrate: point kernels, self terms, layer kernels, lattice sums.

Conventions
-----------
SI units throughout: lengths in m, wavenumbers in 1/m, forces in N, moduli in Pa,
compliances in m/N (real space) or m^3/N (continuum Fourier space).  A compliance
tensor ``C`` maps a tangential surface force ``f`` (N) applied at the origin to the
in-plane surface displacement ``u = C @ f`` (m).  Tensors are returned with the 2x2
axes last, i.e. shape ``(..., 2, 2)``.

Fourier convention (used by the layer and lattice kernels)::

    f_hat(q) = integral f(r) exp(-i q.r) d^2 r,
    f(r)     = (2 pi)^-2 integral f_hat(q) exp(+i q.r) d^2 q.

For an isotropic kernel ``C_hat_ab(q) = C_L qh_a qh_b + C_T (delta_ab - qh_a qh_b)``
(``qh = q/|q|``) the inverse transform is the Hankel pair (derived by the angular
integrals ``int exp(i x cos phi) dphi = 2 pi J0(x)``,
``int cos(2 phi) exp(i x cos phi) dphi = -2 pi J2(x)``)::

    C_ab(r) = (1/2pi) int_0^inf q dq [ (C_L + C_T)/2 J0(qr) delta_ab
                                       - (C_L - C_T)/2 J2(qr) (2 rh_a rh_b - delta_ab) ].

Contents (:ref:`model-substrate`)
---------------------------------
- :func:`cerruti`, :func:`punch_self_compliance`: half-space point kernel and the
  rigid-punch self term (section 4.1).
- :func:`layer_compliance`, :func:`layer_compliance_difference`,
  :func:`layer_origin_difference`, :func:`layer_tensor`, :func:`layer_real_space`:
  an elastic layer of thickness ``h`` bonded to a rigid base (section 4.2).
- :func:`lattice_kernel`: Ewald-split periodic lattice kernel ``K_hat(k)`` of a
  square pillar lattice (section 4.3); :func:`lattice_kernel_bruteforce`: the same
  by a direct real-space image sum, an independent reference for thin layers.

Self term on a layer.  The diagonal (self) compliance of a pillar on a layer of
finite thickness is ``c_self + Delta_C(0)`` (:ref:`model-substrate-layer` [choice]), the punch value
plus the smooth layer correction at the origin.  Both lattice-kernel routes use it,
so ``K_hat(k) = (c_self + Delta_C(0)) I + sum_{m != 0} C(a m) exp(-i k.a m)``; for
the half-space ``Delta_C(0) = 0``.

References
----------
K. L. Johnson, *Contact Mechanics*, CUP 1985, section 3.2 (Cerruti) and 3.7
(tangential loading of a rigid circular punch); R. D. Mindlin, J. Appl. Mech. 16 (1949);
P. P. Ewald, Ann. Phys. 369 (1921) 253 (lattice sums).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import special

from ._validate import poisson, positive

__all__ = [
    "cerruti",
    "cerruti_components",
    "punch_self_compliance",
    "check_poisson",
    "layer_compliance",
    "layer_compliance_difference",
    "layer_origin_difference",
    "layer_tensor",
    "layer_real_space",
    "lattice_kernel",
    "lattice_kernel_bruteforce",
    "LAYER_DECAY_RATE",
]

#: Slowest exponential decay rate, in units of 1/h, of the real-space kernel of a
#: bonded layer over all nu in (-1, 1/2]: the real-space kernel decays like
#: ``exp(-LAYER_DECAY_RATE r / h)``.  It is the distance to the real axis of the
#: nearest zero of ``D(s) = kappa cosh 2s + (1 + kappa^2)/2 + 2 s^2`` (at nu = 1/2:
#: ``s = 0.739085 i``, the root of ``cos y = y``); the transverse part decays faster,
#: like ``exp(-pi r / (2h))``.
LAYER_DECAY_RATE = 0.7390851332151607

# Below this s = qh the layer kernels equal h/G to double precision (relative
# correction O(s^2) < 1e-20).
_S_SMALL = 1e-10
# Upper end of the Hankel quadrature in s = qh: the integrands decay like
# s^2 exp(-2 s), which at s = 30 is 8e-24 of their O(1) size.
_S_MAX_HANKEL = 30.0
# Gauss-Legendre nodes per quadrature panel, and the largest phase q*rho a panel
# may span (panels are also no longer than 30/32 < 1 in s).  Measured against a
# 40-node, pi-phase reference: rounding-level agreement up to 12 pi, 1e-11 at 16 pi.
_GL_NODES = 24
_PANEL_PHASE = 6.0 * math.pi
# Maximum number of matrix elements formed at once in the vectorised loops
# (bounds temporary memory to roughly 16 bytes x this x a few).
_BLOCK = 1 << 21


# --------------------------------------------------------------------------- checks

# The project's validators (fftpillar._validate); check_poisson is the one range
# check of Poisson's ratio, (-1, 0.5], re-exported here (Material uses it).
_check_positive = positive
check_poisson = _check_poisson = poisson


def _check_vectors(name, value):
    arr = np.asarray(value, dtype=float)
    if arr.ndim < 1 or arr.shape[-1] != 2:
        raise ValueError(f"{name}: got shape {arr.shape}; expected shape (..., 2)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got non-finite values; expected finite vectors")
    return arr


def _check_wavenumbers(q):
    q = np.asarray(q, dtype=float)
    if not np.all(np.isfinite(q)):
        raise ValueError("q: got non-finite values; expected finite wavenumbers >= 0 (1/m)")
    if np.any(q < 0):
        raise ValueError(f"q: got min {q.min()!r}; expected wavenumbers >= 0 (1/m)")
    return q


def _common(thickness, shear_modulus, poisson):
    return (_check_positive("thickness", thickness, allow_inf=True),
            _check_positive("shear_modulus", shear_modulus),
            _check_poisson(poisson))


# ------------------------------------------------------------------ half-space (4.1)

def cerruti(r, shear_modulus: float, poisson: float) -> np.ndarray:
    """Cerruti surface compliance of a half-space for a tangential point force.

    ``C_ab(r) = [(1 - nu) delta_ab / |r| + nu r_a r_b / |r|^3] / (2 pi G)``.

    Parameters
    ----------
    r : array_like, shape (..., 2)
        Separation vectors from the loaded point to the observation point, m.
        Must be non-zero (the kernel is singular at the origin; use
        :func:`punch_self_compliance` for the self term).
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu.

    Returns
    -------
    ndarray, shape (..., 2, 2)
        Compliance tensor, m/N.  Symmetric; isotropic in the sense
        ``C(Q r) = Q C(r) Q^T`` for rotations ``Q``.

    Raises
    ------
    ValueError
        For ``r`` not of shape (..., 2), non-finite or zero separations, a
        non-positive or non-finite modulus, or nu outside (-1, 0.5].
    """
    shear_modulus = _check_positive("shear_modulus", shear_modulus)
    poisson = _check_poisson(poisson)
    r = np.asarray(r, dtype=float)
    if r.ndim < 1 or r.shape[-1] != 2:
        raise ValueError(f"r: got shape {r.shape}; expected shape (..., 2)")
    rr = np.sqrt(np.einsum("...a,...a->...", r, r))
    if not np.isfinite(rr).all():  # one pass over |r| instead of a mask over r
        raise ValueError("r: got non-finite separation vectors; expected finite "
                         "vectors (m)")
    if np.any(rr == 0.0):
        raise ValueError("r: the Cerruti kernel is singular at r = 0; "
                         "expected non-zero separation vectors")
    inv = 1.0 / rr
    out = np.einsum("...a,...b->...ab", r, r) * (poisson * inv**3)[..., None, None]
    diag = (1.0 - poisson) * inv
    out[..., 0, 0] += diag
    out[..., 1, 1] += diag
    return out / (2.0 * math.pi * shear_modulus)


def cerruti_components(r, shear_modulus: float, poisson: float) -> np.ndarray:
    """The Cerruti kernel of :func:`cerruti` as its three components, for many vectors.

    ``(xx, xy, yy)`` of ``C(r)`` for separations ``r`` of shape (P, 2), evaluated as
    ``(1 - nu)/|r| + (nu/|r|^3) r_a r_b`` times ``1/(2 pi G)`` (the form the FFT
    kernels are built from; equal to :func:`cerruti` to rounding, tested).  The
    separations are not checked (callers pass non-zero lattice vectors).

    Parameters
    ----------
    r : ndarray, shape (P, 2)
        Non-zero separation vectors, m.
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu.

    Returns
    -------
    ndarray, shape (3, P)
        Components xx, xy, yy, m/N.
    """
    g = _check_positive("shear_modulus", shear_modulus)
    nu = _check_poisson(poisson)
    inv = 1.0 / np.sqrt(r[:, 0] ** 2 + r[:, 1] ** 2)
    diag = (1.0 - nu) * inv
    off = nu * inv ** 3
    c = 1.0 / (2.0 * math.pi * g)
    return np.array([(diag + off * r[:, 0] ** 2) * c,
                     (off * r[:, 0] * r[:, 1]) * c,
                     (diag + off * r[:, 1] ** 2) * c])


def punch_self_compliance(radius: float, shear_modulus: float, poisson: float) -> float:
    """Self compliance of a pillar base: rigid circular punch under tangential load.

    ``c_self = (2 - nu) / (8 G R)``, so that the paper's substrate self stiffness is
    ``k_sii = 8 G R / (2 - nu)`` (17.9 N/m for G = 0.67 MPa, nu = 0.5, R = 5 um).

    Parameters
    ----------
    radius : float
        Pillar (punch) radius R, m.
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu.

    Returns
    -------
    float
        Compliance, m/N (isotropic: the self tensor is ``c_self * I``).

    Raises
    ------
    ValueError
        For a non-positive or non-finite radius or modulus, or nu outside (-1, 0.5].
    """
    radius = _check_positive("radius", radius)
    shear_modulus = _check_positive("shear_modulus", shear_modulus)
    poisson = _check_poisson(poisson)
    return (2.0 - poisson) / (8.0 * shear_modulus * radius)


# ------------------------------------------------------------- bonded layer (4.2)

def _layer_ratios(s, poisson):
    """Dimensionless layer functions of s = qh > 0 (any shape).

    Returns ``(R_L, R_T, P_L, P_T)`` with ``C_L = (1-nu) R_L / (G q)``,
    ``C_T = R_T / (G q)``, ``q dC_L = -(1-nu) P_L / G``, ``q dC_T = -P_T / G`` and
    ``R = 1 - P``; every expression is a ratio of sums of non-negative terms.
    """
    kappa = 3.0 - 4.0 * poisson
    e = np.exp(-2.0 * s)
    den = kappa * (1.0 + e * e) + (1.0 + kappa * kappa + 4.0 * s * s) * e
    r_l = (kappa * -np.expm1(-4.0 * s) + 4.0 * s * e) / den
    p_l = e * (2.0 * kappa * e + kappa * kappa + (2.0 * s - 1.0) ** 2) / den
    r_t = -np.expm1(-2.0 * s) / (1.0 + e)
    p_t = 2.0 * e / (1.0 + e)
    return r_l, r_t, p_l, p_t


def _layer_lt(q, h, g, nu):
    """C_L, C_T (m^3/N) for validated q >= 0 and finite h; exact h/G at small qh."""
    s = q * h
    small = s < _S_SMALL
    s_safe = np.where(small, 1.0, s)
    r_l, r_t, _, _ = _layer_ratios(s_safe, nu)
    scale = h / (g * s_safe)                       # = 1/(G q)
    c_l = np.where(small, h / g, (1.0 - nu) * r_l * scale)
    c_t = np.where(small, h / g, r_t * scale)
    return c_l, c_t


def layer_compliance(q, thickness: float, shear_modulus: float, poisson: float):
    """Fourier-space surface compliance of an elastic layer bonded to a rigid base.

    Longitudinal and transverse parts of ``C_hat_ab(q) = C_L qh_a qh_b +
    C_T (delta_ab - qh_a qh_b)`` (:ref:`model-substrate-layer`), in the overflow-free forms with
    ``s = q h``, ``E = exp(-2 s)``, ``kappa = 3 - 4 nu``::

        C_T = (1 - E) / ((1 + E) G q)                                   (= tanh(s)/(G q))
        C_L = (1 - nu) [kappa (1 - E^2) + 4 s E]
              / (G q [kappa (1 + E^2) + (1 + kappa^2 + 4 s^2) E])

    Accurate to a few ulp for ``q h`` from 0 to beyond 1e6 and at ``nu = 1/2``
    (every expression is a ratio of non-negative sums; ``1 - E`` via ``expm1``).

    Parameters
    ----------
    q : array_like, any shape
        Wavenumbers ``|q| >= 0``, 1/m.  ``q = 0`` gives ``h/G`` exactly.
    thickness : float
        Layer thickness h, m; ``math.inf`` gives the half-space (Cerruti) forms
        ``C_L = (1 - nu)/(G q)``, ``C_T = 1/(G q)``, for which ``q = 0`` is an error.
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu in (-1, 1/2].

    Returns
    -------
    C_L, C_T : ndarray, shape of q
        Compliances, m^3/N (surface displacement per unit traction per unit area
        of the Fourier transform).

    Raises
    ------
    ValueError
        Invalid parameters, or ``q = 0`` with infinite thickness (the half-space
        response to a net force is infinite; the k = 0 value must be supplied by
        the caller, e.g. ``h/G`` of a regularising layer).
    """
    h, g, nu = _common(thickness, shear_modulus, poisson)
    q = _check_wavenumbers(q)
    if math.isinf(h):
        if np.any(q == 0):
            raise ValueError("q: got q = 0 with thickness = inf; the half-space "
                             "compliance diverges like 1/(G q) there; the k = 0 value "
                             "must be supplied explicitly (e.g. h/G of a regularising "
                             "layer)")
        return (1.0 - nu) / (g * q), 1.0 / (g * q)
    return _layer_lt(q, h, g, nu)


def layer_compliance_difference(q, thickness: float, shear_modulus: float,
                                poisson: float):
    """Layer compliance minus the half-space one, cancellation-free.

    With ``s = q h``, ``E = exp(-2 s)``, ``kappa = 3 - 4 nu`` (:ref:`model-substrate-layer`)::

        q dC_L = -(1 - nu)/G * E (2 kappa E + kappa^2 + (2 s - 1)^2)
                 / [kappa (1 + E^2) + (1 + kappa^2 + 4 s^2) E]
        q dC_T = -(2/G) * E / (1 + E)

    Both decay like ``s^2 exp(-2 s)`` and are finite at ``q -> 0`` (where
    ``q dC -> -(1 - nu)/G`` and ``-1/G``).

    Parameters
    ----------
    q : array_like, any shape
        Wavenumbers ``|q| > 0``, 1/m.  For finite thickness ``q = 0`` is an error
        (the difference diverges like ``-1/(G q)``).
    thickness : float
        Layer thickness h, m; ``math.inf`` gives zeros (and accepts ``q = 0``).
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu in (-1, 1/2].

    Returns
    -------
    dC_L, dC_T : ndarray, shape of q
        ``C_L - (1 - nu)/(G q)`` and ``C_T - 1/(G q)``, m^3/N (both <= 0).
    """
    h, g, nu = _common(thickness, shear_modulus, poisson)
    q = _check_wavenumbers(q)
    if math.isinf(h):
        return np.zeros_like(q), np.zeros_like(q)
    if np.any(q == 0):
        raise ValueError("q: got q = 0 with finite thickness; the difference from the "
                         "half-space diverges like -1/(G q) there; expected q > 0")
    _, _, p_l, p_t = _layer_ratios(q * h, nu)
    return -(1.0 - nu) * p_l / (g * q), -p_t / (g * q)


def _origin_difference(h, g, nu):
    if math.isinf(h):
        return 0.0
    kappa = 3.0 - 4.0 * nu
    return -((1.0 - nu) * math.log((1.0 + kappa) / math.sqrt(kappa))
             + math.log(2.0)) / (4.0 * math.pi * g * h)


def layer_origin_difference(thickness: float, shear_modulus: float,
                            poisson: float) -> float:
    """Real-space layer correction at the origin, ``Delta_C(0)`` (:ref:`model-substrate-layer`).

    ``Delta_C_ab(0) = Delta_C(0) delta_ab`` with
    ``Delta_C(0) = -[(1 - nu) ln((1 + kappa)/sqrt(kappa)) + ln 2] / (4 pi G h)``,
    ``kappa = 3 - 4 nu`` (``-3 ln 2 / (8 pi G h)`` at nu = 1/2).  It is the r = 0 value
    of the Hankel transform of :func:`layer_compliance_difference`,
    ``(1/4 pi) int_0^inf (q dC_L + q dC_T) dq``.  The self compliance of a pillar on
    the layer is ``punch_self_compliance(...) + Delta_C(0)`` (:ref:`model-substrate-layer` [choice]).

    Parameters
    ----------
    thickness : float
        Layer thickness h, m (``math.inf`` gives 0).
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu in (-1, 1/2].

    Returns
    -------
    float
        Compliance, m/N (negative: the rigid base stiffens the surface).
    """
    return _origin_difference(*_common(thickness, shear_modulus, poisson))


def layer_tensor(qvec, thickness: float, shear_modulus: float,
                 poisson: float) -> np.ndarray:
    """Fourier-space layer compliance tensor ``C_hat_ab(q)``.

    ``C_hat_ab(q) = C_L qh_a qh_b + C_T (delta_ab - qh_a qh_b)`` with
    ``C_L, C_T`` from :func:`layer_compliance`; ``q = 0`` gives ``(h/G) I``.

    Parameters
    ----------
    qvec : array_like, shape (..., 2)
        Wavevectors, 1/m.
    thickness : float
        Layer thickness h, m; ``math.inf`` for the half-space (then ``q = 0`` is an
        error, see :func:`layer_compliance`).
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu in (-1, 1/2].

    Returns
    -------
    ndarray, shape (..., 2, 2)
        Compliance tensor, m^3/N; real and symmetric.
    """
    qvec = _check_vectors("qvec", qvec)
    qn = np.sqrt(np.einsum("...a,...a->...", qvec, qvec))
    c_l, c_t = layer_compliance(qn, thickness, shear_modulus, poisson)
    qn_safe = np.where(qn == 0, 1.0, qn)
    qh = qvec / qn_safe[..., None]
    out = np.einsum("...a,...b->...ab", qh, qh) * (c_l - c_t)[..., None, None]
    out[..., 0, 0] += c_t
    out[..., 1, 1] += c_t
    return out


# ------------------------------------------------------- real space (Hankel) (4.2)

@functools.lru_cache(maxsize=8)
def _gauss_legendre(n):
    """Gauss-Legendre nodes and weights on [-1, 1], accurate to ~1 ulp.

    ``numpy.polynomial.legendre.leggauss`` weights carry relative errors up to 1e-13
    (24 nodes), which bias oscillatory integrals by ~1e-15 of their scale; coherent
    over the ~1e5 images of :func:`lattice_kernel_bruteforce` that is 1e-13.  Newton
    refinement of the nodes and weights in extended precision removes it.
    """
    x0, _ = np.polynomial.legendre.leggauss(n)
    x = x0.astype(np.longdouble)

    def legendre(x):
        p0, p1 = np.ones_like(x), x.copy()
        for j in range(2, n + 1):
            p0, p1 = p1, ((2 * j - 1) * x * p1 - (j - 1) * p0) / j
        return p0, p1, n * (p0 - x * p1) / (1 - x * x)

    for _ in range(4):
        _, p1, dp = legendre(x)
        x = x - p1 / dp
    _, _, dp = legendre(x)
    w = 2 / ((1 - x * x) * dp * dp)
    return x.astype(float), w.astype(float)


def _gauss_panels(s_max, n_panels):
    """Composite Gauss-Legendre nodes and weights on [0, s_max]."""
    x, w = _gauss_legendre(_GL_NODES)
    edges = np.linspace(0.0, s_max, n_panels + 1)
    half = 0.5 * np.diff(edges)
    mid = 0.5 * (edges[1:] + edges[:-1])
    nodes = (mid[:, None] + half[:, None] * x[None, :]).ravel()
    weights = (half[:, None] * w[None, :]).ravel()
    return nodes, weights


def _hankel_difference(rho, h, g, nu):
    """Hankel integrals of the layer difference, for validated rho >= 0 and finite h.

    Returns ``(I0, I2)``, shape of rho, with
    ``I0 = int_0^inf (q dC_L + q dC_T)/2 J0(q rho) dq`` and
    ``I2 = int_0^inf (q dC_L - q dC_T)/2 J2(q rho) dq``, both m/N, so that
    ``Delta_C_ab(r) = [I0 delta_ab - I2 (2 rh_a rh_b - delta_ab)] / (2 pi)``.

    Composite Gauss-Legendre quadrature in s = qh on [0, 30] (the integrands are
    below 1e-23 beyond), 24 nodes per panel, panels no longer than 1 in s (the
    nearest complex singularity of the integrand is 0.739 from the real axis) and no
    longer than 6 pi in phase q rho.  Radii are grouped by their panel count (a
    multiple of 32) so that each group shares one set of nodes.
    """
    rho = np.asarray(rho, dtype=float)
    flat = rho.ravel()
    i0 = np.empty_like(flat)
    i2 = np.empty_like(flat)
    t = flat / h                                      # rho in units of h
    need = np.maximum(_S_MAX_HANKEL, _S_MAX_HANKEL * t / _PANEL_PHASE)
    if not np.all(need < 2.0 ** 40):   # rho / h overflows: no quadrature can resolve it
        raise ValueError(f"thickness: got {h!r} m; expected a layer thickness that is "
                         "not vanishingly small against the distances between pillars")
    level = np.ceil(need / 32.0).astype(int)
    for lev in np.unique(level):
        idx = np.nonzero(level == lev)[0]
        s, w = _gauss_panels(_S_MAX_HANKEL, 32 * int(lev))
        _, _, p_l, p_t = _layer_ratios(s, nu)
        # q dC / G-scaled integrand, dq = ds / h
        gl = -(1.0 - nu) * p_l / g
        gt = -p_t / g
        wp = w * 0.5 * (gl + gt) / h
        wm = w * 0.5 * (gl - gt) / h
        rows = max(1, _BLOCK // s.size)
        for start in range(0, idx.size, rows):
            sel = idx[start:start + rows]
            x = t[sel, None] * s[None, :]
            j0 = special.j0(x)
            j1 = special.j1(x)
            x_safe = np.where(x == 0, 1.0, x)
            j2 = np.where(x < 1e-4, x * x * (1.0 / 8.0 - x * x / 96.0),
                          2.0 * j1 / x_safe - j0)
            i0[sel] = j0 @ wp
            i2[sel] = j2 @ wm
    return i0.reshape(rho.shape), i2.reshape(rho.shape)


def layer_real_space(r, thickness: float, shear_modulus: float,
                     poisson: float) -> np.ndarray:
    """Real-space surface compliance of a bonded layer at non-zero separations.

    ``C(r) = C_Cerruti(r) + Delta_C(r)`` with the smooth layer correction::

        Delta_C_ab(r) = (1/2pi) int_0^inf q dq [ (dC_L + dC_T)/2 J0(q r) delta_ab
                                                 - (dC_L - dC_T)/2 J2(q r) (2 rh_a rh_b - delta_ab) ]

    (the inverse Hankel pair of the module docstring applied to
    :func:`layer_compliance_difference`), evaluated by composite Gauss-Legendre
    quadrature.  The absolute error is a few 1e-16 / (G h) (about 1e-15 of the
    kernel for r <~ h).  For ``r >> h`` the kernel itself decays like
    ``exp(-0.739 r/h)`` (:data:`LAYER_DECAY_RATE`) as the two parts cancel; the
    result is then accurate in absolute, not relative, terms.  Cost grows like
    ``max(1, r/h)`` per distinct ``|r|``; values are computed once per distinct
    ``|r|``.

    Parameters
    ----------
    r : array_like, shape (..., 2)
        Non-zero separation vectors, m.
    thickness : float
        Layer thickness h, m; ``math.inf`` gives :func:`cerruti`.
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu in (-1, 1/2].

    Returns
    -------
    ndarray, shape (..., 2, 2)
        Compliance tensor, m/N; symmetric, isotropic.
    """
    h, g, nu = _common(thickness, shear_modulus, poisson)
    r = _check_vectors("r", r)
    out = cerruti(r, g, nu)
    if math.isinf(h):
        return out
    rr = np.sqrt(np.einsum("...a,...a->...", r, r))
    uniq, inverse = np.unique(rr.ravel(), return_inverse=True)
    i0u, i2u = _hankel_difference(uniq, h, g, nu)
    i0 = i0u[inverse].reshape(rr.shape)
    i2 = i2u[inverse].reshape(rr.shape)
    rh = r / rr[..., None]
    out += (np.einsum("...a,...b->...ab", rh, rh)
            * (-2.0 * i2 / (2.0 * math.pi))[..., None, None])
    diag = (i0 + i2) / (2.0 * math.pi)
    out[..., 0, 0] += diag
    out[..., 1, 1] += diag
    return out


# ------------------------------------------------------ periodic lattice (4.3)

def _erf_over_x(x):
    """erf(x)/x for x >= 0, with its limit 2/sqrt(pi) at 0."""
    small = x < 1e-8
    x_safe = np.where(small, 1.0, x)
    return np.where(small, (2.0 / math.sqrt(math.pi)) * (1.0 - x * x / 3.0),
                    special.erf(x_safe) / x_safe)


def _ewald_reciprocal(qx, qy, h, g, nu, eta, zero_tol, *, screened=True):
    """Sum over the last axis of M(Q) for Q = (qx, qy), as (sum alpha, sum beta QQ).

    ``M(Q) = alpha(Q) I + beta(Q) Qh Qh`` (:ref:`model-substrate-periodic`).  Where ``Q h >= 1`` the
    difference form is used::

        alpha = dC_T + erfc(x)/(G Q),   beta = (dC_L - dC_T) - nu erfc(x)/(G Q)
                                                 - nu exp(-x^2)/(sqrt(pi) eta G),

    ``x = Q / (2 eta)``; where ``Q h < 1`` the algebraically equal full form
    ``alpha = C_T - erf(x)/(G Q)``, ``beta = (C_L - C_T) + nu erf(x)/(G Q) - ...``
    avoids the 1/Q cancellation and gives ``M(0) = (h/G - 1/(sqrt(pi) eta G)) I``.
    Entries with ``Q <= zero_tol`` in the half-space case are returned as zero and
    flagged; the caller supplies the k = 0 value.

    With ``screened=False`` (finite h, every ``Q > 13 eta`` so that ``erfc(x)`` and
    ``exp(-x^2)`` are below 4e-20 and 6e-19) only the layer difference is summed.

    Returns ``(sa, sxx, sxy, syy, zero)``: sums over the last axis of ``alpha`` and
    ``beta Qh_a Qh_b``, and for the half-space a boolean mask (first axes) of rows
    that contained ``Q <= zero_tol``.
    """
    q2 = qx * qx + qy * qy
    q = np.sqrt(q2)
    if not screened:
        inv_gq = 1.0 / (g * q)
        _, _, p_l, p_t = _layer_ratios(q * h, nu)
        dct = -p_t * inv_gq
        b = (-(1.0 - nu) * p_l * inv_gq - dct) / q2
        return (dct.sum(axis=-1), (b * qx * qx).sum(axis=-1), (b * qx * qy).sum(axis=-1),
                (b * qy * qy).sum(axis=-1), None)
    is_zero = q <= zero_tol
    q_safe = np.where(is_zero, 1.0, q)
    inv_gq = 1.0 / (g * q_safe)
    x = q_safe / (2.0 * eta)
    gauss = nu * np.exp(-x * x) / (math.sqrt(math.pi) * eta * g)
    erfc_term = special.erfc(x) * inv_gq
    alpha = erfc_term
    beta = -nu * erfc_term - gauss
    if math.isinf(h):
        alpha = np.where(is_zero, 0.0, alpha)
        beta = np.where(is_zero, 0.0, beta)
        zero = np.any(is_zero, axis=-1)
    else:
        s = q * h
        big = s >= 1.0
        s_big = np.where(big, s, 1.0)
        _, _, p_l, p_t = _layer_ratios(s_big, nu)
        dcl = -(1.0 - nu) * p_l * inv_gq
        dct = -p_t * inv_gq
        alpha = alpha + dct
        beta = beta + (dcl - dct)
        if not np.all(big):
            small = ~big
            qs = q[small]
            c_l, c_t = _layer_lt(qs, h, g, nu)
            ex = _erf_over_x(qs / (2.0 * eta)) / (2.0 * eta * g)   # erf(x)/(G Q)
            alpha[small] = c_t - ex
            beta[small] = (c_l - c_t) + nu * ex - gauss[small]
        zero = None
    b = beta / np.where(is_zero, 1.0, q2)
    return (alpha.sum(axis=-1), (b * qx * qx).sum(axis=-1), (b * qx * qy).sum(axis=-1),
            (b * qy * qy).sum(axis=-1), zero)


def lattice_kernel(k, spacing: float, thickness: float, shear_modulus: float,
                   poisson: float, radius: float, *, k0_compliance: float | None = None,
                   eta: float | None = None, chunk: int = 1 << 16) -> np.ndarray:
    """Periodic lattice kernel ``K_hat(k)`` of a square pillar lattice (Ewald split).

    ``K_hat(k) = c_layer I + sum_{m != 0} C(a m) exp(-i k.a m)``, the lattice Fourier
    transform of the layer kernel sampled at the sites ``a m`` of a square lattice,
    with the self term ``c_layer = c_self + Delta_C(0)`` (punch value plus the layer
    correction at the origin, :ref:`model-substrate-layer` [choice]).  Evaluated as in :ref:`model-substrate-periodic`::

        K_hat(k) = c_layer I + sum_{0 < |m| <= m_max} C_sr(a m) cos(k.a m)
                   + a^-2 sum_{|n| <= n_g} M(k_red + 2 pi n / a)
                   - [(1 - nu) eta / (pi^{3/2} G) + Delta_C(0)] I

    with ``C_sr`` the erfc-screened Cerruti kernel, ``M`` the long-range part plus
    the layer difference in Fourier space, ``k_red`` the first-Brillouin-zone image
    of k, ``n_g = ceil(Q_max a / 2 pi) + 1``, ``Q_max = max(13 eta, 27/h)`` and
    ``m_max = max(5, ceil(6.5 / (eta a)))`` (= 5 at the default eta; the neglected
    screened terms are below erfc(6.5) = 4e-20 relative).  The two subtracted terms
    remove the m = 0 term that the Fourier alias sum contains.  Result is
    independent of eta to ~1e-14 relative.

    Parameters
    ----------
    k : array_like, shape (..., 2)
        Wavevectors, 1/m, in the frame of the lattice's own axes.  For an ``N1 x N2``
        periodic cell of this lattice, ``k = 2 pi (j1/N1, j2/N2) / a``.
    spacing : float
        Lattice spacing a, m.
    thickness : float
        Layer thickness h, m; ``math.inf`` for the half-space (requires
        ``k0_compliance``).
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu in (-1, 1/2].
    radius : float
        Pillar radius R, m (self term ``c_self = (2 - nu)/(8 G R)``).
    k0_compliance : float, optional
        Half-space only (required there, an error otherwise): the value, m/N, of
        ``K_hat`` at k = 0 (and at every k within 1e-10 * 2 pi/a of a reciprocal
        lattice vector), returned as ``k0_compliance * I``.  The half-space response
        to a net force is infinite; a regularising layer of thickness h_r gives
        ``lattice_kernel(0, ..., thickness=h_r)``, about ``h_r / (G a^2)``.
    eta : float, optional
        Ewald splitting parameter, 1/m; default ``sqrt(pi)/a``.
    chunk : int, optional
        Maximum number of (k, G) pairs evaluated at once (default 65536); temporary
        memory is about ``150 * chunk`` bytes (measured 16 MB at the default, besides
        the 32 bytes per k of the result).  A 1024 x 513 rfft grid at h = 1 mm,
        a = 20 um (81 reciprocal vectors) takes about 4 s on one core; the number
        of reciprocal vectors, hence the cost, grows like (a/h)^2 for h < a/2
        (h = a/4: ~50 s).

    Returns
    -------
    ndarray, shape (..., 2, 2)
        Compliance, m/N: displacement of site 0 per unit force on every site with
        phase ``exp(i k.a m)``.  Real, symmetric, even and reciprocal-lattice
        periodic in k, positive definite.
    """
    a = _check_positive("spacing", spacing)
    h, g, nu = _common(thickness, shear_modulus, poisson)
    rad = _check_positive("radius", radius)
    k = _check_vectors("k", k)
    if math.isinf(h):
        if k0_compliance is None:
            raise ValueError("k0_compliance: got None with thickness = inf; the "
                             "half-space lattice kernel diverges at k = 0, so its k = 0 "
                             "value (m/N, e.g. h/(G a^2) of a regularising layer) must be "
                             "supplied")
        k0 = _check_positive("k0_compliance", k0_compliance)
    elif k0_compliance is not None:
        raise ValueError(f"k0_compliance: got {k0_compliance!r} with finite thickness "
                         f"{h!r}; expected None (the k = 0 value follows from h)")
    eta = math.sqrt(math.pi) / a if eta is None else _check_positive("eta", eta)
    try:
        chunk = int(chunk)
    except (TypeError, ValueError):
        raise ValueError(f"chunk: got {chunk!r}; expected a positive integer") from None
    if chunk < 1:
        raise ValueError(f"chunk: got {chunk!r}; expected a positive integer")

    shape = k.shape[:-1]
    kf = k.reshape(-1, 2)
    b = 2.0 * math.pi / a
    k_red = kf - b * np.round(kf / b)

    # short-range real-space sum over half of {0 < |m| <= m_max} (C_sr even)
    m_max = max(5, math.ceil(6.5 / (eta * a)))
    m1, m2 = np.meshgrid(np.arange(-m_max, m_max + 1), np.arange(-m_max, m_max + 1),
                         indexing="ij")
    m = np.stack([m1.ravel(), m2.ravel()], axis=-1)
    keep = (m[:, 0] ** 2 + m[:, 1] ** 2 <= m_max ** 2) & (
        (m[:, 0] > 0) | ((m[:, 0] == 0) & (m[:, 1] > 0)))
    rm = a * m[keep].astype(float)
    rn = np.sqrt(np.sum(rm * rm, axis=-1))
    er = special.erfc(eta * rn)
    gs = (2.0 * eta * rn / math.sqrt(math.pi)) * np.exp(-(eta * rn) ** 2)
    diag_sr = (1.0 - nu) * er / rn / (2.0 * math.pi * g)
    off_sr = nu * (er + gs) / rn**3 / (2.0 * math.pi * g)
    csr = np.stack([diag_sr + off_sr * rm[:, 0] ** 2, off_sr * rm[:, 0] * rm[:, 1],
                    diag_sr + off_sr * rm[:, 1] ** 2], axis=-1)          # (nm, 3)

    # reciprocal vectors G = b n, |n| <= n_g
    q_max = 13.0 * eta if math.isinf(h) else max(13.0 * eta, 27.0 / h)
    n_g = math.ceil(q_max / b) + 1
    n1, n2 = np.meshgrid(np.arange(-n_g, n_g + 1), np.arange(-n_g, n_g + 1),
                         indexing="ij")
    inside = (n1 ** 2 + n2 ** 2 <= n_g ** 2).ravel()
    gx = b * n1.ravel()[inside].astype(float)
    gy = b * n2.ravel()[inside].astype(float)
    # G beyond 13 eta + max|k_red| (= b/sqrt 2) only carry the layer difference
    # (their screened terms are < erfc(6.5) = 4e-20); the split is a speed-up only.
    inner = np.hypot(gx, gy) <= 13.0 * eta + b / math.sqrt(2.0)
    groups = [(gx[inner], gy[inner], True)]
    if not math.isinf(h) and not np.all(inner):
        groups.append((gx[~inner], gy[~inner], False))

    dc0 = _origin_difference(h, g, nu)
    c_layer = punch_self_compliance(rad, g, nu) + dc0
    const = c_layer - (1.0 - nu) * eta / (math.pi ** 1.5 * g) - dc0

    out = np.empty((kf.shape[0], 2, 2))
    zero_tol = 1e-10 * b
    nk = max(1, chunk // gx.size)
    for start in range(0, kf.shape[0], nk):
        kr = k_red[start:start + nk]
        sa = sxx = sxy = syy = 0.0
        for gxs, gys, screened in groups:
            qx = kr[:, 0, None] + gxs[None, :]
            qy = kr[:, 1, None] + gys[None, :]
            part = _ewald_reciprocal(qx, qy, h, g, nu, eta, zero_tol, screened=screened)
            sa, sxx, sxy, syy = sa + part[0], sxx + part[1], sxy + part[2], syy + part[3]
            if screened:
                zero = part[4]
        sr = 2.0 * np.cos(kr @ rm.T) @ csr
        blk = out[start:start + nk]
        blk[:, 0, 0] = const + sr[:, 0] + (sa + sxx) / a**2
        blk[:, 0, 1] = sr[:, 1] + sxy / a**2
        blk[:, 1, 0] = blk[:, 0, 1]
        blk[:, 1, 1] = const + sr[:, 2] + (sa + syy) / a**2
        if zero is not None and np.any(zero):
            blk[zero] = k0 * np.eye(2)
    return out.reshape(shape + (2, 2))


def lattice_kernel_bruteforce(k, spacing: float, thickness: float, shear_modulus: float,
                              poisson: float, radius: float, *,
                              cutoff: float | None = None) -> np.ndarray:
    """Periodic lattice kernel by a direct real-space image sum (reference route).

    ``K_hat(k) = (c_self + Delta_C(0)) I + sum_{0 < |a m| <= cutoff} C(a m) cos(k.a m)``
    with ``C`` from :func:`layer_real_space`.  The sum converges because the
    Fourier-space layer kernel is analytic in ``q`` (finite at ``q = 0``): the
    real-space kernel of a finite layer decays like ``exp(-0.739 r/h)`` (slowest at
    nu = 1/2, :data:`LAYER_DECAY_RATE`), so the default cutoff ``40 h / 0.739 =
    54 h`` leaves a tail ~``exp(-40) (cutoff/a)^2`` relative.  The work grows like
    ``(h/a)^2 (number of distinct radii) * h``; intended for h of a few spacings.

    Parameters
    ----------
    k : array_like, shape (..., 2)
        Wavevectors, 1/m, in the lattice frame.
    spacing : float
        Lattice spacing a, m.
    thickness : float
        Layer thickness h, m; must be finite (the half-space image sum diverges).
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu in (-1, 1/2].
    radius : float
        Pillar radius R, m.
    cutoff : float, optional
        Image distance cutoff, m; default ``40 h / LAYER_DECAY_RATE``.

    Returns
    -------
    ndarray, shape (..., 2, 2)
        Compliance, m/N; same quantity as :func:`lattice_kernel`.
    """
    a = _check_positive("spacing", spacing)
    h, g, nu = _common(thickness, shear_modulus, poisson)
    rad = _check_positive("radius", radius)
    if math.isinf(h):
        raise ValueError("thickness: got inf; expected a finite thickness (the image "
                         "sum of the half-space kernel diverges)")
    k = _check_vectors("k", k)
    rc = 40.0 * h / LAYER_DECAY_RATE if cutoff is None else _check_positive("cutoff",
                                                                             cutoff)
    n = int(math.floor(rc / a))
    i1, i2 = np.meshgrid(np.arange(0, n + 1), np.arange(-n, n + 1), indexing="ij")
    m = np.stack([i1.ravel(), i2.ravel()], axis=-1)
    # half plane (C(-r) = C(r), cos even): m1 > 0, or m1 = 0 and m2 > 0
    keep = ((m[:, 0] > 0) | (m[:, 1] > 0)) & (a * a * np.sum(m * m, axis=-1) <= rc * rc)
    rm = a * m[keep].astype(float)
    c = layer_real_space(rm, h, g, nu)
    c3 = np.stack([c[:, 0, 0], c[:, 0, 1], c[:, 1, 1]], axis=-1)
    shape = k.shape[:-1]
    kf = k.reshape(-1, 2)
    b = 2.0 * math.pi / a
    k_red = kf - b * np.round(kf / b)
    c_layer = punch_self_compliance(rad, g, nu) + _origin_difference(h, g, nu)
    out = np.empty((kf.shape[0], 2, 2))
    rows = max(1, _BLOCK // max(1, rm.shape[0]))
    for start in range(0, kf.shape[0], rows):
        s = 2.0 * np.cos(k_red[start:start + rows] @ rm.T) @ c3
        blk = out[start:start + rows]
        blk[:, 0, 0] = c_layer + s[:, 0]
        blk[:, 0, 1] = s[:, 1]
        blk[:, 1, 0] = s[:, 1]
        blk[:, 1, 1] = c_layer + s[:, 2]
    return out.reshape(shape + (2, 2))
