"""Tests of fftpillar.fftgrid: the FFT cost model, its lower bound and the padding
rule of open patches (and that fftpillar.lattice still offers their names).

The cost model is a sum of float weights: its two implementations agree to
rounding (1e-12 relative is generous).  Grid sizes are integers, compared exactly.
"""

import math

import numpy as np
import pytest

from fftpillar import fftgrid, lattice, supercell
from fftpillar.fftgrid import check_shape, cost_floor, fft_cost, fft_cost_points
from fftpillar.fftgrid import open_padded_shape, smooth_padded_shape


def test_fft_cost_vectorised_agrees_with_scalar_model():
    # second implementation of the same model: per-value trial division (fft_cost)
    # against the sieve-based vectorised one; the same sums of float weights in the
    # same ascending order of factors, so 1e-12 relative is generous.
    n = np.arange(1, 3001, dtype=np.int64)
    got = fft_cost_points(n, np.ones(n.shape, bool))
    want = [fft_cost((1, int(k))) for k in n]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # several rows (n = 2 * k on a (2, k) grid): no odd-row factor
    got = fft_cost_points(2 * n, np.zeros(n.shape, bool))
    want = [fft_cost((2, int(k))) for k in n]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # an odd single row with a large factor costs more than the same points in rows
    assert fft_cost((1, 13 * 61 * 73)) > 2 * fft_cost((13, 61 * 73))
    # on several rows the model depends on the grid only through d1 d2; it prefers
    # smooth lengths
    assert fft_cost((17, 3485)) == pytest.approx(fft_cost((5, 11849)), rel=1e-15)
    assert fft_cost((1, 2**16)) < fft_cost((1, 41 * 1600))
    assert fft_cost((1, 3 * 2**15)) < fft_cost((1, 101 * 1000))



def test_cost_floor_bounds_every_grid_of_that_size():
    # the stopping rule of the cheapest-cell search: no grid of n points may cost
    # less than cost_floor(n).  Every (d1, d2) with d1 d2 = n for n up to 3000, on
    # one row and on several, against the scalar model (second implementation of
    # the bound: the model itself).  The bound is reached by powers of two (w(2)
    # over ln 2 is the smallest ratio): to rounding.
    for n in range(1, 3001):
        floor = cost_floor(n)
        for d1 in (d for d in range(1, math.isqrt(n) + 1) if n % d == 0):
            assert fft_cost((d1, n // d1)) >= floor * (1 - 1e-12), (d1, n // d1)
    for k in range(1, 21):
        assert fft_cost((2, 2 ** k // 2 or 1)) == pytest.approx(cost_floor(2 ** k),
                                                                rel=1e-12)


def _smooth(m):
    for p in (2, 3, 5):
        while m % p == 0:
            m //= p
    return m == 1


@pytest.mark.parametrize("n", [1, 2, 3, 7, 23, 45, 64, 100, 1013, 2000])
def test_smooth_padded_shape_is_the_smallest_even_smooth_size(n):
    # brute force: the smallest even 5-smooth m >= 2 n - 1, per axis (the old rule)
    want = next(m for m in range(2 * n - 1, 8 * n + 8) if m % 2 == 0 and _smooth(m))
    assert smooth_padded_shape((n, 3)) == (want, smooth_padded_shape((3,))[0])
    assert smooth_padded_shape((n,)) == (want,) == open_padded_shape((n,))


def _factors_ok(m):
    for p in fftgrid.PAD_PRIMES:
        while m % p == 0:
            m //= p
    return m == 1


@pytest.mark.parametrize("shape", [(1, 6), (7, 6), (14, 14), (41, 41), (1, 45), (64, 1013),
                                   (200, 200), (233, 369), (150, 150), (300, 300),
                                   (500, 500), (1000, 1000)])
def test_open_padded_shape_is_the_cheapest_grid_by_brute_force(shape):
    # Brute force over every even grid of small primes from 2 N - 1 up to the next
    # power of two (or the old rule's length, if larger): the chosen grid holds the
    # linear convolution, and no grid is modelled cheaper than it (the Pareto
    # pruning of open_padded_candidates loses nothing); it is the old rule's grid
    # unless the best is modelled at least PAD_MIN_GAIN cheaper, or the old grid
    # has fewer than PAD_MIN_POINTS points.
    old = smooth_padded_shape(shape)
    axes = []
    for n, m_old in zip(shape, old):
        hi = max(m_old, 1 << (2 * n - 2).bit_length())
        axes.append([m for m in range(2 * n - 1, hi + 1) if m % 2 == 0 and _factors_ok(m)])
    best = min(fft_cost((a, b)) for a in axes[0] for b in axes[1])
    got = open_padded_shape(shape)
    assert all(m >= 2 * n - 1 and m % 2 == 0 and _factors_ok(m)
               for m, n in zip(got, shape))
    if old[0] * old[1] < fftgrid.PAD_MIN_POINTS:
        assert got == old
    elif best <= (1 - fftgrid.PAD_MIN_GAIN) * fft_cost(old):
        assert fft_cost(got) == best < fft_cost(old)
    else:
        assert got == old


def test_open_padded_shape_keeps_the_built_in_examples_grids():
    # The grids of the built-in open examples as the runs of the committed results
    # used them (paper-theta5: 41^2 over 57^2, small: 14^2 over 26^2, both below
    # PAD_MIN_POINTS; the experiments' 200^2 bottom, no grid 20 % cheaper): a
    # different grid changes their rounding.  The experiment-theta5 top patch
    # (233 x 369) moves from (480, 750) to (512, 768), measured 0.85x.
    for shape, grid in (((41, 41), (90, 90)), ((57, 57), (120, 120)),
                        ((14, 14), (30, 30)), ((26, 26), (54, 54)),
                        ((200, 200), (400, 400)), ((233, 369), (512, 768))):
        assert open_padded_shape(shape) == grid, shape
    assert smooth_padded_shape((233, 369)) == (480, 750)


@pytest.mark.parametrize("shape", [(0, 3), (3, 0), (-1, 2), (2,), (2, 3, 4), (2.5, 3),
                                   "ab", None])
def test_check_shape_names_the_shape(shape):
    with pytest.raises(ValueError, match="^shape: got"):
        check_shape(shape)
    with pytest.raises(ValueError, match="^shape: got"):
        fft_cost(shape)


def test_lattice_still_offers_the_names_the_docs_teach():
    # the split of lattice.py (issue 22): the same objects under the old names
    for name in ("fft_cost", "open_padded_shape", "FFT_PRIME_WEIGHTS", "FFT_C0",
                 "FFT_ODD_ROW_FACTOR"):
        assert getattr(lattice, name) is getattr(fftgrid, name), name
    for name in ("find_supercell", "smith_normal_form", "Supercell", "DEFAULT_TOL",
                 "DEFAULT_MAX_SITES", "SEARCH_BYTES_PER_SITE"):
        assert getattr(lattice, name) is getattr(supercell, name), name
    assert np.isfinite(lattice.fft_cost((4, 4)))
