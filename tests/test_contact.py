"""Tests of fftpillar.contact: pair search, pair laws, normal force, assembly.

Every quartic coefficient table in this file is SYNTHETIC (made-up polynomials
with chosen roots); the paper's fits are not public.
"""

import math

import numpy as np
import pytest

from fftpillar.contact import (BeamLaw, Pillars, QuarticLaw, assemble,
                               beam_compliance, check_law, find_pairs, gap_length,
                               law_stiffness, pair_forces, relative_shear)
from fftpillar.lattice import Layer

# Micro-scale pillars of the paper: R = 5 um, h_p = 16 um, PDMS G = 0.67 MPa, nu = 0.5.
R = 5e-6
H = 16e-6
A = 4 * R  # lattice spacing, m
PILLARS = Pillars(radius=R, height=H, shear_modulus=0.67e6, poisson=0.5)

# SYNTHETIC table (not the paper's): P(d) = c d (d - 3)(d - 5)(d + 1), d in mm, P in N,
# i.e. (p1, p2, p3, p4) = c (1, -7, 7, 15).  First lobe (0, 3) mm; P < 0 on (3, 5) mm;
# P > 0 again past 5 mm (must be cut).  Rows at h_c = 1.2 and 3.6 mm with c = 0.01
# and 0.03 N/mm^4 (same roots, different amplitudes).
SYNTH_ROOTS = (0.01 * np.array([1.0, -7.0, 7.0, 15.0]))
SYNTHETIC_TABLE = np.array([[1.2, *SYNTH_ROOTS], [3.6, *(3 * SYNTH_ROOTS)]])
ALPHA = 300.0
H_C_ROW0 = 1.2e-3 / ALPHA  # 4 um: the first table row at the micro scale


def synthetic_p(coef, d_mm):
    """Independent evaluation of the synthetic quartic P(d) (N), d in mm."""
    p1, p2, p3, p4 = coef
    return np.polyval([p1, p2, p3, p4, 0.0], d_mm)


def rel_for(delta_y, dx, *, sense=1):
    """rel = (dx, dy) along e_x = x, e_s = y giving the requested delta_y."""
    dy = sense * (delta_y - np.sqrt(4 * R**2 - dx**2))
    return np.stack(np.broadcast_arrays(dx, dy), axis=-1).reshape(-1, 2).astype(float)


# ================================================================ pair search
def brute_pairs(x_top, x_bot, cutoff, wrap=None):
    """All-pairs reference (tests only): distance matrix, optional minimum image."""
    d = x_top[:, None, :] - x_bot[None, :, :]
    if wrap is not None:
        d = wrap(d)
    dist = np.hypot(d[..., 0], d[..., 1])
    i, j = np.nonzero(dist <= cutoff)  # row-major: sorted by (i, j)
    return i, j, d[i, j]


def check_same(got, want):
    i, j, rel = got
    assert i.dtype == np.int64 and j.dtype == np.int64
    assert rel.shape == (i.size, 2)
    np.testing.assert_array_equal(i, want[0])
    np.testing.assert_array_equal(j, want[1])
    # rel is the same difference computed the same way: equal to rounding.
    np.testing.assert_allclose(rel, want[2], rtol=0, atol=1e-18)


@pytest.mark.parametrize("seed", range(6))
def test_find_pairs_open_patches_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-np.pi / 4, np.pi / 4)
    lam = rng.choice([1.0, 1.006, 1.023, 0.95])
    mask = rng.random((21, 23)) > 0.2 if seed % 2 else None
    bottom = Layer.patch((21, 23), A, rng.uniform(-0.1, 0.1), mask=mask,
                         center=rng.uniform(-A, A, 2))
    top = Layer.patch((12, 11), lam * A, theta, center=(A / 2, A / 2))
    x_top = top.positions + rng.uniform(-0.3, 0.3, (top.n_sites, 2)) * A
    x_bot = bottom.positions + rng.uniform(-0.3, 0.3, (bottom.n_sites, 2)) * A
    for cutoff in (2 * R, 0.8 * A, 1.7 * A):
        got = find_pairs(x_top, x_bot, bottom, cutoff)
        want = brute_pairs(x_top, x_bot, cutoff)
        assert want[0].size > 0
        check_same(got, want)


