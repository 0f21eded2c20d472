"""Tests of fftpillar.supercell: the Smith normal form, the commensurate search
(smallest cell and, with ``min_sites``, the fastest-transforming one).

Integer results (SNF, Gaussian integers, site counts) are compared exactly; the
search is checked against independent brute-force searches.
"""

import math

import numpy as np
import pytest

from fftpillar import supercell as supercell_mod
from fftpillar.lattice import Interface
from fftpillar.supercell import Supercell, find_supercell, smith_normal_form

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



# ----------------------------------------------------------- Smith normal form
def _det(M):
    return int(M[0][0]) * int(M[1][1]) - int(M[0][1]) * int(M[1][0])


def test_smith_normal_form_random_matrices():
    rng = np.random.default_rng(20260101)
    for S in _random_matrices(rng, 400) + [np.array([[1000003, 2], [5, 999983]]),
                                          np.array([[0, 1], [1, 0]]),
                                          np.array([[4, 0], [0, 6]]),
                                          np.array([[-3, 0], [0, -5]])]:
        L, D, Rm = smith_normal_form(S)
        assert L.dtype.kind == D.dtype.kind == Rm.dtype.kind == "i"
        np.testing.assert_array_equal(L @ S @ Rm, D)
        assert abs(_det(L)) == 1 and abs(_det(Rm)) == 1          # unimodular
        d1, d2 = int(D[0, 0]), int(D[1, 1])
        assert D[0, 1] == D[1, 0] == 0 and d1 > 0 and d2 > 0 and d2 % d1 == 0
        assert d1 == math.gcd(*(int(x) for x in S.ravel()))      # invariant factor
        assert d1 * d2 == abs(_det(S))


def test_smith_normal_form_rejects_bad_input():
    with pytest.raises(ValueError, match="S"):
        smith_normal_form([[1, 2], [2, 4]])                      # singular
    with pytest.raises(ValueError, match="S"):
        smith_normal_form([[1.5, 0], [0, 1]])
    with pytest.raises(ValueError, match="S"):
        smith_normal_form([1, 2, 3])



# ------------------------------------------------------------- commensurate search
def _brute_force_smallest(theta, lam, tol, max_sites):
    """Independent search: all w_t in a full disc, w_b over a 3 x 3 box around z w_t."""
    z = lam * np.exp(1j * theta)
    r = int(math.isqrt(max_sites)) + 1
    p, q = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
    wt = (p + 1j * q).ravel()
    wt = wt[(wt != 0) & (np.abs(wt) ** 2 <= max_sites)]
    best = None
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            wb = np.floor((z * wt).real) + a + 1j * (np.floor((z * wt).imag) + b)
            ok = (wb != 0)
            strain = np.abs(wb / np.where(ok, wt, 1) - z) / lam
            total = np.abs(wb) ** 2 + np.abs(wt) ** 2
            ok &= (strain <= tol) & (total <= max_sites)
            if ok.any():
                t = int(round(total[ok].min()))
                best = t if best is None else min(best, t)
    return best


def test_find_supercell_exact_mismatch():
    sc = find_supercell(0.0, 1.006, max_sites=1_000_000, tol=1e-9)
    assert isinstance(sc, Supercell)
    assert sc.w_bottom == (503, 0) and sc.w_top == (500, 0)
    assert sc.strain < 1e-15                    # exact ratio up to float rounding
    assert sc.n_bottom == 503**2 and sc.n_top == 500**2 and sc.n_sites == 503**2 + 500**2


@pytest.mark.parametrize("theta_deg, lam, tol, max_sites", [
    (0.0, 1.006, 1e-4, 2_000_000), (5.0, 1.006, 1e-4, 2_000_000),
    (15.0, 1.006, 1e-4, 2_000_000), (0.0, 1.023, 1e-4, 2_000_000),
    (5.0, 1.006, 1e-3, 20_000), (30.0, 1.0, 1e-3, 20_000), (45.0, 0.97, 1e-3, 20_000)])
def test_find_supercell_properties(theta_deg, lam, tol, max_sites):
    theta = math.radians(theta_deg)
    sc = find_supercell(theta, lam, max_sites=max_sites, tol=tol)
    wb, wt = complex(*sc.w_bottom), complex(*sc.w_top)
    z_real = sc.lam * complex(math.cos(sc.theta), math.sin(sc.theta))
    assert abs(z_real - wb / wt) <= 1e-14 * abs(wb / wt)      # realised = w_b / w_t
    assert abs(sc.theta - theta) < 1e-2 and abs(sc.lam / lam - 1) <= 2 * tol
    assert sc.strain <= tol
    assert sc.strain == pytest.approx(abs(wb / wt - lam * np.exp(1j * theta)) / lam,
                                      rel=1e-6, abs=1e-15)
    assert sc.n_bottom == sc.w_bottom[0] ** 2 + sc.w_bottom[1] ** 2
    assert sc.n_top == sc.w_top[0] ** 2 + sc.w_top[1] ** 2
    assert sc.n_sites <= max_sites
    np.testing.assert_array_equal(sc.cell_vectors, [[wb.real, -wb.imag], [wb.imag, wb.real]])
    D = sc.lam / math.sqrt(1 + sc.lam**2 - 2 * sc.lam * math.cos(sc.theta))
    assert sc.period == pytest.approx(D, rel=1e-9)
    assert sc.theta_requested == theta and sc.lam_requested == lam
    if max_sites <= 20_000:                     # small enough for the brute force
        assert sc.n_sites == _brute_force_smallest(theta, lam, tol, max_sites)


