"""Tests of fftpillar._vec: the compiled vector passes of the solver driver.

Each pass is compared with its numpy reference bit for bit (``view(np.int64)``):
the compiled loops claim the same float64 operations in the same order, so any
difference is a bug, not rounding.  Random data are seeded.
"""

import math

import numpy as np
import pytest

from fftpillar import _vec
from fftpillar.relax import euler, node_norms


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


def _data(rng, n):
    # magnitudes over 300 decades (squares underflow and overflow), exact zeros,
    # signed zeros
    F = rng.standard_normal((n, 2)) * 10.0 ** rng.uniform(-160, 160, (n, 1))
    F[rng.random((n, 2)) < 0.05] = 0.0
    F[rng.random((n, 2)) < 0.05] = -0.0
    return F


@pytest.mark.parametrize("n", [0, 1, 2, 7, 1000, 40_001])
def test_max_norm_is_the_einsum_max_to_the_bit(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        F = _data(rng, n)
        residual, bad, first = _vec.max_norm(F)
        want = float(node_norms(F).max(initial=0.0))
        assert (bad, first) == (0, -1)
        assert _bits(residual) == _bits(want)
        # a strided view (a column slice of a wider array): the same
        wide = np.zeros((n, 3))
        wide[:, :2] = F
        assert _bits(_vec.max_norm(wide[:, :2])[0]) == _bits(want)


def test_max_norm_counts_non_finite_nodes():
    rng = np.random.default_rng(1)
    F = rng.standard_normal((50, 2))
    F[[7, 9, 30], [1, 0, 0]] = [np.nan, np.inf, -np.inf]
    F[9, 1] = np.nan                       # one node, two bad entries
    residual, bad, first = _vec.max_norm(F)
    assert math.isnan(residual) and bad == 3 and first == 7
    with pytest.raises(ValueError, match="F: got shape"):
        _vec.max_norm(np.zeros((3, 3)))


def test_add_scaled_is_numpy_to_the_bit():
    rng = np.random.default_rng(2)
    for n in (0, 1, 5, 10_001):
        x, g = _data(rng, n), _data(rng, n)
        for a in (0.0, -0.0, 1e-3, -7.5, 1e300):
            with np.errstate(over="ignore", invalid="ignore"):
                want = x + a * g
                got = _vec.add_scaled(x, a, g)
            assert got.shape == want.shape and got is not x
            assert np.array_equal(_bits(got), _bits(want))
    # other arrays take numpy itself (float32 stays float32, as x + a * g does)
    x32 = np.ones((4, 2), np.float32)
    assert _vec.add_scaled(x32, 0.5, x32).dtype == (x32 + 0.5 * x32).dtype


def test_the_driver_reports_the_first_non_finite_node():
    def force(x):
        F = -x.copy()
        F[3] = (0.0, np.nan)
        F[5] = (np.inf, 0.0)
        return F
    res = euler(force, np.ones((8, 2)), step=0.1, ftol=1e-9)
    assert not res.converged and math.isnan(res.residual)
    assert "iteration 0, node 3 (2 node(s) affected)" in res.message
    # the numpy path (a float32 residual) says the same
    res32 = euler(lambda x: force(x).astype(np.float32), np.ones((8, 2)), step=0.1,
                  ftol=1e-9)
    assert res32.message == res.message
