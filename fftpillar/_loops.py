"""Compiled inner loops of the FFT substrate's hot path (numba).

Three memory-bound passes of :class:`~fftpillar.fftsubstrate.FFTSubstrate` that numpy
can only write as several ufunc passes over the same data:

``multiply_rows``
    The 2 x 2 product per spectral bin, ``p = K s`` (one pass instead of six ufunc
    passes; the kernel is read once, not as an interleaved copy twice its size).
``scatter_box`` / ``gather_box``
    Forces (N, 2) in row-major site order into the component-major FFT input
    buffer (2, M1, M2), and displacements back; one pass each.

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

__all__ = ["multiply_rows", "scatter_box", "gather_box"]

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
