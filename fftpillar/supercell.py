"""Commensurate periodic supercells: integer algebra and the Gaussian-integer search.

A supercell of one square lattice is an integer matrix ``S`` (2 x 2, columns = cell
vectors in lattice units).  Its ``|det S|`` sites are the lattice points reduced
into the cell parallelogram.  With the Smith normal form ``L @ S @ R = diag(d1,
d2)`` (:func:`smith_normal_form`) site ``m`` goes to grid point ``(L @ m) mod (d1,
d2)``; a lattice translation is then a cyclic shift of the d1 x d2 grid
(:meth:`fftpillar.lattice.Layer.cell`, :ref:`model-substrate-tilted`).

Two lattices share one square supercell when (complex notation,
:ref:`model-geometry`) ``V = a_b w_b = a_t exp(i theta) w_t`` for Gaussian integers
``w_b``, ``w_t``; :func:`find_supercell` searches the smallest such cell for a
requested ``(theta, lam)`` within a strain tolerance, or, given ``min_sites``, the
cell of at least that many sites whose grids transform fastest
(:func:`fftpillar.fftgrid.fft_cost`); :meth:`fftpillar.lattice.Interface.periodic`
builds both layers on it.

Exact integer arithmetic (Python ints) for the Smith normal form and the reduced
bases; vectorised int64 shells for the search.  Units: the :class:`Supercell`
record is dimensionless (lengths in units of the bottom spacing a_b), angles in rad.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from ._validate import finite_array, positive
from .fftgrid import cost_floor, fft_cost, fft_cost_points

__all__ = ["DEFAULT_MAX_SITES", "DEFAULT_TOL", "SEARCH_BYTES_PER_SITE", "Supercell",
           "find_supercell", "smith_normal_form", "integer_matrix", "determinant",
           "reduced_basis", "check_integer"]

#: Default bound on n_bottom + n_top of a searched supercell [choice].
DEFAULT_MAX_SITES = 2_000_000
#: Default strain tolerance of the commensurate search [choice]: over a moire
#: period of ~170 a the misfit it implies is < 0.02 a, far below R = a/4.
DEFAULT_TOL = 1e-4

# The project's validators (fftpillar._validate).
_check_finite = finite_array
_check_positive = positive


# --------------------------------------------------------------- integer algebra
def integer_matrix(name, value):
    """2 x 2 integer matrix as nested Python ints; ValueError naming ``name``."""
    arr = np.asarray(value)
    if arr.shape != (2, 2):
        raise ValueError(f"{name}: got shape {arr.shape}; expected a 2 x 2 integer matrix")
    if arr.dtype.kind in "iub":
        return [[int(x) for x in row] for row in arr.tolist()]
    if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.rint(arr)):
        return [[int(x) for x in row] for row in arr.tolist()]
    raise ValueError(f"{name}: got {value!r}; expected a 2 x 2 matrix of integers")


def _ext_gcd(a: int, b: int):
    """Return ``(g, x, y)`` with ``x*a + y*b = g = gcd(a, b) >= 0`` (Python ints)."""
    x0, y0, x1, y1 = 1, 0, 0, 1
    while b:
        quo, rem = divmod(a, b)
        a, b = b, rem
        x0, x1 = x1, x0 - quo * x1
        y0, y1 = y1, y0 - quo * y1
    if a < 0:
        a, x0, y0 = -a, -x0, -y0
    return a, x0, y0


def _mat_mul(X, Y):
    return [[X[0][0] * Y[0][0] + X[0][1] * Y[1][0], X[0][0] * Y[0][1] + X[0][1] * Y[1][1]],
            [X[1][0] * Y[0][0] + X[1][1] * Y[1][0], X[1][0] * Y[0][1] + X[1][1] * Y[1][1]]]


def determinant(X):
    """Determinant of a 2 x 2 integer matrix given as nested lists (exact)."""
    return X[0][0] * X[1][1] - X[0][1] * X[1][0]


def smith_normal_form(S):
    """Smith normal form of a non-singular integer 2 x 2 matrix.

    Finds unimodular integer matrices ``L``, ``R`` (determinant +-1) with
    ``L @ S @ R = D = diag(d1, d2)``, ``d1, d2 > 0`` and ``d1 | d2``.  Then
    ``d1 = gcd`` of the entries of ``S`` and ``d1 * d2 = |det S|``.  The computation
    is exact integer arithmetic (Python ints; extended Euclid), no floats.

    Parameters
    ----------
    S : array_like of int, shape (2, 2)
        Integer matrix with ``det S != 0`` (integer-valued floats are accepted).

    Returns
    -------
    L, D, R : ndarray of int64, shape (2, 2)
        ``D`` is the diagonal matrix itself, so ``L @ S @ R == D`` holds exactly.

    Raises
    ------
    ValueError
        If ``S`` is not a 2 x 2 integer matrix or is singular.

    Notes
    -----
    For a supercell ``S`` (columns = cell vectors in lattice units), lattice point
    ``m`` maps to the grid point ``(L @ m) mod (d1, d2)`` of a d1 x d2 FFT grid
    (:ref:`model-substrate-tilted`).  For ``S = [[p, -q], [q, p]]``: ``d1 = gcd(p, q)``,
    ``d2 = (p**2 + q**2) / d1``.
    """
    A = integer_matrix("S", S)
    if determinant(A) == 0:
        raise ValueError(f"S: got {S!r} with det S = 0; expected a non-singular matrix")
    L = [[1, 0], [0, 1]]
    R = [[1, 0], [0, 1]]
    while True:
        a, c = A[0][0], A[1][0]
        if c != 0:                               # clear column 0 by a row operation
            if a != 0 and c % a == 0:
                U = [[1, 0], [-(c // a), 1]]
            else:                                # |A00| becomes gcd(a, c) < |a|
                g, x, y = _ext_gcd(a, c)
                U = [[x, y], [-(c // g), a // g]]
            A, L = _mat_mul(U, A), _mat_mul(U, L)
        a, b = A[0][0], A[0][1]
        if b != 0:                               # clear row 0 by a column operation
            if b % a == 0:
                V = [[1, -(b // a)], [0, 1]]
            else:                                # |A00| becomes gcd(a, b) < |a|
                g, x, y = _ext_gcd(a, b)
                V = [[x, -(b // g)], [y, a // g]]
            A, R = _mat_mul(A, V), _mat_mul(R, V)
            if A[1][0] != 0:
                continue
        if A[1][1] % A[0][0] != 0:               # enforce d1 | d2: add row 1 to row 0
            U = [[1, 1], [0, 1]]
            A, L = _mat_mul(U, A), _mat_mul(U, L)
            continue
        break
    for i in range(2):                           # positive diagonal
        if A[i][i] < 0:
            A[i] = [-x for x in A[i]]
            L[i] = [-x for x in L[i]]
    assert _mat_mul(_mat_mul(L, integer_matrix("S", S)), R) == A
    assert A[0][1] == A[1][0] == 0 and A[0][0] > 0 and A[1][1] % A[0][0] == 0
    assert abs(determinant(L)) == 1 and abs(determinant(R)) == 1
    return (np.array(L, dtype=np.int64), np.array(A, dtype=np.int64),
            np.array(R, dtype=np.int64))


def reduced_basis(B):
    """Lagrange-Gauss reduced basis of the lattice spanned by the columns of ``B``.

    ``B`` is a 2 x 2 integer matrix (nested lists); returns a basis ``(b1, b2)`` of
    the same lattice with ``|b1| <= |b2|`` and ``|b1 . b2| <= |b1|^2 / 2``.
    """
    b1 = [B[0][0], B[1][0]]
    b2 = [B[0][1], B[1][1]]

    def dot(u, v):
        return u[0] * v[0] + u[1] * v[1]

    if dot(b1, b1) > dot(b2, b2):
        b1, b2 = b2, b1
    while True:
        n1 = dot(b1, b1)
        mu = (2 * dot(b1, b2) + n1) // (2 * n1)        # nearest integer to b1.b2 / |b1|^2
        b2 = [b2[0] - mu * b1[0], b2[1] - mu * b1[1]]
        if dot(b2, b2) >= n1:
            return b1, b2
        b1, b2 = b2, b1


# ------------------------------------------------------------ commensurate cells
@dataclass(frozen=True, eq=False)
class Supercell:
    """A square supercell common to the bottom and the (rotated, strained) top lattice.

    In complex notation the cell vector is ``V = a_b w_b = a_t exp(i theta) w_t``
    with Gaussian integers ``w_b = p_b + i q_b``, ``w_t = p_t + i q_t``; the cell is
    spanned by ``V`` and ``i V`` (:ref:`model-geometry`).  Build with
    :func:`find_supercell` or :meth:`from_gaussian`.

    Attributes
    ----------
    w_bottom, w_top : tuple of int
        ``(p, q)`` of ``w_b`` and ``w_t`` (including ``repeat``).
    theta : float
        Realised misorientation ``arg(w_b / w_t)``, rad, on the branch nearest
        ``theta_requested``.
    lam : float
        Realised mismatch ``a_t / a_b = |w_b / w_t|``.
    theta_requested, lam_requested : float
        The requested values (equal to the realised ones for explicit integers).
    strain : float
        Relative mismatch ``|w_b / w_t - lam_r exp(i theta_r)| / lam_r`` of the
        requested (subscript r) lattice: the strain applied to the top lattice.
    n_bottom, n_top : int
        Sites per cell, ``|w_b|^2`` and ``|w_t|^2``.
    cell_vectors : ndarray, shape (2, 2)
        ``V`` and ``i V`` as columns, in units of the bottom spacing a_b (multiply
        by a_b for metres): ``[[p_b, -q_b], [q_b, p_b]]``.
    period : float
        Moire period ``D / a_b = lam / |1 - lam exp(i theta)|`` of the realised
        lattices (``inf`` for theta = 0, lam = 1).
    repeat : int
        Integer factor the primitive cell was multiplied by (``repeat**2`` times
        the sites).
    """

    w_bottom: tuple
    w_top: tuple
    theta: float
    lam: float
    theta_requested: float
    lam_requested: float
    strain: float
    n_bottom: int
    n_top: int
    cell_vectors: np.ndarray
    period: float
    repeat: int = 1

    @classmethod
    def from_gaussian(cls, w_bottom, w_top, *, theta_requested: float | None = None,
                      lam_requested: float | None = None, repeat: int = 1) -> "Supercell":
        """The supercell of explicit Gaussian integers.

        Parameters
        ----------
        w_bottom, w_top : pair of int
            ``(p, q)`` of ``w_b`` and ``w_t`` (non-zero).
        theta_requested, lam_requested : float, optional
            Requested misorientation (rad) and mismatch, for the strain; default the
            realised ones (strain 0).
        repeat : int, optional
            Multiply both Gaussian integers by this factor (default 1).

        Returns
        -------
        Supercell
        """
        wb = _gaussian("w_bottom", w_bottom)
        wt = _gaussian("w_top", w_top)
        repeat = check_integer("repeat", repeat, 1)
        ratio = complex(*wb) / complex(*wt)
        explicit = theta_requested is not None or lam_requested is not None
        lam = abs(ratio)
        if theta_requested is None:
            theta_requested = cmath.phase(ratio)
        theta_requested = float(_check_finite("theta_requested", theta_requested))
        lam_requested = lam if lam_requested is None else _check_positive(
            "lam_requested", lam_requested)
        z = lam_requested * cmath.exp(1j * theta_requested)
        theta = theta_requested + cmath.phase(ratio / z)
        strain = abs(ratio - z) / lam_requested if explicit else 0.0
        wb = (repeat * wb[0], repeat * wb[1])
        wt = (repeat * wt[0], repeat * wt[1])
        vectors = np.array([[wb[0], -wb[1]], [wb[1], wb[0]]], dtype=float)
        vectors.flags.writeable = False
        moire = abs(1.0 - ratio)
        period = lam / moire if moire > 0 else math.inf
        return cls(w_bottom=wb, w_top=wt, theta=float(theta), lam=float(lam),
                   theta_requested=theta_requested, lam_requested=float(lam_requested),
                   strain=float(strain), n_bottom=wb[0] ** 2 + wb[1] ** 2,
                   n_top=wt[0] ** 2 + wt[1] ** 2, cell_vectors=vectors,
                   period=float(period), repeat=repeat)

    @property
    def n_sites(self) -> int:
        """Total sites per cell, ``n_bottom + n_top``."""
        return self.n_bottom + self.n_top

    @property
    def grid_bottom(self) -> tuple:
        """Smith-normal-form FFT grid (d1, d2) of the bottom layer (its
        ``Layer.grid_shape``)."""
        return _snf_square_grid(*self.w_bottom)

    @property
    def grid_top(self) -> tuple:
        """Smith-normal-form FFT grid (d1, d2) of the top layer (its
        ``Layer.grid_shape``)."""
        return _snf_square_grid(*self.w_top)

    @property
    def fft_cost(self) -> float:
        """Modelled time, s, of one transform pair on both layers' grids
        (:func:`~fftpillar.fftgrid.fft_cost`).

        The quantity ``find_supercell(..., min_sites=N)`` minimises.
        """
        return fft_cost(self.grid_bottom) + fft_cost(self.grid_top)

    @property
    def bottom_matrix(self) -> np.ndarray:
        """Bottom cell matrix ``[[p_b, -q_b], [q_b, p_b]]`` (int, lattice units)."""
        p, q = self.w_bottom
        return np.array([[p, -q], [q, p]], dtype=np.int64)

    @property
    def top_matrix(self) -> np.ndarray:
        """Top cell matrix ``[[p_t, -q_t], [q_t, p_t]]`` (int, top lattice units)."""
        p, q = self.w_top
        return np.array([[p, -q], [q, p]], dtype=np.int64)


def _gaussian(name, w):
    arr = np.asarray(w)
    if (arr.shape != (2,) or not (arr.dtype.kind in "iu" or (
            arr.dtype.kind == "f" and np.all(arr == np.rint(arr))))):
        raise ValueError(f"{name}: got {w!r}; expected a Gaussian integer (p, q)")
    p, q = (int(x) for x in arr.tolist())
    if p == 0 and q == 0:
        raise ValueError(f"{name}: got {w!r}; expected a non-zero Gaussian integer")
    return p, q


def check_integer(name, value, minimum):
    """``int(value)`` for an integer (integer-valued numbers count, bools not)
    ``>= minimum``, else ``ValueError`` naming ``name``."""
    try:
        ok = int(value) == value and not isinstance(value, bool)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or int(value) < minimum:
        raise ValueError(f"{name}: got {value!r}; expected an integer >= {minimum}")
    return int(value)


def _isqrt(x: np.ndarray) -> np.ndarray:
    """Exact floor(sqrt(x)) of non-negative int64 values (vectorised)."""
    s = np.floor(np.sqrt(x.astype(float))).astype(np.int64)
    s -= s * s > x
    s += (s + 1) * (s + 1) <= x
    return s


def _quarter_annulus(n_lo: int, n_hi: int):
    """Gaussian integers ``p + i q`` with ``p > 0``, ``q >= 0``, ``n_lo < p^2+q^2 <= n_hi``.

    One representative of each orbit under multiplication by the units i^k.
    Returns int64 arrays ``(p, q)``.
    """
    p = np.arange(1, math.isqrt(n_hi) + 1, dtype=np.int64)
    q_hi = _isqrt(n_hi - p * p)
    rest = n_lo - p * p
    q_lo = np.where(rest < 0, 0, _isqrt(np.maximum(rest, 0)) + 1)
    counts = np.maximum(q_hi - q_lo + 1, 0)
    total = int(counts.sum())
    pp = np.repeat(p, counts)
    start = np.cumsum(counts) - counts
    q = np.arange(total, dtype=np.int64) - np.repeat(start - q_lo, counts)
    return pp, q



def _snf_square_grid(p: int, q: int) -> tuple:
    """Smith-normal-form grid (d1, d2) of the square cell ``[[p, -q], [q, p]]``.

    ``d1 = gcd(p, q)`` and ``d2 = (p^2 + q^2) / d1`` (see :func:`smith_normal_form`).
    """
    g = math.gcd(p, q)
    return (g, (p * p + q * q) // g)


#: Peak bytes of :func:`find_supercell` per site of ``max_sites / repeat**2``: 21
#: measured (tracemalloc, max_sites = 1e6 .. 1.6e7 with no cell found, ~0.7 us per
#: site); :meth:`fftpillar.config.Geometry.sizes` checks it against the memory.
SEARCH_BYTES_PER_SITE = 32


def _candidate_cells(z: complex, lam: float, n_lo: int, n_hi: int) -> tuple:
    """Candidate cells with top norms |w_t|^2 in [n_lo, n_hi), arrays of int64/float.

    For each top Gaussian integer ``w_t = p + i q`` of the quarter annulus, the
    bottom one ``w_b = pb + i qb`` is the nearest Gaussian integer to ``z w_t``
    (``z = lam e^{i theta}``).  Returns ``(p, q, pb, qb, nt, nb, total, strain)``:
    the norms ``nt = |w_t|^2``, ``nb = |w_b|^2`` (the site counts of the two
    layers' cells), ``total = nt + nb`` and the relative strain
    ``|w_b - z w_t| / (lam |w_t|)``.
    """
    p, q = _quarter_annulus(n_lo, n_hi)
    zr = z.real * p - z.imag * q
    zi = z.imag * p + z.real * q
    pb, qb = np.rint(zr).astype(np.int64), np.rint(zi).astype(np.int64)
    nt = p * p + q * q
    nb = pb * pb + qb * qb
    strain = np.hypot(pb - zr, qb - zi) / (lam * np.sqrt(nt))
    return p, q, pb, qb, nt, nb, nt + nb, strain


def find_supercell(theta: float, lam: float, *, max_sites: int = DEFAULT_MAX_SITES,
                   tol: float = DEFAULT_TOL, repeat: int = 1,
                   min_sites: int | None = None) -> Supercell:
    """Smallest (or fastest of a size) square supercell common to both lattices.

    Searches Gaussian integers ``w_t`` (one per orbit of the units, ``p > 0``,
    ``q >= 0``) by increasing ``|w_t|`` in vectorised shells, with
    ``w_b = round(lam exp(i theta) w_t)`` the nearest Gaussian integer, and returns
    the cell with the fewest sites ``n_bottom + n_top = |w_b|^2 + |w_t|^2`` among
    those with strain ``|w_b / w_t - lam exp(i theta)| / lam <= tol``; ties go to
    the smaller strain, then the smaller ``|w_t|``.  The shells stop once no larger
    ``w_t`` can give fewer sites.  Cost O(max_sites) at worst (~0.1 s for 4e6).

    With ``min_sites`` the cell returned is instead, among those with strain
    ``<= tol`` and ``min_sites <= n_bottom + n_top <= max_sites`` (after
    ``repeat``), the one whose two Smith-normal-form grids transform fastest by the
    model :func:`~fftpillar.fftgrid.fft_cost` (``Supercell.fft_cost``, the sum over
    both layers); ties go to fewer sites, then the smaller strain, then the smaller ``|w_t|``.  The
    shells start at the size ``min_sites`` and stop once no larger cell can be
    cheaper (the model's cost grows at least like ``n (FFT_C0 + kappa ln n)``, kappa
    the smallest ``w(p) / ln p``).  A user asks for a size and gets a fast cell:
    at theta = 5 deg, lam = 1.006, ``min_sites=100_000`` gives grids whose lengths
    have only small prime factors instead of the smallest cell's 37 and 41.

    Parameters
    ----------
    theta : float
        Requested misorientation of the top lattice, rad.
    lam : float
        Requested mismatch a_top / a_bottom (> 0).
    max_sites : int, optional
        Bound on the sites of the final cell, ``n_bottom + n_top`` (>= 2), after
        ``repeat``.  Default :data:`DEFAULT_MAX_SITES`.
    tol : float, optional
        Bound on the strain (> 0).  Default :data:`DEFAULT_TOL`.
    repeat : int, optional
        Multiply the cell found by this integer factor (``repeat**2`` times the
        sites; same theta, lam and strain), e.g. an n x n cell at theta = 0,
        lam = 1.  The search uses the budget ``max_sites // repeat**2``.
    min_sites : int, optional
        Lower bound on ``n_bottom + n_top`` (after ``repeat``; 2 <= min_sites <=
        max_sites): switches the ranking to the modelled transform cost (above).

    Returns
    -------
    Supercell

    Raises
    ------
    ValueError
        On invalid input (naming the parameter), or when no cell fits: the message
        names ``max_sites`` and ``tol`` (and ``min_sites``) and, without
        ``min_sites``, quotes the best (least-strained) cell within ``max_sites``.
    """
    theta = float(_check_finite("theta", theta))
    lam = _check_positive("lam", lam)
    tol = _check_positive("tol", tol)
    max_sites = check_integer("max_sites", max_sites, 2)
    repeat = check_integer("repeat", repeat, 1)
    if min_sites is not None:
        min_sites = check_integer("min_sites", min_sites, 2)
        if min_sites > max_sites:
            raise ValueError(f"min_sites: got {min_sites}; expected an integer <= "
                             f"max_sites={max_sites}")
        return _cheapest_supercell(theta, lam, min_sites=min_sites,
                                   max_sites=max_sites, tol=tol, repeat=repeat)
    budget = max_sites // repeat**2
    z = lam * cmath.exp(1j * theta)
    c = math.sqrt(0.5)                           # largest rounding distance |w_b - z w_t|
    # |w_t| = r can fit only if r^2 + (lam r - c)^2 <= budget.
    r_max = (lam * c + math.sqrt(max(lam**2 * c**2 - (1 + lam**2) * (c**2 - budget),
                                     0.0))) / (1 + lam**2)
    n_max = int(math.floor(r_max**2)) + 1
    best_fit = None                              # (total, strain, nt, p, q, pb, qb)
    best_any = None                              # least strain within the budget
    n_lo, n_hi = 0, 64
    while n_lo < n_max:
        n_hi = min(n_hi, n_max)
        p, q, pb, qb, nt, nb, total, strain = _candidate_cells(z, lam, n_lo, n_hi)
        ok = (total <= budget) & (nb > 0)
        if np.any(ok):
            idx = np.flatnonzero(ok)
            i = idx[np.lexsort((total[idx], strain[idx]))[0]]
            cand = (float(strain[i]), int(total[i]), int(p[i]), int(q[i]),
                    int(pb[i]), int(qb[i]))
            if best_any is None or cand[:2] < best_any[:2]:
                best_any = cand
            fit = idx[strain[idx] <= tol]
            if fit.size:
                i = fit[np.lexsort((nt[fit], strain[fit], total[fit]))[0]]
                cand = (int(total[i]), float(strain[i]), int(nt[i]), int(p[i]),
                        int(q[i]), int(pb[i]), int(qb[i]))
                if best_fit is None or cand[:3] < best_fit[:3]:
                    best_fit = cand
        if best_fit is not None:
            # every w_t beyond this shell has n_t > n_hi and |w_b| >= lam sqrt(n_hi) - c
            bound = n_hi + max(lam * math.sqrt(n_hi) - c, 0.0) ** 2
            if best_fit[0] <= bound:
                break
        n_lo, n_hi = n_hi, 4 * n_hi
    if best_fit is None:
        if best_any is None:
            wb1 = complex(round(z.real), round(z.imag))
            need = 1 + int(abs(wb1) ** 2)
            raise ValueError(
                f"max_sites: got {max_sites} (repeat={repeat}); no cell fits at all, the "
                f"smallest (w_top=(1, 0)) needs {need * repeat**2} sites; increase "
                "max_sites")
        strain_b, total_b, p_b, q_b, pbb, qbb = best_any
        raise ValueError(
            f"max_sites, tol: no commensurate cell with strain <= tol={tol:g} and "
            f"n_bottom + n_top <= max_sites={max_sites} (repeat={repeat}) for "
            f"theta={theta!r} rad, lam={lam!r}; best within max_sites: "
            f"w_bottom=({pbb}, {qbb}), w_top=({p_b}, {q_b}), "
            f"n_bottom={(pbb**2 + qbb**2) * repeat**2}, n_top={(p_b**2 + q_b**2) * repeat**2}"
            f", strain={strain_b:.3e}; increase max_sites or tol")
    _, _, _, p, q, pb, qb = best_fit
    return Supercell.from_gaussian((pb, qb), (p, q), theta_requested=theta,
                                   lam_requested=lam, repeat=repeat)

def _cheapest_supercell(theta, lam, *, min_sites, max_sites, tol, repeat):
    """The ``min_sites`` branch of :func:`find_supercell` (arguments validated)."""
    r2 = repeat * repeat
    lo, hi = -(-min_sites // r2), max_sites // r2       # sites before the repeat
    z = lam * cmath.exp(1j * theta)
    c = math.sqrt(0.5)                           # largest rounding distance |w_b - z w_t|

    def radius(total):
        # largest / smallest |w_t| = r with r^2 + (lam r -/+ c)^2 = total
        disc = math.sqrt(max(lam**2 * c**2 - (1 + lam**2) * (c**2 - total), 0.0))
        return (lam * c + disc) / (1 + lam**2), (-lam * c + disc) / (1 + lam**2)

    n_max = int(math.floor(radius(hi)[0] ** 2)) + 1
    n_lo = max(0, int(math.floor(max(radius(lo)[1], 0.0) ** 2)) - 1)
    # fftgrid.cost_floor(n): the lower bound of the modelled cost of any n-point grid
    best = None                                  # (cost, total, strain, nt, p, q, pb, qb)
    while n_lo < n_max:
        n_hi = min(max(int(1.25 * n_lo), n_lo + 256), n_max)
        p, q, pb, qb, nt, nb, total, strain = _candidate_cells(z, lam, n_lo, n_hi)
        idx = np.flatnonzero((total >= lo) & (total <= hi) & (nb > 0) & (strain <= tol))
        if idx.size:
            # d1 = repeat * gcd(p, q) (the Smith normal form of a square cell)
            one_b = (repeat == 1) & (np.gcd(pb[idx], qb[idx]) == 1)
            one_t = (repeat == 1) & (np.gcd(p[idx], q[idx]) == 1)
            cost = (fft_cost_points(nb[idx] * r2, one_b)
                    + fft_cost_points(nt[idx] * r2, one_t))
            k = np.lexsort((p[idx], nt[idx], strain[idx], total[idx], cost))[0]
            i = idx[k]
            cand = (float(cost[k]), int(total[i]), float(strain[i]), int(nt[i]),
                    int(p[i]), int(q[i]), int(pb[i]), int(qb[i]))
            if best is None or cand < best:
                best = cand
        if best is not None:
            # every w_t beyond this shell has n_t > n_hi and |w_b| >= lam sqrt(n_hi) - c
            nb_min = max(lam * math.sqrt(n_hi) - c, 0.0) ** 2
            if best[0] <= cost_floor(n_hi * r2) + cost_floor(nb_min * r2):
                break
        n_lo = n_hi
    if best is None:
        raise ValueError(
            f"min_sites, max_sites, tol: no commensurate cell with strain <= tol={tol:g} "
            f"and min_sites={min_sites} <= n_bottom + n_top <= max_sites={max_sites} "
            f"(repeat={repeat}) for theta={theta!r} rad, lam={lam!r}; increase "
            "max_sites or tol, or lower min_sites")
    _, _, _, _, p, q, pb, qb = best
    return Supercell.from_gaussian((pb, qb), (p, q), theta_requested=theta,
                                   lam_requested=lam, repeat=repeat)