def test_find_pairs_top_outside_bottom_patch_and_no_pairs():
    bottom = Layer.patch((5, 5), A)
    x_top = np.array([[100 * A, 0.0], [0.5 * A, 0.5 * A]])
    i, j, rel = find_pairs(x_top, bottom.positions, bottom, 2 * R)
    # (A/2, A/2) is sqrt(2)/2 A = 1.41 (2R) from every neighbour: no pair.
    assert i.shape == (0,) and j.shape == (0,) and rel.shape == (0, 2)
    i, j, rel = find_pairs(x_top[:0], bottom.positions, bottom, 2 * R)
    assert i.shape == (0,) and rel.shape == (0, 2)


class FakePeriodicLayer:
    """Minimal periodic L x L axis-aligned cell with the Layer query methods."""

    def __init__(self, L, spacing, origin=(0.0, 0.0)):
        self.L, self.spacing = L, spacing
        self.origin = np.asarray(origin, dtype=float)
        m1, m2 = np.meshgrid(np.arange(L), np.arange(L), indexing="ij")
        self.indices = np.stack([m1.ravel(), m2.ravel()], axis=1)
        self.positions = self.origin + spacing * self.indices

    def to_lattice(self, x):
        return (np.asarray(x, dtype=float) - self.origin) / self.spacing

    def site_index(self, m):
        m = np.asarray(m, dtype=np.int64) % self.L
        return m[..., 0] * self.L + m[..., 1]

    def minimum_image(self, d):
        size = self.L * self.spacing
        d = np.asarray(d, dtype=float)
        return d - size * np.rint(d / size)


@pytest.mark.parametrize("L, seed", [(2, 0), (3, 1), (7, 2), (12, 3)])
def test_find_pairs_periodic_matches_minimum_image_brute_force(L, seed):
    rng = np.random.default_rng(seed)
    a = A
    bottom = FakePeriodicLayer(L, a, origin=rng.uniform(-a, a, 2))
    # Top pillars anywhere, also several cells away (after a long slide).
    x_top = rng.uniform(-3 * L * a, 3 * L * a, (40, 2))
    x_bot = bottom.positions + rng.uniform(-0.3, 0.3, (L * L, 2)) * a
    # Cutoffs below half the cell size so the minimum image is unique; for L = 2, 3
    # the search stencil reaches the same site through several images (dedupe).
    for cutoff in (2 * R, min(0.9 * a, 0.49 * L * a)):
        got = find_pairs(x_top, x_bot, bottom, cutoff)
        want = brute_pairs(x_top, x_bot, cutoff, wrap=bottom.minimum_image)
        assert want[0].size > 0
        check_same(got, want)


@pytest.mark.parametrize("periodic", [False, True])
def test_find_pairs_rigid_shift_of_the_bottom_is_free_and_exact(periodic):
    # The stencil is centred on the bottom layer's mean displacement: a rigid shift
    # by many spacings finds the same pairs as brute force within a spread limit of
    # half a spacing, which an unshifted stencil could not meet.
    rng = np.random.default_rng(7)
    if periodic:
        bottom = FakePeriodicLayer(12, A)
        x_top = rng.uniform(-3 * 12 * A, 3 * 12 * A, (60, 2))
    else:
        bottom = Layer.patch((21, 23), A)
        x_top = rng.uniform(-8 * A, 8 * A, (60, 2)) + (7.3 * A, -4.1 * A)
    x_bot = bottom.positions + (7.3 * A, -4.1 * A) \
        + rng.uniform(-0.2, 0.2, (len(bottom.positions), 2)) * A
    wrap = bottom.minimum_image if periodic else None
    got = find_pairs(x_top, x_bot, bottom, 0.8 * A, max_spread=0.5 * A)
    want = brute_pairs(x_top, x_bot, 0.8 * A, wrap=wrap)
    assert want[0].size > 0
    check_same(got, want)


