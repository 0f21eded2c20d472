"""Tests of the compiled hot-path loops (fftpillar._loops) against numpy.

The numpy expressions are the reference implementation (what FFTSubstrate ran before
the loops were compiled): the same products and sums in the same order, so the
results must agree to the bit, not to a tolerance.  All randomness is seeded.
"""

import numpy as np
import pytest

from fftpillar import _loops


def _rng(seed):
    return np.random.default_rng(seed)


@pytest.mark.parametrize("m1, h", [(1, 1), (7, 4), (32, 17), (45, 23)])
def test_multiply_rows_equals_numpy_to_the_bit(m1, h):
    rng = _rng(m1 * 100 + h)
    k = rng.standard_normal((3, m1, h))
    spec = rng.standard_normal((2, m1, h)) + 1j * rng.standard_normal((2, m1, h))
    s = spec.view(np.float64)
    p = np.full_like(s, np.nan)
    _loops.multiply_rows(k, s, p, 0, m1)
    kxx, kxy, kyy = (np.repeat(c, 2, axis=-1) for c in k)   # (re, im) pairs
    want0 = kxx * s[0] + kxy * s[1]
    want1 = kxy * s[0] + kyy * s[1]
    assert np.array_equal(p[0], want0) and np.array_equal(p[1], want1)
    # the same as the complex 2 x 2 product, to rounding
    prod = p.view(np.complex128)
    ref = np.einsum("abxy,bxy->axy", np.array([[k[0], k[1]], [k[1], k[2]]]), spec)
    assert np.abs(prod - ref).max() <= 1e-14 * np.abs(ref).max()
    # the input is only read
    assert np.array_equal(s.view(np.complex128), spec)
    # in place (output = input), as the substrate runs it: the same bits
    _loops.multiply_rows(k, s, s, 0, m1)
    assert np.array_equal(s, p)


def test_multiply_rows_touches_only_its_rows():
    rng = _rng(1)
    k = rng.standard_normal((3, 10, 6))
    s = rng.standard_normal((2, 10, 12))
    p = np.zeros_like(s)
    _loops.multiply_rows(k, s, p, 3, 7)
    assert not p[:, :3].any() and not p[:, 7:].any() and p[:, 3:7].all()
    # two ranges make up the whole, as two threads do
    q = np.zeros_like(s)
    _loops.multiply_rows(k, s, q, 0, 3)
    _loops.multiply_rows(k, s, q, 3, 10)
    full = np.zeros_like(s)
    _loops.multiply_rows(k, s, full, 0, 10)
    assert np.array_equal(q, full)


@pytest.mark.parametrize("n1, n2, m1, m2", [(1, 1, 2, 2), (5, 3, 5, 3), (7, 6, 14, 12),
                                            (3, 8, 6, 16)])
def test_scatter_and_gather_equal_numpy_transposes(n1, n2, m1, m2):
    rng = _rng(n1 * n2)
    f = rng.standard_normal((n1 * n2, 2))
    buf = np.full((2, m1, m2), 7.0)            # padding must stay as it was
    _loops.scatter_box(f, buf, n2, 0, n1)
    assert np.array_equal(buf[:, :n1, :n2], f.T.reshape(2, n1, n2))
    pad = np.ones((2, m1, m2), dtype=bool)
    pad[:, :n1, :n2] = False
    assert (buf[pad] == 7.0).all()
    u = np.empty_like(f)
    _loops.gather_box(buf, u, n2, 0, n1)
    assert np.array_equal(u, f)
    # in two row ranges, as two threads do
    u = np.zeros_like(f)
    half = n1 // 2
    _loops.gather_box(buf, u, n2, 0, half)
    assert not u[half * n2:].any() or half == n1
    _loops.gather_box(buf, u, n2, half, n1)
    assert np.array_equal(u, f)


def test_pair_direction_equals_numpy_to_the_bit():
    rng = np.random.default_rng(11)
    F = rng.standard_normal((37, 2))
    pt, pb = rng.standard_normal((15, 2)), rng.standard_normal((22, 2))
    out, keep = np.empty((37, 2)), np.empty((37, 2))
    m0, m1 = _loops.pair_direction(F, pt, pb, 3.7, out, keep)
    want = np.concatenate([pt, pb]) * -3.7 + F
    np.testing.assert_array_equal(out.view(np.int64), want.view(np.int64))
    np.testing.assert_array_equal(keep, out)
    assert abs(out[m0, m1]) == np.abs(out).max()


@pytest.mark.parametrize("scale", [1e-12, 1.0, 1e9])
def test_linear_update_accepts_exactly_the_moves_along_g(scale):
    rng = np.random.default_rng(12)
    n, n_top = 41, 19
    x_prev = rng.standard_normal((n, 2)) * scale
    g = rng.standard_normal((n, 2)) * scale
    cg = rng.standard_normal((n, 2))
    uv_prev = rng.standard_normal((n, 2))
    m0, m1 = np.unravel_index(np.abs(g).argmax(), g.shape)

    def update(x):
        keep, uv = x_prev.copy(), uv_prev.copy()
        ok = _loops.linear_update(x, keep, g, m0, m1, cg[:n_top], cg[n_top:], uv)
        np.testing.assert_array_equal(keep, x)        # x_prev becomes x
        return ok, uv

    for s in (1e-9, 0.37, 5e3):                       # tiny to large moves
        ok, uv = update(x_prev + s * g)
        assert ok
        np.testing.assert_allclose(uv, uv_prev + s * cg, rtol=1e-12, atol=0)
    # off the line by 1e-10 of the state (far above rounding): refused
    x = x_prev + 0.37 * g
    x[3, 1] += 1e-10 * np.abs(x).max()
    assert not update(x)[0]
    x = x_prev + 0.37 * g
    x[8, 0] = np.nan
    assert not update(x)[0]
    assert not update(x_prev + 0.37 * (g + 1e-6 * np.abs(g).max()))[0]
