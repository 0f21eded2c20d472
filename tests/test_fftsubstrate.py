"""Tests of the FFT substrate operators (open patches and periodic supercells).

References: the dense open-patch matrix (DenseSubstrate), a plain numpy.fft
implementation of the same convolution, and the brute-force real-space image sum of
the periodic cell (periodic_dense_matrix, independent of the Ewald kernel and of the
Smith-normal-form grid).  All randomness is seeded.
"""

import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import greens, substrate
from fftpillar.fftsubstrate import FFTSubstrate, open_padded_shape
from fftpillar.lattice import Layer
from fftpillar.substrate import DenseSubstrate, Material
from lattice_sums import uniform_force_c1
from periodic_dense import PeriodicDenseSubstrate, periodic_dense_matrix

A = 20e-6  # m, lattice spacing
R = 5e-6  # m, pillar radius
HP = 16e-6  # m, pillar height
G = 0.67e6  # Pa
HALF = Material(shear_modulus=G, poisson=0.5)
THIN = Material(shear_modulus=G, poisson=0.5, thickness=A)  # brute-force sums converge


def _rel(x, ref):
    return float(np.abs(np.asarray(x) - ref).max() / np.abs(ref).max())


def _forces(n, seed=0):
    return np.random.default_rng(seed).standard_normal((n, 2)) * 1e-6  # N


def _matrix(op):
    """Dense matrix of an operator on (N, 2) arrays, interleaved like the substrates."""
    n = op.n_sites
    eye = np.eye(2 * n)
    return np.stack([op.displacement(e.reshape(n, 2)).reshape(-1) for e in eye], axis=1)


# ------------------------------------------------------------------ open patches
_disc = np.hypot(*np.meshgrid(np.arange(11) - 5, np.arange(11) - 5, indexing="ij")) <= 5.2
OPEN_CASES = {
    "odd-7x6": dict(shape=(7, 6), theta=0.0, material=HALF, mask=None),
    "even-8x9-rotated": dict(shape=(8, 9), theta=0.3, material=HALF, mask=None),
    "layer-9x9-rotated": dict(shape=(9, 9), theta=-0.2,
                              material=Material(shear_modulus=G, poisson=0.25,
                                                thickness=3 * A), mask=None),
    "masked-disc-rotated": dict(shape=(11, 11), theta=0.7, material=HALF, mask=_disc),
    "masked-random": dict(shape=(10, 7), theta=0.1, material=HALF,
                          mask=np.random.default_rng(3).random((10, 7)) > 0.3),
    "line-1x6": dict(shape=(1, 6), theta=0.0, material=HALF, mask=None),
}


def _open(case):
    c = OPEN_CASES[case]
    layer = Layer.patch(c["shape"], A, c["theta"], mask=c["mask"])
    return layer, c["material"]


@pytest.mark.parametrize("case", sorted(OPEN_CASES))
def test_open_patch_equals_dense(case):
    # docs: model-substrate-open: the zero-padded convolution is the dense matvec exactly; only
    # rounding differs (measured ~5e-16), the contract is 1e-12 relative.
    layer, mat = _open(case)
    dense = DenseSubstrate(layer, mat, radius=R)
    fft = FFTSubstrate(layer, mat, radius=R)
    f = _forces(layer.n_sites, seed=1)
    assert _rel(fft.displacement(f), dense.displacement(f)) <= 1e-12
    assert all(m % 2 == 0 and m >= 2 * n - 1
               for m, n in zip(fft.fft_shape, layer.grid_shape))


@pytest.mark.parametrize("case", ["even-8x9-rotated", "masked-disc-rotated",
                                  "layer-9x9-rotated"])
def test_open_force_round_trip_and_energy(case):
    layer, mat = _open(case)
    fft = FFTSubstrate(layer, mat, radius=R)
    dense = DenseSubstrate(layer, mat, radius=R)
    f = _forces(layer.n_sites, seed=2)
    u = fft.displacement(f)
    # CG stops at |C f - u|_2 <= 1e-12 |u|_2; cond(C) is ~10 here, so the force is
    # accurate to ~1e-11 relative: 1e-9 leaves margin.
    assert _rel(fft.force(u), f) <= 1e-9
    assert _rel(fft.force(u), dense.force(u)) <= 1e-9
    # energy u.K.u/2 = f.C.f/2 (quadratic form, same accuracy)
    assert fft.energy(u) == pytest.approx(dense.energy(u), rel=1e-10)
    assert fft.energy(u) == pytest.approx(0.5 * float(np.vdot(f, u)), rel=1e-10)
    assert fft.energy(2 * u) == pytest.approx(4 * fft.energy(u), rel=1e-10)


def test_open_cg_preconditioner_keeps_iterations_low():
    # the restricted circulant inverse preconditions C well: ~15 iterations at 32x32
    # (unpreconditioned CG needs ~50); a generous bound catches a broken preconditioner.
    layer = Layer.patch((32, 32), A, 0.2)
    fft = FFTSubstrate(layer, HALF, radius=R)
    f = _forces(layer.n_sites, seed=4)
    fft.force(fft.displacement(f))
    assert fft.last_cg_iterations <= 30


def _numpy_open_convolution(layer, mat, f):
    """Second implementation: complex numpy FFT, kernel built in the lab frame."""
    n1, n2 = layer.grid_shape
    m1, m2 = 2 * n1, 2 * n2                      # any M_i >= 2 N_i - 1 works
    kpad = np.zeros((m1, m2, 2, 2))
    rot = layer.rotation
    for i in range(-(n1 - 1), n1):
        for j in range(-(n2 - 1), n2):
            if i == 0 and j == 0:
                kpad[0, 0] = substrate._self_compliance(mat, R) * np.eye(2)
                continue
            r = layer.spacing * rot @ np.array([i, j], dtype=float)
            kpad[i % m1, j % m2] = substrate._pair_compliance(r, mat)
    fpad = np.zeros((m1, m2, 2))
    fpad[layer.grid_index[:, 0], layer.grid_index[:, 1]] = f
    kh = np.fft.fft2(kpad, axes=(0, 1))
    fh = np.fft.fft2(fpad, axes=(0, 1))
    u = np.fft.ifft2(np.einsum("xyab,xyb->xya", kh, fh), axes=(0, 1)).real
    return u[layer.grid_index[:, 0], layer.grid_index[:, 1]]


