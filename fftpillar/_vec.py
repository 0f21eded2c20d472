"""Vector passes shared by the solvers and the operator checks (a leaf module).

``dot``
    Euclidean inner product (numpy ``einsum``).
``max_norm``
    The driver's per-iteration test of :mod:`fftpillar.relax` in one compiled
    pass: whether every entry is finite (and which node is first not), and the
    largest node norm ``max_n |F_n|``.
``add_scaled``
    ``x + a g`` in one compiled pass (the Euler update).

Arithmetic: the compiled passes compute, in float64 without fused multiply-add
(numba does not contract without ``fastmath``), the same operations in the same
order as their numpy references: ``F0 * F0 + F1 * F1`` per node (``einsum("na,na->n")``
of two terms), its largest value, then ``sqrt`` (``sqrt`` is correctly rounded and
monotonic, so the largest root is the root of the largest square), and
``x + a * g`` entry by entry.  The results are bit-identical (tested in
tests/test_vec.py).  They release the GIL and are compiled on first use and cached
on disk.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["dot", "max_norm", "add_scaled"]

_JIT = dict(nogil=True, cache=True, boundscheck=False, fastmath=False)


def dot(a, b) -> float:
    """Euclidean inner product of two arrays of the same shape, e.g. (N, 2).

    ``einsum`` rather than ``np.vdot``: the BLAS ``ddot`` behind ``vdot`` may start
    threads, and on a busy 2-core machine one call then took milliseconds instead
    of microseconds (measured: 4 ms vs 15 us at n = 2e4).
    """
    return float(np.einsum("na,na->", a, b))


@numba.njit(**_JIT)
def _max_norm2(F):  # pragma: no cover - compiled
    """(largest ``F0^2 + F1^2``, number of nodes with a non-finite entry, first such)."""
    best = 0.0
    bad = 0
    first = -1
    for n in range(F.shape[0]):
        a = F[n, 0]
        b = F[n, 1]
        if not (math.isfinite(a) and math.isfinite(b)):
            bad += 1
            if first < 0:
                first = n
            continue
        s = a * a + b * b
        if s > best:
            best = s
    return best, bad, first


def max_norm(F):
    """``(max_n |F_n|, bad, first)`` of an (n, 2) array in one pass.

    Parameters
    ----------
    F : ndarray, shape (n, 2)
        float64 (other arrays are converted).

    Returns
    -------
    residual : float
        Largest Euclidean node norm, units of F (0 for n = 0; NaN when ``bad``).
    bad : int
        Number of nodes with a non-finite entry.
    first : int
        The first of them (-1 if none).
    """
    F = np.asarray(F, dtype=np.float64)
    if F.ndim != 2 or F.shape[1] != 2:
        raise ValueError(f"F: got shape {F.shape}; expected (n, 2)")
    best, bad, first = _max_norm2(F)
    return (math.nan if bad else math.sqrt(best)), int(bad), int(first)


@numba.njit(**_JIT)
def _add_scaled(x, a, g, out):  # pragma: no cover - compiled
    for n in range(x.shape[0]):
        out[n, 0] = x[n, 0] + a * g[n, 0]
        out[n, 1] = x[n, 1] + a * g[n, 1]


def add_scaled(x, a: float, g) -> np.ndarray:
    """``x + a g`` as a new (n, 2) array (numpy's ``x + a * g``, bit for bit).

    Float64 arrays of one (n, 2) shape take the compiled pass; anything else is
    computed by numpy as ``x + a * g``.
    """
    if (isinstance(x, np.ndarray) and isinstance(g, np.ndarray) and x.ndim == 2
            and x.shape == g.shape and x.shape[1] == 2 and x.dtype == np.float64
            and g.dtype == np.float64):
        out = np.empty(x.shape)
        _add_scaled(x, float(a), g, out)
        return out
    return x + a * g
