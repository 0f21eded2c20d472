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
of the cell (MODEL section 4.5), so that lattice translations become cyclic shifts.
The substrate operators see only this grid; they never see rotations.

Open patches are built by :meth:`Layer.patch`; periodic cells by :meth:`Layer.cell`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Interface", "Layer", "rotation"]


def rotation(theta: float) -> np.ndarray:
    """Counter-clockwise rotation matrix, shape (2, 2), for an angle ``theta`` in rad."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def _check_finite(name, value):
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got {value!r}; expected finite values")
    return arr


def _check_positive(name, value):
    _check_finite(name, value)
    if not value > 0:
        raise ValueError(f"{name}: got {value!r}; expected a positive number")
    return float(value)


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
    cell : ndarray of int, shape (2, 2), or None
        Periodic supercell matrix (columns are the cell vectors in lattice units);
        None for an open patch.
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
    cell: np.ndarray | None = None
    grid_matrix: np.ndarray = field(default_factory=lambda: np.eye(2, dtype=np.int64))
    grid_origin: np.ndarray = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    _lookup: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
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

    # ---------------------------------------------------------------- properties
    @property
    def n_sites(self) -> int:
        """Number of sites N."""
        return int(self.indices.shape[0])

    @property
    def periodic(self) -> bool:
        """True for a periodic supercell."""
        return self.cell is not None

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
        if self.cell is None:
            return None
        return self.spacing * self.rotation @ self.cell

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
        if self.periodic:
            return self._lookup[g[..., 0] % n1, g[..., 1] % n2]
        inside = (g[..., 0] >= 0) & (g[..., 0] < n1) & (g[..., 1] >= 0) & (g[..., 1] < n2)
        out = np.full(m.shape[:-1], -1, dtype=np.int64)
        out[inside] = self._lookup[g[..., 0][inside], g[..., 1][inside]]
        return out

    def minimum_image(self, d) -> np.ndarray:
        """Wrap separation vectors ``d`` (shape (..., 2), m) to the nearest image.

        Identity for open patches.  For periodic cells the fractional cell
        coordinates are rounded, which gives the nearest image for square cells.
        """
        d = np.asarray(d, dtype=float)
        if self.cell is None:
            return d
        V = self.cell_vectors
        frac = d @ np.linalg.inv(V).T
        return d - np.rint(frac) @ V.T

    def to_grid(self, values) -> np.ndarray:
        """Scatter per-site values, shape (N, ...), onto the grid (zeros elsewhere)."""
        values = np.asarray(values)
        out = np.zeros(self.grid_shape + values.shape[1:], dtype=values.dtype)
        out[self.grid_index[:, 0], self.grid_index[:, 1]] = values
        return out

    def from_grid(self, grid) -> np.ndarray:
        """Gather per-site values, shape (N, ...), from a grid array."""
        return grid[self.grid_index[:, 0], self.grid_index[:, 1]]


def _check_shape(shape):
    try:
        n1, n2 = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape: got {shape!r}; expected two positive integers") from None
    if n1 < 1 or n2 < 1 or (n1, n2) != tuple(shape):
        raise ValueError(f"shape: got {shape!r}; expected two positive integers "
                         "(an empty patch has no pillars)")
    return n1, n2


@dataclass(frozen=True, eq=False)
class Interface:
    """Two pillar lattices facing each other: the geometry of a sliding interface.

    The top lattice (upper substrate, layer II) slides over the bottom lattice
    (lower substrate, layer III) along ``direction``.  Construct with
    :meth:`open` (finite patches, the paper's set-up) or, for periodic supercells,
    :meth:`periodic`.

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
        Registry offset of the top lattice's centre site from the bottom's, m.
    """

    top: Layer
    bottom: Layer
    radius: float
    height: float
    direction: np.ndarray
    theta: float
    lam: float
    offset: np.ndarray

    def __post_init__(self):
        _check_positive("radius", self.radius)
        _check_positive("height", self.height)
        for name, layer in (("top", self.top), ("bottom", self.bottom)):
            if not self.radius < layer.spacing / 2:
                raise ValueError(
                    f"radius: got {self.radius!r} m with a {name} spacing of "
                    f"{layer.spacing!r} m; expected R < a/2 (pillars of one lattice "
                    "must not overlap)")
        if self.top.periodic != self.bottom.periodic:
            raise ValueError("top, bottom: expected both layers open or both periodic")

    @property
    def periodic(self) -> bool:
        """True when both lattices are periodic in one common supercell."""
        return self.top.periodic

    @property
    def area(self) -> float:
        """Nominal contact area A_top, m^2: N a_t^2 (open) or the cell area (periodic)."""
        return self.top.area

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
        offset = _check_finite("offset", offset).reshape(2)
        direction = _unit("direction", direction)
        bottom = Layer.patch(bottom_shape, spacing, 0.0, mask=bottom_mask)
        top = Layer.patch(top_shape, lam * spacing, theta, center=offset, mask=top_mask)
        return cls(top=top, bottom=bottom, radius=float(radius), height=float(height),
                   direction=direction, theta=float(theta), lam=lam, offset=offset)


def _unit(name, vector):
    v = _check_finite(name, vector).reshape(2)
    norm = float(np.hypot(*v))
    if norm == 0.0:
        raise ValueError(f"{name}: got {vector!r}; expected a non-zero vector")
    return v / norm