def test_find_supercell_loose_tolerance_is_much_smaller():
    sc = find_supercell(0.0, 1.006, max_sites=2_000_000, tol=1e-4)
    assert sc.n_sites < 0.2 * (503**2 + 500**2)
    assert sc.w_bottom[1] == 0 and sc.w_top[1] == 0      # axis-aligned at theta = 0
    # 165/164 has strain 9.7e-5 <= 1e-4; 168/167 (1.2e-5) is larger
    assert (sc.w_bottom, sc.w_top) == ((165, 0), (164, 0))
    assert _brute_force_smallest(0.0, 1.006, 1e-4, 60_000) == sc.n_sites


def test_find_supercell_identity_and_repeat():
    sc = find_supercell(0.0, 1.0, max_sites=10, tol=1e-9)
    assert sc.w_bottom == sc.w_top == (1, 0) and sc.strain == 0.0
    assert sc.period == math.inf
    sc4 = find_supercell(0.0, 1.0, max_sites=32, tol=1e-9, repeat=4)
    assert sc4.w_bottom == sc4.w_top == (4, 0) and sc4.n_top == 16 and sc4.repeat == 4
    with pytest.raises(ValueError, match="max_sites"):
        find_supercell(0.0, 1.0, max_sites=31, tol=1e-9, repeat=4)


def test_find_supercell_no_fit_quotes_best_cell():
    with pytest.raises(ValueError) as err:
        find_supercell(math.radians(5), 1.006, max_sites=1000, tol=1e-9)
    msg = str(err.value)
    assert "max_sites" in msg and "tol" in msg
    assert "w_bottom=" in msg and "n_bottom=" in msg and "n_top=" in msg and "strain=" in msg
    with pytest.raises(ValueError, match="max_sites"):
        find_supercell(0.0, 3.0, max_sites=5, tol=1e-3)         # even 1 x 1 needs 10


@pytest.mark.parametrize("kwargs, name", [
    (dict(theta=float("nan"), lam=1.0), "theta"), (dict(theta=0.0, lam=0.0), "lam"),
    (dict(theta=0.0, lam=-1.0), "lam"), (dict(theta=0.0, lam=1.0, tol=0.0), "tol"),
    (dict(theta=0.0, lam=1.0, max_sites=1), "max_sites"),
    (dict(theta=0.0, lam=1.0, max_sites=10.5), "max_sites"),
    (dict(theta=0.0, lam=1.0, repeat=0), "repeat")])
def test_find_supercell_validates(kwargs, name):
    with pytest.raises(ValueError, match=name):
        find_supercell(**kwargs)


def test_find_supercell_scans_four_million_sites_in_a_few_vectorised_shells(
        monkeypatch):
    # A no-fit search scans every w_t up to the bound (~1.6e6 Gaussian integers,
    # ~0.3 s; the speed itself is benchmarks' business, not a timed test).  It does
    # so in shells of quadrupling norm, each one vectorised call: counted here,
    # 1.6e6 candidates in at most log4(2e6 / 64) + 2 = 10 calls.
    calls = []
    candidates = supercell_mod._candidate_cells

    def counted(*args):
        out = candidates(*args)
        calls.append(out[0].size)
        return out

    monkeypatch.setattr(supercell_mod, "_candidate_cells", counted)
    with pytest.raises(ValueError, match="best within max_sites"):
        find_supercell(math.radians(5), 1.006, max_sites=4_000_000, tol=1e-9)
    assert len(calls) <= 10 and sum(calls) > 1_500_000



# --------------------------------------------- FFT-friendly cells (min_sites)
def _largest_prime(n):
    p, big = 2, 1
    while p * p <= n:
        while n % p == 0:
            big, n = p, n // p
        p += 1
    return max(big, n)


@pytest.mark.parametrize("theta_deg, lam, tol, lo, hi, largest", [
    (5.0, 1.006, 1e-3, 20_000, 200_000, 13), (15.0, 1.006, 1e-3, 50_000, 400_000, 17),
    (0.0, 1.006, 1e-4, 10_000, 2_000_000, 13), (45.0, 0.97, 1e-3, 100_000, 2_000_000, 13),
    (5.0, 1.006, 1e-3, 100_000, 2_000_000, 13)])
