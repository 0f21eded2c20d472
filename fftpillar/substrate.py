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

Modes (:ref:`model-substrate-modes`), selected by :func:`make_substrate`:

``"dense"``
    The paper's reference: the 2N x 2N compliance matrix built from the reference
    positions (point kernel between distinct sites, punch self compliance on the
    diagonal), Cholesky-factorised once.  Sites are interleaved: row ``2 n + a`` is
    component ``a`` of site ``n``.
``"fft"``
    The Green's-function convolution on the lattice grid (see
    :mod:`fftpillar.fftsubstrate`).
``"auto"``
    The default of the model and of a run file: one of the two, chosen by the
    size of the interface at the measured crossover (:func:`choose_mode`,
    :data:`AUTO_FFT_SITES`); the dense reference stays for validation.

Every operator offers the interface :class:`Substrate` (a :class:`typing.Protocol`);
:class:`MatrixSubstrate` is the common base of operators given by an explicit
compliance matrix (the dense reference here, and the periodic dense reference of
the tests).  Layering: :mod:`fftpillar.material` (the material and the
compliances) and :mod:`fftpillar._checks` (the shared checks) sit below both
operators; this module imports :mod:`fftpillar.fftsubstrate` only when an FFT
operator is made, and nothing below imports this module.
"""

from __future__ import annotations

import contextlib
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.linalg

from . import resources
from ._checks import (check_k_bar, check_layer, check_material, check_radius,
                      largest_eigenvalue)
from .lattice import Layer
from .material import Material, pair_compliance, self_compliance

# Material, largest_eigenvalue and the k_bar check are re-exported here (their home
# before the substrate layer was split); the compliances under their old names too.
_self_compliance = self_compliance
_pair_compliance = pair_compliance

__all__ = ["Material", "Substrate", "MatrixSubstrate", "DenseSubstrate",
           "dense_compliance_matrix", "make_substrate", "largest_eigenvalue",
           "check_k_bar", "SUBSTRATE_MODES", "AUTO", "AUTO_FFT_SITES", "choose_mode",
           "resolve_mode"]


@runtime_checkable
class Substrate(Protocol):
    """The interface of a compliance operator of one layer (dense or FFT).

    Arrays are (N, 2) in the site order of ``layer.positions``, lab frame: forces
    in N, displacements in m; ``C`` the compliance (m/N), ``K = C^-1``.
    """

    mode: str
    n_sites: int

    def displacement(self, force) -> np.ndarray:
        """``u = C f``."""

    def force(self, displacement) -> np.ndarray:
        """``f = K u``."""

    def energy(self, displacement) -> float:
        """``u.K.u / 2``, J."""

    def max_compliance(self) -> float:
        """Largest eigenvalue of C, m/N."""

    def max_stiffness(self) -> float:
        """Largest eigenvalue of K, N/m."""

    def precondition(self, force, k_bar: float) -> np.ndarray:
        """The mass weighting ``[K + k_bar I]^-1 f``, m."""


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
    c_self = self_compliance(material, radius)
    for start in range(0, n, chunk):
        stop = min(start + chunk, n)
        r = X[start:stop, None, :] - X[None, :, :]  # (b, n, 2)
        rows = np.arange(start, stop)
        r[rows - start, rows] = 1.0  # placeholder, overwritten below
        block = pair_compliance(r, material)  # (b, n, 2, 2)
        block[rows - start, rows] = c_self * np.eye(2)
        C[start:stop] = block.transpose(0, 2, 1, 3)
    return C.reshape(2 * n, 2 * n)


class MatrixSubstrate:
    """A compliance operator given by an explicit symmetric positive matrix.

    The common base of the dense operators: it Cholesky-factorises the matrix once
    and offers the :class:`Substrate` interface on it.  Subclasses build the
    matrix and call ``super().__init__``.

    Parameters
    ----------
    layer : Layer
        The layer the matrix belongs to.
    material : Material
        Its substrate material.
    radius : float
        Pillar radius R, m.
    matrix : ndarray, shape (2N, 2N)
        Symmetric positive definite compliance, m/N, interleaved site-major (row
        ``2 n + a`` is component ``a`` of site ``n``), lab frame.

    Notes
    -----
    Memory is ``(2N)^2 * 8`` bytes for the matrix plus as much for its factor, and
    ``(2N)^2 * 8`` more for the eigenvectors of :meth:`precondition` once used.
    The one-time factorisations run on one BLAS thread
    (:func:`fftpillar.resources.blas_threads`) so that results are bit-identical at
    any BLAS thread count.  So do the products of every application
    (:attr:`BLAS_THREADS`), from :attr:`BLAS_MIN_SITES` sites up (below, a product
    costs less than switching the threads): a matrix-vector product is bound by
    memory bandwidth, and OpenBLAS's threads, unlimited by default, spin against
    other work.  Measured on the 2-core machine under load 5.5 (2N x 2N, best of
    30): N = 872, the product 1.03 ms on one thread against 0.64 ms on two, the
    triangular solves 2.6 against 2.8 ms; N = 2,000, 9.6 against 14.4 ms and 38
    against 64 ms; N = 4,000, 47 against 45 ms and 132 against 184 ms.  Without
    the limit, a busy machine tripled the dense relaxation (issue 23).  The limit
    is set and restored around each product (:func:`fftpillar.resources.
    blas_threads`, through OpenBLAS's own ``openblas_set_num_threads``; no
    threadpoolctl, no environment variable, which a library cannot set before
    numpy is imported), so the caller's setting stands outside.
    """

    mode = "matrix"
    #: BLAS threads of the products (:meth:`displacement`, :meth:`force`,
    #: :meth:`precondition`).
    BLAS_THREADS = 1
    #: Sites from which the products run under the :attr:`BLAS_THREADS` limit.
    BLAS_MIN_SITES = 64

    def __init__(self, layer: Layer, material: Material, radius: float, matrix):
        self.layer = layer
        self.material = material
        self.radius = float(radius)
        self.n_sites = layer.n_sites
        self.matrix = matrix
        try:
            with resources.blas_threads(1):
                self._factor = scipy.linalg.cho_factor(self.matrix, lower=False,
                                                       check_finite=False)
        except np.linalg.LinAlgError as exc:  # pragma: no cover - physics guarantees SPD
            raise ValueError("layer: the compliance matrix is not positive definite "
                             "(pillars too close for the point-kernel model?)") from exc
        self._eigen = None
        self._precond_cache = (None, None)

    def _blas(self):
        """The BLAS thread limit of one product (a no-op below BLAS_MIN_SITES)."""
        if self.n_sites < self.BLAS_MIN_SITES:
            return contextlib.nullcontext()
        return resources.blas_threads(self.BLAS_THREADS)

    def _field(self, name, x) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_sites, 2):
            raise ValueError(f"{name}: got shape {x.shape}; expected ({self.n_sites}, 2)")
        return x.reshape(-1)

    def displacement(self, force) -> np.ndarray:
        """Base displacements ``u = C f``, shape (N, 2), m, for forces (N, 2), N."""
        f = self._field("force", force)
        with self._blas():
            return (self.matrix @ f).reshape(-1, 2)

    def force(self, displacement) -> np.ndarray:
        """Forces ``f = K u`` (N, shape (N, 2)) that produce displacements u (m)."""
        u = self._field("displacement", displacement)
        with self._blas():
            return scipy.linalg.cho_solve(self._factor, u,
                                          check_finite=False).reshape(-1, 2)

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

    def precondition(self, force, k_bar: float) -> np.ndarray:
        """Apply the mass weighting ``P = [K + k_bar I]^-1 = C (I + k_bar C)^-1``.

        Exact, through the eigen-decomposition ``C = Q diag(c) Q^T`` made on first
        use (memory-checked, one BLAS thread): ``P = Q diag(c / (1 + k_bar c)) Q^T``;
        ``k_bar = 0`` gives C itself.

        Parameters
        ----------
        force : ndarray, shape (N, 2)
            Residual forces, N.
        k_bar : float
            Mean active pair stiffness k_bar, N/m (>= 0).

        Returns
        -------
        ndarray, shape (N, 2)
            m.
        """
        k_bar = check_k_bar(k_bar)
        if self._eigen is None:
            resources.check_memory(
                resources.dense_eigen_bytes(self.n_sites),
                what=f"the eigen-decomposition of the {self.mode} substrate of "
                     f"{self.n_sites} sites (mass weighting)",
                suggestion="use mode='fft', a smaller patch, or relaxation.precondition "
                           "= 'none'")
            with resources.blas_threads(1):
                self._eigen = np.linalg.eigh(self.matrix)
        c, Q = self._eigen
        key, weight = self._precond_cache
        if key != k_bar:
            weight = c / (1.0 + k_bar * c)
            self._precond_cache = (k_bar, weight)
        F = np.asarray(force, dtype=float).reshape(-1)
        with self._blas():
            return (Q @ (weight * (Q.T @ F))).reshape(-1, 2)


class DenseSubstrate(MatrixSubstrate):
    """Dense reference compliance of one open patch, Cholesky-factorised once.

    The matrix of :func:`dense_compliance_matrix`; the interface and the notes of
    :class:`MatrixSubstrate`.  Intended for cross-checks up to a few thousand sites.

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
    """

    mode = "dense"

    def __init__(self, layer: Layer, material: Material, *, radius: float):
        check_layer(layer)
        check_material(material)
        if layer.is_periodic:
            raise ValueError("layer: the dense substrate takes open patches; "
                             "use mode='fft' (or the periodic dense reference) "
                             "for periodic cells")
        radius = check_radius(radius, layer)
        resources.check_memory(
            resources.dense_substrate_bytes(layer.n_sites),
            what=f"the dense substrate of {layer.n_sites} sites (2N x 2N matrix and its "
                 "factor)",
            suggestion="use mode='fft' (same results, memory linear in N) or a smaller "
                       "patch")
        super().__init__(layer, material, radius,
                         dense_compliance_matrix(layer.positions, material, radius))


def _fft_substrate(layer, material, *, radius, **options):
    import inspect

    from .fftsubstrate import FFTSubstrate  # imported lazily: pyfftw planning
    accepted = [name for name, p in inspect.signature(FFTSubstrate).parameters.items()
                if p.kind is p.KEYWORD_ONLY and name != "radius"]
    unknown = sorted(set(options) - set(accepted))
    if unknown:
        raise ValueError(f"substrate_options: got unknown option(s) {unknown}; expected "
                         f"some of {sorted(accepted)}")
    return FFTSubstrate(layer, material, radius=radius, **options)


SUBSTRATE_MODES = {"dense": DenseSubstrate, "fft": _fft_substrate}

#: The mode that chooses between them (:func:`choose_mode`): the default of
#: :class:`fftpillar.Model`, :func:`fftpillar.slide` and a run file.
AUTO = "auto"

#: Total sites (top + bottom) from which ``"auto"`` takes the FFT operator.
#: Measured by ``python benchmarks/bench_crossover.py`` (benchmarks/results/
#: crossover.json) on the small example's geometry, build plus a 21-increment
#: slide, first run (FFTW_MEASURE planning, empty cache), dense products on one
#: BLAS thread, 2 cores under load 5: 106 sites dense 0.22 s / FFT 0.33 s, 218
#: sites 0.36 / 0.35 s, 424 sites 1.1 / 0.62 s, 872 sites 6.2 / 0.52 s.  FFT
#: planning (~0.2 s, less with the wisdom of an earlier run) is what dense saves
#: on tiny patches; above, the O(N^2) products lose.
AUTO_FFT_SITES = 200


def choose_mode(n_sites: int, *, periodic: bool = False) -> str:
    """The mode ``"auto"`` stands for: ``"fft"`` for periodic cells (the dense
    operator takes open patches only) and from :data:`AUTO_FFT_SITES` total sites
    (top + bottom) up, else ``"dense"``.

    Parameters
    ----------
    n_sites : int
        Sites of both layers together.
    periodic : bool
        Whether the interface is a periodic cell.

    Returns
    -------
    str
        ``"dense"`` or ``"fft"``.
    """
    return "fft" if periodic or int(n_sites) >= AUTO_FFT_SITES else "dense"


def resolve_mode(mode: str, interface) -> str:
    """``mode`` itself, or for ``"auto"`` the :func:`choose_mode` of ``interface``
    (an :class:`~fftpillar.lattice.Interface`); ValueError for an unknown mode."""
    if mode == AUTO:
        return choose_mode(interface.top.n_sites + interface.bottom.n_sites,
                           periodic=interface.top.is_periodic)
    if mode not in SUBSTRATE_MODES:
        raise ValueError(f"mode: got {mode!r}; expected one of "
                         f"{sorted(SUBSTRATE_MODES) + [AUTO]}")
    return mode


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
        Dense reference matrix or FFT convolution (:data:`SUBSTRATE_MODES`).
    **options
        Passed to the FFT substrate (threads, planner effort, cache).

    Returns
    -------
    Substrate
        With ``displacement(force)``, ``force(displacement)``, ``energy(displacement)``
        (arrays (N, 2) in the site order of ``layer.positions``), ``max_compliance()``,
        ``max_stiffness()`` and ``precondition(force, k_bar)``.
    """
    try:
        factory = SUBSTRATE_MODES[mode]
    except KeyError:
        raise ValueError(f"mode: got {mode!r}; expected one of "
                         f"{sorted(SUBSTRATE_MODES)}") from None
    if mode == "dense" and options:
        raise ValueError(f"options: {sorted(options)} apply to mode='fft' only")
    return factory(layer, material, radius=radius, **options)
