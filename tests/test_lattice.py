"""Tests of fftpillar.lattice: open patches, periodic cells, the two Interface
builders and the periodic pair search (the Smith normal form and the supercell
search: tests/test_supercell.py; the FFT grids: tests/test_fftgrid.py).

Tolerances: positions are a handful of float64 products of O(1e-5 m) numbers, so they
agree to ~1e-20 m; we use 1e-12 relative (or 1e-18 m absolute) to leave room without
hiding any real error (a misplaced site is off by a whole spacing).  Integer results
(SNF, site maps, Gaussian integers) are compared exactly.
"""

import inspect
import math

import numpy as np
import pytest

from fftpillar.lattice import Interface, Layer, find_supercell, rotation
from fftpillar.supercell import reduced_basis

A = 20e-6      # spacing, m (paper: a = 4R)
R = 5e-6       # pillar radius, m
H = 16e-6      # pillar height, m


def _random_matrices(rng, n, lo=-40, hi=41):
    mats = []
    while len(mats) < n:
        S = rng.integers(lo, hi, size=(2, 2))
        if round(np.linalg.det(S)) != 0:
            mats.append(S)
    return mats


# ------------------------------------------------------------------ open patches
def test_patch_positions_spacing_and_rotation_about_centre():
    theta, center = 0.3, np.array([1e-4, -2e-4])
    layer = Layer.patch((5, 4), A, theta, center=center)
    assert layer.n_sites == 20 and not layer.is_periodic and layer.cell_matrix is None
    m0 = np.array([2, 1])                       # floor((n - 1) / 2)
    c, s = math.cos(theta), math.sin(theta)
    for n, (i, j) in enumerate(layer.indices + m0):
        di, dj = i - m0[0], j - m0[1]
        expected = center + A * np.array([c * di - s * dj, s * di + c * dj])
        np.testing.assert_allclose(layer.positions[n], expected, rtol=0, atol=1e-18)
    centre_site = layer.site_index(np.array([0, 0]))
    np.testing.assert_allclose(layer.positions[centre_site], center, rtol=0, atol=1e-18)
    # nearest-neighbour distances are the spacing along both rotated axes
    x = layer.positions.reshape(5, 4, 2)
    np.testing.assert_allclose(np.linalg.norm(np.diff(x, axis=0), axis=-1), A, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(np.diff(x, axis=1), axis=-1), A, rtol=1e-12)
    # to_lattice inverts positions
    np.testing.assert_allclose(layer.to_lattice(layer.positions), layer.indices,
                               rtol=0, atol=1e-12)
    assert layer.area == pytest.approx(20 * A**2, rel=1e-15)
    d = np.array([[3 * A, -7 * A]])
    np.testing.assert_array_equal(layer.minimum_image(d), d)   # identity when open


