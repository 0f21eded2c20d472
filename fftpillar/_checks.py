"""Checks and small numerical helpers shared by the substrate operators (private).

One copy each of what :mod:`fftpillar.substrate` (dense) and
:mod:`fftpillar.fftsubstrate` (FFT) both need: the argument checks (layer,
material, pillar radius, positive options, mean pair stiffness k_bar), the
largest eigenvalue of an operator on (N, 2) site vectors, and the inner product
of two such arrays.  Imports only the lattice, the material and the validators
(:mod:`fftpillar._validate`), so that neither operator imports the other.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse.linalg

from ._validate import count, is_real, nonnegative, positive
from .lattice import Layer
from .material import Material

__all__ = ["check_layer", "check_material", "check_radius", "check_positive",
           "check_count", "check_k_bar", "largest_eigenvalue"]


def check_layer(layer) -> Layer:
    """``layer`` if it is a :class:`~fftpillar.lattice.Layer`, else ``ValueError``."""
    if not isinstance(layer, Layer):
        raise ValueError(f"layer: got {type(layer).__name__}; expected a fftpillar Layer")
    return layer


def check_material(material) -> Material:
    """``material`` if it is a :class:`~fftpillar.material.Material`, else ``ValueError``."""
    if not isinstance(material, Material):
        raise ValueError(f"material: got {type(material).__name__}; "
                         "expected a fftpillar Material")
    return material


def check_radius(radius, layer: Layer) -> float:
    """The pillar radius R, m, as a float: finite, ``0 < R < a/2`` of ``layer``."""
    if not (is_real(radius) and math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius: got {radius!r} m; expected a positive finite radius")
    if not radius < layer.spacing / 2:
        raise ValueError(f"radius: got {radius!r} m with spacing {layer.spacing!r} m; "
                         "expected 0 < R < a/2 (pillars of one lattice must not overlap)")
    return float(radius)


# A positive finite number, a positive integer: the project's validators
# (fftpillar._validate), under the names the substrate layer uses.
check_positive = positive
check_count = count


def check_k_bar(k_bar) -> float:
    """The mean pair stiffness k_bar of a mass weighting, N/m: finite and >= 0."""
    return nonnegative("k_bar", k_bar, " N/m")


def largest_eigenvalue(apply, n_sites: int, *, rtol: float = 1e-6) -> float:
    """Largest eigenvalue of a symmetric positive operator on (N, 2) site vectors.

    Up to 32 sites the operator is applied to every unit vector and the matrix
    diagonalised; above, Lanczos (``scipy.sparse.linalg.eigsh``, seeded start).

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
