"""Compiled inner loops of the FFT substrate's hot path (numba).

Memory-bound passes of :class:`~fftpillar.fftsubstrate.FFTSubstrate` (and of the
fused compliance update of :mod:`fftpillar.model`) that numpy can only write as
several ufunc passes over the same data:

``multiply_rows``
    The 2 x 2 product per spectral bin, ``p = K s`` (one pass instead of six ufunc
    passes; the kernel is read once, not as an interleaved copy twice its size).
``scatter_box`` / ``gather_box``
    Forces (N, 2) in row-major site order into the component-major FFT input
    buffer (2, M1, M2), and displacements back; one pass each.
``scatter_component``
    One component of the forces into its plane of that buffer (the first stage
    of an application run as two halves, one component per thread:
    :meth:`fftpillar.fftsubstrate.KernelOperator.halves`).
``pair_direction`` / ``linear_update``
    The compliance-form mass weighting ``F - k_bar P F``, and the update
    ``C x = C x_prev + s C g`` of a move ``x = x_prev + s g`` with its rounding
    test (:meth:`fftpillar.model.Model.force_function`).

Arithmetic: each output is ``a * x + b * y`` evaluated as two products and one sum in
that order, in float64 without fused multiply-add (numba does not contract without
``fastmath``), i.e. the same operations, in the same order, as the numpy reference
``a * x + b * y``; results are bit-identical to it (tested).  The functions release
the GIL (``nogil``), so row ranges can run on several threads at once; they are
compiled on first use and cached on disk (``cache=True``).

Shapes are not checked here: the callers own the buffers.
"""

from __future__ import annotations

import numba

__all__ = ["multiply_rows", "scatter_box", "scatter_component", "gather_box",
           "pair_direction", "linear_update"]

_JIT = dict(nogil=True, cache=True, boundscheck=False, fastmath=False)


@numba.njit(**_JIT)
def multiply_rows(k, s, p, r0, r1):  # pragma: no cover - compiled
    """``p = K s`` per bin on rows ``r0 <= i < r1``.

    Parameters
    ----------
    k : ndarray, shape (3, M1, H), float64
        Symmetric 2 x 2 kernel per bin: components xx, xy, yy (real).
    s : ndarray, shape (2, M1, 2 H), float64
        The two spectra (x, y components) as float views of complex (re, im) pairs.
    p : ndarray, shape (2, M1, 2 H), float64
        Output, same layout as ``s``; may be ``s`` itself (each bin's four inputs
        are read before its four outputs are written).
    r0, r1 : int
        Row range.
    """
    h = k.shape[2]
    for i in range(r0, r1):
        for j in range(h):
            kxx = k[0, i, j]
            kxy = k[1, i, j]
            kyy = k[2, i, j]
            ar = s[0, i, 2 * j]
            ai = s[0, i, 2 * j + 1]
            br = s[1, i, 2 * j]
            bi = s[1, i, 2 * j + 1]
            p[0, i, 2 * j] = kxx * ar + kxy * br
            p[0, i, 2 * j + 1] = kxx * ai + kxy * bi
            p[1, i, 2 * j] = kxy * ar + kyy * br
            p[1, i, 2 * j + 1] = kxy * ai + kyy * bi


@numba.njit(**_JIT)
def scatter_box(f, buf, n2, r0, r1):  # pragma: no cover - compiled
    """``buf[c, i, j] = f[i n2 + j, c]`` for rows ``r0 <= i < r1``, ``j < n2``.

    Parameters
    ----------
    f : ndarray, shape (n1 n2, 2), float64
        Row-major box of n1 x n2 sites (``r1 <= n1``).
    buf : ndarray, shape (2, M1, M2), float64, ``M1 >= n1``, ``M2 >= n2``
        Only the box part of the given rows is written.
    n2 : int
    r0, r1 : int
        Row range.
    """
    for i in range(r0, r1):
        for j in range(n2):
            buf[0, i, j] = f[i * n2 + j, 0]
            buf[1, i, j] = f[i * n2 + j, 1]


@numba.njit(**_JIT)
def scatter_component(f, buf, n2, c, r0, r1):  # pragma: no cover - compiled
    """``buf[c, i, j] = f[i n2 + j, c]`` for rows ``r0 <= i < r1``, ``j < n2``
    (:func:`scatter_box` of one component ``c``; the other plane is not touched)."""
    for i in range(r0, r1):
        for j in range(n2):
            buf[c, i, j] = f[i * n2 + j, c]


@numba.njit(**_JIT)
def gather_box(out, u, n2, r0, r1):  # pragma: no cover - compiled
    """``u[i n2 + j, c] = out[c, i, j]`` for rows ``r0 <= i < r1``, ``j < n2``.

    Parameters
    ----------
    out : ndarray, shape (2, M1, M2), float64
    u : ndarray, shape (n1 n2, 2), float64
    n2 : int
    r0, r1 : int
        Row range.
    """
    for i in range(r0, r1):
        for j in range(n2):
            u[i * n2 + j, 0] = out[0, i, j]
            u[i * n2 + j, 1] = out[1, i, j]


