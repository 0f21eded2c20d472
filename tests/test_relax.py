"""Tests of the relaxation solvers on problems with known answers."""

import numpy as np
import pytest

from fftpillar.relax import SOLVERS, euler


def _quadratic(n=20, seed=0):
    """F(x) = -A (x - x*) with A symmetric positive definite, condition ~ 10."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((2 * n, 2 * n)))
    A = Q @ np.diag(np.linspace(1.0, 10.0, 2 * n)) @ Q.T
    xstar = rng.standard_normal((n, 2))

    def force(x):
        return -(A @ (x - xstar).reshape(-1)).reshape(-1, 2)

    return force, xstar, A


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_quadratic_minimum(name):
    force, xstar, A = _quadratic()
    res = SOLVERS[name](force, np.zeros_like(xstar), step=0.1, ftol=1e-10, max_iter=10_000)
    assert res.converged and res.residual <= 1e-10
    # |x - x*| <= |F| / lambda_min(A) = 1e-10 per component (lambda_min = 1).
    np.testing.assert_allclose(res.x, xstar, atol=2e-10)


@pytest.mark.parametrize("name", sorted(SOLVERS))
def test_iteration_cap_reports_not_converged(name):
    force, xstar, _ = _quadratic()
    res = SOLVERS[name](force, np.zeros_like(xstar), step=0.1, ftol=1e-10, max_iter=1)
    assert not res.converged
    assert res.iterations == 1
    assert "not converged" in res.message


def test_euler_rate_matches_theory():
    # Scalar-per-node decay F = -k x: Euler contracts by (1 - step*k) each iteration.
    k, step = 2.0, 0.1
    res = euler(lambda x: -k * x, np.ones((3, 2)), step=step, ftol=1e-8, max_iter=10_000)
    expected = int(np.ceil(np.log(1e-8 / (k * np.sqrt(2))) / np.log(1 - step * k)))
    assert res.iterations == expected


def test_non_finite_residual_stops_with_node():
    def force(x):
        F = -x.copy()
        F[3, 1] = np.nan
        return F
    res = euler(force, np.ones((5, 2)), step=0.1, ftol=1e-8)
    assert not res.converged and res.iterations == 0
    assert "node 3" in res.message and "iteration 0" in res.message


def test_bad_parameters():
    with pytest.raises(ValueError, match="step"):
        euler(lambda x: -x, np.ones((2, 2)), step=-1.0, ftol=1e-8)
    with pytest.raises(ValueError, match="ftol"):
        euler(lambda x: -x, np.ones((2, 2)), step=0.1, ftol=0.0)