def test_find_pairs_refuses_a_spread_beyond_the_limit():
    bottom = Layer.patch((5, 5), A)
    x_bot = bottom.positions.copy()
    x_bot[7] += (300 * A, 0.0)          # one absurd displacement: no 600^2 stencil
    with pytest.raises(OverflowError, match="bottom pillar 7"):
        find_pairs(bottom.positions, x_bot, bottom, 2 * R, max_spread=8 * A)
    assert find_pairs(bottom.positions, x_bot, bottom, 2 * R)[0].size == 24


def test_find_pairs_rejects_bad_input():
    bottom = Layer.patch((3, 3), A)
    with pytest.raises(ValueError, match="cutoff"):
        find_pairs(np.zeros((1, 2)), bottom.positions, bottom, -1.0)
    with pytest.raises(ValueError, match="x_bot"):
        find_pairs(np.zeros((1, 2)), bottom.positions[:4], bottom, 2 * R)


# =================================================================== beam law
BEAM = BeamLaw(h_c=8e-6)
BEAM_NOFRIC = BeamLaw(h_c=8e-6, friction=False)


def test_timoshenko_compliance_by_hand():
    # Hand computation, micro scale, h_c = 8 um -> l = 16 - 4 = 12 um:
    # E = 2 G (1 + nu) = 2.01 MPa, I = pi R^4/4, A = pi R^2, kappa_s = 9/10 at nu = 1/2.
    ell = 12e-6
    bending = 4 * ell**3 / (3 * math.pi * 2.01e6 * R**4)        # l^3/(3EI)
    shear = ell / (0.9 * 0.67e6 * math.pi * R**2)                # l/(kappa G A)
    assert bending == pytest.approx(0.583794, rel=1e-5)         # m/N
    assert shear == pytest.approx(0.253381, rel=1e-5)
    assert beam_compliance(BEAM, PILLARS) == pytest.approx(bending + shear, rel=1e-13)
    # An explicit lever arm overrides h_p - h_c/2.
    other = BeamLaw(h_c=2e-6, lever_arm=ell)
    assert beam_compliance(other, PILLARS) == pytest.approx(bending + shear, rel=1e-13)


def test_beam_repulsion_along_normal():
    k = 1 / (2 * beam_compliance(BEAM, PILLARS))
    rng = np.random.default_rng(1)
    phi = rng.uniform(0, 2 * np.pi, 50)
    d = rng.uniform(0.05, 1.0, 50) * 2 * R
    n = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    pf = pair_forces(BEAM_NOFRIC, d[:, None] * n, PILLARS)
    np.testing.assert_allclose(pf.force, (k * (2 * R - d))[:, None] * n,
                               rtol=1e-12, atol=0)
    assert pf.active.all()
    np.testing.assert_allclose(pf.stiffness, k, rtol=1e-14)
    # Out of contact: nothing, and inactive.
    far = pair_forces(BEAM, np.array([[2.01 * R, 0.0], [0.0, -3 * R]]), PILLARS)
    assert not far.active.any()
    assert np.all(far.force == 0) and np.all(far.normal == 0)
    assert np.all(far.stiffness == 0) and np.all(far.delta_y == 0)


@pytest.mark.parametrize("sense", [1, -1])
def test_beam_friction_tangential_and_zero_head_on(sense):
    k = 1 / (2 * beam_compliance(BEAM, PILLARS))
    rng = np.random.default_rng(2)
    phi = rng.uniform(0, 2 * np.pi, 40)
    d = rng.uniform(0.1, 0.99, 40) * 2 * R
    n = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    e_s = np.array([0.0, 1.0])
    with_f = pair_forces(BEAM, d[:, None] * n, PILLARS, sense=sense).force
    without = pair_forces(BEAM_NOFRIC, d[:, None] * n, PILLARS, sense=sense).force
    fric = with_f - without
    P = k * (2 * R - d)
    np.testing.assert_allclose(np.einsum("pk,pk->p", fric, n), 0, atol=1e-15 * k * R)
    t_s = sense * (e_s - (n @ e_s)[:, None] * n)
    np.testing.assert_allclose(fric, -0.4 * P[:, None] * t_s, rtol=1e-12, atol=1e-20)
    # Friction opposes the sliding sense.
    assert np.all(sense * (fric @ e_s) <= 1e-20)
    # Head-on (n = -s e_s, the top pillar straight behind): no friction force.
    head = pair_forces(BEAM, np.array([[0.0, -sense * R]]), PILLARS, sense=sense)
    np.testing.assert_allclose(head.force, [[0.0, -sense * k * R]], rtol=1e-12)


