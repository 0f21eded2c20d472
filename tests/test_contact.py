"""Tests of fftpillar.contact (and fftpillar.laws): pair search, pair laws, normal
force, assembly.

Every quartic coefficient table in this file is SYNTHETIC (made-up polynomials
with chosen roots); the paper's fits are not public.
"""

from __future__ import annotations  # config reads the toy law's annotations as text

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import config, contact, runner
from fftpillar.contact import (LAWS, BeamLaw, BendingLaw, NormalBalance, PairGeometry,
                               PairLaw, Pillars, QuarticLaw, assemble, beam_compliance,
                               check_law, find_pairs, gap_length, law_stiffness,
                               pair_forces, pair_geometry, relative_shear)
from fftpillar.lattice import Layer

from cases import TINY_CORE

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
        self.cell_vectors = L * spacing * np.eye(2)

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


# ============================================================ beam mechanics
def test_timoshenko_compliance_by_hand():
    # Hand computation, micro scale, h_c = 8 um -> l = 16 - 4 = 12 um:
    # E = 2 G (1 + nu) = 2.01 MPa, I = pi R^4/4, A = pi R^2, kappa_s = 9/10 at nu = 1/2.
    ell = 12e-6
    bending = 4 * ell**3 / (3 * math.pi * 2.01e6 * R**4)        # l^3/(3EI)
    shear = ell / (0.9 * 0.67e6 * math.pi * R**2)                # l/(kappa G A)
    assert bending == pytest.approx(0.583794, rel=1e-5)         # m/N
    assert shear == pytest.approx(0.253381, rel=1e-5)
    assert beam_compliance(BEAM, PILLARS) == pytest.approx(bending + shear, rel=1e-13)
    c_p, f_b, f_s, l_got = contact.timoshenko(PILLARS, 8e-6)
    assert (f_b, f_s, l_got) == pytest.approx(
        (bending / (bending + shear), shear / (bending + shear), ell), rel=1e-13)
    # The bending law shares the same cantilever (one implementation).
    assert beam_compliance(BENDING, PILLARS) == c_p
    assert BENDING.pair_stiffness(PILLARS) == BEAM.pair_stiffness(PILLARS) == 1 / (2 * c_p)
    # An explicit lever arm overrides h_p - h_c/2.
    other = BeamLaw(h_c=2e-6, lever_arm=ell)
    assert beam_compliance(other, PILLARS) == pytest.approx(bending + shear, rel=1e-13)


def _timoshenko_shortening_by_quadrature(ell, w_b, w_s):
    """Axial shortening of a tip-loaded Timoshenko cantilever, m: half the integral of
    the squared centre-line slope (theta + gamma), by adaptive quadrature."""
    from scipy.integrate import quad

    def slope(x):  # bending slope of a tip load, w_b = F l^3 / (3 E I), + shear strain
        return 3 * w_b / ell**3 * (ell * x - x * x / 2) + w_s / ell

    return 0.5 * quad(lambda x: slope(x) ** 2, 0.0, ell, epsabs=0, epsrel=1e-13)[0]


@pytest.mark.parametrize("h_c", [4e-6, 8e-6, 12e-6, 16e-6])
def test_bending_shortening_matches_quadrature(h_c):
    # s(w) = c_sh w^2 / l against quadrature of the Timoshenko slope, with w_b and w_s
    # from the physical compliances of a tip load F (not from timoshenko()).
    law = BendingLaw(h_c=h_c)
    ell = H - h_c / 2
    E, I, Area = 2 * 0.67e6 * 1.5, math.pi * R**4 / 4, math.pi * R**2
    F = 1e-6
    w_b, w_s = F * ell**3 / (3 * E * I), F * ell / (0.9 * 0.67e6 * Area)
    w = w_b + w_s
    got = law.shortening_coefficient(PILLARS) * w**2 / ell
    # quad converges to ~1e-13 relative on a quartic integrand.
    assert got == pytest.approx(_timoshenko_shortening_by_quadrature(ell, w_b, w_s),
                                rel=1e-11)
    # The release: the two shortenings at w = delta_rel/2 add up to h_c.
    d_rel = law.release_displacement(PILLARS)
    w_rel = d_rel / 2
    s_rel = _timoshenko_shortening_by_quadrature(ell, w_rel * w_b / w, w_rel * w_s / w)
    assert 2 * s_rel == pytest.approx(h_c, rel=1e-11)


def test_bending_release_pure_bending_limit_and_table():
    # Pure bending: s = 0.6 w^2/l, so delta_rel = sqrt(h_c l / 0.3).  Slender pillars
    # (R = 0.05 um, l = 12 um) have f_s = 2.5 R^2/l^2 / (1 + ...) ~ 4e-5, and
    # delta_rel moves by ~f_s/(2*0.6)... < 1e-4 relative.
    slender = Pillars(radius=0.05e-6, height=H, shear_modulus=0.67e6, poisson=0.5)
    law = BendingLaw(h_c=8e-6)
    assert law.release_displacement(slender) == pytest.approx(
        math.sqrt(8e-6 * 12e-6 / 0.3), rel=1e-4)
    assert law.shortening_coefficient(slender) == pytest.approx(0.6, rel=1e-4)
    # Micro scale of the paper, by hand (f_s/f_b = 3EI/(kappa G A l^2) = 2.5 R^2/l^2 at
    # nu = 1/2): h_c = 8 um -> l = 12 um, f_b = 1/(1 + 0.4340) = 0.6973, c_sh = 0.5486,
    # delta_rel = sqrt(2 h_c l / c_sh) = 18.71 um.
    ratio = 2.5 * R**2 / 12e-6**2
    f_b = 1 / (1 + ratio)
    f_s = 1 - f_b
    c_sh = 0.6 * f_b**2 + f_b * f_s + 0.5 * f_s**2
    assert law.shortening_coefficient(PILLARS) == pytest.approx(c_sh, rel=1e-13)
    assert law.release_displacement(PILLARS) == pytest.approx(
        math.sqrt(2 * 8e-6 * 12e-6 / c_sh), rel=1e-13)
    assert law.release_displacement(PILLARS) == pytest.approx(18.71e-6, rel=1e-3)
    # Larger h_c: shorter lever, larger release displacement (beyond 4R at 12 um).
    d = [BendingLaw(h_c=h).release_displacement(PILLARS) for h in (4e-6, 8e-6, 12e-6)]
    assert d[0] < d[1] < 4 * R < d[2]
    assert BendingLaw(h_c=8e-6, release="stick").release_displacement(PILLARS) == math.inf