@pytest.mark.parametrize("case", ["odd-7x6", "masked-disc-rotated", "layer-9x9-rotated"])
def test_open_pyfftw_equals_plain_numpy_fft(case):
    # Independent in padding size, FFT library, complex vs real transforms and frame
    # (lab-frame kernel instead of rotating forces): agreement to rounding.
    layer, mat = _open(case)
    fft = FFTSubstrate(layer, mat, radius=R)
    f = _forces(layer.n_sites, seed=5)
    assert _rel(fft.displacement(f), _numpy_open_convolution(layer, mat, f)) <= 1e-12


def test_open_extreme_eigenvalues_match_dense():
    layer, mat = _open("even-8x9-rotated")
    fft = FFTSubstrate(layer, mat, radius=R)
    dense = DenseSubstrate(layer, mat, radius=R)
    # both use the same Lanczos iteration (rtol 1e-6)
    assert fft.max_compliance() == pytest.approx(dense.max_compliance(), rel=1e-5)
    assert fft.max_stiffness() == pytest.approx(dense.max_stiffness(), rel=1e-5)


def test_open_precondition_is_symmetric_positive():
    # approximate P on open patches: must still be SPD (what a preconditioner needs)
    layer, mat = _open("masked-disc-rotated")
    fft = FFTSubstrate(layer, mat, radius=R)
    x, y = _forces(layer.n_sites, 6), _forces(layer.n_sites, 7)
    k_bar = 10.0  # N/m
    xPy = float(np.vdot(x, fft.precondition(y, k_bar)))
    yPx = float(np.vdot(y, fft.precondition(x, k_bar)))
    assert xPy == pytest.approx(yPx, rel=1e-12)
    assert float(np.vdot(x, fft.precondition(x, k_bar))) > 0


def test_padded_shape_even_and_fast():
    assert open_padded_shape((1, 45)) == (2, 90)
    assert open_padded_shape((64, 1013)) == (128, 2048)   # 2025 is odd; 2048 next
    for n in range(1, 300, 7):
        (m,) = open_padded_shape((n,))[:1]
        assert m % 2 == 0 and m >= 2 * n - 1


# ------------------------------------------------------------------ periodic cells
PERIODIC_CASES = {
    "square-6x6": ((6, 6), 0.0),
    "rect-5x4": ((5, 4), 0.0),                          # SNF grid 1 x 20
    "tilted-3-2": ([[3, -2], [2, 3]], 0.4),             # SNF grid 1 x 13
    "tilted-4-2": ([[4, -2], [2, 4]], -0.3),            # SNF grid 2 x 10
}


@pytest.fixture(scope="module", params=sorted(PERIODIC_CASES))
def periodic_pair(request):
    S, theta = PERIODIC_CASES[request.param]
    layer = Layer.cell(S, A, theta)
    return FFTSubstrate(layer, THIN, radius=R), PeriodicDenseSubstrate(layer, THIN,
                                                                        radius=R)


def test_periodic_equals_bruteforce_image_sum(periodic_pair):
    # Ewald kernel on the SNF grid vs real-space image sum (h = a, cutoff 54 h, tail
    # ~exp(-40)); both routes agree to ~1e-15 (measured), contract 1e-10.
    fft, dense = periodic_pair
    f = _forces(fft.n_sites, seed=8)
    assert _rel(fft.displacement(f), dense.displacement(f)) <= 1e-10
    u = dense.displacement(f)
    assert _rel(fft.force(u), f) <= 1e-10
    assert fft.energy(u) == pytest.approx(dense.energy(u), rel=1e-10)
    assert fft.max_compliance() == pytest.approx(dense.max_compliance(), rel=1e-10)
    assert fft.max_stiffness() == pytest.approx(dense.max_stiffness(), rel=1e-10)


def test_periodic_full_matrix_equals_bruteforce(periodic_pair):
    # the whole operator, column by column: the SNF site -> grid map and the
    # wavevectors of the tilted cells equal the cell done by brute force
    fft, dense = periodic_pair
    M = _matrix(fft)
    assert np.abs(M - dense.matrix).max() <= 1e-10 * np.abs(dense.matrix).max()
    # symmetric (K_hat real, even) and positive definite
    assert np.abs(M - M.T).max() <= 1e-14 * np.abs(M).max()
    assert np.linalg.eigvalsh(0.5 * (M + M.T))[0] > 0


def test_periodic_kernel_real_symmetric_positive_definite():
    layer = Layer.cell([[5, -3], [3, 5]], A, 0.2)
    fft = FFTSubstrate(layer, Material(shear_modulus=G, poisson=0.3, thickness=50 * A),
                       radius=R)
    xx, xy, yy = fft.kernel
    assert fft.kernel.dtype == np.float64 and np.all(np.isfinite(fft.kernel))
    assert np.all(xx > 0) and np.all(yy > 0) and np.all(xx * yy - xy * xy > 0)
    # K_hat even in k: equal to the Ewald kernel at -k
    k = layer.grid_wavevectors(half=True)
    minus = greens.lattice_kernel(-k, A, 50 * A, G, 0.3, R)
    assert np.abs(minus[..., 0, 1] - xy).max() <= 1e-13 * np.abs(xx).max()