def test_beam_stiffness_is_dF_dg_by_finite_differences():
    # The normal component P(g) = F . n is linear in g; the central difference is
    # exact up to rounding of F ~ k R ~ 3e-6 N over h = 1e-9 m: error ~ 1e-16/1e-9.
    rng = np.random.default_rng(3)
    phi = rng.uniform(0, 2 * np.pi, 20)
    d = rng.uniform(0.2, 0.9, 20) * 2 * R
    n = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    h = 1e-9
    fp = pair_forces(BEAM, (d - h)[:, None] * n, PILLARS).force   # overlap g + h
    fm = pair_forces(BEAM, (d + h)[:, None] * n, PILLARS).force   # overlap g - h
    dP_dg = np.einsum("pk,pk->p", fp - fm, n) / (2 * h)
    stiff = pair_forces(BEAM, d[:, None] * n, PILLARS).stiffness
    np.testing.assert_allclose(dP_dg, stiff, rtol=1e-6)


def test_beam_law_stiffness_bounds_jacobian_eigenvalues():
    # law_stiffness claims |most negative eigenvalue of dF/drel| <= k (1 + mu) for
    # overlaps <= R.  Check with finite-difference Jacobians (h = 1e-11 m, errors
    # ~1e-5 relative; margin 1e-4).
    bound = law_stiffness(BEAM, PILLARS)
    k = 1 / (2 * beam_compliance(BEAM, PILLARS))
    assert bound == pytest.approx(1.4 * k, rel=1e-14)
    assert law_stiffness(BEAM_NOFRIC, PILLARS) == pytest.approx(k, rel=1e-14)
    rng = np.random.default_rng(4)
    h = 1e-11
    worst = 0.0
    for _ in range(200):
        phi = rng.uniform(0, 2 * np.pi)
        rel = rng.uniform(1.0, 1.99) * R * np.array([np.cos(phi), np.sin(phi)])
        jac = np.empty((2, 2))
        for c in range(2):
            step = np.zeros(2)
            step[c] = h
            fp = pair_forces(BEAM, (rel + step)[None], PILLARS).force[0]
            fm = pair_forces(BEAM, (rel - step)[None], PILLARS).force[0]
            jac[:, c] = (fp - fm) / (2 * h)
        worst = max(worst, -np.linalg.eigvals(jac).real.min())
    assert worst <= bound * (1 + 1e-4)
    assert worst >= 0.9 * k  # the bound is not vacuous


