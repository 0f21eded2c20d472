"""The FFT grids of the substrates: the transform cost model and the padding rule.

The substrate operators (:mod:`fftpillar.fftsubstrate`) transform fields on
rectangular grids: an open patch's index box zero-padded for its linear
convolution (:func:`open_padded_shape`), a periodic layer's Smith-normal-form grid
(:mod:`fftpillar.supercell`).  :func:`fft_cost` models the time of one transform
pair on a grid, so that the supercell search can rank cells by speed
(:func:`fftpillar.supercell.find_supercell` with ``min_sites``).

A leaf module: it imports no other fftpillar module.  Units: seconds (the cost
model); grid sizes are integers.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FFT_C0", "FFT_PRIME_WEIGHTS", "FFT_LARGE_PRIME_SLOPE", "FFT_LARGE_PRIME_CAP",
           "FFT_HUGE_PRIME_WEIGHT", "FFT_ODD_ROW_FACTOR", "check_shape", "fft_cost",
           "fft_cost_points", "cost_floor", "open_padded_shape", "smooth_padded_shape",
           "open_padded_candidates", "PAD_PRIMES", "PAD_MIN_GAIN", "PAD_MIN_POINTS"]


def check_shape(shape):
    """``(n1, n2)`` as Python ints: two positive integers, else ``ValueError``
    naming ``shape`` (a patch's index box or a grid)."""
    try:
        n1, n2 = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape: got {shape!r}; expected two positive integers") from None
    if n1 < 1 or n2 < 1 or (n1, n2) != tuple(shape):
        raise ValueError(f"shape: got {shape!r}; expected two positive integers "
                         "(an empty patch has no pillars)")
    return n1, n2




#: Modelled cost of one batched rfft2 + irfft2 of both components (the transform
#: pair of one substrate application), per grid point: ``FFT_C0`` plus, for every
#: prime factor p of the number of grid points (with multiplicity), ``w(p)``:
#: ``FFT_PRIME_WEIGHTS[p]`` for the primes FFTW has fast codelets for, else
#: ``min(FFT_LARGE_PRIME_SLOPE * p, FFT_LARGE_PRIME_CAP)`` (generic O(p) butterflies
#: up to p ~ 53, a plateau of FFTW's other algorithms beyond) up to p = 127, and
#: ``FFT_HUGE_PRIME_WEIGHT`` above (Rader-type transforms, measured between 37 and
#: 660 ns per point for lengths with a prime factor 1009 .. 63713, the worst the odd
#: prime lengths themselves: a deliberately heavy weight).  On a single-row grid
#: (d1 = 1) of odd length the weights of the primes above 13 are multiplied by
#: ``FFT_ODD_ROW_FACTOR`` (the odd real-to-complex transforms of such lengths were
#: measured 1.9 - 3.7 times slower than the model without it, e.g. 57889 = 13 61 73,
#: while even lengths and multi-row grids, e.g. (17, 3485), follow it to ~10 %).
#: Seconds per point,
#: one thread, ``FFTW_MEASURE`` [measured on the 2-core development machine by
#: benchmarks/bench_fftcost.py (benchmarks/results/fftcost.json; 9 % rms error over
#: 71 grids); the model only ranks cells, so a machine that differs by tens of per
#: cent picks the same or an equally fast cell].
FFT_C0 = 0.0
FFT_PRIME_WEIGHTS = {2: 0.374e-9, 3: 1.026e-9, 5: 1.772e-9, 7: 1.960e-9, 11: 3.351e-9,
                     13: 2.699e-9}
FFT_LARGE_PRIME_SLOPE = 0.521e-9
FFT_LARGE_PRIME_CAP = 32.1e-9
FFT_HUGE_PRIME_WEIGHT = 150e-9
FFT_ODD_ROW_FACTOR = 3.0


def _prime_weight(p: int) -> float:
    """``w(p)`` of the FFT cost model, s per grid point (see :data:`FFT_PRIME_WEIGHTS`)."""
    if p in FFT_PRIME_WEIGHTS:
        return FFT_PRIME_WEIGHTS[p]
    if p > 127:
        return FFT_HUGE_PRIME_WEIGHT
    return min(FFT_LARGE_PRIME_SLOPE * p, FFT_LARGE_PRIME_CAP)


def _prime_factors(n: int) -> list:
    """Prime factors of a positive integer, with multiplicity, ascending."""
    out, p = [], 2
    while p * p <= n:
        while n % p == 0:
            out.append(p)
            n //= p
        p += 1 if p == 2 else 2
    if n > 1:
        out.append(n)
    return out


def fft_cost(grid_shape) -> float:
    """Modelled time, s, of one batched rfft2 + irfft2 of both components of a grid.

    ``d1 d2 (FFT_C0 + sum_p w(p))`` over the prime factors p of ``d1 d2`` (see
    :data:`FFT_PRIME_WEIGHTS`; weights of primes above 13 times
    ``FFT_ODD_ROW_FACTOR`` when ``d1 = 1`` and ``d2`` is odd): the transform pair of one substrate application on a
    periodic layer's Smith-normal-form grid, one thread.  Smooth lengths (factors 2,
    3, 5) cost 6 - 10 ns per point on the development machine; a factor 41 or 101
    adds 20 - 30 ns.

    Parameters
    ----------
    grid_shape : tuple of int
        ``(d1, d2)``, positive.

    Returns
    -------
    float
        s (a model, calibrated by benchmarks/bench_fftcost.py; use it to rank grids).
    """
    d1, d2 = check_shape(grid_shape)
    n = d1 * d2
    odd_row = FFT_ODD_ROW_FACTOR if d1 == 1 and d2 % 2 == 1 else 1.0
    return n * (FFT_C0 + sum(_prime_weight(p) * (odd_row if p > 13 else 1.0)
                             for p in _prime_factors(n)))


def fft_cost_points(n: np.ndarray, single_row) -> np.ndarray:
    """:func:`fft_cost` of grids of ``n`` points (int64 array, n >= 1), vectorised.

    ``single_row`` (bool array like ``n``) marks the grids with ``d1 = 1``; besides
    that the model depends on the grid only through ``d1 d2``.  Trial division by
    the primes up to ``sqrt(max n)``; the cofactor left (1 or a prime) is weighed
    by :func:`_prime_weight` (memoised per distinct value).
    """
    n = np.asarray(n, dtype=np.int64)
    rest = n.copy()
    per_point = np.full(n.shape, FFT_C0)
    large = np.zeros(n.shape)                    # weights of the primes above 13
    limit = math.isqrt(int(n.max())) if n.size else 1
    sieve = np.ones(limit + 1, dtype=bool)
    sieve[:2] = False
    for k in range(2, math.isqrt(limit) + 1):
        if sieve[k]:
            sieve[k * k::k] = False
    for p in np.flatnonzero(sieve):
        p = int(p)
        w = _prime_weight(p)
        acc = large if p > 13 else per_point
        hit = rest % p == 0
        while np.any(hit):
            acc[hit] += w
            rest[hit] //= p
            hit = rest % p == 0
    big = rest > 1
    if np.any(big):
        vals, inv = np.unique(rest[big], return_inverse=True)
        weights = np.array([_prime_weight(int(v)) for v in vals])[inv]
        small = vals[inv] <= 13
        per_point[big] += np.where(small, weights, 0.0)
        large[big] += np.where(small, 0.0, weights)
    odd_row = np.asarray(single_row, dtype=bool) & (n % 2 == 1)
    return n * (per_point + np.where(odd_row, FFT_ODD_ROW_FACTOR, 1.0) * large)



def _primes_upto(n: int) -> list:
    """The primes <= n, ascending."""
    return [k for k in range(2, n + 1) if _prime_factors(k) == [k]]


#: Smallest ``w(p) / ln p`` over the primes: it is that of p = 2 (0.54 ns); the
#: primes up to 1000 are scanned, and one beyond (weight FFT_HUGE_PRIME_WEIGHT)
#: would need ln p > 277 to go below it
_KAPPA = min(_prime_weight(p) / math.log(p) for p in _primes_upto(1000))


def cost_floor(n: float) -> float:
    """A lower bound, s, of :func:`fft_cost` of any grid of ``n`` points.

    Every prime factor p costs ``w(p) >= kappa ln p`` (kappa the smallest
    ``w(p) / ln p``) and the factors' logarithms sum to ``ln n``, so
    ``fft_cost >= n (FFT_C0 + kappa ln n)``: the bound that stops the cheapest-cell
    search (:func:`fftpillar.supercell.find_supercell`).
    """
    return n * (FFT_C0 + _KAPPA * math.log(max(n, 1)))


# ------------------------------------------------------------------ FFT grid rule
#: Primes of the candidate lengths of an open patch's padded grid: those FFTW has
#: fast codelets for (:data:`FFT_PRIME_WEIGHTS`).
PAD_PRIMES = (2, 3, 5, 7, 11, 13)
#: Least modelled saving, as a fraction of the old rule's cost, for which
#: :func:`open_padded_shape` leaves the old rule's grid (:func:`smooth_padded_shape`)
#: [choice: the cost model ranks cells within 20 % of their measured times
#: (benchmarks/results/fftcost.json), so a smaller predicted saving is not a
#: measured one, and a change of grid changes the results' rounding].
PAD_MIN_GAIN = 0.2
#: Grid points of the old rule's grid below which :func:`open_padded_shape` keeps
#: it: 2**16 [choice: on such grids a transform pair takes < 0.2 ms and an
#: iteration's other work dominates; the 41 x 41 patch's (84, 84) instead of
#: (90, 90) measured 0.073 against 0.091 ms
#: (benchmarks/results/fftcost-ranking-cells.json), a few per cent of an iteration,
#: and would change the built-in examples' curves (within the solver's tolerance:
#: the open mass weighting depends on the grid)].
PAD_MIN_POINTS = 1 << 16


def smooth_padded_shape(grid_shape) -> tuple:
    """The old padding rule: per axis the smallest even 5-smooth ``M_i >= 2 N_i - 1``.

    ``scipy.fft.next_fast_len(2 N_i - 1, real=True)``, raised to the next such even
    number if odd (odd sizes ran ~3x slower per point, :ref:`model-relaxation`):
    the rule :func:`open_padded_shape` starts from, and keeps unless a grid is
    modelled at least :data:`PAD_MIN_GAIN` cheaper.

    Parameters
    ----------
    grid_shape : tuple of int
        The patch's index box (N1, N2) (or any number of positive lengths).

    Returns
    -------
    tuple of int
        (M1, M2).
    """
    import scipy.fft  # third-party only: fftgrid imports no other fftpillar module

    out = []
    for n in grid_shape:
        m = scipy.fft.next_fast_len(2 * int(n) - 1, real=True)
        while m % 2:
            m = scipy.fft.next_fast_len(m + 1, real=True)
        out.append(int(m))
    return tuple(out)


def _smooth_numbers(lo: int, hi: int) -> list:
    """The even integers in [lo, hi] whose prime factors are all in PAD_PRIMES."""
    found = [1]
    for p in PAD_PRIMES:
        more = []
        for m in found:
            m *= p
            while m <= hi:
                more.append(m)
                m *= p
        found += more
    return sorted(m for m in found if m >= lo and m % 2 == 0)


def open_padded_candidates(grid_shape) -> tuple:
    """Per axis, the lengths the padding rule weighs (lists of int, ascending).

    The even ``M >= 2 N - 1`` with prime factors in :data:`PAD_PRIMES`, up to the
    larger of the old rule's length and the next power of two, that no shorter
    candidate beats on the per-point cost of its factors (``sum w(p)``, the Pareto
    front of length and cost: a dominated length can never make a cheaper grid,
    since a grid's modelled cost is ``M1 M2`` times the sum of both axes' terms).
    """
    old = smooth_padded_shape(grid_shape)
    out = []
    for n, m_old in zip(check_shape(grid_shape), old):
        lo = 2 * n - 1 + (2 * n - 1) % 2
        hi = max(m_old, 1 << (lo - 1).bit_length())
        front, best = [], math.inf
        for m in _smooth_numbers(lo, hi):
            w = sum(_prime_weight(p) for p in _prime_factors(m))
            if w < best:
                front.append(m)
                best = w
        out.append(front)
    return tuple(out)


def open_padded_shape(grid_shape) -> tuple:
    """Padded FFT grid of an open patch: the fastest grid ``M_i >= 2 N_i - 1``.

    The rule that places an open patch's index box ``(N1, N2)`` on the grid of its
    zero-padded linear convolution (the FFT substrate, and the memory estimate that
    precedes it).  Among the grids of :func:`open_padded_candidates` (even lengths
    of small primes, at least as large as the convolution needs), the one of least
    modelled cost (:func:`fft_cost`, calibrated by measurement); the old rule's
    grid (:func:`smooth_padded_shape`, the smallest even 5-smooth lengths) unless
    that one is modelled at least :data:`PAD_MIN_GAIN` cheaper, and on grids of
    fewer than :data:`PAD_MIN_POINTS` points (the built-in examples' patches).  A larger grid may
    be the faster: ``(512, 768)`` for a ``233 x 369`` patch instead of
    ``(480, 750)``.  The zero-padded convolution is exact on any grid of at least
    ``2 N_i - 1`` points per axis: the compliance changes only in rounding
    (4.5e-16 relative, 41 x 41 on (84, 84) against (90, 90)).  The open patches'
    mass weighting is built on the padded circulant embedding and changes with the
    grid (4e-3 relative there), and with it the relaxation's path: a run on
    another grid agrees within the solver's tolerance, not to the bit (1.1e-7
    relative in the shear stress of the paper-theta5 example), which is why small
    grids keep the old rule's (:data:`PAD_MIN_POINTS`).

    Parameters
    ----------
    grid_shape : tuple of int
        The patch's index box (N1, N2); a shape of another number of axes (one
        length) gets the old rule's lengths (the cost model is of 2-D grids).

    Returns
    -------
    tuple of int
        (M1, M2).
    """
    old = smooth_padded_shape(grid_shape)
    if len(old) != 2 or old[0] * old[1] < PAD_MIN_POINTS:
        return old
    first, second = open_padded_candidates(grid_shape)
    best = min(((m1, m2) for m1 in first for m2 in second),
               key=lambda g: (fft_cost(g), g[0] * g[1], g))
    if fft_cost(best) <= (1.0 - PAD_MIN_GAIN) * fft_cost(old):
        return best
    return old