@pytest.mark.parametrize("nu", [0.5, 0.25])
@pytest.mark.parametrize("h_over_a", [5, 20, 80])
def test_uniform_force_gives_layer_shear(h_over_a, nu):
    # docs: model-known-answers: mean displacement per site -> F h / (G a^2) + c1/(G a), with the
    # closed form c1 = a (2 - nu)/(8 R) + (2 - nu)/(4 pi) 4 zeta(1/2) beta(1/2)
    # (tests/lattice_sums.py: 0.284440169 at nu = 1/2), independent of h (the layer
    # terms beyond the simple shear decay like exp(-4 pi h / a), < 1e-27 here).
    layer = Layer.cell((8, 8), A, 0.1)
    fft = FFTSubstrate(layer, Material(shear_modulus=G, poisson=nu,
                                       thickness=h_over_a * A), radius=R)
    F = np.array([1e-6, -2e-6])
    u = fft.displacement(np.tile(F, (layer.n_sites, 1)))
    np.testing.assert_allclose(u, np.tile(u[0], (layer.n_sites, 1)), rtol=1e-13)
    c1 = (u.mean(axis=0) / F - h_over_a * A / (G * A * A)) * G * A
    # rounding: u ~ (h/a + c1)/(G a) F to ~1e-15 relative through the transforms,
    # and h/(G a^2) is subtracted, so c1 carries ~1e-15 (h/a + 1) absolute
    # (measured <= 3e-14 at h = 80 a); 2e-14 (h/a + 1) leaves margin
    np.testing.assert_allclose(c1, uniform_force_c1(nu, A, R), rtol=0,
                               atol=2e-14 * (h_over_a + 1))


def test_translation_invariance_on_tilted_cell():
    # shifting the forces by a lattice vector shifts the displacements (a cyclic
    # shift of the SNF grid: nontrivial for a 2 x 10 tilted grid)
    layer = Layer.cell([[4, -2], [2, 4]], A, 0.3)
    fft = FFTSubstrate(layer, THIN, radius=R)
    f = _forces(layer.n_sites, seed=9)
    u = fft.displacement(f)
    for t in ([1, 0], [0, 1], [3, -2]):
        dest = layer.site_index(layer.indices + np.array(t))
        fs = np.empty_like(f)
        fs[dest] = f
        us = fft.displacement(fs)
        assert _rel(us[dest], u) <= 1e-13


def test_periodic_half_space_needs_explicit_k0():
    layer = Layer.cell((6, 6), A)
    with pytest.raises(ValueError, match="k0_compliance"):
        FFTSubstrate(layer, HALF, radius=R)
    k0 = 1e-3 / (G * A * A)  # m/N: a 1 mm regularising layer
    fft = FFTSubstrate(layer, HALF, radius=R, k0_compliance=k0)
    assert fft.kernel[0, 0, 0] == k0 and fft.kernel[2, 0, 0] == k0
    assert fft.kernel[1, 0, 0] == 0.0
    u = fft.displacement(np.tile([1e-6, 0.0], (layer.n_sites, 1)))
    np.testing.assert_allclose(u[:, 0], k0 * 1e-6, rtol=1e-13)


def test_periodic_precondition_inverts_shifted_stiffness():
    # P = [K + k_bar]^-1 exactly on periodic cells; k_bar = 0 gives C
    layer = Layer.cell([[3, -2], [2, 3]], A, 0.4)
    fft = FFTSubstrate(layer, THIN, radius=R)
    u = _forces(layer.n_sites, seed=10) * 1e-2
    k_bar = 25.0  # N/m, of the order of k_sii
    F = fft.force(u) + k_bar * u
    assert _rel(fft.precondition(F, k_bar), u) <= 1e-12
    assert _rel(fft.precondition(F, 0.0), fft.displacement(F)) <= 1e-14
    with pytest.raises(ValueError, match="k_bar"):
        fft.precondition(F, -1.0)


def test_periodic_dense_reference_converges_with_cutoff():
    # the image sum itself: doubling a short cutoff changes it only by the tail
    layer = Layer.cell((4, 4), A)
    full = periodic_dense_matrix(layer, THIN, R)
    short = periodic_dense_matrix(layer, THIN, R, cutoff=30 * A)
    assert np.abs(full - short).max() <= 1e-8 * np.abs(full).max()
    with pytest.raises(ValueError, match="thickness"):
        periodic_dense_matrix(layer, HALF, R)
    with pytest.raises(ValueError, match="layer"):
        periodic_dense_matrix(Layer.patch((3, 3), A), THIN, R)


# ------------------------------------------------------------------ pyfftw and options
def test_options_do_not_change_results(tmp_path):
    layer = Layer.patch((9, 8), A, 0.2)
    f = _forces(layer.n_sites, seed=11)
    ref = FFTSubstrate(layer, HALF, radius=R).displacement(f)
    wisdom = tmp_path / "wisdom.json"
    for opts in (dict(threads=2), dict(planner_effort="FFTW_ESTIMATE"),
                 dict(wisdom_file=wisdom), dict(wisdom_file=wisdom, threads=1)):
        u = FFTSubstrate(layer, HALF, radius=R, **opts).displacement(f)
        assert _rel(u, ref) <= 1e-14
    assert wisdom.exists() and wisdom.stat().st_size > 0


def test_threaded_product_equals_one_thread_to_the_bit(monkeypatch):
    # The per-bin product split into row ranges on two threads (normally only above
    # 2**19 grid points; lowered here) is the same arithmetic: identical bits, given
    # the same transforms (FFTW_ESTIMATE plans do not depend on the thread count).
    from fftpillar import fftsubstrate
    monkeypatch.setattr(fftsubstrate, "_THREADS_MIN_POINTS", 1)
    layer = Layer.cell([[6, -2], [2, 6]], A, 0.3)          # 2 x 20 grid, rotated
    f = _forces(layer.n_sites, seed=21)
    one = FFTSubstrate(layer, THIN, radius=R, threads=1, planner_effort="FFTW_ESTIMATE")
    two = FFTSubstrate(layer, THIN, radius=R, threads=2, planner_effort="FFTW_ESTIMATE")
    assert len(two._rows) == 2 and len(two._box_rows) == 2 and two._pool is not None
    assert np.array_equal(two.displacement(f), one.displacement(f))
    assert np.array_equal(two.force(f * 1e-3), one.force(f * 1e-3))