def test_assemble_newton_third_law():
    rng = np.random.default_rng(5)
    i = rng.integers(0, 7, 60)
    j = rng.integers(0, 11, 60)
    force = rng.normal(size=(60, 2))
    F_top, F_bot = assemble(i, j, force, 7, 11)
    assert F_top.shape == (7, 2) and F_bot.shape == (11, 2)
    ref_top = np.zeros((7, 2))
    np.add.at(ref_top, i, force)
    ref_bot = np.zeros((11, 2))
    np.add.at(ref_bot, j, -force)
    np.testing.assert_allclose(F_top, ref_top, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(F_bot, ref_bot, rtol=1e-13, atol=1e-13)
    # Sum of all forces vanishes to rounding (60 terms of O(1)).
    np.testing.assert_allclose(F_top.sum(0) + F_bot.sum(0), 0, atol=1e-12)


# ================================================================ quartic law
QUARTIC = QuarticLaw(h_c=H_C_ROW0, table=SYNTHETIC_TABLE, alpha=ALPHA)


def test_quartic_zero_at_incipient_contact():
    dx = np.array([0.0, 0.5 * R, 1.2 * R, 1.9 * R])
    pf = pair_forces(QUARTIC, rel_for(0.0, dx), PILLARS)
    assert pf.active.all()
    np.testing.assert_array_equal(pf.force, 0.0)
    np.testing.assert_allclose(pf.delta_y, 0.0, atol=1e-20)
    # Just past contact F_y grows like p4 delta 1e3/alpha (linear term of P).
    small = pair_forces(QUARTIC, rel_for(1e-12, np.array([1.2 * R])), PILLARS)
    p4 = SYNTH_ROOTS[3]
    assert small.force[0, 1] == pytest.approx(-p4 * 1e-12 * 1e3 / ALPHA, rel=1e-6)


@pytest.mark.parametrize("alpha", [300.0, 1.0])
def test_quartic_matches_P_over_alpha_squared(alpha):
    # |dx| >= R so that delta_x <= R and F_y is on.
    pil = PILLARS if alpha == 300.0 else Pillars(1.5e-3, 4.8e-3, 0.67e6, 0.5)
    Rp = pil.radius
    law = QuarticLaw(h_c=1.2e-3 / alpha, table=SYNTHETIC_TABLE, alpha=alpha)
    d_mm = np.array([0.1, 0.7, 1.5, 2.2, 2.9])
    dx = np.array([1.0, 1.1, 1.2, 1.3, 1.05]) * Rp
    delta_y = d_mm * 1e-3 / alpha
    rel = np.stack([dx, delta_y - np.sqrt(4 * Rp**2 - dx**2)], axis=1)
    pf = pair_forces(law, rel, pil)
    P = synthetic_p(SYNTH_ROOTS, d_mm)
    assert np.all(P > 0)
    # 1e-12: same polynomial, different evaluation order, ~10 flops.
    np.testing.assert_allclose(pf.delta_y, delta_y, rtol=1e-12)
    np.testing.assert_allclose(pf.force[:, 1], -P / alpha**2, rtol=1e-12)
    delta_x_mm = (2 * Rp - np.abs(dx)) * 1e3 * alpha
    np.testing.assert_allclose(pf.force[:, 0], np.sign(dx) * P / d_mm * delta_x_mm
                               / alpha**2, rtol=1e-12)


def test_quartic_clipped_past_first_lobe():
    # P < 0 on (3, 5) mm -> clipped to 0; P > 0 past 5 mm -> still 0 (past the end
    # of the first lobe).  cutoff_rule="never" so deep overlaps (dx = 0) keep F_y.
    law = QuarticLaw(h_c=H_C_ROW0, table=SYNTHETIC_TABLE, cutoff_rule="never")
    assert law.lobe == pytest.approx((0.0, 3.0), rel=1e-12)
    d_mm = np.array([2.99, 3.01, 4.0, 4.99, 5.5, 5.9])
    P = synthetic_p(SYNTH_ROOTS, d_mm)
    assert P[0] > 0 and np.all(P[1:4] < 0) and np.all(P[4:] > 0)
    pf = pair_forces(law, rel_for(d_mm * 1e-3 / ALPHA, 0.0), PILLARS)
    assert pf.active.all()
    assert pf.force[0, 1] < 0
    np.testing.assert_array_equal(pf.force[1:], 0.0)
    np.testing.assert_array_equal(pf.stiffness[1:], 0.0)


def test_quartic_negative_start_uses_first_positive_lobe():
    # SYNTHETIC: P = -0.01 d (d - 1)(d - 4)(d + 1): negative on (0, 1), positive on
    # (1, 4) mm; the lobe is (1, 4).
    coef = -0.01 * np.array([1.0, -4.0, -1.0, 4.0])
    law = QuarticLaw(h_c=H_C_ROW0, table=[[1.2, *coef]], cutoff_rule="never")
    assert law.lobe == pytest.approx((1.0, 4.0), rel=1e-10)
    d_mm = np.array([0.5, 2.0, 4.5])
    pf = pair_forces(law, rel_for(d_mm * 1e-3 / ALPHA, 0.0), PILLARS)
    assert pf.force[0, 1] == 0 and pf.force[2, 1] == 0
    assert pf.force[1, 1] == pytest.approx(-synthetic_p(coef, 2.0) / ALPHA**2, rel=1e-12)


def test_quartic_cutoff_rule():
    # |dx| = 0.5 R -> delta_x = 1.5 R > R: F_y off by default, on with "never";
    # F_x is the same either way.
    rel = rel_for(np.array([1.0, 2.0]) * 1e-3 / ALPHA, np.array([0.5 * R, -0.5 * R]))
    off = pair_forces(QUARTIC, rel, PILLARS)
    never = pair_forces(QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, cutoff_rule="never"),
                        rel, PILLARS)
    np.testing.assert_array_equal(off.force[:, 1], 0.0)
    assert np.all(never.force[:, 1] < 0)
    np.testing.assert_array_equal(off.force[:, 0], never.force[:, 0])
    assert off.force[0, 0] > 0 and off.force[1, 0] < 0  # pushed apart across e_s


