"""The substrate compliance operator: displacement <-> force maps of one layer.

Conventions
-----------
A substrate carries the N pillar bases of one :class:`~fftpillar.lattice.Layer`.
``force`` is the in-plane force each pillar transmits to its substrate (N, shape
(N, 2)); ``displacement`` the in-plane displacement of the pillar bases relative to
the far side of the substrate (m, shape (N, 2)), both in the site order of
``layer.positions``.  The compliance is linear: ``u = C f``; the restoring force
of the substrate on the base is ``-K u`` with ``K = C^-1``; the stored elastic
energy is ``E = u.K.u / 2 = f.C.f / 2`` (J).

Modes (MODEL section 4.6), selected by :func:`make_substrate`:

``"dense"``
    The paper's reference: the 2N x 2N compliance matrix built from the reference
    positions (point kernel between distinct sites, punch self compliance on the
    diagonal), Cholesky-factorised once.  Sites are interleaved: row ``2 n + a`` is
    component ``a`` of site ``n``.
``"fft"``
    The Green's-function convolution on the lattice grid (see
    :mod:`fftpillar.fftsubstrate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse.linalg

from . import greens, resources
from .lattice import Layer

__all__ = ["Material", "DenseSubstrate", "make_substrate", "largest_eigenvalue",
           "SUBSTRATE_MODES"]


@dataclass(frozen=True)
class Material:
    """Elastic substrate (and pillar) material.

    Parameters
    ----------
    shear_modulus : float
        Shear modulus G, Pa (PDMS: 0.67e6).
    poisson : float
        Poisson's ratio nu, in (-1, 0.5] (PDMS: 0.5, incompressible).
    thickness : float
        Substrate thickness h, m, bonded to a rigid backing; ``math.inf`` for an
        elastic half-space (the paper's dense model).
    """

    shear_modulus: float = 0.67e6  # Pa
    poisson: float = 0.5  # -
    thickness: float = math.inf  # m

    def __post_init__(self):
        for name in ("shear_modulus", "poisson", "thickness"):
            value = getattr(self, name)
            if (isinstance(value, (bool, np.bool_))
                    or not isinstance(value, (int, float, np.integer, np.floating))):
                raise ValueError(f"{name}: got {value!r}; expected a number")
            object.__setattr__(self, name, float(value))  # numpy scalars: plain floats
        for name in ("shear_modulus", "poisson"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name}: got {value!r}; expected a finite number")
        if not self.shear_modulus > 0:
            raise ValueError(f"shear_modulus: got {self.shear_modulus!r} Pa; "
                             "expected a positive modulus")
        if not -1.0 < self.poisson <= 0.5:
            raise ValueError(f"poisson: got {self.poisson!r}; expected a value in (-1, 0.5]")
        t = self.thickness
        if not isinstance(t, (int, float)) or math.isnan(t) or not t > 0:
            raise ValueError(f"thickness: got {t!r} m; expected a positive thickness "
                             "or math.inf for a half-space")

    @property
    def half_space(self) -> bool:
        """True for an infinitely thick substrate."""
        return math.isinf(self.thickness)


def _self_compliance(material: Material, radius: float) -> float:
    """Self compliance of one pillar base, m/N (punch, plus the layer correction)."""
    c = greens.punch_self_compliance(radius, material.shear_modulus, material.poisson)
    if not material.half_space:
        c += greens.layer_origin_difference(material.thickness, material.shear_modulus,
                                            material.poisson)
    return c


def _pair_compliance(r, material: Material) -> np.ndarray:
    """Compliance tensor between two distinct bases at separations r (..., 2)."""
    if material.half_space:
        return greens.cerruti(r, material.shear_modulus, material.poisson)
    return greens.layer_real_space(r, material.thickness, material.shear_modulus,
                                   material.poisson)


def dense_compliance_matrix(positions, material: Material, radius: float, *,
                            chunk: int = 512) -> np.ndarray:
    """The 2N x 2N compliance matrix of an open set of pillar bases.

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Reference positions of the bases, m.
    material : Material
        Substrate material.
    radius : float
        Pillar radius R, m (punch self term).
    chunk : int, optional
        Rows of sites built at once (bounds the temporary memory).

    Returns
    -------
    ndarray, shape (2N, 2N)
        Symmetric compliance, m/N, interleaved site-major (row ``2 n + a``).
    """
    X = np.asarray(positions, dtype=float)
    n = X.shape[0]
    C = np.empty((n, 2, n, 2))
    c_self = _self_compliance(material, radius)
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        r = X[start:stop, None, :] - X[None, :, :]  # (b, n, 2)
        rows = np.arange(start, stop)
        r[rows - start, rows] = 1.0  # placeholder, overwritten below
        block = _pair_compliance(r, material)  # (b, n, 2, 2)
        block[rows - start, rows] = c_self * np.eye(2)
        C[start:stop] = block.transpose(0, 2, 1, 3)
    return C.reshape(2 * n, 2 * n)


def check_kbar(kbar) -> float:
    """Validate the mean pair stiffness k_bar of a mass weighting, N/m (finite, >= 0)."""
    if not (isinstance(kbar, (int, float, np.floating)) and math.isfinite(kbar)
            and kbar >= 0):
        raise ValueError(f"kbar: got {kbar!r} N/m; expected a finite stiffness >= 0")
    return float(kbar)


class DenseSubstrate:
    """Dense reference compliance of one layer, Cholesky-factorised once.

    Parameters
    ----------
    layer : Layer
        The pillar lattice (open patch).
    material : Material
        Substrate material.
    radius : float
        Pillar radius R, m (``0 < R < a/2``).

    Raises
    ------
    ValueError
        On invalid input, naming the parameter.
    fftpillar.resources.MemoryLimitError
        Before allocating, when the matrix and its factor (``2 (2N)^2 * 8`` bytes
        plus build temporaries) exceed the available memory
        (:func:`fftpillar.resources.check_memory`); the message suggests
        ``mode='fft'``.

    Notes
    -----
    Memory is ``(2N)^2 * 8`` bytes for the matrix plus as much for its factor, and
    ``(2N)^2 * 8`` more for the eigenvectors of :meth:`precondition` once used;
    intended for cross-checks up to a few thousand sites.  The one-time
    factorisations run on one BLAS thread (:func:`fftpillar.resources.blas_threads`)
    so that results are bit-identical at any BLAS thread count.
    """

    mode = "dense"

    def __init__(self, layer: Layer, material: Material, *, radius: float):
        if not isinstance(layer, Layer):
            raise ValueError(f"layer: got {type(layer).__name__}; expected a fftpillar "
                             "Layer")
        if not isinstance(material, Material):
            raise ValueError(f"material: got {type(material).__name__}; expected a "
                             "fftpillar Material")
        if layer.periodic:
            raise ValueError("layer: the dense substrate takes open patches; "
                             "use mode='fft' (or the periodic dense reference) "
                             "for periodic cells")
        self.radius = _check_radius(radius, layer)
        self.layer = layer
        self.material = material
        self.n_sites = layer.n_sites
        resources.check_memory(
            resources.dense_substrate_bytes(self.n_sites),
            what=f"the dense substrate of {self.n_sites} sites (2N x 2N matrix and its "
                 "factor)",
            suggestion="use mode='fft' (same results, memory linear in N) or a smaller "
                       "patch")
        self.matrix = dense_compliance_matrix(layer.positions, material, self.radius)
        try:
            with resources.blas_threads(1):
                self._factor = scipy.linalg.cho_factor(self.matrix, lower=False,
                                                       check_finite=False)
        except np.linalg.LinAlgError as exc:  # pragma: no cover - physics guarantees SPD
            raise ValueError("layer: the compliance matrix is not positive definite "
                             "(pillars too close for the point-kernel model?)") from exc
        self._eigen = None
        self._precond_cache = (None, None)

    def displacement(self, force) -> np.ndarray:
        """Base displacements ``u = C f``, shape (N, 2), m, for forces (N, 2), N."""
        f = np.asarray(force, dtype=float).reshape(-1)
        return (self.matrix @ f).reshape(-1, 2)

    def force(self, displacement) -> np.ndarray:
        """Forces ``f = K u`` (N, shape (N, 2)) that produce displacements u (m)."""
        u = np.asarray(displacement, dtype=float).reshape(-1)
        return scipy.linalg.cho_solve(self._factor, u, check_finite=False).reshape(-1, 2)

    def energy(self, displacement) -> float:
        """Elastic energy ``u.K.u / 2``, J, of displacements u (N, 2), m."""
        u = np.asarray(displacement, dtype=float)
        return 0.5 * float(np.vdot(u, self.force(u)))

    def max_compliance(self) -> float:
        """Largest eigenvalue of C, m/N."""
        return largest_eigenvalue(self.displacement, self.n_sites)

    def max_stiffness(self) -> float:
        """Largest eigenvalue of K = C^-1, N/m."""
        return largest_eigenvalue(self.force, self.n_sites)

    def precondition(self, force, kbar: float) -> np.ndarray:
        """Apply the mass weighting ``P = [K + kbar I]^-1 = C (I + kbar C)^-1``.

        Exact, through the eigen-decomposition ``C = Q diag(c) Q^T`` made on first
        use (memory-checked, one BLAS thread): ``P = Q diag(c / (1 + kbar c)) Q^T``;
        ``kbar = 0`` gives C itself.

        Parameters
        ----------
        force : ndarray, shape (N, 2)
            Residual forces, N.
        kbar : float
            Mean active pair stiffness k_bar, N/m (>= 0).

        Returns
        -------
        ndarray, shape (N, 2)
            m.
        """
        kbar = check_kbar(kbar)
        if self._eigen is None:
            resources.check_memory(
                resources.dense_eigen_bytes(self.n_sites),
                what=f"the eigen-decomposition of the dense substrate of {self.n_sites} "
                     "sites (mass weighting)",
                suggestion="use mode='fft', a smaller patch, or relaxation.precondition "
                           "= 'none'")
            with resources.blas_threads(1):
                self._eigen = np.linalg.eigh(self.matrix)
        c, Q = self._eigen
        key, weight = self._precond_cache
        if key != float(kbar):
            weight = c / (1.0 + float(kbar) * c)
            self._precond_cache = (float(kbar), weight)
        F = np.asarray(force, dtype=float).reshape(-1)
        return (Q @ (weight * (Q.T @ F))).reshape(-1, 2)


def _check_radius(radius, layer):
    if isinstance(radius, bool) or not (isinstance(radius, (int, float, np.floating))
                                        and math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius: got {radius!r} m; expected a positive finite radius")
    if not radius < layer.spacing / 2:
        raise ValueError(f"radius: got {radius!r} m with spacing {layer.spacing!r} m; "
                         "expected 0 < R < a/2 (pillars of one lattice must not overlap)")
    return float(radius)


def largest_eigenvalue(apply, n_sites: int, *, rtol: float = 1e-6) -> float:
    """Largest eigenvalue of a symmetric positive operator on (N, 2) site vectors.

    Parameters
    ----------
    apply : callable
        Maps an (N, 2) array to an (N, 2) array (e.g. ``substrate.displacement``).
    n_sites : int
        N.
    rtol : float, optional
        Relative tolerance of the Lanczos iteration.

    Returns
    -------
    float
        The eigenvalue, in the units of the operator.
    """
    n = 2 * n_sites
    if n <= 64:
        eye = np.eye(n)
        A = np.stack([apply(e.reshape(-1, 2)).reshape(-1) for e in eye], axis=1)
        return float(np.linalg.eigvalsh(0.5 * (A + A.T))[-1])
    op = scipy.sparse.linalg.LinearOperator(
        (n, n), matvec=lambda x: apply(x.reshape(-1, 2)).reshape(-1), dtype=float)
    rng = np.random.default_rng(0)
    vals = scipy.sparse.linalg.eigsh(op, k=1, which="LA", tol=rtol,
                                     v0=rng.standard_normal(n),
                                     return_eigenvectors=False)
    return float(vals[0])


def _fft_substrate(layer, material, *, radius, **options):
    from .fftsubstrate import FFTSubstrate  # imported lazily: pyfftw planning
    return FFTSubstrate(layer, material, radius=radius, **options)


SUBSTRATE_MODES = {"dense": DenseSubstrate, "fft": _fft_substrate}


def make_substrate(layer: Layer, material: Material, *, radius: float,
                   mode: str = "dense", **options):
    """Build the compliance operator of one layer.

    Parameters
    ----------
    layer : Layer
        The pillar lattice.
    material : Material
        Substrate material (thickness ``inf`` for a half-space).
    radius : float
        Pillar radius R, m (self compliance of a base).
    mode : {"dense", "fft"}
        Dense reference matrix or FFT convolution.
    **options
        Passed to the FFT substrate (threads, planner effort, cache).

    Returns
    -------
    object
        With ``displacement(force)``, ``force(displacement)``, ``energy(displacement)``
        (arrays (N, 2) in the site order of ``layer.positions``), ``max_compliance()``
        and ``max_stiffness()``.
    """
    try:
        factory = SUBSTRATE_MODES[mode]
    except KeyError:
        raise ValueError(f"mode: got {mode!r}; expected one of "
                         f"{sorted(SUBSTRATE_MODES)}") from None
    if not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius: got {radius!r} m; expected a positive radius")
    if mode == "dense" and options:
        raise ValueError(f"options: {sorted(options)} apply to mode='fft' only")
    return factory(layer, material, radius=radius, **options)