def test_periodic_direct_layout_accepts_any_input_and_never_aliases():
    # The direct layout hands the (N, 2) arrays to FFTW as they are (16-byte aligned
    # plans); misaligned or non-contiguous inputs are copied first.  Same bits
    # either way, inputs untouched, and returned arrays never reused.
    layer = Layer.cell([[5, -3], [3, 5]], A, 0.2)
    fft = FFTSubstrate(layer, THIN, radius=R, layout="direct")
    assert fft._direct and fft._fwd.input_alignment == 16
    f, g = _forces(layer.n_sites, 31), _forces(layer.n_sites, 32)
    f_keep = f.copy()
    u = fft.displacement(f)
    assert np.array_equal(f, f_keep)
    raw = np.zeros(2 * layer.n_sites + 1)
    odd = np.frombuffer(raw.data, dtype=np.float64, count=2 * layer.n_sites,
                        offset=8).reshape(-1, 2)           # 8 bytes past alignment
    odd[...] = f
    if odd.ctypes.data % 16 == 0:                          # pragma: no cover
        odd = raw[1:].reshape(-1, 2)
    assert np.array_equal(fft.displacement(odd), u)
    assert np.array_equal(fft.displacement(np.asfortranarray(f)), u)
    v = fft.displacement(g)
    fft.bare_transforms()
    assert np.array_equal(fft.displacement(f), u)           # u was not overwritten
    assert np.array_equal(v, FFTSubstrate(layer, THIN, radius=R,
                                          layout="direct").displacement(g))
    assert not np.shares_memory(u, v)
    # the split layout gives the same operator to rounding
    split = FFTSubstrate(layer, THIN, radius=R, layout="split")
    assert _rel(split.displacement(f), u) <= 1e-14
    # open patches keep the scatter/gather layout (zero padding)
    assert FFTSubstrate(Layer.patch((4, 5), A), HALF, radius=R).layout == "split"
    with pytest.raises(ValueError, match="layout"):
        FFTSubstrate(Layer.patch((4, 5), A), HALF, radius=R, layout="direct")
    with pytest.raises(ValueError, match="layout"):
        FFTSubstrate(layer, THIN, radius=R, layout="fast")


def test_layout_choice_is_remembered_in_the_wisdom_file(tmp_path, monkeypatch):
    # FFTW_MEASURE: periodic cells time both layouts once; the choice is kept for the
    # process and written with the wisdom, and a new process (emulated by clearing
    # the memory) reads it back instead of timing again.
    from fftpillar import _cache, fftsubstrate
    monkeypatch.setattr(_cache, "LAYOUT_CHOICES", {})
    wisdom = tmp_path / "w.json"
    layer = Layer.cell((12, 10), A)
    first = FFTSubstrate(layer, THIN, radius=R, wisdom_file=wisdom)
    assert first.layout in fftsubstrate.LAYOUTS
    import json
    key = "{}x{} threads=1 FFTW_MEASURE".format(*first.fft_shape)
    saved = json.loads(wisdom.read_text())["layouts"]
    assert saved == {key: first.layout}
    other = "split" if first.layout == "direct" else "direct"
    wisdom.write_text(json.dumps({"wisdom": json.loads(wisdom.read_text())["wisdom"],
                                  "layouts": {key: other}}))
    monkeypatch.setattr(_cache, "LAYOUT_CHOICES", {})
    assert FFTSubstrate(layer, THIN, radius=R, wisdom_file=wisdom).layout == other
    # FFTW_ESTIMATE never times: always direct
    assert FFTSubstrate(layer, THIN, radius=R,
                        planner_effort="FFTW_ESTIMATE").layout == "direct"


def test_large_grids_take_the_direct_layout_untimed_unless_recorded(tmp_path,
                                                                    monkeypatch):
    # From _LAYOUT_TIMED_MAX_POINTS grid points on the direct layout is taken
    # without planning the split one (and recorded with the wisdom); a choice
    # already in the wisdom file still wins (a resumed run plans as it did)
    from fftpillar import _cache, fftsubstrate
    monkeypatch.setattr(_cache, "LAYOUT_CHOICES", {})
    monkeypatch.setattr(fftsubstrate, "_LAYOUT_TIMED_MAX_POINTS", 120)
    made = []
    real = fftsubstrate._Convolution._make_plans
    monkeypatch.setattr(fftsubstrate._Convolution, "_make_plans",
                        lambda self, layout: made.append(layout) or real(self, layout))
    layer = Layer.cell((12, 10), A)                   # a 2 x 60 grid: 120 points
    wisdom = tmp_path / "w.json"
    big = FFTSubstrate(layer, THIN, radius=R, wisdom_file=wisdom)
    assert big.fft_shape == (2, 60) and big.layout == "direct" and made == ["direct"]
    key = big._layout_key()
    import json
    assert json.loads(wisdom.read_text())["layouts"] == {key: "direct"}
    monkeypatch.setattr(_cache, "LAYOUT_CHOICES", {key: "split"})
    assert FFTSubstrate(layer, THIN, radius=R).layout == "split"
    monkeypatch.setattr(_cache, "LAYOUT_CHOICES", {})
    monkeypatch.setattr(fftsubstrate, "_LAYOUT_TIMED_MAX_POINTS", 121)
    made.clear()
    FFTSubstrate(layer, THIN, radius=R)                # below: both timed
    assert sorted(made) == sorted(fftsubstrate.LAYOUTS)


def test_unreadable_wisdom_file_is_ignored_and_replaced(tmp_path):
    import json
    wisdom = tmp_path / "wisdom.json"
    wisdom.write_text("{not json")
    layer = Layer.patch((5, 4), A)
    with pytest.warns(RuntimeWarning, match="wisdom"):
        fft = FFTSubstrate(layer, HALF, radius=R, wisdom_file=wisdom)
    f = _forces(layer.n_sites, seed=3)
    assert _rel(fft.displacement(f), DenseSubstrate(layer, HALF, radius=R).displacement(f)) \
        <= 1e-12
    assert json.loads(wisdom.read_text())["wisdom"]          # valid again


def test_kernel_cache_round_trip(tmp_path, monkeypatch):
    from fftpillar import fftsubstrate
    layer = Layer.cell([[4, -2], [2, 4]], A)
    a = FFTSubstrate(layer, THIN, radius=R, cache_dir=tmp_path)
    files = sorted(tmp_path.glob("kernel-*.npz"))
    assert len(files) == 1
    # the second operator must read the file: building is forbidden for it
    with monkeypatch.context() as m:
        m.setattr(fftsubstrate._Periodic, "build",
                  staticmethod(lambda sub: pytest.fail("cache miss: kernel rebuilt")))
        b = FFTSubstrate(layer, THIN, radius=R, cache_dir=tmp_path)
    assert np.array_equal(a.kernel, b.kernel)
    # a different parameter is a different file; no temporary files left behind
    FFTSubstrate(layer, Material(shear_modulus=G, poisson=0.4, thickness=A), radius=R,
                 cache_dir=tmp_path)
    assert len(list(tmp_path.glob("kernel-*.npz"))) == 2
    assert not list(tmp_path.glob(".*.tmp"))
    # open patches are cached too (keyed by the box, not the mask)
    FFTSubstrate(Layer.patch((5, 5), A), HALF, radius=R, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("kernel-*.npz"))) == 3