def test_quartic_transverse_zero():
    rel = rel_for(np.array([0.5, 1.5, 2.5]) * 1e-3 / ALPHA, 1.2 * R)
    ratio = pair_forces(QUARTIC, rel, PILLARS)
    zero = pair_forces(QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, transverse="zero"),
                       rel, PILLARS)
    np.testing.assert_array_equal(zero.force[:, 0], 0.0)
    np.testing.assert_array_equal(zero.force[:, 1], ratio.force[:, 1])
    assert np.all(ratio.force[:, 0] > 0)


def test_quartic_interpolation_midpoint_is_mean():
    # SYNTHETIC rows with different roots, so the mean polynomial differs in shape.
    row0 = [1.0, 0.01, -0.07, 0.07, 0.15]
    row1 = [3.0, -0.02, 0.05, 0.01, 0.30]
    mid = QuarticLaw(h_c=2.0e-3 / ALPHA, table=[row0, row1])
    mean = 0.5 * (np.array(row0[1:]) + np.array(row1[1:]))
    np.testing.assert_allclose(mid.coefficients, mean, rtol=1e-14)
    single = QuarticLaw(h_c=2.0e-3 / ALPHA, table=[[2.0, *mean]])
    rel = rel_for(np.linspace(0.1, 3.0, 12) * 1e-3 / ALPHA, 1.1 * R)
    np.testing.assert_allclose(pair_forces(mid, rel, PILLARS).force,
                               pair_forces(single, rel, PILLARS).force,
                               rtol=1e-13, atol=1e-22)
    # Table ends are accepted (up to the rounding of the m -> mm conversion).
    QuarticLaw(h_c=1.0e-3 / ALPHA, table=[row0, row1])
    QuarticLaw(h_c=3.0e-3 / ALPHA, table=[row0, row1])


def test_quartic_sense_mirror():
    rng = np.random.default_rng(6)
    rel = rng.uniform(-2 * R, 2 * R, (200, 2))
    mirrored = rel * np.array([1.0, -1.0])
    for law in (QUARTIC, BEAM):
        plus = pair_forces(law, rel, PILLARS, sense=1)
        minus = pair_forces(law, mirrored, PILLARS, sense=-1)
        np.testing.assert_allclose(minus.force, plus.force * np.array([1.0, -1.0]),
                                   rtol=1e-13, atol=1e-22)
        np.testing.assert_allclose(minus.delta_y, plus.delta_y, rtol=1e-13, atol=1e-21)
        np.testing.assert_array_equal(minus.active, plus.active)
        np.testing.assert_allclose(minus.normal, plus.normal, rtol=1e-12, atol=1e-22)


