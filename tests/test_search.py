"""The compiled cell-list pair search (fftpillar._search via contact.find_pairs).

Reference: the lattice-stencil search the library ran before
(tests/stencil_search.py).  Both keep a pair by the same exact test (``np.hypot``
of ``Layer.minimum_image``), so the pairs must agree exactly and the separations
to the bit, on open patches and periodic cells (square, tilted, oblique, tiny).
All randomness is seeded.
"""

import math

import numpy as np
import pytest

from fftpillar import _search
from fftpillar.contact import find_pairs
from fftpillar.lattice import Interface, Layer

from stencil_search import stencil_pairs

A = 20e-6
R = 5e-6


def check_identical(got, want):
    assert got[0].dtype == np.int64 and got[1].dtype == np.int64
    assert got[2].dtype == np.float64 and got[2].shape == (got[0].size, 2)
    for g, w in zip(got, want):
        assert g.shape == w.shape
        assert np.array_equal(g, w)         # bit for bit: the same exact test


def jitter(rng, layer, amount):
    return layer.positions + rng.uniform(-amount, amount, (layer.n_sites, 2)) * layer.spacing


def cutoffs():
    # 2R and 2R + skin (the contact and Verlet cutoffs), and larger ones
    return (2 * R, 2.2 * R, 0.8 * A, 1.7 * A)