def test_patch_mask_and_site_index_inside_outside():
    n1, n2 = 6, 5
    mask = (np.add.outer(np.arange(n1), np.arange(n2)) % 2) == 0   # checkerboard
    layer = Layer.patch((n1, n2), A, mask=mask)
    assert layer.n_sites == mask.sum()
    np.testing.assert_array_equal(layer.site_index(layer.indices), np.arange(layer.n_sites))
    m0 = np.array([(n1 - 1) // 2, (n2 - 1) // 2])
    off = np.argwhere(~mask) - m0                 # masked-out points inside the box
    assert np.all(layer.site_index(off) == -1)
    outside = np.array([[-m0[0] - 1, 0], [0, n2], [n1, n2], [-10, -10]])
    assert np.all(layer.site_index(outside) == -1)
    vals = np.arange(2 * layer.n_sites, dtype=float).reshape(-1, 2)
    grid = layer.to_grid(vals)
    assert grid.shape == (n1, n2, 2) and np.all(grid[~mask] == 0)
    np.testing.assert_array_equal(layer.from_grid(grid), vals)


@pytest.mark.parametrize("shape", [(0, 3), (3, 0), (-1, 2), (2,), (2, 3, 4), (2.5, 3),
                                   "ab", None])
def test_patch_bad_shape_raises(shape):
    with pytest.raises(ValueError, match="shape"):
        Layer.patch(shape, A)


def test_patch_bad_or_empty_mask_raises():
    with pytest.raises(ValueError, match="mask"):
        Layer.patch((3, 3), A, mask=np.ones((3, 4), dtype=bool))
    with pytest.raises(ValueError, match="mask"):
        Layer.patch((3, 3), A, mask=np.zeros((3, 3), dtype=bool))


def test_open_interface_registry_at_zero_twist():
    """theta = 0, lam = 1, default offset: every top pillar at a bottom cell centre."""
    iface = Interface.open((7, 6), (11, 10), A, radius=R, height=H)
    assert not iface.is_periodic and iface.supercell is None
    assert iface.theta == 0.0 and iface.lam == 1.0
    frac = iface.bottom.to_lattice(iface.top.positions)
    np.testing.assert_allclose(frac - np.floor(frac), 0.5, rtol=0, atol=1e-12)
    # the cell corners are bottom sites: the top patch lies over the bottom patch
    corner = np.floor(frac).astype(np.int64)
    for dm in [(0, 0), (1, 0), (0, 1), (1, 1)]:
        assert np.all(iface.bottom.site_index(corner + dm) >= 0)
    np.testing.assert_allclose(iface.direction, [0.0, 1.0])
    assert iface.area == pytest.approx(42 * A**2, rel=1e-15)


def test_open_interface_radius_too_large_raises():
    with pytest.raises(ValueError, match="radius"):
        Interface.open((3, 3), (5, 5), A, radius=A / 2, height=H)
    # R < a_b / 2 but >= a_t / 2 for lam < 1
    with pytest.raises(ValueError, match="radius"):
        Interface.open((3, 3), (5, 5), A, radius=0.49 * A, height=H, lam=0.9)


def _det(M):
    return int(M[0][0]) * int(M[1][1]) - int(M[0][1]) * int(M[1][0])



# ---------------------------------------------------------- periodic supercells
def _frac_numerators(S, m):
    """adj(S) m * sign(det S): in [0, |det S|) iff S^-1 m is in [0, 1)^2."""
    det = _det(S)
    adj = np.array([[S[1, 1], -S[0, 1]], [-S[1, 0], S[0, 0]]])
    return (m @ adj.T) * (1 if det > 0 else -1), abs(det)


def test_cell_sites_and_periodic_site_index_random():
    rng = np.random.default_rng(7)
    for S in _random_matrices(rng, 40, -30, 31):
        layer = Layer.cell(S, A, 0.2)
        det = abs(_det(S))
        assert layer.is_periodic and layer.n_sites == det
        assert layer.area == pytest.approx(det * A**2, rel=1e-14)
        num, n = _frac_numerators(S, layer.indices)
        assert np.all((num >= 0) & (num < n))                    # inside the cell
        assert len({tuple(r) for r in layer.indices.tolist()}) == det   # distinct
        np.testing.assert_array_equal(layer.site_index(layer.indices), np.arange(det))
        L = layer.grid_matrix
        d = np.array(layer.grid_shape)
        np.testing.assert_array_equal(layer.grid_index, (layer.indices @ L.T) % d)
        shifts = rng.integers(-5, 6, size=(layer.n_sites, 2))
        np.testing.assert_array_equal(layer.site_index(layer.indices + shifts @ S.T),
                                      np.arange(det))
        # a lattice translation t is a cyclic shift of the grid by L t
        t = rng.integers(-9, 10, size=2)
        moved = layer.site_index(layer.indices + t)
        np.testing.assert_array_equal(layer.grid_index[moved],
                                      (layer.grid_index + L @ t) % d)
        np.testing.assert_allclose(layer.cell_vectors, A * rotation(0.2) @ S, rtol=1e-15)


def test_cell_pair_is_rectangular_cell():
    layer = Layer.cell((4, 3), A, origin=(1e-5, 2e-5))
    np.testing.assert_array_equal(layer.cell_matrix, [[4, 0], [0, 3]])
    assert layer.grid_shape == (1, 12)          # gcd(4, 3) = 1: SNF diag(1, 12)
    assert sorted(map(tuple, layer.indices.tolist())) == [(i, j) for i in range(4)
                                                          for j in range(3)]
    np.testing.assert_allclose(layer.positions[layer.site_index(np.array([0, 0]))],
                               [1e-5, 2e-5], rtol=0, atol=1e-18)


def test_cell_bad_matrix_raises():
    for bad in ([[2, 4], [1, 2]], (0, 3), [[1.5, 0], [0, 1]], [1, 2, 3], (2.5, 2)):
        with pytest.raises(ValueError, match="matrix"):
            Layer.cell(bad, A)


@pytest.mark.parametrize("p, q", [(3, 1), (5, 2), (12, 5), (7, 0), (6, 4), (9, 6)])
def test_tilted_cell_grid_shape(p, q):
    """docs: model-substrate-tilted: S = [[p, -q], [q, p]] has d1 = gcd(p, q), d2 = (p^2 + q^2) / d1."""
    layer = Layer.cell([[p, -q], [q, p]], A)
    g = math.gcd(p, q)
    assert layer.grid_shape == (g, (p * p + q * q) // g)
    assert layer.n_sites == p * p + q * q


@pytest.mark.parametrize("S", [[[3, -1], [1, 3]], [[5, 2], [-1, 4]], [[4, 0], [0, 6]],
                               [[5, 0], [0, 3]], [[6, -4], [4, 6]]])
@pytest.mark.parametrize("half", [True, False])
def test_grid_wavevectors_dft_property(S, half):
    layer = Layer.cell(S, A, 0.4)
    k = layer.grid_wavevectors(half=half)
    d1, d2 = layer.grid_shape
    assert k.shape == (d1, d2 // 2 + 1 if half else d2, 2)
    j1 = np.fft.fftfreq(d1, 1.0 / d1)
    j2 = np.fft.rfftfreq(d2, 1.0 / d2) if half else np.fft.fftfreq(d2, 1.0 / d2)
    J1, J2 = np.meshgrid(j1, j2, indexing="ij")
    g = layer.grid_index
    # phases are at most ~2 pi * 100 rad: float64 error ~1e-13; 1e-10 is safe
    lhs = np.exp(1j * np.einsum("abk,nk->abn", k, A * layer.indices))
    rhs = np.exp(2j * np.pi * (J1[..., None] * g[:, 0] / d1 + J2[..., None] * g[:, 1] / d2))
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-10)
    # the zero bin is k = 0; the wavevectors are in the unrotated frame (theta unused)
    np.testing.assert_array_equal(k[0, 0], [0.0, 0.0])
    k0 = Layer.cell(S, A, 0.0).grid_wavevectors(half=half)
    np.testing.assert_array_equal(k, k0)


def test_grid_wavevectors_open_patch_raises():
    with pytest.raises(ValueError, match="open patch"):
        Layer.patch((4, 4), A).grid_wavevectors()


@pytest.mark.parametrize("S, theta", [([[7, 3], [2, 5]], 0.3), ([[1, 9], [0, 2]], 0.0),
                                      ([[5, -2], [2, 5]], 1.1), ([[3, 0], [0, 8]], 0.0),
                                      ([[-5, 11], [3, -4]], 2.0), ([[12, 1], [7, 1]], 0.5)])
def test_minimum_image_is_shortest(S, theta):
    layer = Layer.cell(S, A, theta)
    rng = np.random.default_rng(3)
    V = layer.cell_vectors
    d = rng.uniform(-30, 30, size=(500, 2)) * A
    out = layer.minimum_image(d)
    # out - d is a cell translation
    n = np.linalg.solve(V, (d - out).T).T
    np.testing.assert_allclose(n, np.rint(n), rtol=0, atol=1e-9)
    # brute force over all images n in a window around the naive solution
    # n* = V^-1 d: an image no longer than rho (the naive rounded one) has
    # |n - n*| <= rho ||V^-1||, so a window of that half-width misses none
    nstar = np.linalg.solve(V, d.T).T
    rho = np.max(np.linalg.norm(d - np.rint(nstar) @ V.T, axis=-1))
    K = int(np.ceil(rho * np.linalg.norm(np.linalg.inv(V), 2))) + 1
    ni = np.arange(-K, K + 1)
    offs = np.stack(np.meshgrid(ni, ni, indexing="ij"), -1).reshape(-1, 2)
    N = (np.rint(nstar)[:, None, :] + offs[None]) @ V.T          # (500, (2K+1)^2, 2)
    brute = np.min(np.linalg.norm(d[:, None, :] - N, axis=-1), axis=1)
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), brute, rtol=1e-12, atol=0)
    # a single vector (shape (2,)) gives the same image; BLAS rounding differs ~1e-20 m
    np.testing.assert_allclose(layer.minimum_image(d[7]), out[7], rtol=0, atol=1e-18)


def test_builders_and_instance_attributes_have_distinct_names():
    # issue 16: Layer.cell and Interface.periodic are plain class-method builders;
    # an instance's cell matrix and periodic flag have names of their own
    layer = Layer.cell([[2, 1], [0, 3]], A)
    assert isinstance(layer.cell_matrix, np.ndarray) and layer.is_periodic
    np.testing.assert_array_equal(layer.cell_matrix, [[2, 1], [0, 3]])
    assert isinstance(inspect.getattr_static(Layer, "cell"), classmethod)
    assert "supercell" in Layer.cell.__doc__
    assert layer.cell.__self__ is Layer           # the builder, also via an instance
    iface = Interface.periodic(A, radius=R, height=H, theta=0.0, lam=1.0, max_sites=20)
    assert iface.is_periodic is True
    assert isinstance(inspect.getattr_static(Interface, "periodic"), classmethod)
    assert Interface.open((2, 2), (3, 3), A, radius=R, height=H).is_periodic is False
    assert not Layer.patch((2, 2), A).is_periodic


# -------------------------------------------------------------- periodic interface
def test_periodic_interface_zero_twist_registry():
    iface = Interface.periodic(A, radius=R, height=H, repeat=3)
    assert iface.is_periodic and iface.top.n_sites == iface.bottom.n_sites == 9
    assert iface.theta == 0.0 and iface.lam == 1.0 and iface.supercell.repeat == 3
    frac = iface.bottom.to_lattice(iface.top.positions)
    np.testing.assert_allclose(frac - np.floor(frac), 0.5, rtol=0, atol=1e-12)
    assert iface.area == pytest.approx(9 * A**2, rel=1e-14)
    # every bottom cell of the supercell holds exactly one top pillar
    cells = iface.bottom.site_index(np.floor(frac).astype(np.int64))
    assert sorted(cells.tolist()) == list(range(9))


def test_periodic_interface_twisted_cell():
    iface = Interface.periodic(A, radius=R, height=H, theta=math.radians(5), lam=1.006,
                               tol=1e-4, max_sites=2_000_000)
    sc = iface.supercell
    assert iface.theta == sc.theta and iface.lam == sc.lam
    assert iface.top.spacing == pytest.approx(sc.lam * A, rel=1e-15)
    assert iface.top.n_sites == sc.n_top and iface.bottom.n_sites == sc.n_bottom
    vt, vb = iface.top.cell_vectors, iface.bottom.cell_vectors
    assert np.max(np.abs(vt - vb)) <= 1e-12 * np.max(np.abs(vb))
    np.testing.assert_allclose(vb, A * sc.cell_vectors, rtol=1e-15)
    np.testing.assert_allclose(iface.top.origin, [A / 2, A / 2])
    assert iface.area == pytest.approx(sc.n_bottom * A**2, rel=1e-12)
    # both layers wrap with the same physical cell: a top site moved by V is itself
    x = iface.top.positions[:50] + vb[:, 0]
    m = np.rint(iface.top.to_lattice(x)).astype(np.int64)
    np.testing.assert_array_equal(iface.top.site_index(m), np.arange(50))


def test_periodic_interface_explicit_supercell():
    sc = find_supercell(math.radians(5), 1.006, tol=1e-3, max_sites=20_000)
    a = Interface.periodic(A, radius=R, height=H, supercell=sc)
    b = Interface.periodic(A, radius=R, height=H, supercell=(sc.w_bottom, sc.w_top))
    assert a.supercell.w_top == b.supercell.w_top == sc.w_top
    assert a.supercell.strain == pytest.approx(sc.strain, rel=1e-12)
    assert a.theta == pytest.approx(sc.theta, abs=1e-15) and b.lam == pytest.approx(sc.lam)
    assert b.supercell.strain == 0.0          # explicit integers: nothing requested
    c = Interface.periodic(A, radius=R, height=H, supercell=sc, repeat=2)
    assert c.top.n_sites == 4 * sc.n_top
    with pytest.raises(ValueError, match="supercell"):
        Interface.periodic(A, radius=R, height=H, supercell=sc, theta=math.radians(15))
    with pytest.raises(ValueError, match="supercell"):
        Interface.periodic(A, radius=R, height=H, supercell=42)


def test_periodic_interface_radius_and_mismatched_layers_raise():
    with pytest.raises(ValueError, match="radius"):
        Interface.periodic(A, radius=A / 2, height=H)
    top = Layer.cell((2, 2), A)
    bottom = Layer.cell((3, 3), A)
    with pytest.raises(ValueError, match="top, bottom"):
        Interface(top=top, bottom=bottom, radius=R, height=H, direction=np.array([0, 1.0]),
                  theta=0.0, lam=1.0, offset=np.zeros(2))
    with pytest.raises(ValueError, match="top, bottom"):
        Interface(top=top, bottom=Layer.patch((2, 2), A), radius=R, height=H,
                  direction=np.array([0, 1.0]), theta=0.0, lam=1.0, offset=np.zeros(2))


# ------------------------------------------------------------------ periodic pair search
def _brute_periodic_pairs(x_top, x_bot, cell_vectors, cutoff, reach=3):
    """All (i, j) with the shortest periodic image of x_top[i] - x_bot[j] within the
    cutoff, by trying every image V n, |n_k| <= reach (independent of the lattice's
    own minimum_image); returns (i, j, shortest image vector)."""
    n = np.arange(-reach, reach + 1)
    shifts = (np.stack(np.meshgrid(n, n, indexing="ij"), -1).reshape(-1, 2)
              @ np.asarray(cell_vectors).T)                           # (K, 2)
    d = x_top[:, None, None, :] - x_bot[None, :, None, :] + shifts[None, None]
    dist = np.hypot(d[..., 0], d[..., 1])
    best = dist.argmin(axis=-1)
    i, j = np.nonzero(np.take_along_axis(dist, best[..., None], -1)[..., 0] <= cutoff)
    return i, j, d[i, j, best[i, j]]


def _check_pairs_against_brute_force(top, bottom, seed):
    from fftpillar.contact import find_pairs
    rng = np.random.default_rng(seed)
    x_top = top.positions + rng.uniform(-0.3, 0.3, (top.n_sites, 2)) * A
    x_bot = bottom.positions + rng.uniform(-0.3, 0.3, (bottom.n_sites, 2)) * A
    found = 0
    for cutoff in (2 * R, 0.8 * A, 1.7 * A):
        i, j, rel = find_pairs(x_top, x_bot, bottom, cutoff)
        bi, bj, brel = _brute_periodic_pairs(x_top, x_bot, bottom.cell_vectors, cutoff)
        order = np.lexsort((j, i))
        np.testing.assert_array_equal(i[order], bi)
        np.testing.assert_array_equal(j[order], bj)
        # the same image, computed two ways: rounding of ~10 a sized sums
        np.testing.assert_allclose(rel[order], brel, rtol=0, atol=1e-12 * A)
        found += bi.size
    assert found > 0


@pytest.mark.parametrize("seed", range(3))
def test_periodic_pair_search_on_a_tilted_cell_matches_brute_force(seed):
    # the cell [[4, -2], [2, 4]]: a square cell tilted by atan(1/2) against the
    # lattice axes (20 sites, SNF grid 2 x 10), so that the minimum image is not a
    # component-wise rounding in lattice coordinates; both layers on it, the
    # pillars displaced at random by up to 0.3 a
    bottom = Layer.cell([[4, -2], [2, 4]], A)
    top = Layer.cell([[4, -2], [2, 4]], A)
    assert np.all(bottom.cell_matrix != 0) and bottom.n_sites == 20
    _check_pairs_against_brute_force(top, bottom, seed)


@pytest.mark.parametrize("seed", range(3))
def test_periodic_pair_search_on_an_oblique_cell_matches_brute_force(seed):
    # the tilted square cell above is orthogonal, where rounding the fractional
    # coordinates is already the minimum image; on the oblique cell (4, 1), (1, 3)
    # (11 sites) the reduced basis (1, 3), (3, -2) is not orthogonal, so the
    # neighbouring images must be compared as well
    bottom = Layer.cell([[4, 1], [1, 3]], A)
    top = Layer.cell([[4, 1], [1, 3]], A)
    b1, b2 = reduced_basis([[4, 1], [1, 3]])
    assert bottom.n_sites == 11 and b1[0] * b2[0] + b1[1] * b2[1] != 0
    _check_pairs_against_brute_force(top, bottom, seed)


@pytest.mark.parametrize("seed", range(2))
def test_periodic_pair_search_on_a_moire_supercell_matches_brute_force(seed):
    iface = Interface.periodic(A, radius=R, height=16e-6, theta=math.radians(5),
                               lam=1.0, max_sites=400, tol=1e-2)
    assert iface.top.is_periodic and abs(iface.theta - math.radians(5)) < 0.02
    _check_pairs_against_brute_force(iface.top, iface.bottom, seed)
