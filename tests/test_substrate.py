"""Tests of the substrate operators (dense reference)."""

import math

import numpy as np
import pytest

from fftpillar.greens import cerruti, punch_self_compliance
from fftpillar.lattice import Layer
from fftpillar.substrate import DenseSubstrate, Material, make_substrate

A = 20e-6  # m, lattice spacing
R = 5e-6  # m, pillar radius
MAT = Material(shear_modulus=0.67e6, poisson=0.5)


@pytest.fixture(scope="module")
def dense():
    layer = Layer.patch((7, 6), A, theta=0.3)
    return make_substrate(layer, MAT, radius=R, mode="dense")


def test_matrix_blocks_are_the_point_kernels(dense):
    # The matrix is assembled in chunks and interleaved; check blocks against the
    # kernels evaluated directly (same formulas, so agreement is to rounding).
    X = dense.layer.positions
    C = dense.matrix.reshape(len(X), 2, len(X), 2)
    np.testing.assert_allclose(C[3, :, 3, :], punch_self_compliance(R, 0.67e6, 0.5) * np.eye(2),
                               rtol=1e-15)
    np.testing.assert_allclose(C[3, :, 10, :], cerruti(X[3] - X[10], 0.67e6, 0.5), rtol=1e-14)


def test_dense_symmetric_positive_definite(dense):
    C = dense.matrix
    np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-15 * np.abs(C).max())
    assert np.linalg.eigvalsh(C).min() > 0


def test_force_displacement_round_trip(dense):
    rng = np.random.default_rng(1)
    f = rng.standard_normal((dense.n_sites, 2))
    u = dense.displacement(f)
    # Cholesky solve of a well-conditioned (cond ~ 50) matrix: ~1e-14 relative.
    np.testing.assert_allclose(dense.force(u), f, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dense.displacement(dense.force(u)), u, rtol=0,
                               atol=1e-12 * np.abs(u).max())


def test_energy_gradient_is_the_force(dense):
    rng = np.random.default_rng(2)
    u = 1e-7 * rng.standard_normal((dense.n_sites, 2))
    grad = dense.force(u)
    h = 1e-10
    for n, a in [(0, 0), (5, 1), (20, 0), (41, 1)]:
        du = np.zeros_like(u)
        du[n, a] = h
        fd = (dense.energy(u + du) - dense.energy(u - du)) / (2 * h)
        # central difference of a quadratic is exact up to rounding of E ~ 1e-12 J
        assert fd == pytest.approx(grad[n, a], rel=1e-6)


def test_energy_is_quadratic(dense):
    rng = np.random.default_rng(3)
    u = rng.standard_normal((dense.n_sites, 2))
    assert dense.energy(2.5 * u) == pytest.approx(2.5**2 * dense.energy(u), rel=1e-13)


def test_eigenvalue_bounds(dense):
    ev = np.linalg.eigvalsh(dense.matrix)
    assert dense.max_compliance() == pytest.approx(ev[-1], rel=1e-6)
    assert dense.max_stiffness() == pytest.approx(1 / ev[0], rel=1e-6)


def test_two_far_sites_decouple():
    # Two bases 1000 spacings apart, a unit force on the first along x.  The
    # responses are exact closed forms: the punch self compliance (2 - nu)/(8 G R)
    # at the loaded base, and the Cerruti kernel at the other, written out here:
    # u_x = [(1 - nu)/r + nu r_x^2 / r^3] / (2 pi G), u_y = nu r_x r_y / r^3 / (2 pi G)
    # (~2e-4 of the self term: the bases decouple).  Rounding only: 1e-14.
    layer = Layer.patch((1, 2), 1000 * A, theta=0.3)
    sub = DenseSubstrate(layer, MAT, radius=R)
    u = sub.displacement(np.array([[1.0, 0.0], [0.0, 0.0]]))
    G, nu = MAT.shear_modulus, MAT.poisson
    assert u[0, 0] == pytest.approx((2 - nu) / (8 * G * R), rel=1e-15)
    assert u[0, 1] == 0.0
    rx, ry = layer.positions[1] - layer.positions[0]
    r = math.hypot(rx, ry)
    assert r == pytest.approx(1000 * A, rel=1e-15)
    assert u[1, 0] == pytest.approx(((1 - nu) / r + nu * rx * rx / r**3)
                                    / (2 * math.pi * G), rel=1e-14)
    assert u[1, 1] == pytest.approx(nu * rx * ry / r**3 / (2 * math.pi * G), rel=1e-14)
    assert abs(u[1, 0]) < 1e-3 * u[0, 0]


def test_precondition_is_the_shifted_inverse(dense):
    # P = [K + k_bar I]^-1 exactly (eigen-decomposition), P(0) = C; k_bar validated
    rng = np.random.default_rng(4)
    u = 1e-7 * rng.standard_normal((dense.n_sites, 2))
    k_bar = 20.0                                  # N/m, of the order of k_sii
    F = dense.force(u) + k_bar * u
    np.testing.assert_allclose(dense.precondition(F, k_bar), u, rtol=0,
                               atol=1e-10 * np.abs(u).max())
    np.testing.assert_allclose(dense.precondition(F, 0.0), dense.displacement(F),
                               rtol=0, atol=1e-12 * np.abs(dense.displacement(F)).max())
    with pytest.raises(ValueError, match="k_bar"):
        dense.precondition(F, float("nan"))


def test_every_mode_offers_the_substrate_protocol():
    from fftpillar.substrate import SUBSTRATE_MODES, Substrate
    layer = Layer.patch((3, 4), A)
    for mode in SUBSTRATE_MODES:
        assert isinstance(make_substrate(layer, MAT, radius=R, mode=mode), Substrate)


def test_cerruti_components_equal_the_tensor():
    # the component form the FFT kernels are built from, against greens.cerruti
    from fftpillar.greens import cerruti_components
    r = np.random.default_rng(5).standard_normal((50, 2)) * A
    xx, xy, yy = cerruti_components(r, 0.67e6, 0.3)
    C = cerruti(r, 0.67e6, 0.3)
    np.testing.assert_allclose(np.stack([xx, xy, yy]), [C[:, 0, 0], C[:, 0, 1], C[:, 1, 1]],
                               rtol=1e-14, atol=0)


@pytest.mark.parametrize("kwargs, name", [
    (dict(shear_modulus=-1.0), "shear_modulus"),
    (dict(shear_modulus=float("nan")), "shear_modulus"),
    (dict(poisson=0.6), "poisson"),
    (dict(poisson=-1.0), "poisson"),
    (dict(thickness=0.0), "thickness"),
    (dict(thickness=float("nan")), "thickness"),
])
def test_material_validation(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Material(**kwargs)


def test_make_substrate_validation():
    layer = Layer.patch((2, 2), A)
    with pytest.raises(ValueError, match="mode"):
        make_substrate(layer, MAT, radius=R, mode="sparse")
    with pytest.raises(ValueError, match="radius"):
        make_substrate(layer, MAT, radius=-R)