def test_sliding_direction_rotates_forces():
    # Rotating both rel and e_s by phi rotates the forces: the laws are isotropic.
    rng = np.random.default_rng(7)
    rel = rng.uniform(-2 * R, 2 * R, (100, 2))
    phi = 0.7
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    for law in (QUARTIC, BEAM):
        ref = pair_forces(law, rel, PILLARS)
        turned = pair_forces(law, rel @ rot.T, PILLARS, direction=rot @ [0.0, 1.0])
        np.testing.assert_allclose(turned.force, ref.force @ rot.T, rtol=1e-9,
                                   atol=1e-12 * np.abs(ref.force).max())
        np.testing.assert_allclose(turned.delta_y, ref.delta_y, rtol=1e-9, atol=1e-18)


def test_quartic_stiffness_finite_differences_and_bound():
    # Along delta_y (dx = 1.2 R fixed): dF_y/d delta_y = -stiffness sign(P').
    # Central differences with h = 1e-12 m on a quartic of mm-scale curvature:
    # truncation ~ h^2 P''' ~ 1e-12 relative, rounding ~ 1e-16 F / h ~ 1e-7.
    d_mm = np.linspace(0.2, 2.8, 14)
    delta_y = d_mm * 1e-3 / ALPHA
    h = 1e-12
    f = lambda dy: pair_forces(QUARTIC, rel_for(dy, 1.2 * R), PILLARS).force[:, 1]
    fd = (f(delta_y + h) - f(delta_y - h)) / (2 * h)
    stiff = pair_forces(QUARTIC, rel_for(delta_y, 1.2 * R), PILLARS).stiffness
    np.testing.assert_allclose(np.abs(fd), stiff, rtol=1e-5)
    # law_stiffness is the max of |dP/d delta| 1e3/alpha over [0, lobe end]; compare
    # with a dense sampling (spacing 3e-5 mm -> relative error < 1e-6 of the max).
    grid = np.linspace(0, 3.0, 100001)
    slope = np.polyval(np.polyder([*SYNTH_ROOTS, 0.0]), grid)
    bound = law_stiffness(QUARTIC, PILLARS)
    assert bound == pytest.approx(np.abs(slope).max() * 1e3 / ALPHA, rel=1e-6)
    assert np.all(stiff <= bound * (1 + 1e-12))


# =============================================================== normal force
@pytest.mark.parametrize("law", [BEAM, QUARTIC, BeamLaw(h_c=8e-6, gap_length=30e-6)])
def test_normal_force_formula(law):
    rng = np.random.default_rng(8)
    rel = rng.uniform(-2 * R, 2 * R, (300, 2))
    pf = pair_forces(law, rel, PILLARS)
    two_l = 30e-6 if law.gap_length else 2 * H - law.h_c
    assert gap_length(law, PILLARS) == pytest.approx(two_l, rel=1e-15)
    tan_a = pf.delta_y / two_l
    F = np.hypot(pf.force[:, 0], pf.force[:, 1])
    # N = F (sin a - mu cos a)/(cos a + mu sin a), written with the angle itself.
    a = np.arctan(tan_a)
    want = F * (np.sin(a) - 0.4 * np.cos(a)) / (np.cos(a) + 0.4 * np.sin(a))
    np.testing.assert_allclose(pf.normal, want, rtol=1e-12, atol=1e-22)
    assert np.any(pf.normal < 0)
    if isinstance(law, BeamLaw):
        # The beam law reaches tan a > mu (delta_y up to 4R = 20 um vs 2L <= 30 um);
        # the synthetic quartic's lobe ends at 10 um < mu 2L = 11.2 um.
        assert np.any(pf.normal > 0)
    np.testing.assert_array_equal(pf.normal[~pf.active], 0.0)


def test_normal_force_vanishes_at_tan_alpha_equal_mu():
    # 2L = 2 h_p - h_c = 24 um; tan a = mu = 0.4 -> delta_y = 9.6 um (head-on, dx = 0).
    rel = rel_for(np.array([0.4 * 24e-6]), 0.0)
    pf = pair_forces(BEAM, rel, PILLARS)
    assert np.abs(pf.force).max() > 1e-7
    assert abs(pf.normal[0]) <= 1e-12 * np.abs(pf.force).max()


