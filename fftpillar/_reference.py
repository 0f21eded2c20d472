"""The periodic dense reference operator (private: cross-checks, not a mode).

:func:`periodic_dense_matrix` builds the 2N x 2N compliance of a small periodic cell
by an independent route, a brute-force real-space image sum of the layer kernel
(through the cell matrix S alone, not the Smith-normal-form grid and not the Ewald
kernel), and :class:`PeriodicDenseSubstrate` is that matrix as a substrate
operator (:class:`fftpillar.substrate.MatrixSubstrate`: the same factorisation,
mass weighting and eigenvalue bounds as the dense open-patch operator).  Used by
``fftpillar validate`` on periodic cases, by the tests (through
tests/periodic_dense.py), validation/study_1_dense_fft.py and
benchmarks/bench_substrate.py.  Cost: the image sum evaluates the layer kernel at
every lattice vector within ``40 h / 0.739`` (h the thickness): ~2 s for h = 2 a,
~10 s for 5 a, ~35 s for 10 a on one core (measured on a 201-site cell).
"""

from __future__ import annotations

import math

import numpy as np

from . import greens
from ._checks import check_layer, check_material, check_positive, check_radius
from .lattice import Layer
from .material import Material, self_compliance
from .substrate import MatrixSubstrate

__all__ = ["periodic_dense_matrix", "PeriodicDenseSubstrate"]


def _reduce_into_cell(m, S):
    """Lattice points m (P, 2) reduced into the cell parallelogram of S (exact ints)."""
    S = np.asarray(S, dtype=np.int64)
    det = int(S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0])
    adj = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]], dtype=np.int64)
    sign = 1 if det > 0 else -1
    shift = ((m @ adj.T) * sign) // abs(det)          # floor(S^-1 m)
    return m - shift @ S.T


def periodic_dense_matrix(layer: Layer, material: Material, radius: float, *,
                          cutoff: float | None = None) -> np.ndarray:
    """Dense 2N x 2N compliance of a small periodic cell by a real-space image sum.

    An independent route to the periodic operator (:ref:`model-substrate-periodic`, for cross-checks):
    ``C_ij = sum_t C(a (m_i - m_j + S t))`` over all images within ``cutoff``, with
    the layer kernel :func:`greens.layer_real_space` at non-zero separations and
    ``(c_self + Delta_C(0)) I`` at zero.  The cell is handled through its matrix S
    alone (reduction into the cell parallelogram), not through the Smith-normal-form
    grid.  Converges because the finite-layer kernel decays like ``exp(-0.739 r/h)``;
    intended for thin layers (h of a few spacings) and cells of a few hundred sites.

    Parameters
    ----------
    layer : Layer
        A periodic layer (:meth:`Layer.cell`).
    material : Material
        Finite thickness required.
    radius : float
        Pillar radius R, m.
    cutoff : float, optional
        Image distance cutoff, m; default ``40 h / LAYER_DECAY_RATE`` (neglected tail
        ~exp(-40) relative).

    Returns
    -------
    ndarray, shape (2N, 2N)
        Symmetric compliance, m/N, lab frame, interleaved site-major (row ``2 n + a``)
        like :func:`fftpillar.substrate.dense_compliance_matrix`.
    """
    check_layer(layer)
    check_material(material)
    radius = check_radius(radius, layer)
    if not layer.is_periodic:
        raise ValueError("layer: got an open patch; expected a periodic cell (Layer.cell)")
    if material.half_space:
        raise ValueError("material: got thickness = inf; expected a finite thickness (the "
                         "image sum of the half-space kernel diverges)")
    h, g, nu, a = material.thickness, material.shear_modulus, material.poisson, \
        layer.spacing
    rc = (40.0 * h / greens.LAYER_DECAY_RATE if cutoff is None
          else check_positive("cutoff", cutoff, " m"))
    S = np.asarray(layer.cell_matrix, dtype=np.int64)
    n = layer.n_sites
    # classes of lattice points mod S, keyed by their reduced representative
    reps = _reduce_into_cell(np.asarray(layer.indices, dtype=np.int64), S)
    span = int(np.abs(reps).max()) + 1
    base = 4 * span + 1

    def code(mm):
        return (mm[:, 0] + 2 * span) * base + (mm[:, 1] + 2 * span)

    rep_codes = code(reps)
    order = np.argsort(rep_codes)
    if np.unique(rep_codes).size != n:
        raise ValueError("layer: two sites reduce to the same point of the cell; "
                         "expected one site per class")

    def classify(mm):
        cc = code(_reduce_into_cell(mm, S))
        pos = np.searchsorted(rep_codes[order], cc)
        return order[pos]

    nmax = int(math.floor(rc / a))
    i1, i2 = np.meshgrid(np.arange(-nmax, nmax + 1), np.arange(-nmax, nmax + 1),
                         indexing="ij")
    m = np.stack([i1.ravel(), i2.ravel()], axis=-1).astype(np.int64)
    keep = (m[:, 0] ** 2 + m[:, 1] ** 2 > 0) & (a * a * (m[:, 0] ** 2 + m[:, 1] ** 2)
                                               <= rc * rc)
    m = m[keep]
    c = greens.layer_real_space(a * m.astype(float), h, g, nu)     # (P, 2, 2)
    kper = np.zeros((n, 2, 2))
    np.add.at(kper, classify(m), c)
    zero_class = classify(np.zeros((1, 2), dtype=np.int64))[0]
    kper[zero_class] += self_compliance(material, radius) * np.eye(2)
    Rm = layer.rotation
    kper = Rm @ kper @ Rm.T                                           # lab frame
    idx = np.asarray(layer.indices, dtype=np.int64)
    d = (idx[:, None, :] - idx[None, :, :]).reshape(-1, 2)
    blocks = kper[classify(d)].reshape(n, n, 2, 2)
    return np.ascontiguousarray(blocks.transpose(0, 2, 1, 3).reshape(2 * n, 2 * n))


class PeriodicDenseSubstrate(MatrixSubstrate):
    """Dense reference operator of a small periodic cell (cross-checks only).

    The matrix of :func:`periodic_dense_matrix` (brute-force image sum),
    Cholesky-factorised once, with the interface of
    :class:`~fftpillar.substrate.MatrixSubstrate`.  Not registered as a mode (the
    tests register it where they need it).

    Parameters
    ----------
    layer : Layer
        A periodic layer.
    material : Material
        Finite thickness required.
    radius : float
        Pillar radius R, m.
    cutoff : float, optional
        Image cutoff, m (see :func:`periodic_dense_matrix`).
    """

    mode = "periodic-dense"

    def __init__(self, layer: Layer, material: Material, *, radius: float,
                 cutoff: float | None = None):
        matrix = periodic_dense_matrix(layer, material, radius, cutoff=cutoff)
        super().__init__(layer, material, radius, matrix)