def test_repeated_application_reuses_buffers_without_leaking_state():
    # the planned buffers are reused: results must not depend on the previous call
    layer, mat = _open("masked-random")
    fft = FFTSubstrate(layer, mat, radius=R)
    f, g = _forces(layer.n_sites, 12), _forces(layer.n_sites, 13)
    u1 = fft.displacement(f)
    fft.displacement(g)
    fft.force(u1)
    assert np.array_equal(fft.displacement(f), u1)


@pytest.mark.parametrize("kwargs, match", [
    (dict(planner_effort="FFTW_FAST"), "planner_effort"),
    (dict(threads=0), "threads"),
    (dict(cg_rtol=0.0), "cg_rtol"),
    (dict(cg_maxiter=0), "cg_maxiter"),
    (dict(k0_compliance=1.0), "k0_compliance"),
    (dict(eta=1e5), "eta"),
])
def test_invalid_options_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FFTSubstrate(Layer.patch((3, 3), A), HALF, radius=R, **kwargs)


def test_invalid_inputs_raise():
    layer = Layer.patch((3, 3), A)
    with pytest.raises(ValueError, match="radius"):
        FFTSubstrate(layer, HALF, radius=-1.0)
    with pytest.raises(ValueError, match="radius"):
        FFTSubstrate(layer, HALF, radius=A)
    with pytest.raises(ValueError, match="material"):
        FFTSubstrate(layer, "PDMS", radius=R)
    with pytest.raises(ValueError, match="k0_compliance"):
        FFTSubstrate(Layer.cell((3, 3), A), THIN, radius=R, k0_compliance=1.0)
    fft = FFTSubstrate(layer, HALF, radius=R)
    with pytest.raises(ValueError, match="force"):
        fft.displacement(np.zeros((8, 2)))
    with pytest.raises(ValueError, match="displacement"):
        fft.force(np.zeros((9, 3)))


def test_make_substrate_fft_mode():
    layer = Layer.patch((4, 5), A)
    op = substrate.make_substrate(layer, HALF, radius=R, mode="fft", threads=1)
    assert isinstance(op, FFTSubstrate) and op.mode == "fft"


# ------------------------------------------------------------------ slides
def test_open_slide_dense_equals_fft():
    # same equilibria to solver tolerance: ftol = 1e-12 N on pair forces ~1e-6 N
    # -> curves agree to ~1e-6 relative at worst (measured ~1e-9)
    iface = fp.Interface.open((5, 5), (9, 9), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    law = fp.BeamLaw(h_c=8e-6)
    relax = fp.Relaxation(ftol=1e-12)
    drive = fp.Drive(travel=10e-6, step=2e-6)
    dense = fp.slide(iface, law, HALF, drive, relaxation=relax, mode="dense")
    fft = fp.slide(iface, law, HALF, drive, relaxation=relax, mode="fft")
    assert dense.all_converged and fft.all_converged
    np.testing.assert_allclose(fft.shear_stress, dense.shear_stress, rtol=1e-6)
    np.testing.assert_allclose(fft.final.u, dense.final.u, rtol=1e-6,
                               atol=1e-6 * np.abs(dense.final.u).max())


def _periodic_interface():
    return fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5), lam=1.0,
                                 max_sites=400, tol=1e-2)


def test_periodic_slide_fft_equals_bruteforce_dense(monkeypatch):
    # A short periodic slide (243 sites, theta ~ 5.2 deg) with mode="fft", and the
    # same slide on the brute-force periodic dense operator (registered only here).
    iface = _periodic_interface()
    law = fp.BeamLaw(h_c=8e-6)
    relax = fp.Relaxation(ftol=1e-12)
    drive = fp.Drive(travel=4e-6, step=2e-6)
    fft = fp.slide(iface, law, THIN, drive, relaxation=relax, mode="fft")
    assert fft.all_converged and np.all(fft.n_contacts > 0)
    monkeypatch.setitem(substrate.SUBSTRATE_MODES, "periodic-dense",
                        PeriodicDenseSubstrate)
    ref = fp.slide(iface, law, THIN, drive, relaxation=relax, mode="periodic-dense")
    np.testing.assert_allclose(fft.shear_stress, ref.shear_stress, rtol=1e-6)


# ------------------------------------------------------------------ slow
@pytest.mark.slow
def test_open_64x64_rotated_equals_dense():
    layer = Layer.patch((64, 64), A, math.radians(15))
    dense = DenseSubstrate(layer, HALF, radius=R)
    fft = FFTSubstrate(layer, HALF, radius=R)
    f = _forces(layer.n_sites, seed=14)
    assert _rel(fft.displacement(f), dense.displacement(f)) <= 1e-12
    assert _rel(fft.force(dense.displacement(f)), f) <= 1e-9


@pytest.mark.slow
def test_periodic_tilted_cell_thicker_layer_equals_bruteforce():
    layer = Layer.cell([[7, -4], [4, 7]], A, 0.25)           # 65 sites, SNF 1 x 65
    mat = Material(shear_modulus=G, poisson=0.3, thickness=3 * A)
    fft = FFTSubstrate(layer, mat, radius=R)
    dense = PeriodicDenseSubstrate(layer, mat, radius=R)
    assert np.abs(_matrix(fft) - dense.matrix).max() <= 1e-10 * np.abs(dense.matrix).max()


