"""Compiled cell-list candidate search of the pillar pairs (numba).

:func:`fftpillar.contact.find_pairs` finds every (top, bottom) pair closer than a
cutoff r in two steps: this module's :func:`candidates` returns, in one compiled
pass, a superset of the pairs, and the caller then keeps the pairs whose minimum
image (``Layer.minimum_image``) has ``np.hypot <= r``, the one exact test.  The
pairs found are therefore those of the exact test whatever the candidates are, as
long as no pair within r is missed; the superset is only about speed.

Frame
-----
Positions are mapped to frame coordinates ``f = W (x - o)`` (``W`` a 2 x 2 matrix,
``o`` an origin, m).  Periodic cells: ``W = V^-1`` with ``V`` the physical cell
vectors (columns, m) and ``o = 0``, so a lattice translation by ``V t`` is
``f -> f + t``; open patches: ``W`` scales the bounding box of the bottom pillars to
the unit square.  The unit square is cut into ``n0 x n1`` bins and the bottom
pillars are sorted into them (a counting sort, O(M)).

Completeness
------------
A disk of radius r about a top pillar covers the frame interval ``g_k +- r |W_k|``
along coordinate k (``|W_k|`` the Euclidean norm of row k of W, exactly), so the
bins it touches are ``floor((g_k - h_k) n_k) .. floor((g_k + h_k) n_k)`` with
``h_k = r' |W_k|``.  In a periodic cell every unwrapped bin index ``B`` is one
image: bin ``B mod n`` shifted by ``floor(B / n)`` cells, so every image of every
bottom pillar within r' is visited once, and a pair is a candidate when some image
is within r'.  ``r' = r (1 + 1e-9) + 1e-12 s`` (s the coordinate scale, m) is wider
than r by far more than the rounding of any of these sums (~1e-16 s), so a pair
whose minimum image is within r (the caller's exact test) is always a candidate.
Rounding in the bin of a pillar near a bin edge moves it by one bin at most, which
the same margin covers (``h_k`` is ~1e-3 of a bin or more wider than needed).

Output: the candidates sorted by (i, j), each pair once (a bottom pillar reached
through several images, in cells smaller than 2 r, is kept once).

:func:`spread` estimates the bottom layer's spread of ``find_pairs`` in one
pass (the caller decides from it, with a rounding bound, whether the exact
numpy evaluation is needed), and :func:`differences` gathers the candidates'
separations before the minimum image.

Top pillars whose frame coordinates exceed ``2^50`` (about 10^15 cells or patch
sizes away) are not searched: bin indices would overflow.  The functions release
the GIL and are compiled on first use and cached on disk.  Inputs must be finite
(the caller checks them); shapes are not checked here.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["candidates", "spread", "differences", "MARGIN"]

_JIT = dict(nogil=True, cache=True, boundscheck=False, fastmath=False)

#: Relative widening of the cutoff in the candidate test [choice]: 1e-9 is ~10^7
#: times the rounding of a distance in float64 and costs ~1e-9 more candidates.
MARGIN = 1e-9

_FAR = 2.0 ** 50


@numba.njit(**_JIT)
def _bins(x_bot, o0, o1, w, periodic, n0, n1):  # pragma: no cover - compiled
    """Counting sort of the bottom pillars into bins.

    Returns ``(start, order, xs, ts)``: the pillars of bin ``b = b0 n1 + b1`` are
    ``order[start[b]:start[b + 1]]``, with their positions ``xs`` (m) and the whole
    cells ``ts`` each was moved by into the unit square (0 for open patches) in the
    same order, so that a bin is read from contiguous memory.
    """
    m = x_bot.shape[0]
    nb = n0 * n1
    bin_of = np.empty(m, np.int64)
    t = np.zeros((m, 2), np.int64)
    count = np.zeros(nb + 1, np.int64)
    for j in range(m):
        dx = x_bot[j, 0] - o0
        dy = x_bot[j, 1] - o1
        f0 = w[0] * dx + w[1] * dy
        f1 = w[2] * dx + w[3] * dy
        if periodic:
            a0 = math.floor(f0)
            a1 = math.floor(f1)
            f0 -= a0
            f1 -= a1
            t[j, 0] = np.int64(a0)
            t[j, 1] = np.int64(a1)
        b0 = min(max(np.int64(math.floor(f0 * n0)), 0), n0 - 1)
        b1 = min(max(np.int64(math.floor(f1 * n1)), 0), n1 - 1)
        b = b0 * n1 + b1
        bin_of[j] = b
        count[b + 1] += 1
    for b in range(nb):
        count[b + 1] += count[b]
    order = np.empty(m, np.int64)
    xs = np.empty((m, 2))
    ts = np.empty((m, 2), np.int64)
    fill = count[:nb].copy()
    for j in range(m):
        b = bin_of[j]
        q = fill[b]
        fill[b] = q + 1
        order[q] = j
        xs[q, 0] = x_bot[j, 0]
        xs[q, 1] = x_bot[j, 1]
        ts[q, 0] = t[j, 0]
        ts[q, 1] = t[j, 1]
    return count, order, xs, ts


@numba.njit(**_JIT)
def _grow(a, n):  # pragma: no cover - compiled
    out = np.empty(max(2 * a.shape[0], n), np.int64)
    out[:a.shape[0]] = a
    return out


@numba.njit(**_JIT)
def candidates(x_top, x_bot, o0, o1, w, v, periodic, cutoff, scale, n0, n1):
    # pragma: no cover - compiled
    """Candidate pairs (i, j): some image of bottom pillar j within r' of top i.

    Parameters
    ----------
    x_top : ndarray, shape (N, 2)
        Top pillar positions, m (finite).
    x_bot : ndarray, shape (M, 2)
        Bottom pillar positions, m (finite).
    o0, o1 : float
        Frame origin o, m.
    w : ndarray, shape (4,)
        Frame matrix W, row-major (w00, w01, w10, w11), 1/m.
    v : ndarray, shape (4,)
        Periodic: the physical cell vectors V = W^-1 (columns), row-major, m;
        read only when ``periodic``.
    periodic : bool
        Wrap bins and images (else bins outside the unit square are empty).
    cutoff : float
        r, m.
    scale : float
        Coordinate scale s of the margin, m (the largest |coordinate| of the
        bottom pillars plus the cell or box size); the top pillar's own
        |coordinates| are added per pillar.
    n0, n1 : int
        Bins per frame coordinate (>= 1).

    Returns
    -------
    i, j : ndarray of int64, shape (P,)
        Sorted by (i, j), without repeats.
    """
    start, order, xs, ts = _bins(x_bot, o0, o1, w, periodic, n0, n1)
    wn0 = math.sqrt(w[0] * w[0] + w[1] * w[1])
    wn1 = math.sqrt(w[2] * w[2] + w[3] * w[3])
    out_i = np.empty(4 * x_top.shape[0] + 16, np.int64)
    out_j = np.empty(4 * x_top.shape[0] + 16, np.int64)
    p = 0
    buf = np.empty(256, np.int64)
    for i in range(x_top.shape[0]):
        x = x_top[i, 0]
        y = x_top[i, 1]
        rr = cutoff * (1.0 + MARGIN) + 1e-12 * (scale + abs(x) + abs(y))
        rr2 = rr * rr
        dx = x - o0
        dy = y - o1
        g0 = w[0] * dx + w[1] * dy
        g1 = w[2] * dx + w[3] * dy
        h0 = rr * wn0
        h1 = rr * wn1
        if abs(g0) + h0 > _FAR or abs(g1) + h1 > _FAR:
            continue
        lo0 = np.int64(math.floor((g0 - h0) * n0))
        hi0 = np.int64(math.floor((g0 + h0) * n0))
        lo1 = np.int64(math.floor((g1 - h1) * n1))
        hi1 = np.int64(math.floor((g1 + h1) * n1))
        if not periodic:
            lo0 = max(lo0, 0)
            hi0 = min(hi0, n0 - 1)
            lo1 = max(lo1, 0)
            hi1 = min(hi1, n1 - 1)
        c1_lo = lo1 % n1           # Python semantics in numba: 0 <= c < n
        s1_lo = (lo1 - c1_lo) // n1
        k = 0
        for bb0 in range(lo0, hi0 + 1):
            c0 = bb0 % n0
            s0 = (bb0 - c0) // n0
            row = c0 * n1
            c1 = c1_lo
            s1 = s1_lo
            for _ in range(lo1, hi1 + 1):
                b = row + c1
                for q in range(start[b], start[b + 1]):
                    d0 = x - xs[q, 0]
                    d1 = y - xs[q, 1]
                    if periodic:
                        u0 = float(s0 - ts[q, 0])
                        u1 = float(s1 - ts[q, 1])
                        d0 -= v[0] * u0 + v[1] * u1
                        d1 -= v[2] * u0 + v[3] * u1
                    if d0 * d0 + d1 * d1 <= rr2:
                        if k == buf.shape[0]:
                            buf = _grow(buf, k + 1)
                        buf[k] = order[q]
                        k += 1
                c1 += 1
                if c1 == n1:
                    c1 = 0
                    s1 += 1
        # insertion sort (a few entries), then append without repeats
        for a in range(1, k):
            key = buf[a]
            b = a - 1
            while b >= 0 and buf[b] > key:
                buf[b + 1] = buf[b]
                b -= 1
            buf[b + 1] = key
        if p + k > out_i.shape[0]:
            out_i = _grow(out_i, p + k)
            out_j = _grow(out_j, p + k)
        for a in range(k):
            if a > 0 and buf[a] == buf[a - 1]:
                continue
            out_i[p] = i
            out_j[p] = buf[a]
            p += 1
    return out_i[:p].copy(), out_j[:p].copy()


@numba.njit(**_JIT)
def spread(x_bot, ref, reach):  # pragma: no cover - compiled
    """An estimate of the spread D of :func:`fftpillar.contact.find_pairs` without
    minimum images: ``max_j |d_j - mean(d)|`` with ``d_j = x_bot[j] - ref[j]``.

    Where every ``|d_j| < reach`` (half the shortest cell vector, or infinity for
    an open patch), ``d_j`` is its own minimum image, so this differs from D only
    by rounding (bounded by the caller).

    Returns
    -------
    (float, float, bool)
        The estimate (m), ``max_j |d_j|`` (m), and whether every ``|d_j| < reach``
        (if not, the estimate is not computed: 0).
    """
    m = x_bot.shape[0]
    s0 = 0.0
    s1 = 0.0
    big = 0.0
    r2 = reach * reach
    for j in range(m):
        d0 = x_bot[j, 0] - ref[j, 0]
        d1 = x_bot[j, 1] - ref[j, 1]
        q = d0 * d0 + d1 * d1
        if not q < r2:
            return 0.0, 0.0, False
        big = max(big, q)
        s0 += d0
        s1 += d1
    c0 = s0 / m
    c1 = s1 / m
    best = 0.0
    for j in range(m):
        e0 = (x_bot[j, 0] - ref[j, 0]) - c0
        e1 = (x_bot[j, 1] - ref[j, 1]) - c1
        best = max(best, e0 * e0 + e1 * e1)
    return math.sqrt(best), math.sqrt(big), True


@numba.njit(**_JIT)
def differences(x_top, x_bot, i, j):  # pragma: no cover - compiled
    """``x_top[i] - x_bot[j]``, shape (P, 2), m (numpy's gather and subtraction,
    bit for bit: one subtraction per entry)."""
    p = i.shape[0]
    out = np.empty((p, 2))
    for k in range(p):
        a = i[k]
        b = j[k]
        out[k, 0] = x_top[a, 0] - x_bot[b, 0]
        out[k, 1] = x_top[a, 1] - x_bot[b, 1]
    return out
