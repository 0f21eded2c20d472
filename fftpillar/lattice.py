"""Where the pillars are: square lattices, open patches, site -> grid maps.

Conventions
-----------
A layer is a set of sites of a square lattice of spacing ``a`` (m), rotated by
``theta`` (rad, counter-clockwise) in the x-y plane.  Site ``n`` has integer lattice
coordinates ``indices[n] = (m1, m2)`` and reference position

    positions[n] = origin + a * R(theta) @ indices[n]        (m)

Each site also has a place on a rectangular FFT grid, ``grid_index[n]`` (two
integers, ``0 <= grid_index[:, k] < grid_shape[k]``).  For an open patch the grid
is the patch's index box; for a periodic supercell it is the Smith-normal-form grid
of the cell (:ref:`model-substrate-tilted`), so that lattice translations become cyclic shifts.
The substrate operators see only this grid; they never see rotations.

Open patches are built by :meth:`Layer.patch`; periodic cells by :meth:`Layer.cell`.

Periodic supercells
-------------------
A supercell of one lattice is an integer matrix ``S`` (2 x 2, columns = cell vectors
in lattice units).  Its ``|det S|`` sites are the lattice points reduced into the cell
parallelogram.  With the Smith normal form ``L @ S @ R = diag(d1, d2)``
(:func:`smith_normal_form`) site ``m`` goes to grid point ``(L @ m) mod (d1, d2)``;
a lattice translation is then a cyclic shift of the d1 x d2 grid, and FFT bin ``j``
carries the wavevector ``k`` with ``k a = 2 pi L^T D^-1 j``
(:meth:`Layer.grid_wavevectors`).

Two lattices share one square supercell when (complex notation, :ref:`model-geometry`)
``V = a_b w_b = a_t exp(i theta) w_t`` for Gaussian integers ``w_b``, ``w_t``;
:func:`find_supercell` searches the smallest such cell for a requested
``(theta, lam)`` within a strain tolerance, or, given ``min_sites``, the cell of at
least that many sites whose grids transform fastest (:func:`fft_cost`), and
:meth:`Interface.periodic` builds both layers on it.

Units: lengths in m, angles in rad, wavevectors in rad/m; the :class:`Supercell`
record is dimensionless (lengths in units of the bottom spacing a_b).
"""

from __future__ import annotations

import cmath
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._validate import finite_array, positive

__all__ = ["DEFAULT_MAX_SITES", "DEFAULT_TOL", "Interface", "Layer", "Supercell",
           "TravelWarning", "check_travel", "fft_cost", "find_supercell", "rotation",
           "smith_normal_form", "travel_exit"]

#: Default bound on n_bottom + n_top of a searched supercell [choice].
DEFAULT_MAX_SITES = 2_000_000
#: Default strain tolerance of the commensurate search [choice]: over a moire
#: period of ~170 a the misfit it implies is < 0.02 a, far below R = a/4.
DEFAULT_TOL = 1e-4


