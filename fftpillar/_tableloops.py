"""Compiled interpolation of a single-pair table over the pairs (numba).

:func:`interpolate` evaluates a :class:`fftpillar.pairtable.PairTable` at P pairs in
one loop, with no numpy temporaries: the engagement, the in-plane force magnitude
P, the normal force N and the slope ``|dP/d delta_y|`` of each pair.  It is the hot
path of the tabulated pair laws (:mod:`fftpillar.tablelaw`); the numpy reference
that the tests compare it with bit for bit is
:func:`fftpillar.tablelaw.interpolate_reference`.

The interpolation (the model document, section on pair laws, tabulated laws): with
``a = |dx|`` in the offset cell ``[o_k, o_{k+1}]`` (the last cell for
``a = o_{K-1}``), ``u = (a - o_k) / (o_{k+1} - o_k)``,

    r = rel_k + u (rel_{k+1} - rel_k)                        (release, m)

and a pair is engaged while ``active``, ``a <= o_{K-1}`` and ``0 <= delta_y < r``.
Then ``t = delta_y / r`` lies in the fraction cell ``[f_m, f_{m+1}]``,
``v = (t - f_m) / (f_{m+1} - f_m)``, and for a tabulated quantity X

    lo = X[k, m] + u (X[k+1, m] - X[k, m])
    hi = X[k, m+1] + u (X[k+1, m+1] - X[k, m+1])
    X(a, t) = lo + v (hi - lo)

(bilinear in (a, t)); the slope is ``|(hi - lo) / (f_{m+1} - f_m) / r|``, the exact
derivative of the bilinear P along delta_y inside the cell.  ``k`` is the largest
index with ``o_k <= a``, capped at K - 2 (as ``numpy.searchsorted(o, a, "right") -
1``), and likewise ``m``: found from the uniform-grid guess when it brackets the
value, else by bisection (:func:`grid_cell`).  The fused contact pass, which has
this lookup written out in its loop (:func:`fftpillar._contactpass.pair_forces`),
finds ``k`` from the bucket table of the offsets instead (:func:`offset_buckets`,
:func:`offset_cell`): the same cell.

Arithmetic: the same float64 operations in the same order as the reference,
without fused multiply-add (numba does not contract without ``fastmath``), so the
results are bit-identical.  Compiled on first use and cached on disk; releases the
GIL.  Shapes are not checked here: the callers own the arrays.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["interpolate", "lookup", "grid_cell", "offset_cell", "offset_buckets",
           "bucket_scale", "BUCKETS_MAX"]

_JIT = dict(nogil=True, cache=True, boundscheck=False, fastmath=False)
#: The per-pair body and its cell search are inlined by numba into their callers
#: (``inline="always"``, numba's own IR inlining; the arithmetic and its order are
#: unchanged, so are the bits).  As calls they were not inlined by LLVM: at
#: 74,856 candidate pairs one evaluation of the table (``interpolate``) took
#: 6.4-6.9 ms as calls and 4.1 ms inlined (2.3 ms for the same body written into
#: the loop by hand, without the normal force).
_INLINE = dict(_JIT, inline="always")


@numba.njit(**_INLINE)
def grid_cell(grid, x):  # pragma: no cover - compiled
    """Largest k with grid[k] <= x, capped at len(grid) - 2 (x >= grid[0]).

    First the cell that a uniform grid with the same ends would give, kept if it
    brackets x (always, on the uniform fraction grids; on the rod law's offsets
    only 2 % of the time, hence their bucket table, :func:`offset_cell`); else
    bisection.  The same k either way on a sorted grid (the check accepts
    only the answer), so only the time differs: on the rod law's 82 x 201 table the
    two bisections cost about 90 ns a pair, the guesses about half of that, and one
    iteration at 159,092 sites went from 19.1-19.7 to 15.8-16.6 ms (best of eight,
    ``benchmarks/bench_relax.py --floor --law rod``, results
    ``relax-floor-rod-bisection.json`` and ``relax-floor-rod.json``).
    """
    n = grid.shape[0]
    g = (x - grid[0]) / (grid[n - 1] - grid[0]) * (n - 1)
    if g >= 0.0:                        # False for NaN and for x < grid[0]
        k = n - 2
        if g < n - 2:
            k = int(g)
        if grid[k] <= x and (k == n - 2 or x < grid[k + 1]):
            return k
    lo = 0
    hi = grid.shape[0] - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if grid[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


#: Most buckets of :func:`offset_buckets` (2**16, 256 kB) [choice: a table with
#: finer offsets than span / 2**15 still gets the exact cell, by more than one
#: step of the correction].
BUCKETS_MAX = 1 << 16


def offset_buckets(offsets) -> np.ndarray:
    """The cell of the offsets at the lower edge of each of B equal buckets.

    ``buckets[b]`` is the largest ``k <= K - 2`` with ``offsets[k] <= o_0 + b w``,
    ``w = (o_{K-1} - o_0) / B``, B the smallest power of two of at least twice
    the span over the smallest spacing (at most :data:`BUCKETS_MAX`): a bucket
    then holds at most one offset, and :func:`offset_cell` finds the cell of a
    value in one multiplication, one table read and about one comparison,
    where the bisection of :func:`grid_cell` took about seven dependent steps (the
    rod law's offsets are not uniform, so the uniform guess brackets 2 % of the
    values).  The cell is exact however the bucket is rounded: the correction
    steps of :func:`offset_cell` end only on the cell's defining inequalities.

    Parameters
    ----------
    offsets : ndarray, shape (K,)
        Strictly increasing, K >= 2.

    Returns
    -------
    ndarray of int64, shape (B,)
    """
    offsets = np.asarray(offsets, dtype=np.float64)
    span = offsets[-1] - offsets[0]
    need = 2.0 * span / float(np.diff(offsets).min())
    count = min(1 << max(1, math.ceil(math.log2(need))), BUCKETS_MAX)
    edges = offsets[0] + np.arange(count) * (span / count)
    cells = np.searchsorted(offsets, edges, side="right") - 1
    return np.clip(cells, 0, offsets.size - 2).astype(np.int64)


@numba.njit(**_INLINE)
def offset_cell(grid, x, buckets, scale):  # pragma: no cover - compiled
    """:func:`grid_cell` of ``grid`` at ``x`` (``grid[0] <= x``, not NaN) from its
    bucket table (:func:`offset_buckets`; ``scale`` = buckets / span): the bucket's
    cell, moved up while the next offset is <= x and down while its own is > x."""
    n = grid.shape[0]
    b = int((x - grid[0]) * scale)
    if b < 0:
        b = 0
    elif b >= buckets.shape[0]:
        b = buckets.shape[0] - 1
    k = buckets[b]
    while k < n - 2 and grid[k + 1] <= x:
        k += 1
    while k > 0 and grid[k] > x:
        k -= 1
    return k


@numba.njit(**_INLINE)
def bucket_scale(offsets, buckets):  # pragma: no cover - compiled
    """``scale`` of :func:`offset_cell`: buckets per metre of the offsets' span (a
    float; compiled, so that the fused contact pass computes it as the tests do)."""
    return buckets.shape[0] / (offsets[offsets.shape[0] - 1] - offsets[0])


@numba.njit(**_INLINE)
def lookup(dx, d, active, offsets, fractions, release, force,
           normal):  # pragma: no cover - compiled
    """``(P, N, |dP/d delta_y|, engaged)`` of one pair from one table.

    The per-pair body of :func:`interpolate` (the fused contact pass,
    :func:`fftpillar._contactpass.pair_forces`, has the same operations written
    out in its loop, which numba compiles faster than this function inlined, and
    the offsets' cell from their bucket table): ``(0.0, 0.0, 0.0, False)`` where
    the pair is not engaged.

    Parameters
    ----------
    dx, d : float
        Lateral offset (m, any sign) and shear displacement delta_y (m).
    active : bool
        ``d <= 2R``.
    offsets, fractions, release, force, normal : ndarray
        The table's grids and values, as for :func:`interpolate`.
    """
    n_off = offsets.shape[0]
    a = abs(dx)
    if not active or not a <= offsets[n_off - 1]:
        return 0.0, 0.0, 0.0, False
    k = grid_cell(offsets, a)
    u = (a - offsets[k]) / (offsets[k + 1] - offsets[k])
    r = release[k] + u * (release[k + 1] - release[k])
    if not (d >= 0.0 and d < r):
        return 0.0, 0.0, 0.0, False
    t = d / r
    m = grid_cell(fractions, t)
    dt = fractions[m + 1] - fractions[m]
    v = (t - fractions[m]) / dt
    lo = force[k, m] + u * (force[k + 1, m] - force[k, m])
    hi = force[k, m + 1] + u * (force[k + 1, m + 1] - force[k, m + 1])
    p_value = lo + v * (hi - lo)
    slope = abs((hi - lo) / dt / r)
    lo = normal[k, m] + u * (normal[k + 1, m] - normal[k, m])
    hi = normal[k, m + 1] + u * (normal[k + 1, m + 1] - normal[k, m + 1])
    return p_value, lo + v * (hi - lo), slope, True


@numba.njit(**_JIT)
def interpolate(dx, delta_y, active, offsets, fractions, release, force, normal,
                p_out, n_out, k_out, on_out):  # pragma: no cover - compiled
    """Engagement, P, N and |dP/d delta_y| of P pairs from one table (in place).

    Parameters
    ----------
    dx, delta_y : ndarray, shape (P,)
        Lateral offset (m, any sign) and shear displacement (m) of each pair.
    active : ndarray of bool, shape (P,)
        ``d <= 2R``.
    offsets, fractions, release : ndarray, shapes (K,), (M,), (K,)
        The table's grids (m, -, m).
    force, normal : ndarray, shape (K, M)
        Tabulated P (N) and N (N).
    p_out, n_out, k_out : ndarray, shape (P,)
        Written: P (N), N (N) and |dP/d delta_y| (N/m); 0 where not engaged.
    on_out : ndarray of bool, shape (P,)
        Written: engaged.
    """
    for p in range(dx.shape[0]):
        p_out[p], n_out[p], k_out[p], on_out[p] = lookup(
            dx[p], delta_y[p], active[p], offsets, fractions, release, force, normal)