# ============================================================= relative shear
def test_relative_shear_takes_largest_active_delta_y():
    i = np.array([0, 0, 0, 2, 3])
    delta_y = np.array([1.0, 3.0, 5.0, 2.0, 4.0]) * 1e-6
    active = np.array([True, True, False, True, False])
    got = relative_shear(i, delta_y, active, 5)
    np.testing.assert_array_equal(got, np.array([3.0, 0.0, 2.0, 0.0, 0.0]) * 1e-6)
    assert relative_shear(i[:0], delta_y[:0], active[:0], 3).tolist() == [0, 0, 0]


# ================================================================ bad input
@pytest.mark.parametrize("table", [
    np.zeros((3, 4)),                                   # wrong number of columns
    np.zeros(5),                                        # 1-D
    np.zeros((0, 5)),                                   # no rows
    [[1.0, 0.1, 0.1, 0.1, np.nan]],                     # NaN
    [[2.0, 0, 0, 0, 1.0], [1.0, 0, 0, 0, 1.0]],         # unsorted h_c
    [[1.0, 0, 0, 0, 1.0], [1.0, 0, 0, 0, 2.0]],         # duplicate h_c
    "not a table",
])
def test_malformed_tables_raise(table):
    with pytest.raises(ValueError, match="table"):
        QuarticLaw(h_c=H_C_ROW0, table=table)


def test_h_c_checks():
    with pytest.raises(ValueError, match="h_c"):
        check_law(BeamLaw(h_c=20e-6), PILLARS)               # > h_p
    with pytest.raises(ValueError, match="h_c"):
        pair_forces(BeamLaw(h_c=20e-6), np.zeros((1, 2)), PILLARS)
    for bad in (0.0, -1e-6, np.nan):
        with pytest.raises(ValueError, match="h_c"):
            BeamLaw(h_c=bad)
    check_law(BeamLaw(h_c=H), PILLARS)                       # h_c = h_p is allowed
    # Outside the table's range (1.2 ... 3.6 mm at the fit scale).
    for bad in (1.0e-3 / ALPHA, 4.0e-3 / ALPHA):
        with pytest.raises(ValueError, match="h_c"):
            QuarticLaw(h_c=bad, table=SYNTHETIC_TABLE)
    # In the table's range but above h_p at the micro scale.
    tall = QuarticLaw(h_c=20e-6, table=[[6.0, *SYNTH_ROOTS]])
    with pytest.raises(ValueError, match="h_c"):
        check_law(tall, PILLARS)


def test_pillars_and_option_validation():
    with pytest.raises(ValueError, match="radius"):
        Pillars(radius=-5e-6, height=H, shear_modulus=0.67e6, poisson=0.5)
    with pytest.raises(ValueError, match="height"):
        Pillars(radius=R, height=np.inf, shear_modulus=0.67e6, poisson=0.5)
    with pytest.raises(ValueError, match="shear_modulus"):
        Pillars(radius=R, height=H, shear_modulus=0.0, poisson=0.5)
    for nu in (0.6, -1.0, np.nan):
        with pytest.raises(ValueError, match="poisson"):
            Pillars(radius=R, height=H, shear_modulus=0.67e6, poisson=nu)
    Pillars(radius=R, height=H, shear_modulus=0.67e6, poisson=-0.99)
    with pytest.raises(ValueError, match="mu"):
        BeamLaw(h_c=8e-6, mu=-0.1)
    with pytest.raises(ValueError, match="cutoff_rule"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, cutoff_rule="sometimes")
    with pytest.raises(ValueError, match="transverse"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, transverse="full")
    with pytest.raises(ValueError, match="alpha"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, alpha=0.0)
    with pytest.raises(ValueError, match="sense"):
        pair_forces(BEAM, np.zeros((1, 2)), PILLARS, sense=0)
    with pytest.raises(ValueError, match="direction"):
        pair_forces(BEAM, np.zeros((1, 2)), PILLARS, direction=(0.0, 0.0))
    with pytest.raises(ValueError, match="rel"):
        pair_forces(BEAM, np.zeros((3, 3)), PILLARS)