# ------------------------------------------------------------------ memory estimate
@pytest.mark.parametrize("layer, mat", [
    (Layer.patch((64, 64), A), HALF),                       # open: 128 x 128 split
    (Layer.cell((128, 128), A), THIN),                      # periodic: direct or split
], ids=["open", "periodic"])
def test_fft_memory_estimate_from_both_sides(layer, mat):
    """The estimate of resources.fft_substrate_bytes bounds the measured peak from
    above, and its persistent part (150 bytes per grid point) is neither loose nor
    short: tracemalloc sees the numpy and pyFFTW buffers an operator keeps after
    building, preconditioning and one application (its kernels, buffers, the
    arrays the direct plans still reference), which must lie within [0.6, 1] of
    150 P (measured 113 P open, 141 P periodic direct)."""
    import tracemalloc
    from fftpillar import resources
    FFTSubstrate(Layer.patch((2, 2), A), HALF, radius=R)   # compile the loops first
    tracemalloc.start()
    try:
        fft = FFTSubstrate(layer, mat, radius=R)
        fft.precondition(np.zeros((layer.n_sites, 2)), 1.0)
        fft.displacement(np.ones((layer.n_sites, 2)))
        kept, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    points = int(np.prod(fft.fft_shape))
    assert peak <= resources.fft_substrate_bytes(fft.fft_shape)
    persistent = resources._FFT_PERSISTENT_PER_POINT * points
    assert 0.6 * persistent <= kept <= persistent, (kept / points, fft.layout)


# ------------------------------------------------------------------ options in effect
def test_eta_changes_the_ewald_split_not_the_kernel(tmp_path):
    # the Ewald parameter only moves work between the real and reciprocal sums:
    # the kernel is the same to the sums' accuracy (~1e-13 of its size), and eta is
    # part of the cache key (a different eta is a different file)
    layer = Layer.cell([[5, -3], [3, 5]], A, 0.2)
    ref = FFTSubstrate(layer, THIN, radius=R, cache_dir=tmp_path)
    assert ref.eta is None
    for eta in (0.5 * math.sqrt(math.pi) / A, 2.0 * math.sqrt(math.pi) / A):
        fft = FFTSubstrate(layer, THIN, radius=R, eta=eta, cache_dir=tmp_path)
        assert fft.eta == eta
        assert np.abs(fft.kernel - ref.kernel).max() <= 1e-12 * np.abs(ref.kernel).max()
        assert not np.array_equal(fft.kernel, ref.kernel)   # really recomputed
    assert len(list(tmp_path.glob("kernel-*.npz"))) == 3


def test_cg_rtol_sets_the_residual_of_the_force_solve():
    layer = Layer.patch((16, 16), A, 0.2)
    f = _forces(layer.n_sites, seed=21)
    tight = FFTSubstrate(layer, HALF, radius=R)
    u = tight.displacement(f)
    for rtol in (1e-3, 1e-6, 1e-10):
        fft = FFTSubstrate(layer, HALF, radius=R, cg_rtol=rtol)
        x = fft.force(u)
        res = np.linalg.norm(tight.displacement(x) - u) / np.linalg.norm(u)
        assert res <= rtol
        assert fft.last_cg_iterations >= 1
    loose = FFTSubstrate(layer, HALF, radius=R, cg_rtol=1e-3)
    loose.force(u)
    tight.force(u)
    assert loose.last_cg_iterations < tight.last_cg_iterations


def test_cg_maxiter_caps_the_force_solve():
    layer = Layer.patch((16, 16), A, 0.2)
    fft = FFTSubstrate(layer, HALF, radius=R)
    assert fft.cg_maxiter == max(200, 2 * layer.n_sites)      # the default
    u = fft.displacement(_forces(layer.n_sites, seed=22))
    fft.force(u)
    needed = fft.last_cg_iterations
    assert needed >= 2
    capped = FFTSubstrate(layer, HALF, radius=R, cg_maxiter=needed - 1)
    with pytest.raises(RuntimeError, match="cg_maxiter"):
        capped.force(u)
    # also a ValueError (the CLI's one-line error; a traceback on main)
    with pytest.raises(ValueError, match="^cg_maxiter: the conjugate-gradient solve"):
        capped.force(u)
    # a tolerance double precision cannot reach is refused up front
    with pytest.raises(ValueError, match="^cg_rtol: got 1e-300"):
        FFTSubstrate(layer, HALF, radius=R, cg_rtol=1e-300)
    enough = FFTSubstrate(layer, HALF, radius=R, cg_maxiter=needed)
    assert np.array_equal(enough.force(u), fft.force(u))


def test_option_names_are_the_fields_of_fftoptions():
    # the constructor's keywords and the options record cannot drift apart
    import dataclasses
    import inspect
    from fftpillar.fftsubstrate import FFTOptions
    params = inspect.signature(FFTSubstrate.__init__).parameters
    kw = [n for n, p in params.items() if p.kind is p.KEYWORD_ONLY and n != "radius"]
    assert kw == [f.name for f in dataclasses.fields(FFTOptions)]
    for f in dataclasses.fields(FFTOptions):
        assert params[f.name].default == f.default
    layer = Layer.patch((4, 5), A)
    opts = FFTOptions(threads=1, cg_rtol=1e-10)
    sub = FFTSubstrate.from_options(layer, HALF, radius=R, options=opts)
    assert sub.options == opts and sub.cg_rtol == 1e-10
    with pytest.raises(ValueError, match="layout"):
        FFTOptions(layout="diagonal")
    with pytest.raises(ValueError, match="wisdom_file"):
        FFTOptions(wisdom_file=3)


# ------------------------------------------------------------------ threads
def test_resolve_threads_argument_environment_and_default(monkeypatch):
    from fftpillar import resources
    monkeypatch.delenv(resources.THREADS_ENV, raising=False)
    assert resources.resolve_threads(None) == resources.physical_cores() >= 1
    assert resources.resolve_threads(3) == 3
    monkeypatch.setenv(resources.THREADS_ENV, " 5 ")
    assert resources.resolve_threads(None) == 5
    assert resources.resolve_threads(2) == 2              # the argument wins
    for bad in ("0", "-1", "two", "1.5"):
        monkeypatch.setenv(resources.THREADS_ENV, bad)
        with pytest.raises(ValueError, match=resources.THREADS_ENV):
            resources.resolve_threads(None)
    for bad in (0, -2, 1.0, True, "2"):
        with pytest.raises(ValueError, match="threads"):
            resources.resolve_threads(bad)


