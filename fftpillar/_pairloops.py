"""Compiled single passes of the residual's contact part (numba).

What :meth:`fftpillar.model.Model.force_function` does per evaluation around the
pair law, written as one loop each instead of several numpy passes:

``max_moved``
    The Verlet list's rebuild test: the largest distance any base has moved since
    the last build (top and bottom layers in one pass, no temporaries).
``separations``
    Gather the candidate pairs' base positions, take ``x_i - x_j`` and wrap it to
    the minimum image of a cell with orthogonal integer cell vectors (or not at all
    for open patches): one pass, no (P, 2) temporaries.
``residual``
    Accumulate the pair forces onto both layers (Newton's third law) and subtract
    the restoring force: ``[sum_j F_ij; -sum_i F_ij] - restoring`` in one pass over
    the pairs and one over the sites (``residual_into``: the same into a given
    array, the sums the compiled contact pass also uses).

These are the passes of the numpy path, the reference of the fused contact pass
(:mod:`fftpillar._contactpass`), which does the others and the pair law in one
loop over the pairs; here the pair law is the vectorised definition of
:mod:`fftpillar.laws`, evaluated between ``separations`` and ``residual``.

Arithmetic: every result is computed with the same float64 operations, in the same
order, as the numpy reference in :mod:`fftpillar.model` and :mod:`fftpillar.contact`
(``np.rint(w00 * d0 + w01 * d1)``; ``np.bincount``'s in-order sums, negated after
summation for the bottom layer; ``d0 * d0 + d1 * d1`` then ``sqrt`` of the maximum),
without fused multiply-add (numba does not contract without ``fastmath``), so the
results are bit-identical (tested in tests/test_loops.py).  The functions release
the GIL and are compiled on first use and cached on disk.

Shapes are not checked here: the callers own the arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["max_moved", "separations", "residual", "residual_into"]

_JIT = dict(nogil=True, cache=True, boundscheck=False, fastmath=False)


@numba.njit(**_JIT)
def max_moved(x_top, ref_top, x_bot, ref_bot):  # pragma: no cover - compiled
    """``max(max_n |x_top - ref_top|, max_n |x_bot - ref_bot|)``, m (0 if empty).

    Inputs must be finite (the caller tests the state first).

    Parameters
    ----------
    x_top, ref_top : ndarray, shape (N, 2)
    x_bot, ref_bot : ndarray, shape (M, 2)
    """
    best = 0.0
    for n in range(x_top.shape[0]):
        d0 = x_top[n, 0] - ref_top[n, 0]
        d1 = x_top[n, 1] - ref_top[n, 1]
        s = d0 * d0 + d1 * d1
        if s > best:
            best = s
    for n in range(x_bot.shape[0]):
        d0 = x_bot[n, 0] - ref_bot[n, 0]
        d1 = x_bot[n, 1] - ref_bot[n, 1]
        s = d0 * d0 + d1 * d1
        if s > best:
            best = s
    return math.sqrt(best)


@numba.njit(**_JIT)
def separations(x_top, x_bot, i, j, v, w, wrap):  # pragma: no cover - compiled
    """``rel[k] = x_top[i[k]] - x_bot[j[k]]``, wrapped to the minimum image.

    Parameters
    ----------
    x_top : ndarray, shape (N, 2)
    x_bot : ndarray, shape (M, 2)
    i, j : ndarray of int64, shape (P,)
    v, w : ndarray, shape (4,)
        Physical cell vectors V (columns, row-major entries v00, v01, v10, v11, m)
        and ``W = V^-1`` (same order); read only when ``wrap``.
    wrap : bool
        Wrap with ``d - V rint(W d)`` (exact for orthogonal cell vectors).

    Returns
    -------
    ndarray, shape (P, 2)
    """
    p = i.shape[0]
    out = np.empty((p, 2))
    for k in range(p):
        a, b = i[k], j[k]
        d0 = x_top[a, 0] - x_bot[b, 0]
        d1 = x_top[a, 1] - x_bot[b, 1]
        if wrap:
            n0 = np.rint(w[0] * d0 + w[1] * d1)
            n1 = np.rint(w[2] * d0 + w[3] * d1)
            out[k, 0] = d0 - (v[0] * n0 + v[1] * n1)
            out[k, 1] = d1 - (v[2] * n0 + v[3] * n1)
        else:
            out[k, 0] = d0
            out[k, 1] = d1
    return out


@numba.njit(**_JIT)
def residual(i, j, force, restoring, n_top):  # pragma: no cover - compiled
    """``[F_top; F_bot] - restoring`` with ``F_top = sum_j F_ij``, ``F_bot = -sum_i F_ij``.

    Parameters
    ----------
    i, j : ndarray of int64, shape (P,)
        Top pillar and bottom pillar of each pair (``0 <= i < n_top``,
        ``0 <= j < n - n_top``).
    force : ndarray, shape (P, 2)
        Force on the top pillar of each pair, N.
    restoring : ndarray, shape (n, 2)
        Substrate force to subtract, stacked top then bottom, N.
    n_top : int

    Returns
    -------
    ndarray, shape (n, 2)
    """
    out = np.empty((restoring.shape[0], 2))
    residual_into(i, j, force, restoring, n_top, out)
    return out


@numba.njit(**_JIT)
def residual_into(i, j, force, restoring, n_top, out):  # pragma: no cover - compiled
    """:func:`residual` written into ``out`` (shape (n, 2)), summed in the pairs'
    order (also the sums of the compiled contact pass, :mod:`fftpillar._contactpass`)."""
    n = out.shape[0]
    for r in range(n):
        out[r, 0] = 0.0
        out[r, 1] = 0.0
    for k in range(i.shape[0]):
        a, b = i[k], j[k]
        f0, f1 = force[k, 0], force[k, 1]
        out[a, 0] += f0
        out[a, 1] += f1
        out[n_top + b, 0] += f0
        out[n_top + b, 1] += f1
    for r in range(n_top):
        out[r, 0] = out[r, 0] - restoring[r, 0]
        out[r, 1] = out[r, 1] - restoring[r, 1]
    # numpy's bincount of no pairs is an integer 0, whose negation has no sign:
    # keep +0.0 then, -0.0 (the negated float sum) otherwise, as the reference does
    sign = -1.0 if i.shape[0] > 0 else 1.0
    for r in range(n_top, n):
        out[r, 0] = sign * out[r, 0] - restoring[r, 0]
        out[r, 1] = sign * out[r, 1] - restoring[r, 1]
