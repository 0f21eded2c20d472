"""Where the pillars are: square lattices, open patches, periodic cells, interfaces.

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

Open patches are built by :meth:`Layer.patch`; periodic cells by :meth:`Layer.cell`;
two facing lattices by :meth:`Interface.open` and :meth:`Interface.periodic`.  The
travel check (:func:`check_travel`) says when an open patch leaves the other.

The pieces that are not geometry live apart: the integer algebra and the
commensurate search in :mod:`fftpillar.supercell` (:func:`smith_normal_form`,
:class:`Supercell`, :func:`find_supercell`), the FFT cost model and the padding
rule in :mod:`fftpillar.fftgrid` (:func:`fft_cost`, :func:`open_padded_shape`).
Their public names are re-exported here, where the documentation has taught them.

Units: lengths in m, angles in rad, wavevectors in rad/m.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._memory import check_memory
from ._validate import finite_array, positive
from .fftgrid import (FFT_C0, FFT_HUGE_PRIME_WEIGHT, FFT_LARGE_PRIME_CAP,
                      FFT_LARGE_PRIME_SLOPE, FFT_ODD_ROW_FACTOR, FFT_PRIME_WEIGHTS,
                      check_shape, fft_cost, open_padded_shape)
from .supercell import (DEFAULT_MAX_SITES, DEFAULT_TOL, SEARCH_BYTES_PER_SITE, Supercell,
                        check_integer, determinant, find_supercell, integer_matrix,
                        reduced_basis, smith_normal_form)

__all__ = ["DEFAULT_MAX_SITES", "DEFAULT_TOL", "Interface", "Layer", "Supercell",
           "TravelWarning", "AngleWarning", "check_travel", "fft_cost", "find_supercell",
           "rotation", "smith_normal_form", "travel_exit", "open_padded_shape"]

#: Peak bytes per site of building an open patch (:meth:`Layer.patch`: the mask,
#: the nonzero indices, grid and lattice indices, positions): 72 measured with
#: tracemalloc on 10^6 sites, with a margin.
PATCH_BYTES_PER_SITE = 96
#: Patches from this many sites on are checked against the available memory first.
_CHECKED_SITES = 1_000_000

# Re-exported from fftpillar.fftgrid and fftpillar.supercell (names the docs teach
# as lattice.X); new code imports them from their modules.
_REEXPORTED = (FFT_C0, FFT_HUGE_PRIME_WEIGHT, FFT_LARGE_PRIME_CAP, FFT_LARGE_PRIME_SLOPE,
               FFT_ODD_ROW_FACTOR, FFT_PRIME_WEIGHTS, SEARCH_BYTES_PER_SITE)


def rotation(theta: float) -> np.ndarray:
    """Counter-clockwise rotation matrix, shape (2, 2), for an angle ``theta`` in rad."""
    theta = float(_check_finite("theta", theta))
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _named(check, name, *args, **kwargs):
    """``check(*args, **kwargs)``, its ValueError about ``shape`` or ``mask`` (the
    generic names of :meth:`Layer.patch`) renamed to the caller's parameter."""
    try:
        return check(*args, **kwargs)
    except ValueError as exc:
        text = str(exc)
        for generic in ("shape: ", "mask: "):
            if text.startswith(generic) and name.endswith(generic[:-2]):
                raise ValueError(name + text[len(generic) - 2:]) from None
        raise


# The project's validators (fftpillar._validate).
_check_finite = finite_array
_check_positive = positive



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
        n1, n2 = check_shape(shape)
        spacing = _check_positive("spacing", spacing)
        theta = float(_check_finite("theta", theta))
        center = _check_finite("center", center).reshape(2)
        if n1 * n2 >= _CHECKED_SITES:      # refuse before allocating, as the CLI does
            check_memory(PATCH_BYTES_PER_SITE * n1 * n2,
                         what=f"a {n1} x {n2} patch ({n1 * n2:.3g} sites)",
                         suggestion="use a smaller shape")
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
            S = integer_matrix("matrix", arr)
        except ValueError:
            raise ValueError(f"matrix: got {matrix!r}; expected a 2 x 2 integer matrix "
                             "or a pair (L1, L2)") from None
        det = determinant(S)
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
            b1, b2 = reduced_basis(self.cell_matrix.tolist())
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
        n_sites = (math.prod(_named(check_shape, "top_shape", top_shape))
                   + math.prod(_named(check_shape, "bottom_shape", bottom_shape)))
        if n_sites >= _CHECKED_SITES:      # both patches, before either is built
            check_memory(PATCH_BYTES_PER_SITE * n_sites,
                         what=f"open patches of {n_sites:.3g} sites (top + bottom)",
                         suggestion="use smaller top_shape and bottom_shape, or a "
                                    "periodic cell (Interface.periodic)")
        bottom = _named(Layer.patch, "bottom_mask", bottom_shape, spacing, 0.0,
                        mask=bottom_mask)
        top = _named(Layer.patch, "top_mask", top_shape, lam * spacing, theta,
                     center=offset, mask=top_mask)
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
        repeat = check_integer("repeat", repeat, 1)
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
            try:
                sc = Supercell.from_gaussian(wb, wt, theta_requested=theta_r,
                                             lam_requested=lam_r, repeat=r * repeat)
            except ValueError as exc:      # w_bottom, w_top: the parts of supercell
                raise ValueError(f"supercell: {exc}") from None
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