@pytest.mark.parametrize("seed", range(4))
def test_open_patches_identical_to_the_stencil_search(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((31, 27)) > 0.25 if seed % 2 else None
    bottom = Layer.patch((31, 27), A, rng.uniform(-0.3, 0.3), mask=mask,
                         center=rng.uniform(-A, A, 2))
    top = Layer.patch((20, 19), 1.006 * A, rng.uniform(-0.5, 0.5),
                      center=rng.uniform(-3 * A, 3 * A, 2))
    x_top = jitter(rng, top, 0.3)
    x_top[:5] += 100 * A                       # far outside the bottom patch
    x_bot = jitter(rng, bottom, 0.3)
    for cutoff in cutoffs():
        got = find_pairs(x_top, x_bot, bottom, cutoff)
        want = stencil_pairs(x_top, x_bot, bottom, cutoff)
        assert want[0].size > 0
        check_identical(got, want)


def _cells():
    yield Layer.cell((9, 11), A)                            # rectangular
    yield Layer.cell((8, 8), A, math.radians(17), origin=(3e-6, -7e-6))  # tilted
    yield Layer.cell([[7, 3], [-2, 6]], A, 0.3)             # oblique, tilted
    yield Layer.cell([[5, 4], [1, 5]], A, -0.1)             # oblique, far from reduced
    yield Layer.cell([[55, -225], [225, 55]], A, 0.0)       # the cell's shape
    yield Layer.cell((2, 3), A)                             # smaller than 4R across


@pytest.mark.parametrize("case", range(6))
def test_periodic_cells_identical_to_the_stencil_search(case):
    bottom = list(_cells())[case]
    rng = np.random.default_rng(10 + case)
    n_top = min(bottom.n_sites, 3000)
    size = np.abs(bottom.cell_vectors).sum()
    # top pillars anywhere, also several cells away (after a long slide)
    x_top = rng.uniform(-2 * size, 2 * size, (n_top, 2))
    x_bot = jitter(rng, bottom, 0.3)
    x_bot[::7] += bottom.cell_vectors @ np.array([1.0, -2.0])   # other images
    found = 0
    for cutoff in cutoffs():
        got = find_pairs(x_top, x_bot, bottom, cutoff)
        want = stencil_pairs(x_top, x_bot, bottom, cutoff)
        check_identical(got, want)
        found += want[0].size
    assert found > 0


@pytest.mark.parametrize("seed", range(2))
def test_interface_periodic_cell_identical_to_the_stencil_search(seed):
    rng = np.random.default_rng(seed)
    iface = Interface.periodic(A, radius=R, height=16e-6, theta=math.radians(5),
                               lam=1.006, max_sites=4000, tol=1e-3)
    x_top = jitter(rng, iface.top, 0.2) + (0.0, rng.uniform(0, 3 * A))
    x_bot = jitter(rng, iface.bottom, 0.2)
    for cutoff in cutoffs():
        got = find_pairs(x_top, x_bot, iface.bottom, cutoff, max_spread=8 * A)
        check_identical(got, stencil_pairs(x_top, x_bot, iface.bottom, cutoff))


def test_pairs_exactly_at_the_cutoff_are_kept():
    # cutoff = the exact np.hypot of chosen pairs: the search keeps them (<=),
    # in an open patch and a tilted cell
    rng = np.random.default_rng(3)
    for bottom in (Layer.patch((9, 9), A, 0.2), Layer.cell((9, 9), A, 0.2)):
        x_bot = jitter(rng, bottom, 0.2)
        x_top = x_bot[[10, 40]] + rng.uniform(-0.5, 0.5, (2, 2)) * A
        r = bottom.minimum_image(x_top[0] - x_bot[10])
        cutoff = float(np.hypot(r[0], r[1]))
        got = find_pairs(x_top, x_bot, bottom, cutoff)
        check_identical(got, stencil_pairs(x_top, x_bot, bottom, cutoff))
        assert (0, 10) in set(zip(got[0].tolist(), got[1].tolist()))


@pytest.mark.parametrize("periodic", [False, True])
def test_candidates_are_a_sorted_superset_within_the_margin(periodic):
    # the compiled pass alone, against brute force over all pairs and 5 x 5 images:
    # every pair with an image within r is a candidate, every candidate has an
    # image within r (1 + 1e-9) + 1e-12 s, sorted by (i, j), no repeats
    rng = np.random.default_rng(5)
    V = np.array([[7.0, 2.5], [-1.0, 6.0]]) * A if periodic else np.diag([9.0, 7.0]) * A
    x_bot = rng.uniform(0, 1, (300, 2)) @ V.T
    x_top = rng.uniform(-0.5, 1.5, (300, 2)) @ V.T
    r = 1.3 * A
    W = np.linalg.inv(V)
    lo = x_bot.min(axis=0)
    o = (0.0, 0.0) if periodic else tuple(lo)
    if not periodic:
        W = np.diag(1 / (x_bot.max(axis=0) - lo))
    scale = float(np.abs(x_bot).max() + np.abs(V).sum())
    i, j = _search.candidates(x_top, x_bot, o[0], o[1], np.ascontiguousarray(W.ravel()),
                              np.ascontiguousarray(V.ravel()), periodic, r, scale, 4, 3)
    keys = i * 300 + j
    assert np.all(np.diff(keys) > 0)
    n = np.arange(-2, 3) if periodic else np.zeros(1)
    shifts = np.array([[a, b] for a in n for b in n]) @ V.T
    d = x_top[:, None, None, :] - x_bot[None, :, None, :] - shifts[None, None]
    dist = np.hypot(d[..., 0], d[..., 1]).min(axis=-1)
    inner = set(zip(*np.nonzero(dist <= r)))
    got = set(zip(i.tolist(), j.tolist()))
    assert inner and inner <= got
    slack = r * (1 + _search.MARGIN) + 1e-12 * (scale + 2 * np.abs(x_top).max())
    assert all(dist[a, b] <= slack for a, b in got)


def test_a_large_displacement_costs_no_stencil():
    # the cell list does not grow with the spread: a bottom pillar 300 spacings off
    # is found where it is (the stencil search needs a 600^2 stencil for it)
    bottom = Layer.patch((5, 5), A)
    x_bot = bottom.positions.copy()
    x_bot[7] += (300 * A, 0.0)
    x_top = np.vstack([bottom.positions, x_bot[7] + (R, 0.0)])
    i, j, rel = find_pairs(x_top, x_bot, bottom, 2 * R)
    assert i.size == 25 and (25, 7) in set(zip(i.tolist(), j.tolist()))


def _exact_spread(x_bot, bottom):
    disp = bottom.minimum_image(x_bot - bottom.positions)
    disp = disp - disp.mean(axis=0)
    return float(np.max(np.hypot(disp[:, 0], disp[:, 1])))


@pytest.mark.parametrize("case", range(4))
def test_max_spread_refuses_exactly_where_the_stencil_search_did(case):
    # the compiled estimate decides only where it is sure; at the edge (max_spread
    # = D, D (1 -+ 1e-13)) the exact evaluation does, as before
    rng = np.random.default_rng(20 + case)
    bottom = [Layer.patch((9, 8), A, 0.3), Layer.cell((9, 8), A, 0.3),
              Layer.cell([[5, 4], [1, 5]], A, -0.1), Layer.cell((2, 3), A)][case]
    x_bot = jitter(rng, bottom, 0.3)
    if case > 1:       # the estimate cannot tell: wrapped images, the exact D decides
        x_bot[3] += bottom.cell_vectors @ np.array([2.0, -1.0])   # another image
        x_bot[5] += 0.45 * bottom.cell_vectors[:, 0]             # near half a cell
    x_top = jitter(rng, bottom, 0.3)
    d = _exact_spread(x_bot, bottom)
    for limit in (d, d * (1 - 1e-13), d * (1 + 1e-13), 0.5 * d, 2 * d):
        try:
            want = stencil_pairs(x_top, x_bot, bottom, 2 * R, max_spread=limit)
        except OverflowError:
            with pytest.raises(OverflowError, match="beyond max_spread"):
                find_pairs(x_top, x_bot, bottom, 2 * R, max_spread=limit)
            assert limit < d
            continue
        assert limit >= d
        check_identical(find_pairs(x_top, x_bot, bottom, 2 * R, max_spread=limit), want)


def test_candidates_argument_gives_the_pairs_of_a_search():
    # a Verlet list of a larger cutoff, then the exact test of find_pairs
    rng = np.random.default_rng(8)
    bottom = Layer.cell([[7, 3], [-2, 6]], A, 0.3)
    x_bot = jitter(rng, bottom, 0.3)
    x_top = jitter(rng, bottom, 0.3) + (0.3 * A, 0.0)
    i, j, _ = find_pairs(x_top, x_bot, bottom, 2.4 * R)
    got = find_pairs(x_top, x_bot, bottom, 2 * R, candidates=(i, j))
    check_identical(got, find_pairs(x_top, x_bot, bottom, 2 * R))
    empty = np.empty(0, np.int64)
    assert find_pairs(x_top, x_bot, bottom, 2 * R, candidates=(empty, empty))[0].size == 0


def test_extreme_cutoffs():
    # a cutoff far below the spacing (bins capped at a few per pillar) and one of
    # several cells (every image visited): still the stencil search's pairs
    rng = np.random.default_rng(9)
    bottom = Layer.cell((3, 4), A, 0.2)
    x_bot = jitter(rng, bottom, 0.3)
    x_top = np.vstack([x_bot[:3] + 1e-300, jitter(rng, bottom, 0.3)])
    for cutoff in (1e-290, 2.5 * 4 * A):
        check_identical(find_pairs(x_top, x_bot, bottom, cutoff),
                        stencil_pairs(x_top, x_bot, bottom, cutoff))
    assert find_pairs(x_top, x_bot, bottom, 1e-290)[0].size == 3