# ================================================================= bending law
BENDING = BendingLaw(h_c=8e-6)


def bending_contact(**kw):
    """BendingLaw(transverse="contact") (accepted with its warning silenced)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return BendingLaw(h_c=8e-6, transverse="contact", allow_no_equilibrium=True, **kw)
K = 1 / (2 * beam_compliance(BENDING, PILLARS))
D_REL = BENDING.release_displacement(PILLARS)


def test_bending_defaults():
    assert (BENDING.mu, BENDING.release, BENDING.transverse, BENDING.friction_mu,
            BENDING.gap_rule) == (0.4, "shortening", "zero", 0.4, "tilt")
    assert BENDING.lever_arm is None and BENDING.gap_length is None
    assert isinstance(BENDING, PairLaw)


@pytest.mark.parametrize("sense", [1, -1])
def test_bending_force_resists_linearly_then_releases(sense):
    # Head-on (dx = 0): F_y = -s k delta_y for 0 <= delta_y < delta_rel, then 0.
    delta = np.array([0.0, 1e-6, 0.5 * D_REL, D_REL * (1 - 1e-9), D_REL * (1 + 1e-9),
                      19.9e-6])
    pf = pair_forces(BENDING, rel_for(delta, 0.0, sense=sense), PILLARS, sense=sense)
    assert pf.active.all()
    np.testing.assert_allclose(pf.delta_y, delta, rtol=1e-12, atol=1e-20)
    want = np.where(delta < D_REL, -sense * K * delta, 0.0)
    # 1e-12: the same product, delta_y recomputed from rel (rounding ~1e-16 of 2R).
    np.testing.assert_allclose(pf.force[:, 1], want, rtol=1e-9, atol=1e-12 * K * R)
    np.testing.assert_array_equal(pf.force[:, 0], 0.0)
    np.testing.assert_array_equal(pf.engaged, delta < D_REL)
    np.testing.assert_array_equal(pf.stiffness, np.where(delta < D_REL, K, 0.0))
    # Out of contact: nothing.
    far = pair_forces(BENDING, np.array([[0.0, 2.01 * R], [2.01 * R, 0.0]]), PILLARS)
    assert not far.active.any() and not far.engaged.any()
    assert np.all(far.force == 0) and np.all(far.normal == 0)


def test_bending_rigid_single_pair_is_a_sawtooth():
    # Rigid limit of one pair: the top base moves by Y along e_s, rel = (dx, Y - Y0).
    # The force rises linearly with slope k from first contact and drops to 0 at the
    # release (head-on: delta_rel; glancing: the exit, delta_y = 2 sqrt(4R^2 - dx^2)).
    for dx, end in ((0.0, D_REL), (0.8 * R, 2 * math.sqrt(4 * R**2 - (0.8 * R)**2))):
        Y = np.linspace(0, 6 * R, 6001)
        rel = np.stack([np.full_like(Y, dx), Y - 3 * R], axis=1)
        f = -pair_forces(BENDING, rel, PILLARS).force[:, 1]
        first = 3 * R - math.sqrt(4 * R**2 - dx**2)
        on = (Y >= first) & (Y - first < end)
        np.testing.assert_allclose(f[on], K * (Y[on] - first), rtol=1e-9,
                                   atol=1e-9 * K * R)
        np.testing.assert_array_equal(f[~on], 0.0)
        jumps = -np.diff(f)
        # One abrupt drop, by the whole peak (within one grid step of the slope).
        assert jumps.max() >= f.max() - K * (Y[1] - Y[0]) * 1.01
        assert np.sum(jumps > 0.1 * f.max()) == 1


def test_bending_stick_and_both_releases():
    limit = 2 * R * math.sin(math.atan(0.4))  # 3.714 um
    law = BendingLaw(h_c=8e-6, release="stick")
    assert law.stick_offset(PILLARS) == pytest.approx(2 * R * 0.4 / math.sqrt(1.16),
                                                      rel=1e-14)
    dx = np.array([0.0, limit * (1 - 1e-9), limit * (1 + 1e-9), -limit * (1 + 1e-9),
                   -0.5 * limit])
    pf = pair_forces(law, rel_for(2e-6, dx), PILLARS)
    np.testing.assert_array_equal(pf.engaged, [True, True, False, False, True])
    np.testing.assert_allclose(pf.force[:, 1], np.where(pf.engaged, -K * 2e-6, 0.0),
                               rtol=1e-9)
    # "stick" alone never releases head-on before the exit; "shortening" does.
    head = rel_for(np.array([0.99 * 4 * R]), 0.0)
    assert pair_forces(law, head, PILLARS).engaged.all()
    assert not pair_forces(BENDING, head, PILLARS).engaged.any()
    # A friction coefficient of its own.
    wide = BendingLaw(h_c=8e-6, release="stick", friction_mu=1.0)
    assert pair_forces(wide, rel_for(2e-6, np.array([1.2 * limit])), PILLARS).engaged.all()
    # "both": engaged only where both hold.
    both = BendingLaw(h_c=8e-6, release="both")
    rng = np.random.default_rng(11)
    rel = rng.uniform(-2 * R, 2 * R, (400, 2))
    e_both = pair_forces(both, rel, PILLARS).engaged
    e_short = pair_forces(BENDING, rel, PILLARS).engaged
    e_stick = pair_forces(law, rel, PILLARS).engaged
    np.testing.assert_array_equal(e_both, e_short & e_stick)
    assert e_short.sum() > e_both.sum() and e_stick.sum() > e_both.sum() > 0


def test_bending_contact_transverse_is_the_tip_contact_normal():
    law = bending_contact()
    rng = np.random.default_rng(12)
    rel = rng.uniform(-2 * R, 2 * R, (500, 2))
    pf = pair_forces(law, rel, PILLARS)
    zero = pair_forces(BENDING, rel, PILLARS)
    np.testing.assert_array_equal(pf.force[:, 1], zero.force[:, 1])
    dx = rel[:, 0]
    chord = np.sqrt(np.maximum(4 * R**2 - dx**2, 0))
    P = -pf.force[:, 1]
    # The force is along the contact normal (dx, -chord)/(2R) at the touching tips.
    on = pf.engaged & (P > 0)
    assert on.sum() > 50
    cross = pf.force[on, 0] * (-chord[on]) - pf.force[on, 1] * dx[on]
    np.testing.assert_allclose(cross, 0, atol=1e-12 * K * R * R)
    # Bounded by 2 k |dx| and zero at incipient contact.
    assert np.all(np.abs(pf.force[:, 0]) <= 2 * K * np.abs(dx) * (1 + 1e-12))
    start = pair_forces(law, rel_for(0.0, np.array([0.3, 1.1, 1.9]) * R), PILLARS)
    np.testing.assert_array_equal(start.force, 0.0)


def _fd_jacobian(law, rel, h, sense=1):
    jac = np.empty((2, 2))
    for c in range(2):
        step = np.zeros(2)
        step[c] = h
        fp_ = pair_forces(law, (rel + step)[None], PILLARS, sense=sense).force[0]
        fm_ = pair_forces(law, (rel - step)[None], PILLARS, sense=sense).force[0]
        jac[:, c] = (fp_ - fm_) / (2 * h)
    return jac


def test_bending_forces_match_finite_differences():
    # Where smooth (engaged, away from the release): "zero": dF_y/d(dy) = -k,
    # dF_y/d(dx) = s k dx/chord, dF_x = 0.  "contact": F = -grad(k delta_y^2/2), checked
    # against central differences of the potential (h = 1e-12 m: truncation ~h^2 F'''
    # ~1e-14 relative, rounding ~1e-16 F/h ~ 1e-4 of k h / (k h) -> rtol 1e-5).
    rng = np.random.default_rng(13)
    law_c = bending_contact()
    for sense in (1, -1):
        for _ in range(40):
            dx = rng.uniform(-1.6, 1.6) * R
            delta = rng.uniform(0.1, 0.9) * min(D_REL, 2 * math.sqrt(4 * R**2 - dx**2))
            rel = rel_for(np.array([delta]), np.array([dx]), sense=sense)[0]
            chord = math.sqrt(4 * R**2 - dx**2)
            jac = _fd_jacobian(BENDING, rel, 1e-12, sense)
            np.testing.assert_allclose(jac, [[0, 0], [sense * K * dx / chord, -K]],
                                       rtol=1e-5, atol=1e-6 * K)

            def energy(r):
                d_y = sense * r[1] + math.sqrt(4 * R**2 - r[0]**2)
                return 0.5 * K * d_y**2

            h = 1e-12
            grad = [(energy(rel + h * e) - energy(rel - h * e)) / (2 * h)
                    for e in np.eye(2)]
            f = pair_forces(law_c, rel[None], PILLARS, sense=sense).force[0]
            np.testing.assert_allclose(f, -np.array(grad), rtol=1e-5, atol=1e-6 * K * R)


def test_bending_stiffness_bound_against_finite_difference_jacobians():
    assert law_stiffness(BENDING, PILLARS) == pytest.approx(K, rel=1e-14)
    law_c = bending_contact()
    assert law_stiffness(law_c, PILLARS) == pytest.approx(4 * K, rel=1e-14)
    rng = np.random.default_rng(14)
    worst = {BENDING: 0.0, law_c: 0.0}
    for _ in range(200):
        dx = rng.uniform(-math.sqrt(3), math.sqrt(3)) * R   # the bound's range
        delta = rng.uniform(0.05, 0.95) * min(D_REL, 2 * math.sqrt(4 * R**2 - dx**2))
        rel = rel_for(np.array([delta]), np.array([dx]))[0]
        for law in worst:
            ev = np.linalg.eigvals(_fd_jacobian(law, rel, 1e-12))
            worst[law] = max(worst[law], -ev.real.min())
    # FD errors ~1e-5 relative (see above): margin 1e-4; and the bound is attained.
    assert worst[BENDING] <= K * (1 + 1e-4) and worst[BENDING] >= K * (1 - 1e-4)
    assert worst[law_c] <= 4 * K * (1 + 1e-4) and worst[law_c] >= 2 * K


@pytest.mark.parametrize("law", [BENDING, bending_contact(),
                                 BeamLaw(h_c=8e-6)])
def test_newton_third_law_seen_from_the_bottom_pillar(law):
    # Swapping the roles (the bottom pillar as "top": rel -> -rel, and it slides the
    # other way, s -> -s) must give it minus the force on the top pillar.
    rng = np.random.default_rng(15)
    rel = rng.uniform(-2 * R, 2 * R, (400, 2))
    for s in (1, -1):
        top = pair_forces(law, rel, PILLARS, sense=s)
        bot = pair_forces(law, -rel, PILLARS, sense=-s)
        np.testing.assert_allclose(bot.force, -top.force, rtol=1e-12,
                                   atol=1e-12 * K * R)
        np.testing.assert_array_equal(bot.engaged, top.engaged)
        assert top.engaged.sum() > 20


def test_gap_rules_and_normal_balance_mu():
    tilt = 2 * H - 8e-6
    assert gap_length(BENDING, PILLARS) == pytest.approx(tilt, rel=1e-15)
    cant = BendingLaw(h_c=8e-6, gap_rule="cantilever")
    assert gap_length(cant, PILLARS) == pytest.approx(tilt / 1.5, rel=1e-15)
    assert gap_length(BendingLaw(h_c=8e-6, gap_length=7e-6), PILLARS) == 7e-6
    rel = rel_for(np.array([6e-6]), 0.0)
    for law in (BENDING, cant, BendingLaw(h_c=8e-6, mu=0.1)):
        pf = pair_forces(law, rel, PILLARS)
        t = 6e-6 / gap_length(law, PILLARS)
        F = K * 6e-6
        assert pf.normal[0] == pytest.approx(F * (t - law.mu) / (1 + law.mu * t),
                                             rel=1e-12)
    with pytest.raises(ValueError, match="gap_rule"):
        BendingLaw(h_c=8e-6, gap_rule="bent")


# =================================================================== beam law
BEAM = BeamLaw(h_c=8e-6)
BEAM_NOFRIC = BeamLaw(h_c=8e-6, friction=False)


def test_beam_repulsion_along_normal():
    k = 1 / (2 * beam_compliance(BEAM, PILLARS))
    rng = np.random.default_rng(1)
    phi = rng.uniform(0, 2 * np.pi, 50)
    d = rng.uniform(0.05, 1.0, 50) * 2 * R
    n = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    pf = pair_forces(BEAM_NOFRIC, d[:, None] * n, PILLARS)
    np.testing.assert_allclose(pf.force, (k * (2 * R - d))[:, None] * n,
                               rtol=1e-12, atol=0)
    assert pf.active.all() and pf.engaged.all()
    np.testing.assert_allclose(pf.stiffness, k, rtol=1e-14)
    # Out of contact: nothing, and inactive.
    far = pair_forces(BEAM, np.array([[2.01 * R, 0.0], [0.0, -3 * R]]), PILLARS)
    assert not far.active.any()
    assert np.all(far.force == 0) and np.all(far.normal == 0)
    assert np.all(far.stiffness == 0) and np.all(far.delta_y == 0)


@pytest.mark.parametrize("sense", [1, -1])
def test_beam_friction_is_coulomb_along_the_unit_tangent(sense):
    k = 1 / (2 * beam_compliance(BEAM, PILLARS))
    rng = np.random.default_rng(2)
    phi = rng.uniform(0, 2 * np.pi, 40)
    d = rng.uniform(0.1, 0.99, 40) * 2 * R
    n = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    with_f = pair_forces(BEAM, d[:, None] * n, PILLARS, sense=sense).force
    without = pair_forces(BEAM_NOFRIC, d[:, None] * n, PILLARS, sense=sense).force
    fric = with_f - without
    P = k * (2 * R - d)
    np.testing.assert_allclose(np.einsum("pk,pk->p", fric, n), 0, atol=1e-15 * k * R)
    # Independent form: |t_s| = |sin| of the angle between n and e_s = |cos phi| here.
    sin_abs = np.abs(np.cos(phi))
    np.testing.assert_allclose(np.hypot(fric[:, 0], fric[:, 1]),
                               0.4 * P * sin_abs / np.sqrt(sin_abs**2 + 0.05**2),
                               rtol=1e-12)
    # Coulomb away from head-on: |friction| = mu P within 1 % once |t_s| > 7 eps.
    far = sin_abs > 0.35
    np.testing.assert_allclose(np.hypot(fric[far, 0], fric[far, 1]), 0.4 * P[far],
                               rtol=0.01)
    # Friction opposes the sliding sense.
    assert np.all(sense * (fric @ [0.0, 1.0]) <= 1e-20)
    # Head-on (n = -s e_s, the top pillar straight behind): no friction force.
    head = pair_forces(BEAM, np.array([[0.0, -sense * R]]), PILLARS, sense=sense)
    np.testing.assert_allclose(head.force, [[0.0, -sense * k * R]], rtol=1e-12)
    # friction_mu is its own coefficient; mu (normal balance) does not change F.
    other = pair_forces(BeamLaw(h_c=8e-6, mu=0.9), d[:, None] * n, PILLARS,
                        sense=sense).force
    np.testing.assert_array_equal(other, with_f)
    double = pair_forces(BeamLaw(h_c=8e-6, friction_mu=0.8), d[:, None] * n, PILLARS,
                         sense=sense).force
    np.testing.assert_allclose(double - without, 2 * fric, rtol=1e-12, atol=1e-20)


def test_beam_friction_is_continuous_through_head_on():
    # Passing the head-on direction, the regularised tangent turns smoothly: the force
    # changes by O(step / eps), no jump (a unit tangent without eps would flip sign).
    k = 1 / (2 * beam_compliance(BEAM, PILLARS))
    phi = -np.pi / 2 + np.linspace(-1e-3, 1e-3, 2001)
    rel = 1.2 * R * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    f = pair_forces(BEAM, rel, PILLARS).force
    step = np.hypot(*np.diff(f, axis=0).T).max()
    # |dF/dphi| <= mu P / eps with P = 0.8 k R; dphi = 1e-6.
    assert step <= 0.4 * 0.8 * k * R / 0.05 * 1e-6 * 1.01


def test_beam_stiffness_is_dF_dg_by_finite_differences():
    # The normal component P(g) = F . n is linear in g; the central difference is
    # exact up to rounding of F ~ k R ~ 3e-6 N over h = 1e-9 m: error ~ 1e-16/1e-9.
    rng = np.random.default_rng(3)
    phi = rng.uniform(0, 2 * np.pi, 20)
    d = rng.uniform(0.2, 0.9, 20) * 2 * R
    n = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    h = 1e-9
    fp_ = pair_forces(BEAM, (d - h)[:, None] * n, PILLARS).force   # overlap g + h
    fm_ = pair_forces(BEAM, (d + h)[:, None] * n, PILLARS).force   # overlap g - h
    dP_dg = np.einsum("pk,pk->p", fp_ - fm_, n) / (2 * h)
    stiff = pair_forces(BEAM, d[:, None] * n, PILLARS).stiffness
    np.testing.assert_allclose(dP_dg, stiff, rtol=1e-6)


@pytest.mark.parametrize("eps", [0.05, 0.2])
def test_beam_law_stiffness_bounds_jacobian_eigenvalues(eps):
    # stiffness_bound claims |most negative eigenvalue of dF/drel| <= k (1 + mu (1 +
    # 1/eps)) for overlaps <= R.  Finite-difference Jacobians (h = 1e-12 m, errors ~1e-4
    # relative; margin 1e-3), half of the samples near head-on where 1/eps matters.
    law = BeamLaw(h_c=8e-6, eps=eps)
    bound = law_stiffness(law, PILLARS)
    k = 1 / (2 * beam_compliance(law, PILLARS))
    assert bound == pytest.approx(k * (1 + 0.4 * (1 + 1 / eps)), rel=1e-14)
    assert law_stiffness(BEAM_NOFRIC, PILLARS) == pytest.approx(k, rel=1e-14)
    rng = np.random.default_rng(4)
    worst = 0.0
    for n in range(400):
        phi = rng.uniform(0, 2 * np.pi) if n % 2 else -np.pi / 2 + 0.1 * rng.normal()
        rel = rng.uniform(1.0, 1.99) * R * np.array([np.cos(phi), np.sin(phi)])
        worst = max(worst, -np.linalg.eigvals(_fd_jacobian(law, rel, 1e-12)).real.min())
    assert worst <= bound * (1 + 1e-3)
    assert worst >= 0.3 * bound  # the bound is not vacuous (measured 0.70 and 0.32)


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


def quartic(**kw):
    """A QuarticLaw on the SYNTHETIC table ("contact" and "ratio" accepted, their
    warning silenced)."""
    kw.setdefault("allow_no_equilibrium", kw.get("transverse", "zero") != "zero")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return QuarticLaw(h_c=kw.pop("h_c", H_C_ROW0),
                          table=kw.pop("table", SYNTHETIC_TABLE), **kw)


def test_quartic_defaults():
    assert (QUARTIC.cutoff_rule, QUARTIC.transverse, QUARTIC.mu, QUARTIC.gap_rule,
            QUARTIC.allow_no_equilibrium) == ("never", "zero", 0.4, "tilt", False)


@pytest.mark.parametrize("transverse", ["contact", "ratio"])
@pytest.mark.parametrize("cutoff", ["never", "offset_gt_radius", "overlap_gt_radius"])
def test_quartic_rules_without_equilibrium_are_refused_or_warned(transverse, cutoff):
    # Measured (study 9): no increment converges with "contact" or "ratio" on the
    # paper's patch, with any cut-off.  Refused unless explicitly allowed; then warned.
    with pytest.raises(ValueError, match=f"transverse: got '{transverse}'.*no "
                                         "equilibrium.*allow_no_equilibrium=True"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, transverse=transverse, cutoff_rule=cutoff)
    what = "incipient contact" if transverse == "ratio" else "release"
    with pytest.warns(UserWarning, match=f"no equilibrium.*{what}|{what}.*no equilibrium"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, transverse=transverse, cutoff_rule=cutoff,
                   allow_no_equilibrium=True)
    QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, transverse="zero", cutoff_rule=cutoff)


def test_bending_contact_is_refused_or_warned():
    with pytest.raises(ValueError, match="transverse: got 'contact'.*no equilibrium"):
        BendingLaw(h_c=8e-6, transverse="contact")
    with pytest.warns(UserWarning, match="no equilibrium"):
        BendingLaw(h_c=8e-6, transverse="contact", allow_no_equilibrium=True)
    with pytest.raises(ValueError, match="allow_no_equilibrium"):
        BendingLaw(h_c=8e-6, allow_no_equilibrium="yes")


@pytest.mark.parametrize("transverse", ["zero", "contact", "ratio"])
def test_quartic_zero_at_incipient_contact(transverse):
    law = quartic(transverse=transverse)
    dx = np.array([0.0, 0.5 * R, 1.2 * R, 1.9 * R])
    pf = pair_forces(law, rel_for(0.0, dx), PILLARS)
    assert pf.active.all()
    np.testing.assert_array_equal(pf.force, 0.0)
    np.testing.assert_allclose(pf.delta_y, 0.0, atol=1e-20)
    # Just past contact F_y grows like p4 delta 1e3/alpha (linear term of P).
    small = pair_forces(law, rel_for(1e-12, np.array([1.2 * R])), PILLARS)
    p4 = SYNTH_ROOTS[3]
    assert small.force[0, 1] == pytest.approx(-p4 * 1e-12 * 1e3 / ALPHA, rel=1e-6)
    if transverse == "ratio":
        # The old rule's jump: F_x -> p4 delta_x 1e3/alpha as delta_y -> 0+.
        assert small.force[0, 0] == pytest.approx(p4 * 0.8 * R * 1e3 / ALPHA, rel=1e-6)
    else:
        assert abs(small.force[0, 0]) <= 2 * abs(small.force[0, 1])  # continuous


@pytest.mark.parametrize("alpha", [300.0, 1.0])
def test_quartic_matches_P_over_alpha_squared(alpha):
    pil = PILLARS if alpha == 300.0 else Pillars(1.5e-3, 4.8e-3, 0.67e6, 0.5)
    Rp = pil.radius
    d_mm = np.array([0.1, 0.7, 1.5, 2.2, 2.9])
    dx = np.array([1.0, 1.1, 1.2, 1.3, 1.05]) * Rp
    delta_y = d_mm * 1e-3 / alpha
    rel = np.stack([dx, delta_y - np.sqrt(4 * Rp**2 - dx**2)], axis=1)
    P = synthetic_p(SYNTH_ROOTS, d_mm)
    assert np.all(P > 0)
    chord = np.sqrt(4 * Rp**2 - dx**2)
    delta_x_mm = (2 * Rp - np.abs(dx)) * 1e3 * alpha
    want_x = {"zero": 0 * P, "contact": P / alpha**2 * dx / chord,
              "ratio": np.sign(dx) * P / d_mm * delta_x_mm / alpha**2}
    for transverse, fx in want_x.items():
        law = quartic(h_c=1.2e-3 / alpha, alpha=alpha, transverse=transverse)
        pf = pair_forces(law, rel, pil)
        # 1e-12: same polynomial, different evaluation order, ~10 flops.
        np.testing.assert_allclose(pf.delta_y, delta_y, rtol=1e-12)
        np.testing.assert_allclose(pf.force[:, 1], -P / alpha**2, rtol=1e-12)
        np.testing.assert_allclose(pf.force[:, 0], fx, rtol=1e-12, atol=0)


def test_quartic_clipped_past_first_lobe():
    # P < 0 on (3, 5) mm -> clipped to 0; P > 0 past 5 mm -> still 0 (past the end
    # of the first lobe).
    assert QUARTIC.lobe == pytest.approx((0.0, 3.0), rel=1e-12)
    d_mm = np.array([2.99, 3.01, 4.0, 4.99, 5.5, 5.9])
    P = synthetic_p(SYNTH_ROOTS, d_mm)
    assert P[0] > 0 and np.all(P[1:4] < 0) and np.all(P[4:] > 0)
    pf = pair_forces(QUARTIC, rel_for(d_mm * 1e-3 / ALPHA, 0.0), PILLARS)
    assert pf.active.all()
    assert pf.force[0, 1] < 0 and pf.engaged[0]
    np.testing.assert_array_equal(pf.force[1:], 0.0)
    np.testing.assert_array_equal(pf.stiffness[1:], 0.0)
    assert not pf.engaged[1:].any()


def test_quartic_negative_start_uses_first_positive_lobe():
    # SYNTHETIC: P = -0.01 d (d - 1)(d - 4)(d + 1): negative on (0, 1), positive on
    # (1, 4) mm; the lobe is (1, 4).
    coef = -0.01 * np.array([1.0, -4.0, -1.0, 4.0])
    law = QuarticLaw(h_c=H_C_ROW0, table=[[1.2, *coef]])
    assert law.lobe == pytest.approx((1.0, 4.0), rel=1e-10)
    d_mm = np.array([0.5, 2.0, 4.5])
    pf = pair_forces(law, rel_for(d_mm * 1e-3 / ALPHA, 0.0), PILLARS)
    assert pf.force[0, 1] == 0 and pf.force[2, 1] == 0
    assert pf.force[1, 1] == pytest.approx(-synthetic_p(coef, 2.0) / ALPHA**2, rel=1e-12)


def test_quartic_cutoff_rules():
    # |dx| = 0.5 R (delta_x = 1.5 R, head-on-ish) and 1.5 R (delta_x = 0.5 R, glancing).
    dx = np.array([0.5 * R, -0.5 * R, 1.5 * R, -1.5 * R])
    rel = rel_for(np.array([1.0, 2.0, 1.0, 2.0]) * 1e-3 / ALPHA, dx)
    never = pair_forces(quartic(cutoff_rule="never"), rel, PILLARS)
    literal = pair_forces(quartic(cutoff_rule="overlap_gt_radius"), rel, PILLARS)
    slip = pair_forces(quartic(cutoff_rule="offset_gt_radius"), rel, PILLARS)
    assert never.engaged.all() and np.all(never.force[:, 1] < 0)
    # Literal: off where delta_x = 2R - |dx| > R (the head-on pairs), both components.
    np.testing.assert_array_equal(literal.engaged, [False, False, True, True])
    np.testing.assert_array_equal(literal.force[:2], 0.0)
    np.testing.assert_array_equal(literal.force[2:], never.force[2:])
    # Slip reading: off where |dx| > R (the glancing pairs).
    np.testing.assert_array_equal(slip.engaged, [True, True, False, False])
    np.testing.assert_array_equal(slip.force[2:], 0.0)
    np.testing.assert_array_equal(slip.force[:2], never.force[:2])
    np.testing.assert_array_equal(slip.stiffness[2:], 0.0)
    # With "ratio" the cut-off acts on F_y only (the old behaviour).
    r_lit = pair_forces(quartic(cutoff_rule="overlap_gt_radius", transverse="ratio"),
                        rel, PILLARS)
    r_never = pair_forces(quartic(cutoff_rule="never", transverse="ratio"), rel, PILLARS)
    np.testing.assert_array_equal(r_lit.force[:2, 1], 0.0)
    np.testing.assert_array_equal(r_lit.force[:, 0], r_never.force[:, 0])
    assert r_lit.force[0, 0] > 0 and r_lit.force[1, 0] < 0  # pushed apart across e_s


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


ALL_LAWS = [BENDING, bending_contact(release="both"), BEAM,
            QUARTIC, quartic(transverse="zero", cutoff_rule="offset_gt_radius"),
            quartic(transverse="ratio", cutoff_rule="overlap_gt_radius")]


@pytest.mark.parametrize("law", ALL_LAWS, ids=lambda law: type(law).__name__)
def test_sense_mirror(law):
    rng = np.random.default_rng(6)
    rel = rng.uniform(-2 * R, 2 * R, (200, 2))
    mirrored = rel * np.array([1.0, -1.0])
    plus = pair_forces(law, rel, PILLARS, sense=1)
    minus = pair_forces(law, mirrored, PILLARS, sense=-1)
    np.testing.assert_allclose(minus.force, plus.force * np.array([1.0, -1.0]),
                               rtol=1e-13, atol=1e-22)
    np.testing.assert_allclose(minus.delta_y, plus.delta_y, rtol=1e-13, atol=1e-21)
    np.testing.assert_array_equal(minus.active, plus.active)
    np.testing.assert_array_equal(minus.engaged, plus.engaged)
    np.testing.assert_allclose(minus.normal, plus.normal, rtol=1e-12, atol=1e-22)


@pytest.mark.parametrize("law", ALL_LAWS, ids=lambda law: type(law).__name__)
def test_sliding_direction_rotates_forces(law):
    # Rotating both rel and e_s by phi rotates the forces: the laws are isotropic.
    # Pairs within 1e-9 R of a release edge may flip under rounding: excluded.
    rng = np.random.default_rng(7)
    rel = rng.uniform(-2 * R, 2 * R, (100, 2))
    phi = 0.7
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    ref = pair_forces(law, rel, PILLARS)
    turned = pair_forces(law, rel @ rot.T, PILLARS, direction=rot @ [0.0, 1.0])
    np.testing.assert_array_equal(turned.engaged, ref.engaged)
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
    # stiffness_bound is the max of |dP/d delta| 1e3/alpha over [0, lobe end] (x 4 for
    # "contact"); compare with a dense sampling (spacing 3e-5 mm -> relative error
    # < 1e-6 of the max).
    grid = np.linspace(0, 3.0, 100001)
    slope = np.abs(np.polyval(np.polyder([*SYNTH_ROOTS, 0.0]), grid)).max() * 1e3 / ALPHA
    assert law_stiffness(QUARTIC, PILLARS) == pytest.approx(slope, rel=1e-6)
    assert law_stiffness(quartic(transverse="contact"), PILLARS) == pytest.approx(
        4 * slope, rel=1e-6)
    assert np.all(stiff <= slope * (1 + 1e-6))


# =============================================================== normal force
@pytest.mark.parametrize("law", [BENDING, BEAM, QUARTIC,
                                 BeamLaw(h_c=8e-6, gap_length=30e-6),
                                 QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, gap_length=20e-6)],
                         ids=["bending", "beam", "quartic", "beam-2L", "quartic-2L"])
def test_normal_force_formula(law):
    rng = np.random.default_rng(8)
    rel = rng.uniform(-2 * R, 2 * R, (300, 2))
    pf = pair_forces(law, rel, PILLARS)
    two_l = law.gap_length if law.gap_length else 2 * H - law.h_c
    assert gap_length(law, PILLARS) == pytest.approx(two_l, rel=1e-15)
    tan_a = pf.delta_y / two_l
    F = np.hypot(pf.force[:, 0], pf.force[:, 1])
    # N = F (sin a - mu cos a)/(cos a + mu sin a), written with the angle itself.
    a = np.arctan(tan_a)
    want = F * (np.sin(a) - 0.4 * np.cos(a)) / (np.cos(a) + 0.4 * np.sin(a))
    np.testing.assert_allclose(pf.normal, want, rtol=1e-12, atol=1e-22)
    assert np.any(pf.normal < 0)
    # N > 0 needs a loaded pair with delta_y > mu 2L: the bending and beam laws reach
    # delta_y ~ 20 um > 0.4 * 24 or 0.4 * 30 um; the synthetic quartic's lobe ends at
    # 10 um, below mu 2L = 11.2 um at h_c = 4 um (2L = 28 um) but above 8 um at 2L = 20 um.
    reach = 10e-6 if isinstance(law, QuarticLaw) else 20e-6
    assert np.any(pf.normal > 0) == (reach > 0.4 * two_l)
    np.testing.assert_array_equal(pf.normal[~pf.active], 0.0)


def test_normal_force_vanishes_at_tan_alpha_equal_mu():
    # 2L = 2 h_p - h_c = 24 um; tan a = mu = 0.4 -> delta_y = 9.6 um (head-on, dx = 0).
    rel = rel_for(np.array([0.4 * 24e-6]), 0.0)
    for law in (BENDING, BEAM):
        pf = pair_forces(law, rel, PILLARS)
        assert np.abs(pf.force).max() > 1e-7
        assert abs(pf.normal[0]) <= 1e-12 * np.abs(pf.force).max()


# =========================================================== registry, summary
@dataclasses.dataclass(frozen=True)
class ToyLaw:
    """A linear spring along -s e_s on delta_y, for registry tests (not a real law)."""

    h_c: float
    k: float = 0.3          # N/m
    mu: float = 0.4
    gap_length: float | None = None
    gap_rule: str = "tilt"

    def check(self, pillars):
        if not 0 < self.h_c <= pillars.height:
            raise ValueError(f"h_c: got {self.h_c!r}")

    def engaged(self, geom):
        return geom.active.copy()

    def forces(self, geom):
        p = np.where(geom.active, self.k * geom.delta_y, 0.0)
        return (-geom.s * p)[:, None] * geom.e_s

    def stiffness(self, geom):
        return np.where(geom.active, self.k, 0.0)

    def stiffness_bound(self, pillars):
        return self.k

    def normal_forces(self, geom, force):
        return NormalBalance(self.mu, self.gap_length, self.gap_rule).normal(
            force, geom.delta_y, geom.pillars, self.h_c)

    def h_c_range(self, pillars):
        return 0.1 * pillars.height, pillars.height

    def summary(self):
        return {"law": contact.law_name(self), "h_c": self.h_c, "k": self.k,
                "mu": self.mu}


@dataclasses.dataclass(frozen=True)
class OldToyLaw:
    """ToyLaw written to the old protocol: mu, gap_length, gap_rule, no normal_forces
    and no h_c_range (deprecated, still served)."""

    h_c: float
    k: float = 0.3          # N/m
    mu: float = 0.4
    gap_length: float | None = None
    gap_rule: str = "tilt"

    check, engaged, forces = ToyLaw.check, ToyLaw.engaged, ToyLaw.forces
    stiffness, stiffness_bound = ToyLaw.stiffness, ToyLaw.stiffness_bound


def test_an_old_protocol_law_gets_the_balance_with_a_deprecation_warning(monkeypatch):
    monkeypatch.setitem(LAWS, "oldtoy", OldToyLaw)
    rel = rel_for(np.array([1e-6, 3e-6]), 0.0)
    with pytest.warns(DeprecationWarning, match="normal_forces"):
        old = pair_forces(OldToyLaw(h_c=8e-6, mu=0.3), rel, PILLARS)
    monkeypatch.setitem(LAWS, "toy", ToyLaw)
    new = pair_forces(ToyLaw(h_c=8e-6, mu=0.3), rel, PILLARS)
    np.testing.assert_array_equal(old.normal, new.normal)   # the same balance, same bits
    assert np.all(old.normal != 0)
    with pytest.warns(DeprecationWarning, match="h_c_range"):
        assert contact.h_c_range(OldToyLaw(h_c=8e-6), PILLARS) == (0.05 * H, H)


def test_a_new_law_is_one_class_and_one_registry_line(monkeypatch, tmp_path):
    law = ToyLaw(h_c=8e-6)
    assert isinstance(law, PairLaw)
    with pytest.raises(ValueError, match="ToyLaw"):
        pair_forces(law, rel_for(1e-6, 0.0), PILLARS)
    monkeypatch.setitem(LAWS, "toy", ToyLaw)
    pf = pair_forces(law, rel_for(np.array([1e-6, 3e-6]), 0.0), PILLARS)
    np.testing.assert_allclose(pf.force[:, 1], [-0.3e-6, -0.9e-6], rtol=1e-9)
    assert law_stiffness(law, PILLARS) == 0.3
    assert config.LAWS is LAWS  # one registry
    # Through a Model and a slide (dense, 3 increments), with no other file touched.
    iface = fp.Interface.open((2, 2), (4, 4), A, radius=R, height=H,
                              theta=math.radians(5), lam=1.006, offset=(6e-6, 4e-6))
    res = fp.slide(iface, law, fp.Material(), fp.Drive(travel=3e-6, step=1e-6))
    assert np.all(res.converged) and np.any(res.shear_stress != 0)
    # Through a run file; its summary is the law's own.
    spec = config.loads(TINY_CORE.replace('law = "beam"\nh_c = 8e-6',
                                          'law = "toy"\nh_c = 8e-6\nk = 0.5'))
    assert isinstance(spec.law, ToyLaw) and spec.law.k == 0.5
    assert spec.law.summary() == {"law": "toy", "h_c": 8e-6, "k": 0.5, "mu": 0.4}
    assert runner._law_summary(spec.law) == spec.law.summary()




@pytest.mark.parametrize("law", ALL_LAWS + [BendingLaw(h_c=9e-6, lever_arm=1e-5,
                                                        gap_length=2e-5)],
                         ids=lambda law: type(law).__name__)
def test_summary_names_the_law_and_every_parameter(law):
    out = law.summary()
    assert out["law"] == {BendingLaw: "bending", BeamLaw: "beam",
                          QuarticLaw: "quartic"}[type(law)]
    names = [f.name for f in dataclasses.fields(law)]
    assert sorted(out) == sorted(["law", *names])
    back = json.loads(json.dumps(out))
    for name in names:
        value = getattr(law, name)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(back[name], value)
        else:
            assert back[name] == value
    # Rebuilding from the summary gives the same law (nothing is lost).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # the "ratio" option warns
        again = LAWS[out["law"]](**{k: v for k, v in back.items() if k != "law"})
    assert again.summary() == out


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


@pytest.mark.parametrize("cls", [BendingLaw, BeamLaw])
def test_h_c_checks(cls):
    with pytest.raises(ValueError, match="h_c"):
        check_law(cls(h_c=20e-6), PILLARS)               # > h_p
    with pytest.raises(ValueError, match="h_c"):
        pair_forces(cls(h_c=20e-6), np.zeros((1, 2)), PILLARS)
    for bad in (0.0, -1e-6, np.nan):
        with pytest.raises(ValueError, match="h_c"):
            cls(h_c=bad)
    check_law(cls(h_c=H), PILLARS)                       # h_c = h_p is allowed
    with pytest.raises(ValueError, match="lever_arm"):
        check_law(cls(h_c=8e-6, lever_arm=2 * H), PILLARS)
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
    for kw, name in ((dict(mu=-0.1), "mu"), (dict(friction_mu=np.nan), "friction_mu"),
                     (dict(eps=0.0), "eps"), (dict(friction=1), "friction"),
                     (dict(gap_rule="x"), "gap_rule"), (dict(gap_length=-1.0),
                                                        "gap_length")):
        with pytest.raises(ValueError, match=name):
            BeamLaw(h_c=8e-6, **kw)
    for kw, name in ((dict(release="never"), "release"),
                     (dict(friction_mu=-1.0), "friction_mu"), (dict(mu=np.inf), "mu")):
        with pytest.raises(ValueError, match=name):
            BendingLaw(h_c=8e-6, **kw)
    with pytest.raises(ValueError, match="transverse"):
        BendingLaw(h_c=8e-6, transverse="ratio", allow_no_equilibrium=True)
    with pytest.raises(ValueError, match="cutoff_rule"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, cutoff_rule="sometimes")
    with pytest.raises(ValueError, match="transverse"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, transverse="full")
    with pytest.raises(ValueError, match="alpha"):
        QuarticLaw(H_C_ROW0, SYNTHETIC_TABLE, alpha=0.0)
    with pytest.raises(ValueError, match="sense"):
        pair_forces(BENDING, np.zeros((1, 2)), PILLARS, sense=0)
    with pytest.raises(ValueError, match="direction"):
        pair_forces(BENDING, np.zeros((1, 2)), PILLARS, direction=(0.0, 0.0))
    with pytest.raises(ValueError, match="rel"):
        pair_forces(BENDING, np.zeros((3, 3)), PILLARS)
    with pytest.raises(ValueError, match="pillars"):
        pair_geometry(np.zeros((1, 2)), "pillars")
    assert isinstance(pair_geometry(np.zeros((1, 2)), PILLARS), PairGeometry)


# ============================================================ through a Model
def test_bending_rigid_lattice_slide_is_the_sum_of_independent_pair_forces():
    # Rigid substrates (G = 1e16 Pa; pillars PDMS): bases do not move, so tau(Y) is
    # the sum over all pairs of an independent, brute-force bending law: F_y = -k delta_y
    # while d <= 2R and delta_y < delta_rel (k and delta_rel by hand, as above).
    iface = fp.Interface.open((7, 7), (13, 13), A, radius=R, height=H,
                              theta=math.radians(5), lam=1.006)
    rigid = fp.Material(shear_modulus=1e16, poisson=0.5)
    mat = fp.Material(shear_modulus=0.67e6, poisson=0.5)
    res = fp.slide(iface, BENDING, rigid, fp.Drive(travel=1.5 * A, step=A / 10),
                   pillar_material=mat)
    ell = 12e-6
    c_p = 4 * ell**3 / (3 * math.pi * 2.01e6 * R**4) + ell / (0.9 * 0.67e6 * math.pi * R**2)
    f_b = 1 / (1 + 2.5 * R**2 / ell**2)
    c_sh = 0.6 * f_b**2 + f_b * (1 - f_b) + 0.5 * (1 - f_b)**2
    k, d_rel = 1 / (2 * c_p), math.sqrt(2 * 8e-6 * ell / c_sh)
    for y, tau in zip(res.drive, res.shear_stress):
        rel = (iface.top.positions + [0.0, y])[:, None, :] - iface.bottom.positions[None]
        dx, dy = rel[..., 0], rel[..., 1]
        on = np.hypot(dx, dy) <= 2 * R
        delta = dy + np.sqrt(np.maximum(4 * R**2 - dx**2, 0))
        on &= delta < d_rel
        expected = k * delta[on].sum() / iface.area
        # substrate compliance ~1e-10 of the pillars': tau agrees to ~1e-9 relative
        assert tau == pytest.approx(expected, rel=1e-7, abs=1e-9)
    assert np.ptp(res.shear_stress) > 0


@pytest.mark.parametrize("release", ["shortening", "stick", "both"])
def test_bending_slide_on_compliant_substrates_converges(release):
    # offset (2, 5) um: columns 2 um apart across e_s, so head-on contacts stick.
    iface = fp.Interface.open((5, 5), (9, 9), A, radius=R, height=H,
                              theta=math.radians(5), lam=1.006, offset=(2e-6, 5e-6))
    law = BendingLaw(h_c=8e-6, release=release)
    res = fp.slide(iface, law, fp.Material(), fp.Drive(travel=A, step=A / 10))
    assert res.all_converged
    assert np.any(res.shear_stress > 0)