def test_layer_runner_runs_the_second_operator_on_the_worker():
    import threading
    import time

    from fftpillar import resources
    where = {}

    def op(name):
        def f(x):
            where[name] = threading.current_thread().name
            return 2 * x
        return f

    run = resources.LayerRunner(True)
    # op_a waits until the worker has claimed op_b: op_b then runs on the worker
    started = threading.Event()

    def slow_a(x):
        assert started.wait(timeout=60)
        return op("a")(x)

    def signalling_b(x):
        started.set()
        return op("b")(x)

    assert run(slow_a, 1, signalling_b, 2) == (2, 4)
    assert where["a"] == threading.current_thread().name
    assert where["b"] != where["a"] and where["b"].startswith("fftpillar-layer")
    assert run.offloaded == 1
    # a worker that has not started op_b when op_a is done: this thread runs it
    gate = threading.Event()
    blocker = resources._layer_pool().submit(gate.wait, 60)   # keep the worker busy
    where.clear()
    assert run(op("a"), 1, op("b"), 2) == (2, 4)
    assert where["a"] == where["b"] == threading.current_thread().name
    assert run.offloaded == 1
    gate.set()
    blocker.result()
    where.clear()
    assert resources.LayerRunner(False)(op("a"), 1, op("b"), 2) == (2, 4)
    assert where["a"] == where["b"] == threading.current_thread().name
    # the first operator's exception propagates, after the second has finished
    done = []

    def boom_after_b(x):
        assert started.wait(timeout=60)
        raise ZeroDivisionError("a")

    def slow_b(x):
        started.set()
        time.sleep(0.05)
        done.append(x)

    started.clear()
    with pytest.raises(ZeroDivisionError, match="a"):
        run(boom_after_b, 0, slow_b, 7)
    assert done == [7]
    # an error of op_b on the worker reaches the caller
    started.clear()

    def raising_b(x):
        started.set()
        raise KeyError("b")

    with pytest.raises(KeyError, match="b"):
        run(slow_a, 1, raising_b, 2)


def test_layer_runner_concurrent_only_for_single_threaded_fft_substrates():
    from fftpillar import resources
    layer = Layer.cell((8, 8), A)
    one = FFTSubstrate(layer, THIN, radius=R, threads=1)
    two = FFTSubstrate(layer, THIN, radius=R, threads=2)
    dense = DenseSubstrate(Layer.patch((3, 3), A), HALF, radius=R)
    assert resources.LayerRunner.for_substrates(2, (one, one)).concurrent
    assert not resources.LayerRunner.for_substrates(1, (one, one)).concurrent
    assert not resources.LayerRunner.for_substrates(2, (one, two)).concurrent
    assert not resources.LayerRunner.for_substrates(2, (dense, dense)).concurrent


def _halves_cases():
    # an open box (compiled scatter and gather by rows), a masked patch (the numpy
    # gather), a periodic cell planned split (its grid is (1, 88): one half of the
    # rows of the product is empty)
    yield "box", FFTSubstrate(Layer.patch((9, 7), A, 0.3), HALF, radius=R, threads=1)
    yield "masked", FFTSubstrate(Layer.patch((11, 11), A, 0.7, mask=_disc), HALF,
                                 radius=R, threads=1)
    yield "periodic", FFTSubstrate(Layer.cell((11, 8), A), THIN, radius=R, threads=1,
                                   layout="split")


@pytest.mark.parametrize("case", ["box", "masked", "periodic"])
def test_kernel_operator_halves_give_the_bits_of_one_application(case):
    # KernelOperator.halves: the stages (scatter + forward per component, product
    # per half of the rows, backward per component, gather per half) run in order,
    # in either order within a stage, are the same float64 operations as the
    # batched application: the displacements and mass weighting agree to the bit
    sub = dict(_halves_cases())[case]
    f = _forces(sub.n_sites, seed=4)
    for op, whole in ((sub.displacement_operator(), sub.displacement(f)),
                      (sub.precondition_operator(3.0), sub.precondition(f, 3.0))):
        assert np.array_equal(op(f), whole)
        for swap in (False, True):
            stages, result = op.halves(f)
            assert len(stages) == 4
            for first, second in stages:
                (second() if swap else first())
                (first() if swap else second())
            assert np.array_equal(result(), whole)
    assert sub._component not in (None, False)         # planned once, kept
    assert np.array_equal(sub.displacement(f), sub.displacement_operator()(f))


def test_kernel_operator_halves_refused_where_the_component_plans_differ(monkeypatch):
    # a direct-layout grid, several FFTW threads, or component plans whose bits
    # differ from the batched plans' (simulated: the check's comparison fails)
    # give no halves, and the runner then applies the operators whole
    from fftpillar import fftsubstrate, resources
    direct = FFTSubstrate(Layer.cell((8, 8), A), THIN, radius=R, threads=1,
                          layout="direct")
    assert not direct.supports_halves and direct.displacement_operator().halves(
        _forces(64, seed=1)) is None
    assert not FFTSubstrate(Layer.patch((6, 6), A), HALF, radius=R,
                            threads=2).supports_halves
    sub = FFTSubstrate(Layer.patch((9, 7), A, 0.3), HALF, radius=R, threads=1)
    small = FFTSubstrate(Layer.patch((4, 4), A), HALF, radius=R, threads=1)
    f = _forces(sub.n_sites, seed=2)
    g = _forces(small.n_sites, seed=3)
    monkeypatch.setattr(fftsubstrate.np, "array_equal", lambda a, b: False)
    assert sub.displacement_operator().halves(f) is None and sub._component is False
    monkeypatch.undo()
    runner = resources.LayerRunner(True, balanced=True)
    u, w = runner(sub.displacement_operator(), f, small.displacement_operator(), g)
    assert np.array_equal(u, sub.displacement(f))
    assert np.array_equal(w, small.displacement(g))


