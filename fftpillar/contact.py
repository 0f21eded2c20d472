"""Pillar-pillar contact: pair search, force laws and the normal-force balance.

Conventions
-----------
SI units throughout: lengths in m, forces in N, moduli in Pa, stiffnesses in N/m,
angles in rad.  Per-site arrays are float64 of shape (N, 2), in-plane (x, y).

"Top" pillars ``i`` belong to the upper substrate (layer II), "bottom" pillars ``j``
to the lower one (layer III).  For a pair (i, j)

    rel = x_i - x_j                                             (m)

is the in-plane vector from the bottom pillar's current base position to the top
one's (minimum image in periodic cells), ``d = |rel|`` and ``n = rel / d``.  The
sliding direction is the unit vector ``e_s`` (default +y) and the sliding sense is
``s = +1`` or ``-1``.  "y" components are along ``e_s`` and "x" components across
it, along ``e_x = e_s`` rotated by -90 degrees (``e_s = (0, 1)`` gives
``e_x = (1, 0)``):

    dy = rel . e_s,   dx = rel . e_x.

Every force returned for a pair is the force ON THE TOP pillar; the bottom pillar
receives minus it (:func:`assemble`), so Newton's third law holds by construction.
A pair is active when ``d <= 2R`` (MODEL section 5).

Shear displacement of a pair (both laws, MODEL section 5):

    delta_y = s dy + sqrt(4 R^2 - dx^2)                          (m)

which is 0 at incipient contact and lies in [0, 2 sqrt(4R^2 - dx^2)] for an active
pair.  It enters the quartic law and the bending angle of the normal-force balance
(MODEL section 6): ``tan(alpha) = delta_y / (2L)`` and

    N = F (tan(alpha) - mu) / (1 + mu tan(alpha)),

with F the in-plane pair-force magnitude and 2L the gap between the substrates'
pillar surfaces, ``2L = 2 h_p - h_c`` by default.  N is not clipped: it is negative
while ``tan(alpha) < mu``.

Force laws
----------
:class:`QuarticLaw`
    The paper's empirical law (Kaur et al., Langmuir 2026): quartic fits
    P(delta) of mm-scale single-pillar-pair shear tests, interpolated in the
    height of contact h_c and rescaled to the simulation by alpha.  The fit
    coefficients are **user input**: the paper's values are not public, and this
    module deliberately ships no "paper" table.  Tests and examples use tables
    labelled as synthetic.
:class:`BeamLaw`
    Our mechanistic default (not the paper's): Timoshenko cantilevers in series,
    linear repulsion along ``n`` plus Coulomb-like friction along the tangential
    part of the sliding direction.

References
----------
Kaur, Xiao, Karnal, Hui, Jagota, "A Layer-Based Model for Frictional Sliding of
Pillar Arrays", Langmuir (2026), doi:10.1021/acs.langmuir.5c05261.
S. P. Timoshenko, J. M. Gere, *Mechanics of Materials* (cantilever compliance);
G. R. Cowper, J. Appl. Mech. 33 (1966) (shear coefficient of a circular section).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Pillars",
    "BeamLaw",
    "QuarticLaw",
    "PairForces",
    "check_law",
    "beam_compliance",
    "gap_length",
    "find_pairs",
    "pair_forces",
    "law_stiffness",
    "assemble",
    "relative_shear",
]

# Candidate bottom sites are generated for this many top pillars at a time, so the
# working arrays stay near (chunk x stencil) <= _CANDIDATES_PER_CHUNK entries.
_CANDIDATES_PER_CHUNK = 1 << 22


# --------------------------------------------------------------------- checks
def _finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: got {value!r}; expected a finite number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: got {value!r}; expected a finite number")
    return v


def _positive(name, value):
    v = _finite(name, value)
    if not v > 0:
        raise ValueError(f"{name}: got {value!r}; expected a positive finite number")
    return v


def _nonnegative(name, value):
    v = _finite(name, value)
    if not v >= 0:
        raise ValueError(f"{name}: got {value!r}; expected a non-negative finite number")
    return v


def _optional_positive(name, value):
    return None if value is None else _positive(name, value)


def _bool(name, value):
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: got {value!r}; expected True or False")
    return bool(value)


def _choice(name, value, options):
    if value not in options:
        raise ValueError(f"{name}: got {value!r}; expected one of {sorted(options)}")
    return value


def _vectors(name, value, n=None):
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or (n is not None and arr.shape[0] != n):
        want = f"({n}, 2)" if n is not None else "(P, 2)"
        raise ValueError(f"{name}: got shape {arr.shape}; expected {want}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got non-finite values; expected finite coordinates")
    return arr


def _direction(direction):
    e = np.asarray(direction, dtype=float).reshape(-1)
    norm = float(np.hypot(*e)) if e.shape == (2,) and np.all(np.isfinite(e)) else 0.0
    if not norm > 0:
        raise ValueError(f"direction: got {direction!r}; expected a finite non-zero "
                         "in-plane vector (it is normalised)")
    return e / norm


def _sense(sense):
    if sense not in (1, -1):
        raise ValueError(f"sense: got {sense!r}; expected +1 or -1")
    return int(sense)


# ----------------------------------------------------------------- parameters
@dataclass(frozen=True)
class Pillars:
    """Geometry and material of the pillars (both arrays are taken identical).

    Parameters
    ----------
    radius : float
        Pillar radius R, m (micro-scale default of the paper: 5e-6).
    height : float
        Pillar height h_p, m (paper: 16e-6).
    shear_modulus : float
        Shear modulus G of the pillar material (PDMS), Pa (paper: 0.67e6).
    poisson : float
        Poisson's ratio nu, in (-1, 0.5] (paper: 0.5).
    """

    radius: float          # R, m
    height: float          # h_p, m
    shear_modulus: float   # G, Pa
    poisson: float         # nu, dimensionless, (-1, 0.5]

    def __post_init__(self):
        for name in ("radius", "height", "shear_modulus"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        nu = _finite("poisson", self.poisson)
        if not -1.0 < nu <= 0.5:
            raise ValueError(f"poisson: got {self.poisson!r}; expected a value in "
                             "(-1, 0.5]")
        object.__setattr__(self, "poisson", nu)


@dataclass(frozen=True)
class BeamLaw:
    """Linear repulsion of two Timoshenko cantilevers, plus friction [our model].

    Each pillar is a cantilever of radius R loaded at the lever arm
    ``l = h_p - h_c / 2`` (the middle of the contact zone), with compliance

        c_p = l^3 / (3 E I) + l / (kappa_s G A),
        E = 2 G (1 + nu),  I = pi R^4 / 4,  A = pi R^2,
        kappa_s = 6 (1 + nu) / (7 + 6 nu),

    and a pair is the two cantilevers in series: ``k = 1 / (2 c_p)``.  For an
    overlap ``g = 2R - d > 0`` the force on the top pillar is

        F = k g n - mu k g t_s,   t_s = s (e_s - (e_s . n) n),

    the second term being friction along the tangential part of the sliding
    direction (continuous, zero for a head-on contact).  At ``d = 0`` exactly,
    ``n`` is taken as ``-s e_s``.  This law is a documented choice of fftpillar,
    not the paper's (MODEL section 5).

    Parameters
    ----------
    h_c : float
        Height of contact (vertical overlap of the two arrays), m; must lie in
        (0, h_p], which is checked against :class:`Pillars` by :func:`check_law`.
    mu : float, optional
        Pillar-pillar friction coefficient (paper's FE value 0.4).  Used by the
        friction force and by the normal-force balance.
    friction : bool, optional
        Include the in-plane friction force (default True).  The normal-force
        balance uses ``mu`` either way.
    lever_arm : float or None, optional
        Lever arm l, m; None for ``h_p - h_c / 2``.
    gap_length : float or None, optional
        2L of the normal-force balance, m (the whole gap, not L); None for
        ``2 h_p - h_c``.
    """

    h_c: float                        # height of contact, m, in (0, h_p]
    mu: float = 0.4                   # friction coefficient, dimensionless
    friction: bool = True             # in-plane friction force on/off
    lever_arm: float | None = None    # l, m; None -> h_p - h_c/2
    gap_length: float | None = None   # 2L, m; None -> 2 h_p - h_c

    def __post_init__(self):
        object.__setattr__(self, "h_c", _positive("h_c", self.h_c))
        object.__setattr__(self, "mu", _nonnegative("mu", self.mu))
        object.__setattr__(self, "friction", _bool("friction", self.friction))
        object.__setattr__(self, "lever_arm",
                           _optional_positive("lever_arm", self.lever_arm))
        object.__setattr__(self, "gap_length",
                           _optional_positive("gap_length", self.gap_length))


_CUTOFF_RULES = ("overlap_gt_radius", "never")
_TRANSVERSE = ("ratio", "zero")


@dataclass(frozen=True, eq=False)
class QuarticLaw:
    """The paper's empirical quartic pair law, with user-supplied coefficients.

    At the fit (mm) scale the shear force of a pillar pair is

        P(delta) = p1 delta^4 + p2 delta^3 + p3 delta^2 + p4 delta    (N, delta in mm)

    with coefficients tabulated per height of contact and interpolated linearly
    in h_c.  On the micro scale, lengths are divided by alpha and forces by
    alpha^2 (stress invariance).  With ``delta_mm = 1e3 alpha delta_y``
    (delta_y in m), the force on the top pillar is

        F_y = -s P(delta_mm) / alpha^2                  (along e_s)
        F_x = sign(dx) (P(delta_mm) / delta_mm) (1e3 alpha delta_x) / alpha^2
                                                        (along e_x, "ratio")

    with ``delta_x = 2R - |dx|`` the diametral overlap across the sliding
    direction.  P is used only on its first positive lobe: clipped to 0 where the
    fit is negative and set to 0 past the end of the first interval of delta > 0
    on which P > 0 (its first root after the hump).  F_y is switched off when
    ``delta_x > R`` (``cutoff_rule="overlap_gt_radius"``, the paper's literal
    reading; F_x is not affected) or never (``"never"``).  F_x = 0 with
    ``transverse="zero"``.  Both components vanish at incipient contact
    (delta_y = 0); note that the "ratio" F_x tends to ``sign(dx) p4 delta_x
    1e3/alpha`` as delta_y -> 0+, i.e. it switches on with a jump, a property of
    the law itself.  P / delta is evaluated as the cubic
    ``p1 delta^3 + p2 delta^2 + p3 delta + p4``, so nothing is divided by delta_y.

    The coefficient table is **user input**: the paper's fits are not public and
    no built-in table is provided.

    Parameters
    ----------
    h_c : float
        Height of contact at the simulation scale, m.  It corresponds to the
        table's ``h_c_mm = 1e3 alpha h_c`` and must lie within the table's range
        (a one-row table accepts only its own h_c).  Must also lie in (0, h_p]
        (:func:`check_law`).
    table : array_like, shape (K, 5)
        Rows ``[h_c_mm, p1, p2, p3, p4]``: h_c at the fit scale in mm (strictly
        increasing), coefficients in N/mm^4, N/mm^3, N/mm^2, N/mm.
    alpha : float, optional
        Scale factor fit scale / simulation scale (paper: 300, mm-scale pillars of
        3 mm diameter vs 10 um).  ``alpha = 1`` runs the simulation at the fit scale.
    mu : float, optional
        Pillar-pillar friction coefficient of the normal-force balance (0.4).
    cutoff_rule : {"overlap_gt_radius", "never"}, optional
        When F_y is switched off.
    transverse : {"ratio", "zero"}, optional
        The F_x rule.
    gap_length : float or None, optional
        2L of the normal-force balance, m; None for ``2 h_p - h_c``.

    Attributes
    ----------
    coefficients : ndarray, shape (4,)
        (p1, p2, p3, p4) interpolated at this h_c (mm-scale units).
    lobe : tuple of float
        (start, end) of the first positive lobe of P, mm (end may be inf).
    """

    h_c: float                           # height of contact, m (simulation scale)
    table: np.ndarray                    # (K, 5): h_c_mm, p1..p4 (N, mm)
    alpha: float = 300.0                 # fit scale / simulation scale
    mu: float = 0.4                      # friction coefficient, dimensionless
    cutoff_rule: str = "overlap_gt_radius"
    transverse: str = "ratio"
    gap_length: float | None = None      # 2L, m; None -> 2 h_p - h_c

    def __post_init__(self):
        object.__setattr__(self, "h_c", _positive("h_c", self.h_c))
        object.__setattr__(self, "alpha", _positive("alpha", self.alpha))
        object.__setattr__(self, "mu", _nonnegative("mu", self.mu))
        _choice("cutoff_rule", self.cutoff_rule, _CUTOFF_RULES)
        _choice("transverse", self.transverse, _TRANSVERSE)
        object.__setattr__(self, "gap_length",
                           _optional_positive("gap_length", self.gap_length))
        table = _check_table(self.table)
        object.__setattr__(self, "table", table)
        coef = _interpolate_coefficients(table, self.h_c, self.alpha)
        coef.setflags(write=False)
        object.__setattr__(self, "_coef", coef)
        object.__setattr__(self, "_lobe", _first_lobe(coef))

    @property
    def coefficients(self) -> np.ndarray:
        """(p1, p2, p3, p4) at this h_c, shape (4,), N/mm^4 ... N/mm."""
        return self._coef.copy()

    @property
    def lobe(self) -> tuple:
        """(start, end) of the first positive lobe of P(delta), mm."""
        return self._lobe


def _check_table(table):
    try:
        arr = np.array(table, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"table: got {table!r}; expected a numeric array of shape "
                         "(K, 5)") from None
    if arr.ndim != 2 or arr.shape[1] != 5 or arr.shape[0] < 1:
        raise ValueError(f"table: got shape {arr.shape}; expected (K, 5) with K >= 1 "
                         "rows [h_c_mm, p1, p2, p3, p4]")
    if not np.all(np.isfinite(arr)):
        raise ValueError("table: got non-finite entries; expected finite values")
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise ValueError(f"table: got h_c column {arr[:, 0].tolist()}; expected "
                         "strictly increasing h_c (no duplicates)")
    if arr[0, 0] <= 0:
        raise ValueError(f"table: got h_c = {arr[0, 0]!r} mm; expected positive h_c")
    arr.setflags(write=False)
    return arr


def _interpolate_coefficients(table, h_c, alpha):
    h_mm = 1e3 * alpha * h_c
    lo, hi = float(table[0, 0]), float(table[-1, 0])
    rtol = 1e-9  # absorbs the rounding of the m -> mm conversion
    if not (lo * (1 - rtol) <= h_mm <= hi * (1 + rtol)):
        raise ValueError(
            f"h_c: got {h_c!r} m, i.e. {h_mm!r} mm at the fit scale (alpha = {alpha}); "
            f"expected a value within the table's range [{lo}, {hi}] mm, i.e. "
            f"[{lo * 1e-3 / alpha!r}, {hi * 1e-3 / alpha!r}] m")
    h_mm = min(max(h_mm, lo), hi)
    return np.array([np.interp(h_mm, table[:, 0], table[:, k]) for k in range(1, 5)])


def _cubic(coef, x):
    """P(delta) / delta = p1 x^3 + p2 x^2 + p3 x + p4."""
    p1, p2, p3, p4 = coef
    return ((p1 * x + p2) * x + p3) * x + p4


def _quartic_slope(coef, x):
    """dP/d delta = 4 p1 x^3 + 3 p2 x^2 + 2 p3 x + p4."""
    p1, p2, p3, p4 = coef
    return ((4 * p1 * x + 3 * p2) * x + 2 * p3) * x + p4


def _positive_real_roots(poly):
    """Sorted distinct positive real roots of a polynomial (highest power first)."""
    poly = np.asarray(poly, dtype=float)
    if not np.any(poly):
        return np.empty(0)
    r = np.roots(poly)
    scale = np.maximum(1.0, np.abs(r))
    real = r.real[(np.abs(r.imag) <= 1e-7 * scale) & (r.real > 0)]
    return np.unique(real)


def _first_lobe(coef):
    """(start, end) in mm of the first interval of delta > 0 with P(delta) > 0."""
    edges = np.concatenate([[0.0], _positive_real_roots(coef), [np.inf]])
    for a, b in zip(edges[:-1], edges[1:]):
        mid = 2 * a + 1 if np.isinf(b) else 0.5 * (a + b)
        if _cubic(coef, mid) > 0:
            return (float(a), float(b))
    return (0.0, 0.0)


# ---------------------------------------------------------------- law helpers
def check_law(law, pillars: Pillars) -> None:
    """Check a force law against the pillar geometry.

    Parameters
    ----------
    law : BeamLaw or QuarticLaw
    pillars : Pillars

    Raises
    ------
    ValueError
        If ``h_c`` is not in (0, h_p], or ``law`` is not a known force law.
    """
    if type(law) not in _LAWS:
        raise ValueError(f"law: got {type(law).__name__}; expected one of "
                         f"{[t.__name__ for t in _LAWS]}")
    if not isinstance(pillars, Pillars):
        raise ValueError(f"pillars: got {type(pillars).__name__}; expected Pillars")
    if not 0 < law.h_c <= pillars.height:
        raise ValueError(f"h_c: got {law.h_c!r} m; expected a value in (0, h_p] = "
                         f"(0, {pillars.height!r}] m")


def beam_compliance(law: BeamLaw, pillars: Pillars) -> float:
    """Timoshenko cantilever compliance c_p of one pillar, m/N.

    ``c_p = l^3/(3EI) + l/(kappa_s G A)`` at the lever arm l of ``law``; the pair
    stiffness of :class:`BeamLaw` is ``1 / (2 c_p)``.
    """
    check_law(law, pillars)
    R, G, nu = pillars.radius, pillars.shear_modulus, pillars.poisson
    ell = law.lever_arm if law.lever_arm is not None else pillars.height - law.h_c / 2
    E = 2 * G * (1 + nu)
    inertia = math.pi * R**4 / 4
    area = math.pi * R**2
    kappa_s = 6 * (1 + nu) / (7 + 6 * nu)
    return ell**3 / (3 * E * inertia) + ell / (kappa_s * G * area)


def gap_length(law, pillars: Pillars) -> float:
    """2L of the normal-force balance, m: ``law.gap_length`` or ``2 h_p - h_c``."""
    check_law(law, pillars)
    return law.gap_length if law.gap_length is not None else 2 * pillars.height - law.h_c


# ----------------------------------------------------------------- pair search
def find_pairs(x_top, x_bot, bottom, cutoff: float, *, max_spread: float | None = None):
    """All (top, bottom) pillar pairs closer than ``cutoff``, in O(N).

    Candidates are taken from the bottom lattice's own indexing: for each top
    pillar at x, the lattice points within ``cutoff + D`` of ``x - s`` (s = the
    mean displacement of the bottom pillars from their reference sites, minimum
    image; D = the largest distance of one bottom pillar's displacement from s),
    mapped to sites with ``bottom.site_index``.  A rigid shift of the whole bottom
    layer therefore costs nothing; the stencil (and the time) grows like D^2.  Works for open patches
    (lattice points without a site are skipped) and periodic layers (every lattice
    point is a site; a pair reached through several images is kept once, with the
    minimum-image separation).  No all-pairs search.

    Parameters
    ----------
    x_top : array_like, shape (N, 2)
        Current base positions of the top pillars, m.
    x_bot : array_like, shape (M, 2)
        Current base positions of the bottom pillars, m; row j belongs to site j
        of ``bottom``.
    bottom : Layer
        The bottom layer (anything with ``to_lattice``, ``site_index``,
        ``minimum_image``, ``positions`` and ``spacing`` as in
        :class:`fftpillar.lattice.Layer`).
    cutoff : float
        Search radius, m (2R for the contact laws).  In periodic cells it should be
        below half the cell size, so that the minimum image is the only candidate.
    max_spread : float, optional
        Largest D accepted, m (None: no limit).  Beyond it the search raises
        ``OverflowError`` instead of building a stencil of ~(D/a)^2 points per
        pillar (a diverging solver must not hang or exhaust memory here).

    Returns
    -------
    i : ndarray of int64, shape (P,)
        Top pillar of each pair.
    j : ndarray of int64, shape (P,)
        Bottom pillar of each pair.
    rel : ndarray of float64, shape (P, 2)
        ``x_i - x_j`` (minimum image), m, with ``|rel| <= cutoff``.
        Pairs are sorted by (i, j).
    """
    cutoff = _positive("cutoff", cutoff)
    ref = np.asarray(bottom.positions, dtype=float)
    x_top = _vectors("x_top", x_top)
    x_bot = _vectors("x_bot", x_bot, ref.shape[0])
    a = float(bottom.spacing)
    n_top, n_bot = x_top.shape[0], x_bot.shape[0]
    empty = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty((0, 2)))
    if n_top == 0 or n_bot == 0:
        return empty

    disp = np.asarray(bottom.minimum_image(x_bot - ref), dtype=float)
    shift = disp.mean(axis=0)
    disp -= shift
    spread = float(np.max(np.hypot(disp[:, 0], disp[:, 1])))
    if not math.isfinite(spread) or (max_spread is not None and spread > max_spread):
        worst = int(np.nanargmax(np.where(np.isfinite(disp).all(axis=1),
                                          np.hypot(disp[:, 0], disp[:, 1]), np.inf)))
        raise OverflowError(
            f"pair search: bottom pillar {worst} is displaced {spread:.3e} m from the "
            f"layer's mean displacement, beyond max_spread {max_spread!r} m "
            f"({spread / a:.3g} spacings); the state is out of range")
    reach = (cutoff + spread) / a
    reach = reach * (1 + 1e-12) + 1e-9  # margin against rounding in to_lattice
    # Stencil of offsets o from floor(f): keep o if the unit cell [0, 1]^2 (where
    # f - floor(f) lies) comes within `reach` of o, so no lattice point within
    # `reach` of f is missed.
    w = int(math.ceil(reach))
    o1, o2 = np.meshgrid(np.arange(-w, w + 2), np.arange(-w, w + 2), indexing="ij")
    offsets = np.stack([o1.ravel(), o2.ravel()], axis=1)
    gap = np.maximum(0, np.maximum(-offsets, offsets - 1))
    offsets = offsets[np.hypot(gap[:, 0], gap[:, 1]) <= reach].astype(np.int64)

    chunk = max(1, _CANDIDATES_PER_CHUNK // len(offsets))
    keys, rels = [], []
    for start in range(0, n_top, chunk):
        xt = x_top[start:start + chunk]
        base = np.floor(np.asarray(bottom.to_lattice(xt - shift))).astype(np.int64)
        m = base[:, None, :] + offsets[None, :, :]
        jj = np.asarray(bottom.site_index(m), dtype=np.int64)
        ii, kk = np.nonzero(jj >= 0)
        jj = jj[ii, kk]
        r = np.asarray(bottom.minimum_image(xt[ii] - x_bot[jj]), dtype=float)
        keep = np.hypot(r[:, 0], r[:, 1]) <= cutoff
        keys.append((ii[keep] + start) * np.int64(n_bot) + jj[keep])
        rels.append(r[keep])
    keys = np.concatenate(keys)
    rels = np.concatenate(rels)
    # Sorts by (i, j) and drops repeats (the same site reached via two images).
    keys, first = np.unique(keys, return_index=True)
    return keys // n_bot, keys % n_bot, rels[first]


# ----------------------------------------------------------------- pair forces
@dataclass(frozen=True, eq=False)
class PairForces:
    """Per-pair results of :func:`pair_forces` (P pairs).

    Attributes
    ----------
    force : ndarray, shape (P, 2)
        In-plane force on the top pillar, N (the bottom pillar gets minus it).
    normal : ndarray, shape (P,)
        Normal force of the pair from the bending-angle balance, N (MODEL
        section 6); positive pushes the arrays apart; 0 for inactive pairs.
    delta_y : ndarray, shape (P,)
        Shear displacement ``s dy + sqrt(4R^2 - dx^2)``, m; 0 for inactive pairs.
    stiffness : ndarray, shape (P,)
        Pair stiffness estimate |dF/d delta|, N/m: k for the beam law, the slope
        of the quartic ``|dP/d delta| 1e3 / alpha``; 0 where no force acts.
    active : ndarray of bool, shape (P,)
        True where ``d <= 2R``.
    """

    force: np.ndarray
    normal: np.ndarray
    delta_y: np.ndarray
    stiffness: np.ndarray
    active: np.ndarray


def pair_forces(law, rel, pillars: Pillars, *, direction=(0.0, 1.0),
                sense: int = 1) -> PairForces:
    """Pair forces on the top pillars, normal forces and pair stiffnesses.

    Parameters
    ----------
    law : BeamLaw or QuarticLaw
        The pair force law.
    rel : array_like, shape (P, 2)
        ``x_i - x_j`` for each pair (top minus bottom, minimum image), m.
    pillars : Pillars
        Pillar geometry and material.
    direction : array_like, shape (2,), keyword-only
        Sliding direction e_s (normalised here); default +y.
    sense : {1, -1}, keyword-only
        Sliding sense s: +1 when the top array moves along +e_s.

    Returns
    -------
    PairForces
        ``force`` (P, 2) N on the top pillar, ``normal`` (P,) N, ``delta_y`` (P,) m,
        ``stiffness`` (P,) N/m, ``active`` (P,) bool.
    """
    check_law(law, pillars)
    rel = _vectors("rel", rel)
    e_s = _direction(direction)
    s = _sense(sense)
    e_x = np.array([e_s[1], -e_s[0]])
    R = pillars.radius
    dist = np.hypot(rel[:, 0], rel[:, 1])
    dx = rel @ e_x
    dy = rel @ e_s
    active = dist <= 2 * R
    delta_y = np.where(active, s * dy + np.sqrt(np.maximum(4 * R * R - dx * dx, 0.0)),
                       0.0)
    delta_y = np.maximum(delta_y, 0.0)  # rounding at incipient contact
    force, stiffness = _LAWS[type(law)](law, pillars, rel, dist, dx, delta_y, active,
                                        e_s, e_x, s)
    magnitude = np.hypot(force[:, 0], force[:, 1])
    tan_a = delta_y / gap_length(law, pillars)
    normal = magnitude * (tan_a - law.mu) / (1 + law.mu * tan_a)
    return PairForces(force=force, normal=normal, delta_y=delta_y,
                      stiffness=stiffness, active=active)


def _beam_forces(law, pillars, rel, dist, dx, delta_y, active, e_s, e_x, s):
    k = 1.0 / (2.0 * beam_compliance(law, pillars))
    safe = np.where(dist > 0, dist, 1.0)
    n = np.where((dist > 0)[:, None], rel / safe[:, None], -s * e_s)
    push = np.where(active, k * (2 * pillars.radius - dist), 0.0)
    force = push[:, None] * n
    if law.friction and law.mu > 0:
        t_s = s * (e_s - (n @ e_s)[:, None] * n)
        force = force - (law.mu * push)[:, None] * t_s
    stiffness = np.where(active, k, 0.0)
    return force, stiffness


def _quartic_forces(law, pillars, rel, dist, dx, delta_y, active, e_s, e_x, s):
    alpha, R = law.alpha, pillars.radius
    coef = law._coef
    lo, hi = law._lobe
    d_mm = 1e3 * alpha * delta_y
    ratio = _cubic(coef, d_mm)                    # P / delta, N/mm
    on = active & (d_mm > lo) & (d_mm < hi) & (ratio > 0)
    ratio = np.where(on, ratio, 0.0)
    p = ratio * d_mm                              # P(delta_mm) >= 0, N
    delta_x = 2 * R - np.abs(dx)
    f_y = -s * p / alpha**2
    if law.cutoff_rule == "overlap_gt_radius":
        f_y = np.where(delta_x > R, 0.0, f_y)
    if law.transverse == "ratio":
        f_x = np.sign(dx) * ratio * (1e3 * alpha * delta_x) / alpha**2
    else:
        f_x = np.zeros_like(f_y)
    force = f_y[:, None] * e_s + f_x[:, None] * e_x
    stiffness = np.where(on, np.abs(_quartic_slope(coef, d_mm)) * 1e3 / alpha, 0.0)
    return force, stiffness


_LAWS = {BeamLaw: _beam_forces, QuarticLaw: _quartic_forces}


def law_stiffness(law, pillars: Pillars) -> float:
    """Upper bound of the pair stiffness, N/m, for stable explicit time steps.

    Beam law: ``k (1 + mu)`` with friction, ``k`` without.  The Jacobian of the
    pair force with respect to ``rel`` has (in the basis n, t) the real
    eigenvalues ``(g b - k)/2 -+ sqrt((k + g b)^2/4 + k g mu^2 (e_s.t)^2)`` with
    ``g = P/d`` the geometric stiffness and ``b = 1 + s mu (e_s.n)``; the negative
    one, which limits explicit steps, is bounded by ``k + mu sqrt(k g)``, i.e. by
    ``k (1 + mu)`` as long as ``P/d <= k`` (overlap ``2R - d <= R``).  The positive
    one is the softening of a repulsive central force (a physical instability,
    not a step limit).  Deeper overlaps can exceed the bound.

    Quartic law: ``max |dP/d delta| 1e3 / alpha`` over
    ``[0, min(lobe end, 1e3 alpha 4R)]`` (the geometric maximum of delta_y is 4R).
    By the mean-value theorem this also bounds ``P / delta``, the slope of the
    "ratio" F_x in delta_x.

    Parameters
    ----------
    law : BeamLaw or QuarticLaw
    pillars : Pillars

    Returns
    -------
    float
        Stiffness bound, N/m.
    """
    check_law(law, pillars)
    if isinstance(law, BeamLaw):
        k = 1.0 / (2.0 * beam_compliance(law, pillars))
        return k * (1.0 + law.mu) if law.friction else k
    coef = law._coef
    lo, hi = law._lobe
    if hi <= lo:
        return 0.0
    top = min(hi, 1e3 * law.alpha * 4 * pillars.radius)
    p1, p2, p3, _ = coef
    candidates = [0.0, top]
    candidates += [r for r in _positive_real_roots([12 * p1, 6 * p2, 2 * p3]) if r < top]
    slope = max(abs(_quartic_slope(coef, x)) for x in candidates)
    return float(slope * 1e3 / law.alpha)


# -------------------------------------------------------------- per-node sums
def assemble(i, j, force, n_top: int, n_bot: int):
    """Sum pair forces onto the pillars (Newton's third law by construction).

    Parameters
    ----------
    i, j : array_like of int, shape (P,)
        Top and bottom pillar of each pair.
    force : array_like, shape (P, 2)
        Force on the top pillar of each pair, N.
    n_top, n_bot : int
        Number of top and bottom pillars.

    Returns
    -------
    F_top : ndarray, shape (n_top, 2)
        Total pair force on each top pillar, N.
    F_bot : ndarray, shape (n_bot, 2)
        Total pair force on each bottom pillar (the reactions), N.
    """
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    force = _vectors("force", force, i.shape[0])
    if j.shape != i.shape:
        raise ValueError(f"j: got shape {j.shape}; expected {i.shape} like i")
    F_top = np.stack([np.bincount(i, weights=force[:, c], minlength=n_top)
                      for c in range(2)], axis=1)
    F_bot = -np.stack([np.bincount(j, weights=force[:, c], minlength=n_bot)
                       for c in range(2)], axis=1)
    if F_top.shape[0] != n_top or F_bot.shape[0] != n_bot:
        raise ValueError("i, j: pillar index out of range for n_top, n_bot")
    return F_top, F_bot


def relative_shear(i, delta_y, active, n_top: int) -> np.ndarray:
    """Relative shear displacement of each top pillar to its partner (moire maps).

    For each top pillar, the shear displacement delta_y of its active pair with
    the largest delta_y; 0 for pillars without an active pair (MODEL section 8).

    Parameters
    ----------
    i : array_like of int, shape (P,)
        Top pillar of each pair.
    delta_y : array_like, shape (P,)
        Shear displacement of each pair, m (``PairForces.delta_y``).
    active : array_like of bool, shape (P,)
        Pairs that interact (``PairForces.active``).
    n_top : int
        Number of top pillars.

    Returns
    -------
    ndarray, shape (n_top,)
        Relative shear displacement, m.
    """
    i = np.asarray(i, dtype=np.int64)
    delta_y = np.asarray(delta_y, dtype=float)
    active = np.asarray(active, dtype=bool)
    for name, arr in (("delta_y", delta_y), ("active", active)):
        if arr.shape != i.shape:
            raise ValueError(f"{name}: got shape {arr.shape}; expected {i.shape} like i")
    out = np.full(int(n_top), -np.inf)
    np.maximum.at(out, i[active], delta_y[active])
    out[np.isinf(out)] = 0.0
    return out