@numba.njit(**_JIT)
def pair_direction(F, pf_top, pf_bot, k_bar, out, keep):  # pragma: no cover - compiled
    """``out = keep = F - k_bar [pf_top; pf_bot]``; the index of its largest |entry|.

    The compliance-form mass weighting of :meth:`fftpillar.model.Model.preconditioner`
    (``(I + k_bar C)^-1 F = F - k_bar P F``) in one pass, each entry evaluated as
    ``F + pf * (-k_bar)`` (the numpy reference ``np.multiply(pf, -k_bar); out += F``,
    bit for bit), written twice: to the caller's array and to a private copy.

    Parameters
    ----------
    F : ndarray, shape (n, 2)
    pf_top, pf_bot : ndarray, shapes (N, 2) and (n - N, 2)
        ``P F`` of the two layers.
    k_bar : float
    out, keep : ndarray, shape (n, 2)
        Outputs (distinct arrays).

    Returns
    -------
    (int, int)
        Row and column of the first entry of largest magnitude (0, 0 if all zero).
    """
    n_top = pf_top.shape[0]
    nk = -k_bar
    best, m0, m1 = -1.0, 0, 0
    for r in range(F.shape[0]):
        for c in range(2):
            if r < n_top:
                v = F[r, c] + pf_top[r, c] * nk
            else:
                v = F[r, c] + pf_bot[r - n_top, c] * nk
            out[r, c] = v
            keep[r, c] = v
            a = abs(v)
            if a > best:
                best, m0, m1 = a, r, c
    return m0, m1


@numba.njit(**_JIT)
def _update_range(xf, pf, gf, cf, uf, s, k0, k1, off, acc):  # pragma: no cover
    """Entries ``k0 <= k < k1`` of :func:`linear_update` (``cf[k - off]`` is C g)."""
    rmax, xmax, total = acc
    for k in range(k0, k1):
        xv = xf[k]
        res = abs((xv - pf[k]) - s * gf[k])
        total += res                     # NaN-sticky: a non-finite entry fails
        rmax = max(rmax, res)
        xmax = max(xmax, abs(xv))
        pf[k] = xv
        uf[k] = uf[k] + s * cf[k - off]
    return rmax, xmax, total


@numba.njit(**_JIT)
def linear_update(x, x_prev, g, m0, m1, cg_top, cg_bot, uv):  # pragma: no cover
    """``uv += s [cg_top; cg_bot]`` (in place) where ``x - x_prev = s g`` to rounding.

    The step length is read at the largest entry of g, ``s = (x - x_prev)[m] / g[m]``,
    and the move is accepted when every entry satisfies
    ``|x - x_prev - s g| <= 8 u (max|x| + |s| max|g|)`` (u = 2^-53): the rounding
    of ``x = x_prev + s g`` evaluated in float64 is at most ``u (|x| + 2 |s g|)``
    per entry, and the error of ``s`` read at the largest entry adds at most
    ``u (|x_m| + 3 |s g_m|)``, so a move made as ``x_prev + s g`` always passes, and
    one that passes differs from it by rounding only.  Then, with ``cg = C g`` and
    ``uv = C x_prev`` on entry, ``uv`` is ``C x`` to rounding on return.  A
    non-finite entry fails.  One pass; ``x_prev`` is overwritten with ``x`` and
    ``uv`` updated whatever the outcome (a caller that is refused recomputes both).

    Parameters
    ----------
    x, x_prev, g : ndarray, shape (n, 2), C-contiguous
    m0, m1 : int
        Row and column of the largest |entry| of g.
    cg_top, cg_bot : ndarray, shapes (N, 2) and (n - N, 2), C-contiguous
        ``C g`` of the two layers.
    uv : ndarray, shape (n, 2), C-contiguous
        ``C x_prev`` on entry, ``C x`` on return if accepted.

    Returns
    -------
    bool
        Whether the move was accepted.
    """
    gm = g[m0, m1]
    if not gm != 0.0:
        return False
    s = (x[m0, m1] - x_prev[m0, m1]) / gm
    xf, pf, gf, uf = x.reshape(-1), x_prev.reshape(-1), g.reshape(-1), uv.reshape(-1)
    ct, cb = cg_top.reshape(-1), cg_bot.reshape(-1)
    nt = ct.shape[0]
    acc = _update_range(xf, pf, gf, ct, uf, s, 0, nt, 0, (0.0, 0.0, 0.0))
    rmax, xmax, total = _update_range(xf, pf, gf, cb, uf, s, nt, xf.shape[0], nt, acc)
    tol = 8.0 * 2.0 ** -53 * (xmax + abs(s) * abs(gm))
    return total == total and rmax <= tol