def test_min_sites_cell_is_valid_and_smooth(theta_deg, lam, tol, lo, hi, largest):
    theta = math.radians(theta_deg)
    iface = Interface.periodic(A, radius=R, height=H, theta=theta, lam=lam, tol=tol,
                               min_sites=lo, max_sites=hi)
    sc = iface.supercell
    assert lo <= sc.n_sites <= hi and sc.strain <= tol
    assert iface.top.n_sites + iface.bottom.n_sites == sc.n_sites
    # the reported grids are the layers' own Smith-normal-form grids
    assert iface.bottom.grid_shape == sc.grid_bottom
    assert iface.top.grid_shape == sc.grid_top
    # commensurate: both layers wrap with one physical cell (checked by Interface
    # itself to 1e-12); realised angle and mismatch within the strain of the request
    assert abs(sc.lam * np.exp(1j * sc.theta) - lam * np.exp(1j * theta)) <= tol * lam
    # smooth lengths (the smallest cells have factors like 37, 41, 53, 101, 109): the
    # bound is what these cases reach (a cell with both norms 13-smooth is rare at
    # 15 deg); the modelled cost per point is within 2.5x of a power-of-two grid's
    from fftpillar.lattice import fft_cost
    for n in (sc.n_bottom, sc.n_top):
        assert _largest_prime(n) <= largest, (sc.grid_bottom, sc.grid_top)
    per_point = sc.fft_cost / sc.n_sites
    assert 0 < per_point <= 2.5 * fft_cost((1, 2**17)) / 2**17


def test_min_sites_matches_exhaustive_ranking():
    # All cells (w_b, w_t) in a small window, every Gaussian integer w_t and every
    # w_b near lam e^{i theta} w_t (all of them within tol), each costed with
    # fft_cost on the grid of its actual Layer.cell (smith_normal_form), against the
    # vectorised search.  tol * lam * |w_t| < 0.5 here, so only the nearest w_b can
    # fit and both searches see the same cells.
    from fftpillar.lattice import fft_cost
    theta, lam, tol, lo, hi = math.radians(5.0), 1.006, 5e-3, 2_000, 6_000
    z = lam * np.exp(1j * theta)
    best = None
    for p in range(-60, 61):
        for q in range(-60, 61):
            wt = complex(p, q)
            nt = p * p + q * q
            if nt == 0 or nt > hi:
                continue
            zw = z * wt
            for pb in range(int(np.floor(zw.real)) - 1, int(np.floor(zw.real)) + 3):
                for qb in range(int(np.floor(zw.imag)) - 1, int(np.floor(zw.imag)) + 3):
                    nb = pb * pb + qb * qb
                    strain = abs(complex(pb, qb) / wt - z) / lam
                    if nb == 0 or strain > tol or not lo <= nb + nt <= hi:
                        continue
                    gb = smith_normal_form([[pb, -qb], [qb, pb]])[1].diagonal()
                    gt = smith_normal_form([[p, -q], [q, p]])[1].diagonal()
                    cost = fft_cost(tuple(gb)) + fft_cost(tuple(gt))
                    key = (cost, nb + nt, strain)
                    best = key if best is None or key < best else best
    sc = find_supercell(theta, lam, tol=tol, min_sites=lo, max_sites=hi)
    assert best is not None
    assert sc.fft_cost == pytest.approx(best[0], rel=1e-12)
    assert sc.n_sites == best[1] and sc.strain == pytest.approx(best[2], rel=1e-9)


def test_min_sites_with_repeat_counts_the_repeated_cell():
    sc = find_supercell(0.0, 1.0, tol=1e-9, min_sites=1000, max_sites=5000, repeat=2)
    # identity lattices: w_t = w_b = n; with repeat 2 the cell has 2 (2n)^2 sites
    assert sc.repeat == 2 and sc.w_bottom == sc.w_top and sc.n_sites >= 1000
    assert _largest_prime(sc.n_bottom) <= 5
    n0 = find_supercell(0.0, 1.0, tol=1e-9, min_sites=1000, max_sites=5000)
    assert n0.n_sites >= 1000 and n0.fft_cost <= sc.fft_cost * (1 + 1e-12)


@pytest.mark.parametrize("min_sites", [0, 1, 2.5, "many", True, 3_000_000])
def test_min_sites_validates(min_sites):
    with pytest.raises(ValueError, match="min_sites"):
        find_supercell(math.radians(5), 1.006, min_sites=min_sites)


def test_min_sites_errors_name_the_parameters():
    with pytest.raises(ValueError, match="min_sites, max_sites, tol"):
        find_supercell(math.radians(5), 1.006, tol=1e-9, min_sites=100, max_sites=2000)
    sc = find_supercell(math.radians(5), 1.006, tol=1e-3, max_sites=20_000)
    with pytest.raises(ValueError, match="min_sites"):
        Interface.periodic(A, radius=R, height=H, supercell=sc, min_sites=100)