def test_layer_runner_balanced_for_unequal_grids_that_split(monkeypatch):
    # balanced: concurrent, both substrates split-layout on one FFTW thread, the
    # larger grid >= BALANCE_MIN_POINTS points and >= BALANCE_MIN_RATIO times the
    # smaller; then the halves run stage by stage on the two threads, same bits
    from fftpillar import resources
    big = FFTSubstrate(Layer.patch((12, 12), A), HALF, radius=R, threads=1)  # 24^2
    mid = FFTSubstrate(Layer.patch((11, 11), A), HALF, radius=R, threads=1)  # 22^2
    small = FFTSubstrate(Layer.patch((8, 8), A), HALF, radius=R, threads=1)  # 16^2
    assert not resources.LayerRunner.for_substrates(2, (big, small)).balanced
    monkeypatch.setattr(resources, "BALANCE_MIN_POINTS", 24 * 24)
    assert resources.LayerRunner.for_substrates(2, (big, small)).balanced
    assert resources.LayerRunner.for_substrates(2, (small, big)).balanced
    assert not resources.LayerRunner.for_substrates(1, (big, small)).balanced
    assert not resources.LayerRunner.for_substrates(2, (big, mid)).balanced  # 1.19
    runner = resources.LayerRunner.for_substrates(2, (big, small))
    f, g = _forces(big.n_sites, seed=5), _forces(small.n_sites, seed=6)
    runner.offloaded = 0
    for _ in range(3):
        u, w = runner(big.displacement_operator(), f,
                      small.precondition_operator(2.0), g)
        assert np.array_equal(u, big.displacement(f))
        assert np.array_equal(w, small.precondition(g, 2.0))
    assert runner.offloaded <= 3 * 4          # four stages a call, whole otherwise


def test_model_with_threads_sets_both_runners():
    # with_threads: the layers' operators and the contact pass's pairs follow the
    # new count (a copy that kept the old pair runner would split the pairs of a
    # one-thread model), the substrates are shared, and a bad count is refused
    model = fp.Model(_periodic_interface(), fp.BendingLaw(h_c=8e-6), THIN, mode="fft",
                     threads=2)
    assert model._layers.concurrent and model._pairs.concurrent
    one = model.with_threads(1)
    assert one.threads == 1 and not one._layers.concurrent and not one._pairs.concurrent
    assert one.top_substrate is model.top_substrate
    assert model._pairs.concurrent                     # the original unchanged
    assert model.with_threads(2)._pairs.concurrent
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="threads"):
            model.with_threads(bad)


@pytest.mark.parametrize("kind", ["periodic", "open"])
def test_slide_two_threads_bit_identical_to_one(monkeypatch, kind):
    # The two layers' operators on two threads (every C, K and mass weighting of
    # the relaxation goes through Model's LayerRunner): the same arithmetic per
    # layer, so the curves and fields must agree to the bit, not to a tolerance.
    from fftpillar import _contactpass, resources
    # and the compiled contact pass's pairs split between the two threads, which
    # it does only from SPLIT_MIN_PAIRS pairs on (more than these patches have)
    monkeypatch.setattr(_contactpass, "SPLIT_MIN_PAIRS", 2)
    # and the open patches' unequal layers run in halves (KernelOperator.halves),
    # which they do only from BALANCE_MIN_POINTS grid points on
    monkeypatch.setattr(resources, "BALANCE_MIN_POINTS", 2)
    if kind == "periodic":
        iface, mat = _periodic_interface(), THIN
    else:
        iface = fp.Interface.open((8, 8), (12, 12), A, radius=R, height=HP,
                                  theta=math.radians(5), lam=1.006)
        mat = HALF
    law = fp.BendingLaw(h_c=8e-6)
    drive = fp.Drive(travel=4e-6, step=2e-6)
    out = {}
    for threads in (1, 2):
        monkeypatch.setenv(resources.THREADS_ENV, str(threads))
        model = fp.Model(iface, law, mat, mode="fft")
        assert model.threads == threads and model._layers.concurrent == (threads == 2)
        assert model._pairs.concurrent == (threads == 2)
        assert model._layers.balanced == (threads == 2 and kind == "open")
        out[threads] = fp.slide(iface, law, mat, drive, mode="fft")
    one, two = out[1], out[2]
    assert one.all_converged and np.all(one.n_contacts > 0)
    assert np.array_equal(one.shear_stress, two.shear_stress)
    assert np.array_equal(one.final.u, two.final.u)
    assert np.array_equal(one.final.v, two.final.v)


def test_run_file_substrate_threads_reaches_the_model():
    from fftpillar import config
    text = open(config.example_path("periodic")).read()
    assert "[substrate]\nmode = \"fft\"\n" in text
    spec1 = config.loads(text.replace("[substrate]\n", "[substrate]\nthreads = 1\n"))
    spec2 = config.loads(text.replace("[substrate]\n", "[substrate]\nthreads = 2\n"))
    assert spec1.substrate.threads == 1 and spec2.substrate.threads == 2
    # bit for bit the same results: not part of the physics (a resume may change it)
    assert config.physics_fingerprint(spec1) == config.physics_fingerprint(
        config.loads(text))
    for bad in ("0", "1.5", "\"2\""):
        with pytest.raises(ValueError, match="threads"):
            config.loads(text.replace("[substrate]\n", f"[substrate]\nthreads = {bad}\n"))


def test_fftw_threads_default_follows_the_run_threads_only_on_large_grids(monkeypatch):
    from fftpillar import fftsubstrate, resources
    monkeypatch.setenv(resources.THREADS_ENV, "3")
    assert fftsubstrate._resolve_threads(None, (1 << 19) - 1) == 1
    assert fftsubstrate._resolve_threads(None, 1 << 19) == 3
    assert fftsubstrate._resolve_threads(2, 10) == 2


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="no fork")
def test_layer_runner_in_a_forked_child_gets_its_own_worker():
    # A forked child inherits the parent's pool object but not its thread; it
    # must make a new worker (else every offered op_b would wait in a dead queue).
    import os

    from fftpillar import resources
    run = resources.LayerRunner(True)
    assert run(lambda x: x + 1, 1, lambda x: x + 2, 2) == (2, 4)   # parent's worker
    pid = os.fork()
    if pid == 0:                                                  # pragma: no cover
        ok = resources._pool is None
        ok = ok and run(lambda x: x + 1, 1, lambda x: x + 2, 2) == (2, 4)
        ok = ok and resources._pool is not None
        os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