def rotation(theta: float) -> np.ndarray:
    """Counter-clockwise rotation matrix, shape (2, 2), for an angle ``theta`` in rad."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


# The project's validators (fftpillar._validate).
_check_finite = finite_array
_check_positive = positive


# --------------------------------------------------------------- integer algebra
def _int_matrix(name, value):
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


def _det(X):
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
    A = _int_matrix("S", S)
    if _det(A) == 0:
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
    assert _mat_mul(_mat_mul(L, _int_matrix("S", S)), R) == A
    assert A[0][1] == A[1][0] == 0 and A[0][0] > 0 and A[1][1] % A[0][0] == 0
    assert abs(_det(L)) == 1 and abs(_det(R)) == 1
    return (np.array(L, dtype=np.int64), np.array(A, dtype=np.int64),
            np.array(R, dtype=np.int64))


def _gauss_reduce(B):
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


@dataclass(frozen=True, eq=False)
class Layer:
    """Sites of one pillar lattice, with their reference positions and grid map.

    Construct with :meth:`patch` (open patch) or :meth:`cell` (periodic supercell)
    rather than directly.

    Attributes
    ----------
    spacing : float
        Lattice spacing a, m.
    theta : float
        Rotation of the lattice axes, rad.
    origin : ndarray, shape (2,)
        Position of lattice index (0, 0), m.
    indices : ndarray of int, shape (N, 2)
        Integer lattice coordinates of the sites.
    grid_shape : tuple of int
        Shape (n1, n2) of the FFT grid that carries the sites.
    grid_index : ndarray of int, shape (N, 2)
        Place of each site on the grid.
    cell_matrix : ndarray of int, shape (2, 2), or None
        Periodic supercell matrix (columns are the cell vectors in lattice units);
        None for an open patch.  (:meth:`cell` is the builder; :attr:`is_periodic`
        the flag.)
    grid_matrix : ndarray of int, shape (2, 2)
        Integer matrix mapping lattice coordinates to grid coordinates: for any
        lattice vector ``m`` of the layer, ``grid = grid_matrix @ (m - m0)`` (mod
        ``grid_shape`` when periodic).  Identity for open patches.
    grid_origin : ndarray of int, shape (2,)
        ``m0`` above.
    """

    spacing: float
    theta: float
    origin: np.ndarray
    indices: np.ndarray
    grid_shape: tuple
    grid_index: np.ndarray
    cell_matrix: np.ndarray | None = None
    grid_matrix: np.ndarray = field(default_factory=lambda: np.eye(2, dtype=np.int64))
    grid_origin: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    _lookup: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
        gi = self.grid_index
        if (gi.ndim != 2 or gi.shape != self.indices.shape or gi.shape[-1] != 2
                or np.any(gi < 0) or np.any(gi >= np.asarray(self.grid_shape))):
            raise ValueError("grid_index: expected shape (N, 2) like indices, with "
                             f"0 <= grid_index[:, k] < grid_shape = {self.grid_shape}")
        lookup = np.full(self.grid_shape, -1, dtype=np.int64)
        lookup[self.grid_index[:, 0], self.grid_index[:, 1]] = np.arange(self.n_sites)
        if np.count_nonzero(lookup >= 0) != self.n_sites:
            raise ValueError("grid_index: two sites share one grid point; "
                             "expected a one-to-one site -> grid map")
        object.__setattr__(self, "_lookup", lookup)

    # ------------------------------------------------------------------ builders
    @classmethod
    def patch(cls, shape, spacing: float, theta: float = 0.0, *, center=(0.0, 0.0),
              mask=None) -> "Layer":
        """An open n1 x n2 patch of a square lattice.

        Parameters
        ----------
        shape : tuple of int
            Number of sites (n1, n2) along the first and second lattice axes.
        spacing : float
            Lattice spacing a, m.
        theta : float, optional
            Rotation of the lattice, rad, about the centre site.
        center : array_like, shape (2,), optional
            Position, m, of the centre site, index ``(floor((n1-1)/2), floor((n2-1)/2))``
            (the geometric centre of the patch when n1 and n2 are odd).
        mask : array_like of bool, shape (n1, n2), optional
            Keep only the sites where True (non-rectangular patches).

        Returns
        -------
        Layer
        """
        n1, n2 = _check_shape(shape)
        spacing = _check_positive("spacing", spacing)
        theta = float(_check_finite("theta", theta))
        center = _check_finite("center", center).reshape(2)
        if mask is None:
            mask = np.ones((n1, n2), dtype=bool)
        else:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != (n1, n2):
                raise ValueError(f"mask: got shape {mask.shape}; expected {(n1, n2)}")
        g1, g2 = np.nonzero(mask)
        if g1.size == 0:
            raise ValueError("mask: no site selected; expected a non-empty patch")
        grid_index = np.stack([g1, g2], axis=1).astype(np.int64)
        m0 = np.array([(n1 - 1) // 2, (n2 - 1) // 2], dtype=np.int64)
        indices = grid_index - m0
        return cls(spacing=spacing, theta=theta, origin=center, indices=indices,
                   grid_shape=(n1, n2), grid_index=grid_index, grid_origin=-m0)

    @classmethod
    def cell(cls, matrix, spacing: float, theta: float = 0.0, *,
             origin=(0.0, 0.0)) -> "Layer":
        """A periodic supercell of a square lattice.

        Parameters
        ----------
        matrix : array_like of int, shape (2, 2), or pair (L1, L2)
            Supercell matrix ``S`` whose columns are the cell vectors in lattice units;
            a pair means ``diag(L1, L2)`` (an L1 x L2 rectangular cell).  Must be
            non-singular; either orientation is accepted.
        spacing : float
            Lattice spacing a, m.
        theta : float, optional
            Rotation of the lattice axes, rad (about ``origin``).
        origin : array_like, shape (2,), optional
            Position of lattice index (0, 0), m.

        Returns
        -------
        Layer
            ``n_sites = |det S|`` sites: the lattice points of one cell, reduced into the
            cell parallelogram (fractional cell coordinates ``S^-1 m`` in [0, 1)),
            numbered in row-major order of their grid points.  The grid is the
            Smith-normal-form grid ``grid_shape = (d1, d2)`` of :func:`smith_normal_form`
            with ``grid_index = (L m) mod (d1, d2)``, ``grid_matrix = L``,
            ``grid_origin = 0`` and ``cell = S``; every grid point carries one site.
            Translating by a lattice vector ``t`` shifts the grid cyclically by
            ``L t``; ``site_index`` maps every integer lattice point to its site.
        """
        arr = np.asarray(matrix)
        if arr.shape == (2,):
            if not (arr.dtype.kind in "iu" or (arr.dtype.kind == "f"
                                                and np.all(arr == np.rint(arr)))):
                raise ValueError(f"matrix: got {matrix!r}; expected two integers (L1, L2)")
            arr = np.diag(arr)
        try:
            S = _int_matrix("matrix", arr)
        except ValueError:
            raise ValueError(f"matrix: got {matrix!r}; expected a 2 x 2 integer matrix "
                             "or a pair (L1, L2)") from None
        det = _det(S)
        if det == 0:
            raise ValueError(f"matrix: got {matrix!r} with det = 0; expected a "
                             "non-singular cell")
        spacing = _check_positive("spacing", spacing)
        theta = float(_check_finite("theta", theta))
        origin = _check_finite("origin", origin).reshape(2)
        L, D, _ = smith_normal_form(S)
        d1, d2 = int(D[0, 0]), int(D[1, 1])
        g1, g2 = np.meshgrid(np.arange(d1, dtype=np.int64), np.arange(d2, dtype=np.int64),
                             indexing="ij")
        grid_index = np.stack([g1.ravel(), g2.ravel()], axis=1)
        Linv = int(round(np.linalg.det(L))) * np.array([[L[1, 1], -L[0, 1]],
                                                         [-L[1, 0], L[0, 0]]], dtype=np.int64)
        m = grid_index @ Linv.T                      # L m = g exactly
        adj = np.array([[S[1][1], -S[0][1]], [-S[1][0], S[0][0]]], dtype=np.int64)
        sign = 1 if det > 0 else -1
        shift = ((m @ adj.T) * sign) // abs(det)      # floor(S^-1 m), exact
        Sm = np.array(S, dtype=np.int64)
        indices = m - shift @ Sm.T
        return cls(spacing=spacing, theta=theta, origin=origin, indices=indices,
                   grid_shape=(d1, d2), grid_index=grid_index, cell_matrix=Sm,
                   grid_matrix=L, grid_origin=np.zeros(2, dtype=np.int64))

    # ---------------------------------------------------------------- properties
    @property
    def n_sites(self) -> int:
        """Number of sites N."""
        return int(self.indices.shape[0])

    @property
    def is_periodic(self) -> bool:
        """True for a periodic supercell."""
        return self.cell_matrix is not None

    @property
    def rotation(self) -> np.ndarray:
        """Rotation matrix R(theta), shape (2, 2)."""
        return rotation(self.theta)

    @property
    def positions(self) -> np.ndarray:
        """Reference positions of the sites, shape (N, 2), m."""
        return self.origin + self.spacing * (self.indices @ self.rotation.T)

    @property
    def cell_vectors(self) -> np.ndarray | None:
        """Physical supercell vectors as columns, shape (2, 2), m (None if open)."""
        if self.cell_matrix is None:
            return None
        return self.spacing * self.rotation @ self.cell_matrix

    @property
    def area(self) -> float:
        """Area carried by the layer, m^2: N a^2 (open) or the cell area (periodic)."""
        return self.n_sites * self.spacing**2

    # ------------------------------------------------------------------- queries
    def to_lattice(self, x) -> np.ndarray:
        """Fractional lattice coordinates of points ``x`` (shape (..., 2), m)."""
        x = np.asarray(x, dtype=float)
        return ((x - self.origin) @ self.rotation) / self.spacing

    def site_index(self, m) -> np.ndarray:
        """Site number of integer lattice coordinates ``m`` (shape (..., 2)).

        Returns -1 where no site of the layer sits (outside an open patch, or masked).
        For a periodic cell every lattice point maps onto a site.
        """
        m = np.asarray(m, dtype=np.int64)
        g = (m - self.grid_origin) @ self.grid_matrix.T
        n1, n2 = self.grid_shape
        if self.is_periodic:
            return self._lookup[g[..., 0] % n1, g[..., 1] % n2]
        inside = (g[..., 0] >= 0) & (g[..., 0] < n1) & (g[..., 1] >= 0) & (g[..., 1] < n2)
        out = np.full(m.shape[:-1], -1, dtype=np.int64)
        out[inside] = self._lookup[g[..., 0][inside], g[..., 1][inside]]
        return out

    def minimum_image(self, d) -> np.ndarray:
        """Wrap separation vectors ``d`` (shape (..., 2), m) to the nearest image.

        Identity for open patches.  For periodic cells returns ``d - V n`` with the
        integer ``n`` that makes it shortest (``V`` the physical cell vectors, any
        cell shape): the fractional coordinates in a Lagrange-Gauss reduced basis
        are rounded and, unless that basis is orthogonal (where rounding is already
        exact, e.g. the square cells of :meth:`Interface.periodic`), the 3 x 3
        neighbouring images are compared.  Ties are broken arbitrarily.
        """
        d = np.asarray(d, dtype=float)
        if self.cell_matrix is None:
            return d
        if d.ndim == 1:
            return self.minimum_image(d[None])[0]
        (v00, v01, v10, v11), (w00, w01, w10, w11), shifts = self._image_basis()
        d0, d1 = d[..., 0], d[..., 1]
        n0 = np.rint(w00 * d0 + w01 * d1)
        n1 = np.rint(w10 * d0 + w11 * d1)
        x = np.empty_like(d)
        x0, x1 = x[..., 0], x[..., 1]
        np.subtract(d0, v00 * n0 + v01 * n1, out=x0)
        np.subtract(d1, v10 * n0 + v11 * n1, out=x1)
        if not shifts:
            return x
        best0, best1 = x0.copy(), x1.copy()
        best_n2 = x0 * x0 + x1 * x1
        for s0, s1 in shifts:
            c0 = x0 - s0
            c1 = x1 - s1
            n2 = c0 * c0 + c1 * c1
            closer = n2 < best_n2
            np.copyto(best0, c0, where=closer)
            np.copyto(best1, c1, where=closer)
            np.copyto(best_n2, n2, where=closer)
        x0[...] = best0
        x1[...] = best1
        return x

    def _image_basis(self):
        """Reduced cell basis of :meth:`minimum_image`, computed once per layer.

        Returns ``(V entries, V^-1 entries, shifts)``: the physical reduced basis V
        (columns, m) and its inverse in row-major order, and the 8 neighbouring
        image shifts ``i V[:, 0] + j V[:, 1]`` to compare (empty for an orthogonal
        basis, where rounding is exact).
        """
        cached = self.__dict__.get("_image_cache")
        if cached is None:
            b1, b2 = _gauss_reduce(self.cell_matrix.tolist())
            B = np.array([b1, b2], dtype=float).T                 # reduced basis
            V = self.spacing * self.rotation @ B                   # physical, m
            W = np.linalg.inv(V)
            shifts = ()
            if b1[0] * b2[0] + b1[1] * b2[1] != 0:
                shifts = tuple(tuple((i * V[:, 0] + j * V[:, 1]).tolist())
                               for i, j in ((-1, -1), (-1, 0), (-1, 1), (0, -1),
                                            (0, 1), (1, -1), (1, 0), (1, 1)))
            cached = (tuple(V.ravel().tolist()), tuple(W.ravel().tolist()), shifts)
            object.__setattr__(self, "_image_cache", cached)
        return cached

    def grid_wavevectors(self, *, half: bool = True) -> np.ndarray:
        """Wavevector of every FFT bin of a periodic layer's grid.

        Bin ``j = (j1, j2)`` of the d1 x d2 grid carries the wavevector ``k`` with
        ``k a = 2 pi L^T D^-1 j`` (``L = grid_matrix``, ``D = diag(grid_shape)``),
        so that for every site ``m`` with grid index ``g``::

            exp(i k_j . (a m)) == exp(2 pi i (j1 g1 / d1 + j2 g2 / d2)).

        Bin indices are signed on full axes (``numpy.fft.fftfreq`` order:
        ``0, 1, ..., -1``) and ``0 .. d2 // 2`` on the rfft half axis.  ``k`` is not
        reduced to the first Brillouin zone; a periodic kernel does not care.

        Parameters
        ----------
        half : bool, optional
            True (default): the ``numpy.fft.rfft2`` half grid, shape
            (d1, d2 // 2 + 1); False: the full grid, shape (d1, d2).

        Returns
        -------
        ndarray of float, shape (d1, d2', 2)
            ``k`` in rad/m, components in the lattice's own axis frame (before the
            rotation ``theta``; the substrate works in that frame).

        Raises
        ------
        ValueError
            For an open patch (its zero-padded convolution needs no wavevectors).
        """
        if not self.is_periodic:
            raise ValueError("grid_wavevectors: the layer is an open patch; "
                             "expected a periodic layer (Layer.cell)")
        d1, d2 = self.grid_shape
        j1 = _signed_bins(d1)
        j2 = np.arange(d2 // 2 + 1) if half else _signed_bins(d2)
        L = self.grid_matrix.astype(float)
        scale = 2.0 * math.pi / self.spacing
        # k_c = (2 pi / a) sum_i L[i, c] j_i / d_i
        k = (scale * (j1 / d1)[:, None, None] * L[0][None, None, :]
             + scale * (j2 / d2)[None, :, None] * L[1][None, None, :])
        return k

    def to_grid(self, values) -> np.ndarray:
        """Scatter per-site values, shape (N, ...), onto the grid (zeros elsewhere)."""
        values = np.asarray(values)
        out = np.zeros(self.grid_shape + values.shape[1:], dtype=values.dtype)
        out[self.grid_index[:, 0], self.grid_index[:, 1]] = values
        return out

    def from_grid(self, grid) -> np.ndarray:
        """Gather per-site values, shape (N, ...), from a grid array."""
        return grid[self.grid_index[:, 0], self.grid_index[:, 1]]


def _signed_bins(n: int) -> np.ndarray:
    """Integer FFT bin indices in ``numpy.fft.fftfreq`` order: 0, 1, ..., -1."""
    j = np.arange(n)
    j[j >= (n + 1) // 2] -= n
    return j


def _check_shape(shape):
    try:
        n1, n2 = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape: got {shape!r}; expected two positive integers") from None
    if n1 < 1 or n2 < 1 or (n1, n2) != tuple(shape):
        raise ValueError(f"shape: got {shape!r}; expected two positive integers "
                         "(an empty patch has no pillars)")
    return n1, n2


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
        repeat = _check_int("repeat", repeat, 1)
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
        """Smith-normal-form FFT grid (d1, d2) of the bottom layer (``Layer.grid_shape``)."""
        return _snf_square_grid(*self.w_bottom)

    @property
    def grid_top(self) -> tuple:
        """Smith-normal-form FFT grid (d1, d2) of the top layer (``Layer.grid_shape``)."""
        return _snf_square_grid(*self.w_top)

    @property
    def fft_cost(self) -> float:
        """Modelled time, s, of one transform pair on both layers' grids (:func:`fft_cost`).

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


def _check_int(name, value, minimum):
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


# ------------------------------------------------------------ FFT cost model
#: Modelled cost of one batched rfft2 + irfft2 of both components (the transform
#: pair of one substrate application), per grid point: ``FFT_C0`` plus, for every
#: prime factor p of the number of grid points (with multiplicity), ``w(p)``:
#: ``FFT_PRIME_WEIGHTS[p]`` for the primes FFTW has fast codelets for, else
#: ``min(FFT_LARGE_PRIME_SLOPE * p, FFT_LARGE_PRIME_CAP)`` (generic O(p) butterflies
#: up to p ~ 53, a plateau of FFTW's other algorithms beyond) up to p = 127, and
#: ``FFT_HUGE_PRIME_WEIGHT`` above (Rader-type transforms, measured between 37 and
#: 660 ns per point for lengths with a prime factor 1009 .. 63713, the worst the odd
#: prime lengths themselves: a deliberately heavy weight).  On a single-row grid
#: (d1 = 1) of odd length the weights of the primes above 13 are multiplied by
#: ``FFT_ODD_ROW_FACTOR`` (the odd real-to-complex transforms of such lengths were
#: measured 1.9 - 3.7 times slower than the model without it, e.g. 57889 = 13 61 73,
#: while even lengths and multi-row grids, e.g. (17, 3485), follow it to ~10 %).
#: Seconds per point,
#: one thread, ``FFTW_MEASURE`` [measured on the 2-core development machine by
#: benchmarks/bench_fftcost.py (benchmarks/results/fftcost.json; 9 % rms error over
#: 71 grids); the model only ranks cells, so a machine that differs by tens of per
#: cent picks the same or an equally fast cell].
FFT_C0 = 0.0
FFT_PRIME_WEIGHTS = {2: 0.374e-9, 3: 1.026e-9, 5: 1.772e-9, 7: 1.960e-9, 11: 3.351e-9,
                     13: 2.699e-9}
FFT_LARGE_PRIME_SLOPE = 0.521e-9
FFT_LARGE_PRIME_CAP = 32.1e-9
FFT_HUGE_PRIME_WEIGHT = 150e-9
FFT_ODD_ROW_FACTOR = 3.0


def _prime_weight(p: int) -> float:
    """``w(p)`` of the FFT cost model, s per grid point (see :data:`FFT_PRIME_WEIGHTS`)."""
    if p in FFT_PRIME_WEIGHTS:
        return FFT_PRIME_WEIGHTS[p]
    if p > 127:
        return FFT_HUGE_PRIME_WEIGHT
    return min(FFT_LARGE_PRIME_SLOPE * p, FFT_LARGE_PRIME_CAP)


def _prime_factors(n: int) -> list:
    """Prime factors of a positive integer, with multiplicity, ascending."""
    out, p = [], 2
    while p * p <= n:
        while n % p == 0:
            out.append(p)
            n //= p
        p += 1 if p == 2 else 2
    if n > 1:
        out.append(n)
    return out


def fft_cost(grid_shape) -> float:
    """Modelled time, s, of one batched rfft2 + irfft2 of both components of a grid.

    ``d1 d2 (FFT_C0 + sum_p w(p))`` over the prime factors p of ``d1 d2`` (see
    :data:`FFT_PRIME_WEIGHTS`; weights of primes above 13 times
    ``FFT_ODD_ROW_FACTOR`` when ``d1 = 1`` and ``d2`` is odd): the transform pair of one substrate application on a
    periodic layer's Smith-normal-form grid, one thread.  Smooth lengths (factors 2,
    3, 5) cost 6 - 10 ns per point on the development machine; a factor 41 or 101
    adds 20 - 30 ns.

    Parameters
    ----------
    grid_shape : tuple of int
        ``(d1, d2)``, positive.

    Returns
    -------
    float
        s (a model, calibrated by benchmarks/bench_fftcost.py; use it to rank grids).
    """
    d1, d2 = _check_shape(grid_shape)
    n = d1 * d2
    odd_row = FFT_ODD_ROW_FACTOR if d1 == 1 and d2 % 2 == 1 else 1.0
    return n * (FFT_C0 + sum(_prime_weight(p) * (odd_row if p > 13 else 1.0)
                             for p in _prime_factors(n)))


def _fft_cost_points(n: np.ndarray, single_row) -> np.ndarray:
    """:func:`fft_cost` of grids of ``n`` points (int64 array, n >= 1), vectorised.

    ``single_row`` (bool array like ``n``) marks the grids with ``d1 = 1``; besides
    that the model depends on the grid only through ``d1 d2``.  Trial division by
    the primes up to ``sqrt(max n)``; the cofactor left (1 or a prime) is weighed
    by :func:`_prime_weight` (memoised per distinct value).
    """
    n = np.asarray(n, dtype=np.int64)
    rest = n.copy()
    per_point = np.full(n.shape, FFT_C0)
    large = np.zeros(n.shape)                    # weights of the primes above 13
    limit = math.isqrt(int(n.max())) if n.size else 1
    sieve = np.ones(limit + 1, dtype=bool)
    sieve[:2] = False
    for k in range(2, math.isqrt(limit) + 1):
        if sieve[k]:
            sieve[k * k::k] = False
    for p in np.flatnonzero(sieve):
        p = int(p)
        w = _prime_weight(p)
        acc = large if p > 13 else per_point
        hit = rest % p == 0
        while np.any(hit):
            acc[hit] += w
            rest[hit] //= p
            hit = rest % p == 0
    big = rest > 1
    if np.any(big):
        vals, inv = np.unique(rest[big], return_inverse=True)
        weights = np.array([_prime_weight(int(v)) for v in vals])[inv]
        small = vals[inv] <= 13
        per_point[big] += np.where(small, weights, 0.0)
        large[big] += np.where(small, 0.0, weights)
    odd_row = np.asarray(single_row, dtype=bool) & (n % 2 == 1)
    return n * (per_point + np.where(odd_row, FFT_ODD_ROW_FACTOR, 1.0) * large)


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
    model :func:`fft_cost` (``Supercell.fft_cost``, the sum over both layers); ties
    go to fewer sites, then the smaller strain, then the smaller ``|w_t|``.  The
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
    max_sites = _check_int("max_sites", max_sites, 2)
    repeat = _check_int("repeat", repeat, 1)
    if min_sites is not None:
        min_sites = _check_int("min_sites", min_sites, 2)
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
    # lower bound of the modelled cost per point of any n-point grid: every prime
    # factor p costs w(p) >= kappa ln p and the factors' logs sum to ln n
    kappa = min(_prime_weight(p) / math.log(p) for p in _prime_factors_upto(1000))

    def cost_floor(n):
        return n * (FFT_C0 + kappa * math.log(max(n, 1)))

    best = None                                  # (cost, total, strain, nt, p, q, pb, qb)
    while n_lo < n_max:
        n_hi = min(max(int(1.25 * n_lo), n_lo + 256), n_max)
        p, q, pb, qb, nt, nb, total, strain = _candidate_cells(z, lam, n_lo, n_hi)
        idx = np.flatnonzero((total >= lo) & (total <= hi) & (nb > 0) & (strain <= tol))
        if idx.size:
            # d1 = repeat * gcd(p, q) (the Smith normal form of a square cell)
            one_b = (repeat == 1) & (np.gcd(pb[idx], qb[idx]) == 1)
            one_t = (repeat == 1) & (np.gcd(p[idx], q[idx]) == 1)
            cost = (_fft_cost_points(nb[idx] * r2, one_b)
                    + _fft_cost_points(nt[idx] * r2, one_t))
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


def _prime_factors_upto(n: int) -> list:
    """The primes <= n, ascending."""
    return [k for k in range(2, n + 1) if _prime_factors(k) == [k]]


@dataclass(frozen=True, eq=False)
class Interface:
    """Two pillar lattices facing each other: the geometry of a sliding interface.

    The top lattice (upper substrate, layer II) slides over the bottom lattice
    (lower substrate, layer III) along ``direction``.  Construct with
    :meth:`open` (finite patches, the paper's set-up) or :meth:`periodic` (one
    common periodic supercell).

    Attributes
    ----------
    top, bottom : Layer
        The two lattices (reference positions at zero drive).
    radius : float
        Pillar radius R, m.
    height : float
        Pillar height h_p, m.
    direction : ndarray, shape (2,)
        Unit sliding direction e_s.
    theta : float
        Realised misorientation of the top lattice, rad.
    lam : float
        Realised mismatch a_top / a_bottom.
    offset : ndarray, shape (2,)
        Registry offset of the top lattice's centre site (open) or index-(0, 0)
        site (periodic) from the bottom's, m.
    supercell : Supercell or None
        The common supercell of a periodic interface; None for open patches.
    """

    top: Layer
    bottom: Layer
    radius: float
    height: float
    direction: np.ndarray
    theta: float
    lam: float
    offset: np.ndarray
    supercell: Supercell | None = None

    def __post_init__(self):
        _check_positive("radius", self.radius)
        _check_positive("height", self.height)
        _check_finite("theta", self.theta)
        _check_positive("lam", self.lam)
        _check_pair("offset", self.offset)
        if not abs(float(np.hypot(*_check_pair("direction", self.direction))) - 1.0) <= 1e-12:
            raise ValueError(f"direction: got {self.direction!r}; expected a unit vector "
                             "(the builders normalise it)")
        for name, layer in (("top", self.top), ("bottom", self.bottom)):
            if not self.radius < layer.spacing / 2:
                raise ValueError(
                    f"radius: got {self.radius!r} m with a {name} spacing of "
                    f"{layer.spacing!r} m; expected R < a/2 (pillars of one lattice "
                    "must not overlap)")
        if self.top.is_periodic != self.bottom.is_periodic:
            raise ValueError("top, bottom: expected both layers open or both periodic")
        if self.is_periodic:
            vt, vb = self.top.cell_vectors, self.bottom.cell_vectors
            # both are a few float products of O(1) numbers: agreement to ~1e-15
            # relative is expected; 1e-12 leaves room without hiding a wrong cell.
            if not np.max(np.abs(vt - vb)) <= 1e-12 * np.max(np.abs(vb)):
                raise ValueError(
                    "top, bottom: the physical cell vectors differ (top "
                    f"{vt.tolist()} m, bottom {vb.tolist()} m); expected one common "
                    "supercell to ~1e-12 relative")

    @property
    def is_periodic(self) -> bool:
        """True when both lattices are periodic in one common supercell."""
        return self.top.is_periodic

    @property
    def area(self) -> float:
        """Nominal contact area, m^2, that stresses are divided by.

        Periodic: the cell area.  Open: the smaller of the two patch areas,
        ``min(N a_t^2, M a_b^2)`` -- the paper's ``A_top = N a_t^2`` whenever the
        top patch is the smaller one (its set-up), and the bottom sample's area when
        a larger top sample slides over it (the experiment's set-up, where forces are
        divided by the 16 mm^2 of the smaller sample).
        """
        if self.is_periodic:
            return self.top.area
        return min(self.top.area, self.bottom.area)

    @classmethod
    def open(cls, top_shape, bottom_shape, spacing: float, *, radius: float,
             height: float, theta: float = 0.0, lam: float = 1.0, offset=None,
             direction=(0.0, 1.0), top_mask=None, bottom_mask=None) -> "Interface":
        """Open patches: an n1 x n2 top patch over a (larger) bottom patch.

        Parameters
        ----------
        top_shape, bottom_shape : tuple of int
            Sites (n1, n2) of the top and bottom patches.
        spacing : float
            Bottom lattice spacing a_b, m.  The top spacing is ``lam * spacing``.
        radius : float
            Pillar radius R, m (must be < a/2 on both lattices).
        height : float
            Pillar height h_p, m.
        theta : float, optional
            Misorientation of the top lattice, rad, about its centre site.
        lam : float, optional
            Lattice mismatch a_top / a_bottom.
        offset : array_like, shape (2,), optional
            Position of the top centre site relative to the bottom centre site, m.
            Default (a_b/2, a_b/2): at theta = 0, lam = 1 every top pillar sits at
            a bottom cell centre (interdigitated).
        direction : array_like, shape (2,), optional
            Sliding direction e_s (normalised here); default +y.
        top_mask, bottom_mask : array_like of bool, optional
            Site masks for non-rectangular patches (see :meth:`Layer.patch`).

        Returns
        -------
        Interface
        """
        spacing = _check_positive("spacing", spacing)
        lam = _check_positive("lam", lam)
        if offset is None:
            offset = (spacing / 2, spacing / 2)
        offset = _check_pair("offset", offset)
        direction = _unit("direction", direction)
        bottom = Layer.patch(bottom_shape, spacing, 0.0, mask=bottom_mask)
        top = Layer.patch(top_shape, lam * spacing, theta, center=offset, mask=top_mask)
        _warn_angle(theta)
        return cls(top=top, bottom=bottom, radius=_check_positive("radius", radius),
                   height=_check_positive("height", height),
                   direction=direction, theta=float(theta), lam=lam, offset=offset)

    @classmethod
    def periodic(cls, spacing: float, *, radius: float, height: float,
                 theta: float | None = None, lam: float | None = None,
                 max_sites: int = DEFAULT_MAX_SITES, tol: float = DEFAULT_TOL,
                 repeat: int = 1, offset=None, direction=(0.0, 1.0),
                 supercell=None, min_sites: int | None = None) -> "Interface":
        """Both lattices periodic in one common square supercell.

        The bottom lattice is axis-aligned with spacing a_b = ``spacing`` and index
        (0, 0) at the origin.  The top lattice has the realised spacing
        ``a_t = lam_realised * a_b``, rotation ``theta_realised`` and index (0, 0) at
        ``offset`` (in a periodic cell the rotation centre is only a choice of
        offset).  The cell is found by :func:`find_supercell` unless ``supercell``
        is given; the tiny strain it implies is applied to the top lattice.

        Parameters
        ----------
        spacing : float
            Bottom lattice spacing a_b, m.
        radius : float
            Pillar radius R, m (must be < a/2 on both lattices).
        height : float
            Pillar height h_p, m.
        theta : float, optional
            Requested misorientation, rad.  Default 0, or, with ``supercell``, that
            cell's own value.
        lam : float, optional
            Requested mismatch a_top / a_bottom.  Default 1, or, with ``supercell``,
            that cell's own value.
        max_sites, tol, repeat : optional
            Passed to :func:`find_supercell`; ``repeat`` also multiplies an
            explicit ``supercell``.  ``tol`` also bounds the strain of an explicit
            ``supercell`` relative to ``theta``, ``lam`` when those are given.
        offset : array_like, shape (2,), optional
            Position of the top index-(0, 0) site, m.  Default (a_b/2, a_b/2): at
            theta = 0, lam = 1 every top pillar sits at a bottom cell centre.
        direction : array_like, shape (2,), optional
            Sliding direction e_s (normalised here); default +y.
        supercell : Supercell or pair of Gaussian integers, optional
            Skip the search: a :class:`Supercell`, or ``(w_bottom, w_top)`` as
            ``((p_b, q_b), (p_t, q_t))``.
        min_sites : int, optional
            Ask for a size: the cell with at least ``min_sites`` sites (and at most
            ``max_sites``), strain within ``tol``, whose grids transform fastest
            (:func:`find_supercell`; the choice is in ``supercell.grid_bottom``,
            ``grid_top`` and ``fft_cost``).  Not with ``supercell``.

        Returns
        -------
        Interface
            With the realised ``theta``, ``lam`` and the ``supercell`` record.
        """
        spacing = _check_positive("spacing", spacing)
        repeat = _check_int("repeat", repeat, 1)
        if theta is not None:
            _warn_angle(float(_check_finite("theta", theta)))
        if supercell is None:
            sc = find_supercell(0.0 if theta is None else theta,
                                1.0 if lam is None else lam,
                                max_sites=max_sites, tol=tol, repeat=repeat,
                                min_sites=min_sites)
        elif min_sites is not None:
            raise ValueError(f"min_sites: got {min_sites!r} with an explicit supercell; "
                             "expected one of the two (min_sites selects a cell)")
        else:
            if isinstance(supercell, Supercell):
                r0 = supercell.repeat
                wb = tuple(w // r0 for w in supercell.w_bottom)
                wt = tuple(w // r0 for w in supercell.w_top)
                theta_r, lam_r, r = supercell.theta_requested, supercell.lam_requested, r0
            else:
                try:
                    wb, wt = supercell
                except (TypeError, ValueError):
                    raise ValueError(f"supercell: got {supercell!r}; expected a "
                                     "Supercell or (w_bottom, w_top)") from None
                theta_r, lam_r, r = None, None, 1
            if theta is not None:
                theta_r = theta
            if lam is not None:
                lam_r = lam
            sc = Supercell.from_gaussian(wb, wt, theta_requested=theta_r,
                                         lam_requested=lam_r, repeat=r * repeat)
            tol = _check_positive("tol", tol)
            if (theta is not None or lam is not None) and not sc.strain <= tol:
                raise ValueError(
                    f"supercell: its strain {sc.strain:.3e} relative to theta={theta!r}"
                    f", lam={lam!r} exceeds tol={tol:g}; expected a matching cell")
        if offset is None:
            offset = (spacing / 2, spacing / 2)
        offset = _check_pair("offset", offset)
        direction = _unit("direction", direction)
        bottom = Layer.cell(sc.bottom_matrix, spacing, 0.0)
        top = Layer.cell(sc.top_matrix, sc.lam * spacing, sc.theta, origin=offset)
        return cls(top=top, bottom=bottom, radius=_check_positive("radius", radius),
                   height=_check_positive("height", height), direction=direction,
                   theta=sc.theta, lam=sc.lam, offset=offset, supercell=sc)



def _check_pair(name, value):
    arr = _check_finite(name, value)
    if arr.shape != (2,):
        raise ValueError(f"{name}: got {value!r} (shape {arr.shape}); expected two "
                         "finite numbers (x, y)")
    return arr


def _unit(name, vector):
    v = _check_pair(name, vector)
    norm = float(np.hypot(*v))
    if norm == 0.0:
        raise ValueError(f"{name}: got {vector!r}; expected a non-zero vector")
    return v / norm


class AngleWarning(UserWarning):
    """An angle in radians larger than pi/4: perhaps degrees given as radians."""


def _warn_angle(theta) -> None:
    """Square lattices repeat every 90 degrees: |theta| > pi/4 rad is unusual."""
    theta = float(theta)
    if abs(theta) > math.pi / 4:
        warnings.warn(f"theta: got {theta!r} rad = {math.degrees(theta):.6g} degrees; "
                      "theta is in radians (is it degrees?)", AngleWarning, stacklevel=3)


# ------------------------------------------------------------ travel check
class TravelWarning(UserWarning):
    """The top patch leaves the bottom patch's footprint during a requested slide.

    Issued by :func:`check_travel` before a slide starts (open patches only).
    """


def _footprint_box(bottom):
    """(lo, hi) lattice-coordinate box of an unmasked rectangular bottom patch, or None."""
    n1, n2 = bottom.grid_shape
    if bottom.is_periodic or bottom.n_sites != n1 * n2:
        return None
    lo = bottom.indices.min(axis=0) - 0.5
    hi = bottom.indices.max(axis=0) + 0.5
    return lo, hi


def _smaller_first(interface):
    """(name, smaller, larger, sign) of an open interface's two patches.

    ``name`` is ``"top"`` or ``"bottom"``: which layer ``smaller`` is; ``smaller``
    is the patch that must stay covered, ``larger`` the one covering it, and
    ``sign`` the sign of the smaller patch's motion relative to the larger one
    along e_s (+1: the top, being the smaller, moves forward)."""
    if interface.top.area <= interface.bottom.area:
        return "top", interface.top, interface.bottom, 1.0
    return "bottom", interface.bottom, interface.top, -1.0


def travel_exit(interface, drive_values):
    """The first drive value at which the smaller patch leaves the larger one's footprint.

    The paper's set-up has the smaller top patch sliding over a larger bottom one:
    then a top pillar is over the bottom patch while the bottom lattice point nearest
    to its (unrelaxed) base, ``X_i + Y e_s``, carries a site of the bottom patch: the
    footprint is the union of the a_b x a_b cells centred on the bottom sites (for
    an unmasked patch, its index box widened by a_b / 2 on every side; points on
    the edge, to 1e-9 a_b, count as inside).  When the top patch is the larger one
    (a big top sample over a small bottom sample, as in the experiments) the roles
    swap: every bottom pillar must stay under the top patch, which moves by
    ``Y e_s`` relative to it.  Beyond the footprint a pillar has fewer partners
    than in the bulk and the finite patches no longer stand for the interface.
    Periodic interfaces never leave (returns None).

    Parameters
    ----------
    interface : Interface
    drive_values : array_like, shape (K,)
        Drive Y of every increment, m (``Drive.values(a_b)``); increment ``k`` is
        ``drive_values[k]``.

    Returns
    -------
    tuple (increment, pillar) of int, or None
        The first increment with a pillar of the smaller patch (by area, see
        :attr:`Interface.area`) outside, and that pillar (the first one outside,
        in that patch's site order); None if every pillar stays covered at every
        drive value.

    Notes
    -----
    Cost O(N + K) for an unmasked covering patch (each pillar's inside interval
    of Y is intersected analytically); otherwise O(N) per drive value until
    the first exit, in chunks.
    """
    ys = _check_finite("drive_values", drive_values).reshape(-1)
    if interface.is_periodic or ys.size == 0:
        return None
    _, moving, bottom, sign = _smaller_first(interface)
    # "bottom" is the covering patch, "moving" the one that must stay over it
    f0 = bottom.to_lattice(moving.positions)                          # (N, 2)
    d = sign * (np.asarray(interface.direction, float) @ bottom.rotation) / bottom.spacing
    eps = 1e-9
    box = _footprint_box(bottom)
    if box is not None:
        lo, hi = box[0] - eps, box[1] + eps
        y_lo = np.full(f0.shape[0], -np.inf)
        y_hi = np.full(f0.shape[0], np.inf)
        inside_always = np.ones(f0.shape[0], bool)
        for c in range(2):
            if d[c] == 0.0:
                inside_always &= (f0[:, c] >= lo[c]) & (f0[:, c] <= hi[c])
                continue
            a = (lo[c] - f0[:, c]) / d[c]
            b = (hi[c] - f0[:, c]) / d[c]
            y_lo = np.maximum(y_lo, np.minimum(a, b))
            y_hi = np.minimum(y_hi, np.maximum(a, b))
        # a pillar outside for every Y (off the footprint across the sliding
        # direction) leaves at the first increment
        y_lo = np.where(inside_always, y_lo, np.inf)
        y_hi = np.where(inside_always, y_hi, -np.inf)
        A, B = float(y_lo.max()), float(y_hi.min())
        out = np.flatnonzero((ys < A) | (ys > B))
        if out.size == 0:
            return None
        k = int(out[0])
        y = ys[k]
        bad = np.flatnonzero((y < y_lo) | (y > y_hi))
        return k, int(bad[0])
    chunk = max(1, (1 << 22) // max(1, f0.shape[0]))
    for start in range(0, ys.size, chunk):
        yk = ys[start:start + chunk]
        m = np.rint(f0[None, :, :] + yk[:, None, None] * d).astype(np.int64)
        outside = bottom.site_index(m) < 0                             # (k, N)
        rows = np.flatnonzero(outside.any(axis=1))
        if rows.size:
            k = int(rows[0])
            return start + k, int(np.flatnonzero(outside[k])[0])
    return None


def check_travel(interface, drive_values):
    """Warn (:class:`TravelWarning`) when the smaller patch leaves the larger one.

    Call it before a slide starts: the warning names the first increment, its
    drive value and the pillar (see :func:`travel_exit`).  Open patches only
    (periodic interfaces never warn).  The slide itself is not changed.

    Parameters
    ----------
    interface : Interface
    drive_values : array_like, shape (K,)
        Drive Y of every increment, m.

    Returns
    -------
    tuple (increment, pillar) or None
        As :func:`travel_exit`.
    """
    hit = travel_exit(interface, drive_values)
    if hit is not None:
        k, i = hit
        name, moving, _, _ = _smaller_first(interface)
        other = "bottom" if name == "top" else "top"
        ys = np.asarray(drive_values, dtype=float).reshape(-1)
        where = "already at the start, increment 0" if k == 0 else f"at increment {k}"
        warnings.warn(
            f"travel: {name} pillar {i} (of {moving.n_sites}) leaves the {other} "
            f"patch's footprint {where} (drive Y = {ys[k]:.6g} m of "
            f"{ys[0]:.6g} .. {ys[-1]:.6g} m); from there on it has fewer partners "
            f"than in the bulk: enlarge {other}_shape, move the offset or shorten the "
            "travel", TravelWarning, stacklevel=2)
    return hit


# ------------------------------------------------------------------ FFT grid rule
def open_padded_shape(grid_shape) -> tuple:
    """Padded FFT grid of an open patch: even FFTW-friendly sizes ``M_i >= 2 N_i - 1``.

    The rule that places an open patch's index box ``(N1, N2)`` on the grid of its
    zero-padded linear convolution (the FFT substrate, and the memory estimate that
    precedes it): ``scipy.fft.next_fast_len(2 N_i - 1, real=True)`` (5-smooth),
    raised to the next such even number if odd (odd sizes ran ~3x slower per point,
    :ref:`model-relaxation`).

    Parameters
    ----------
    grid_shape : tuple of int
        The patch's index box (N1, N2).

    Returns
    -------
    tuple of int
        (M1, M2).
    """
    import scipy.fft  # third-party only: lattice imports no other fftpillar module

    out = []
    for n in grid_shape:
        m = scipy.fft.next_fast_len(2 * int(n) - 1, real=True)
        while m % 2:
            m = scipy.fft.next_fast_len(m + 1, real=True)
        out.append(int(m))
    return tuple(out)


__all__ += ["open_padded_shape"]
