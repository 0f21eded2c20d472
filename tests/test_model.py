"""End-to-end checks of the model against known answers (docs: model-known-answers)."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.optimize

import fftpillar as fp
from fftpillar import contact
from fftpillar.greens import punch_self_compliance
from fftpillar.model import Model

A = 20e-6  # m
R = 5e-6  # m
HP = 16e-6  # m
MAT = fp.Material(shear_modulus=0.67e6, poisson=0.5)
TIGHT = fp.Relaxation(ftol=1e-14)  # N; ~1e-8 of the pair forces below


def _one_pair(offset, law):
    return fp.Interface.open((1, 1), (1, 1), A, radius=R, height=HP, offset=offset), law


@pytest.mark.parametrize("form", ["compliance", "stiffness"])
def test_single_pair_frictionless_is_springs_in_series(form):
    # Two punch springs (c_self each) in series with the pair spring k along the line
    # of centres: d = (d0 + 2 c k 2R) / (1 + 2 c k), with d0 the rigid distance.
    law = fp.BeamLaw(h_c=8e-6, friction=False)
    iface, law = _one_pair((3e-6, -6e-6), law)
    res = fp.slide(iface, law, MAT, fp.Drive(travel=2e-6, step=1e-6),
                   relaxation=fp.Relaxation(form=form, ftol=1e-14))
    model = Model(iface, law, MAT)
    k = 1 / (2 * contact.beam_compliance(law, model.pillars))
    c = punch_self_compliance(R, MAT.shear_modulus, MAT.poisson)
    for y, tau, state in [(res.drive[-1], res.shear_stress[-1], res.final)]:
        rel0 = np.array([3e-6, -6e-6 + y])
        d0 = np.linalg.norm(rel0)
        d = (d0 + 2 * c * k * 2 * R) / (1 + 2 * c * k)
        force = k * (2 * R - d) * rel0 / d0
        # residual <= ftol = 1e-14 N on forces ~2e-6 N: ~1e-8 relative at most
        np.testing.assert_allclose(state.u[0], c * force, rtol=2e-8)
        np.testing.assert_allclose(state.v[0], -c * force, rtol=2e-8)
        assert tau == pytest.approx(-force[1] / A**2, rel=2e-8)
    assert res.all_converged


def test_single_pair_with_friction_matches_scalar_root():
    # With friction the pair force is not central: solve rel = rel0 + 2 c F(rel) for
    # the 2-vector rel with scipy, independently of the model's solver.
    law = fp.BeamLaw(h_c=8e-6, mu=0.4)
    iface, law = _one_pair((4e-6, -5e-6), law)
    res = fp.slide(iface, law, MAT, fp.Drive(travel=1e-6, step=1e-6), relaxation=TIGHT)
    pillars = Model(iface, law, MAT).pillars
    c = punch_self_compliance(R, MAT.shear_modulus, MAT.poisson)
    rel0 = np.array([4e-6, -5e-6 + res.drive[-1]])

    def eq(rel):
        F = contact.pair_forces(law, rel[None, :], pillars).force[0]
        return (rel - rel0 - 2 * c * F) / R

    rel = scipy.optimize.fsolve(eq, rel0, xtol=1e-14)
    F = contact.pair_forces(law, rel[None, :], pillars).force[0]
    np.testing.assert_allclose(res.final.u[0], c * F, rtol=1e-8)
    assert res.shear_stress[-1] == pytest.approx(-F[1] / A**2, rel=1e-8)


def test_rigid_substrates_sum_independent_pair_forces():
    # G -> infinity on the substrates (pillars keep their compliance): bases do not
    # move, so tau is the sum of the pair forces at the rigid positions.
    iface = fp.Interface.open((5, 5), (9, 9), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    law = fp.BeamLaw(h_c=8e-6)
    rigid = fp.Material(shear_modulus=1e16, poisson=0.5)
    res = fp.slide(iface, law, rigid, fp.Drive(travel=10e-6, step=2e-6),
                   pillar_material=MAT)
    pillars = contact.Pillars(R, HP, MAT.shear_modulus, MAT.poisson)
    for y, tau in zip(res.drive, res.shear_stress):
        x_top = iface.top.positions + y * iface.direction
        i, j, rel = contact.find_pairs(x_top, iface.bottom.positions, iface.bottom, 2 * R)
        F = contact.pair_forces(law, rel, pillars).force
        expected = -F[:, 1].sum() / iface.area
        # substrate compliance 1e-16/0.67e6 of the MPa one: displacements ~1e-10 relative
        assert tau == pytest.approx(expected, rel=1e-8, abs=1e-12)
    assert np.any(res.shear_stress > 0)


def test_no_overlap_gives_zero_everywhere():
    # R = 0.2 a and top columns at x = a/2 + m a: |dx| >= a/2 > 2R for every pair.
    iface = fp.Interface.open((4, 4), (8, 8), A, radius=0.2 * A, height=HP)
    res = fp.slide(iface, fp.BeamLaw(h_c=8e-6), MAT, fp.Drive(travel=A, step=A / 10))
    assert np.all(res.shear_stress == 0) and np.all(res.normal_stress == 0)
    assert np.all(res.n_contacts == 0) and np.all(res.iterations == 0)
    assert np.all(res.final.u == 0) and np.all(res.final.v == 0)


def test_aligned_lattices_are_periodic_in_drive():
    # theta = 0, lambda = 1: after a drive of one spacing the configuration repeats
    # (the bottom patch covers the top one throughout, and bases without force do not
    # matter).  The frictional law has no memory, so tau(Y + a) = tau(Y) up to the
    # solver tolerance: residual <= ftol per node gives |d tau| <~ N ftol / A / k_eff.
    iface = fp.Interface.open((4, 4), (10, 10), A, radius=R, height=HP, offset=(0.3 * A, 0.5 * A))
    law = fp.BeamLaw(h_c=8e-6)
    res = fp.slide(iface, law, MAT, fp.Drive(travel=2 * A, step=A / 10),
                   relaxation=fp.Relaxation(ftol=1e-13))
    tau = res.shear_stress
    assert np.ptp(tau) > 0.1 * np.abs(tau).max()  # a real oscillation
    np.testing.assert_allclose(tau[10:20], tau[0:10], rtol=0, atol=1e-6 * np.abs(tau).max())
    np.testing.assert_allclose(tau[20], tau[10], rtol=0, atol=1e-6 * np.abs(tau).max())


def test_contact_stress_equals_substrate_stress_and_forms_agree():
    iface = fp.Interface.open((6, 6), (12, 12), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    law = fp.BeamLaw(h_c=8e-6)
    ftol = 1e-13
    drive = fp.Drive(travel=4e-6, step=1e-6)
    a = fp.slide(iface, law, MAT, drive, relaxation=fp.Relaxation(form="compliance", ftol=ftol))
    b = fp.slide(iface, law, MAT, drive, relaxation=fp.Relaxation(form="stiffness", ftol=ftol))
    # Equilibrium: sum of pillar forces = force carried by the upper substrate, to
    # N * ftol / A (N = 36 top nodes).
    tol = 36 * ftol / iface.area
    np.testing.assert_allclose(a.shear_stress, a.substrate_shear_stress, rtol=0, atol=tol)
    np.testing.assert_allclose(b.shear_stress, b.substrate_shear_stress, rtol=0, atol=tol)
    # Both forms reach the same equilibrium: displacements differ by <~ ftol * c_max.
    np.testing.assert_allclose(a.final.u, b.final.u, rtol=0, atol=ftol * 1.0)
    np.testing.assert_array_equal(a.n_contacts, b.n_contacts)
    assert a.all_converged and b.all_converged


def test_non_convergence_is_flagged_and_policy_applies():
    iface = fp.Interface.open((4, 4), (8, 8), A, radius=R, height=HP, theta=0.1)
    law = fp.BeamLaw(h_c=8e-6)
    drive = fp.Drive(travel=3e-6, step=1e-6)
    go = fp.slide(iface, law, MAT, drive, relaxation=fp.Relaxation(max_iter=1))
    assert len(go.drive) == 4 and not go.converged.any()
    stop = fp.slide(iface, law, MAT, drive, relaxation=fp.Relaxation(max_iter=1, on_fail="stop"))
    assert len(stop.drive) == 1 and stop.stopped and "not converged" in stop.stopped


def test_observables_of_snapshot():
    iface = fp.Interface.open((6, 6), (12, 12), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    res = fp.slide(iface, fp.BeamLaw(h_c=8e-6), MAT, fp.Drive(travel=4e-6, step=1e-6),
                   snapshot_every=2)
    assert sorted(res.snapshots) == [0, 2, 4]
    snap = res.snapshots[4]
    assert snap["u"].shape == (36, 2) and snap["relative_shear"].shape == (36,)
    assert np.count_nonzero(snap["relative_shear"]) <= res.n_contacts[-1]


# ------------------------------------------------------- fast residual, mass weighting
def _small_model(periodic=False):
    law = fp.BeamLaw(h_c=8e-6)
    if periodic:
        iface = fp.Interface.periodic(A, radius=R, height=HP, theta=0.0, lam=1.0,
                                      repeat=3, offset=(0.3 * A, 0.13 * A))
        return Model(iface, law, fp.Material(thickness=1e-4), mode="fft")
    iface = fp.Interface.open((4, 4), (7, 7), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    return Model(iface, law, MAT)


def _random_state(model, form, scale, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((model.n_top + model.n_bottom, 2)) * 0.05 * R
    return x if form == "stiffness" else model.stiffness(x) * scale


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("form", ["compliance", "stiffness"])
def test_force_function_equals_residual(periodic, form):
    model = _small_model(periodic)
    ff = model.force_function(3e-6, form=form)
    for k in range(4):  # several states: the candidate list is reused and rebuilt
        x = _random_state(model, form, 1.0, seed=k)
        ref = model.residual(x, 3e-6, form=form)
        scale = np.abs(ref).max()
        # the same pair forces (pairs beyond 2R give exact zeros); only the minimum
        # image is computed differently (rounding of order 1e-16 of the cell size)
        np.testing.assert_allclose(ff(x), ref, rtol=0, atol=1e-12 * scale)
    assert ff.stats["evaluations"] == 4


def test_verlet_list_is_rebuilt_only_past_half_the_skin():
    model = _small_model()
    skin = 0.2 * R
    ff = model.force_function(0.0, form="stiffness", skin=skin)
    x = np.zeros((model.n_top + model.n_bottom, 2))
    ff(x)
    x[3] = (0.4 * skin, 0.0)       # below skin / 2: keep the list
    ff(x)
    assert ff.stats["builds"] == 1
    x[5] = (0.0, 0.6 * skin)       # beyond skin / 2: rebuild
    ff(x)
    assert ff.stats["builds"] == 2
    every = model.force_function(0.0, form="stiffness", skin=0.0)
    every(x)
    x[5] += 1e-12
    every(x)               # skin 0: any move rebuilds
    assert every.stats["builds"] == 2


@pytest.mark.parametrize("law", [fp.BendingLaw(h_c=2e-6), fp.BeamLaw(h_c=8e-6)])
def test_engaged_keys_are_the_pairs_carrying_force_at_the_last_state(law):
    # The release guard's branch: keys i * M + j of the engaged pairs of the state
    # last evaluated, checked against an independent contact() at that state.  At
    # Y = 12 um the bending law's small h_c (release at delta_y ~ 10 um) leaves
    # touching pairs released (measured: 9 of 12 engaged at rest).
    y = 12e-6
    model = Model(_small_model().interface, law, MAT)
    ff = model.force_function(y, form="stiffness")
    assert ff.engaged_keys().size == 0                     # nothing evaluated yet
    seen_released = False
    for k in range(3):
        x = _random_state(model, "stiffness", 1.0, seed=k)
        ff(x)
        u, v = model.split(x)
        c = model.contact(u, v, y)
        on = c.pairs.engaged
        want = c.i[on] * model.n_bottom + c.j[on]
        got = ff.engaged_keys()
        assert got.dtype == np.int64 and np.all(np.diff(got) > 0)
        np.testing.assert_array_equal(got, want)
        assert want.size > 0
        seen_released |= bool((c.pairs.active & ~on).any())
    # released pairs touch but carry no force: not engaged
    assert seen_released == isinstance(law, fp.BendingLaw)
    x[2, 0] = np.nan                                       # a non-finite state
    ff(x)
    assert ff.engaged_keys().size == 0


def test_only_the_beam_law_releases_continuously():
    # The beam law's force k (2R - d) vanishes at d = 2R; the bending law's drops
    # from k delta_y > 0 to 0 where the pillars part.
    iface = _small_model().interface
    assert not Model(iface, fp.BeamLaw(h_c=8e-6), MAT).abrupt_release
    bending = Model(iface, fp.BendingLaw(h_c=8e-6), MAT)
    assert bending.abrupt_release
    # the flag is the law's own class attribute (a new law is one class plus one
    # registry line: no isinstance branch in the model); a law without it is abrupt
    assert fp.BeamLaw.abrupt_release is False and "abrupt_release" not in {
        f.name for f in dataclasses.fields(fp.BeamLaw)}
    import types
    beam = Model(iface, fp.BeamLaw(h_c=8e-6), MAT)
    beam.law = types.SimpleNamespace()
    assert beam.abrupt_release is True
    pillars = bending.pillars
    dx = 1.3 * R
    just_in = [[dx, math.sqrt(4 * R * R - dx * dx) * (1 - 1e-9)]]
    for law, jumps in ((fp.BeamLaw(h_c=8e-6), False), (fp.BendingLaw(h_c=8e-6), True)):
        f = contact.pair_forces(law, np.array(just_in), pillars).force
        scale = contact.law_stiffness(law, pillars) * R     # force at overlap R
        assert (np.abs(f).max() > 1e-3 * scale) == jumps


def test_force_function_non_finite_state_marks_the_node():
    model = _small_model()
    x = np.zeros((model.n_top + model.n_bottom, 2))
    x[4, 1] = np.nan
    F = model.force_function(0.0, form="stiffness")(x)
    assert not np.isfinite(F[4]).all()      # no exception from the pair search
    res = fp.relax.euler(model.force_function(0.0, form="stiffness"), x, step=1e-3,
                         ftol=1e-12)
    assert not res.converged and "iteration 0" in res.message


@pytest.mark.parametrize("k_bar", [0.0, 0.6])
def test_dense_preconditioner_is_the_shifted_inverse(k_bar):
    model = _small_model()
    n = model.n_top
    C = model.top_substrate.matrix
    K = np.linalg.inv(C)
    rng = np.random.default_rng(3)
    F = rng.standard_normal((n + model.n_bottom, 2))
    P_u = model.preconditioner("stiffness", k_bar)(F)
    P_f = model.preconditioner("compliance", k_bar)(F)
    expect_u = np.linalg.solve(K + k_bar * np.eye(2 * n), F[:n].reshape(-1))
    expect_f = np.linalg.solve(np.eye(2 * n) + k_bar * C, F[:n].reshape(-1))
    # both are well conditioned (cond(K + k) <= cond(K) ~ 1e2): ~1e-13 relative
    np.testing.assert_allclose(P_u[:n].reshape(-1), expect_u, rtol=1e-10,
                               atol=1e-12 * np.abs(expect_u).max())
    np.testing.assert_allclose(P_f[:n].reshape(-1), expect_f, rtol=1e-10,
                               atol=1e-12 * np.abs(expect_f).max())


def _jacobian(fn, x, h):
    n = x.size
    J = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        J[:, k] = (fn((x.reshape(-1) + e).reshape(-1, 2))
                   - fn((x.reshape(-1) - e).reshape(-1, 2))).reshape(-1) / (2 * h)
    return J


@pytest.mark.parametrize("form", ["compliance", "stiffness"])
@pytest.mark.parametrize("weighted", [False, True])
def test_stable_step_bounds_the_weighted_jacobian(form, weighted):
    # A configuration with several contacts; the step must satisfy
    # step * max |eig(P J)| <= 1 for the (finite-difference) Jacobian J of -F.
    iface = fp.Interface.open((2, 2), (3, 3), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006, offset=(0.2 * A, 0.1 * A))
    model = Model(iface, fp.BeamLaw(h_c=8e-6), MAT)
    y = 4e-6
    z = np.zeros((model.n_top + model.n_bottom, 2))
    assert model.contact(z[:4], z[4:], y).n_contacts >= 2
    fn = model.force_function(y, form=form)
    x = z if form == "stiffness" else z
    h = 1e-9 * R if form == "stiffness" else 1e-9 * R / model.top_substrate.matrix[0, 0]
    J = -_jacobian(fn, x, h)
    k_bar = contact.law_stiffness(model.law, model.pillars) / 1.4 if weighted else None
    if weighted:
        P = model.preconditioner(form, k_bar)
        PJ = np.stack([P(J[:, k].reshape(-1, 2)).reshape(-1) for k in range(J.shape[1])],
                      axis=1)
    else:
        PJ = J
    lam = np.abs(np.linalg.eigvals(PJ)).max()
    assert lam * model.stable_step(form, k_bar=k_bar) <= 1.0


@pytest.mark.parametrize("form", ["compliance", "stiffness"])
@pytest.mark.parametrize("weighted", [False, True])
def test_stable_step_is_tight_on_a_chain_of_stiff_pairs(form, weighted):
    # Gershgorin: lambda_max(J_p) <= 2 z k for z partners per pillar.  A row of 4
    # top pillars between 5 bottom ones (R = 0.3 a, each top pillar overlaps its two
    # neighbours) is a chain of 9 nodes with z = 2, whose pair stiffness matrix has
    # lambda = 2 k (1 + cos(pi / 9)) = 3.88 k, near the bound 4 k; with pillars 100x
    # stiffer than the substrates (k = 109 N/m, k_max(K) = 32 N/m) it dominates the
    # Jacobian.  The step must stay within half the Euler limit (step * lambda <= 1,
    # here 0.91-0.96) and is not loose (>= 0.9); a bound of z k instead of 2 z k
    # would give 1.75-1.87.  The finite-difference Jacobian (h = 1e-9 R, forces
    # smooth on that scale) is exact far below these margins.
    r = 0.3 * A
    iface = fp.Interface.open((4, 1), (5, 1), A, radius=r, height=HP, offset=(-A / 2, 0))
    stiff = fp.Material(shear_modulus=100 * MAT.shear_modulus, poisson=0.5)
    model = Model(iface, fp.BeamLaw(h_c=8e-6, friction=False), MAT, pillar_material=stiff)
    z = np.zeros((model.n_top + model.n_bottom, 2))
    c = model.contact(z[:4], z[4:], 0.0)
    assert c.n_contacts == 8 and np.bincount(c.j[c.pairs.active]).tolist() == [1, 2, 2, 2, 1]
    k = contact.law_stiffness(model.law, model.pillars)
    assert k > 3 * model.top_substrate.max_stiffness()
    fn = model.force_function(0.0, form=form)
    h = 1e-9 * r if form == "stiffness" else 1e-9 * r / model.top_substrate.matrix[0, 0]
    J = -_jacobian(fn, z, h)
    k_bar = k / 1.4 if weighted else None
    if weighted:
        P = model.preconditioner(form, k_bar)
        J = np.stack([P(J[:, n].reshape(-1, 2)).reshape(-1) for n in range(J.shape[1])],
                     axis=1)
    lam = np.abs(np.linalg.eigvals(J)).max()
    assert 0.9 <= lam * model.stable_step(form, k_bar=k_bar) <= 1.0


def test_default_ftol_resolves_pair_forces_on_stiff_substrates():
    # the model document's 1e-6 k_sii R grows with the substrate modulus; with rigid substrates
    # it would exceed the pair forces and every increment would "converge" unrelaxed.
    iface = fp.Interface.open((3, 3), (5, 5), A, radius=R, height=HP, theta=0.2)
    law = fp.BeamLaw(h_c=8e-6)
    soft = Model(iface, law, MAT)
    stiff = Model(iface, law, fp.Material(shear_modulus=1e12, poisson=0.5),
                  pillar_material=MAT)
    k_pair = contact.law_stiffness(law, soft.pillars)
    k_sii = 1 / punch_self_compliance(R, MAT.shear_modulus, MAT.poisson)
    assert soft.default_ftol() == pytest.approx(1e-6 * R * min(k_sii, 20 * k_pair))
    assert soft.default_ftol() > 0.9 * 1e-6 * R * k_sii  # the model document's value for PDMS
    assert stiff.default_ftol() == pytest.approx(2e-5 * k_pair * R)


def test_slide_warns_when_the_top_patch_leaves_the_bottom_one():
    iface = fp.Interface.open((3, 3), (5, 5), A, radius=R, height=HP, theta=0.2)
    from fftpillar.lattice import TravelWarning
    with pytest.warns(TravelWarning, match="increment"):
        fp.slide(iface, fp.BeamLaw(h_c=8e-6), MAT, fp.Drive(travel=3 * A, step=A))


def test_nominal_area_is_the_smaller_patch():
    small_top = fp.Interface.open((3, 4), (9, 9), A, radius=R, height=HP, lam=1.01)
    assert small_top.area == pytest.approx(12 * (1.01 * A) ** 2)
    big_top = fp.Interface.open((12, 12), (5, 6), A, radius=R, height=HP)
    assert big_top.area == pytest.approx(30 * A**2)


def test_absurd_displacements_end_the_increment_not_converged_quickly():
    # A state far beyond the pair-search range: the force function raises
    # OverflowError at its first call, before any search (no stencil of (300 a)^2
    # points is built), and the solver reports it: counted, not timed.
    from fftpillar.relax import fire
    iface = fp.Interface.open((3, 3), (5, 5), 20e-6, radius=5e-6, height=16e-6)
    model = Model(iface, fp.BeamLaw(h_c=8e-6), fp.Material(), mode="dense")
    x0 = np.zeros((model.n_top + model.n_bottom, 2))
    x0[model.n_top + 3] = (300 * 20e-6, 0.0)
    f_fn = model.force_function(0.0, form="stiffness")
    res = fire(f_fn, x0, step=1e-3, ftol=1e-12, max_iter=100)
    assert res.out_of_range and res.iterations == 0
    assert f_fn.stats["evaluations"] == 1 and f_fn.stats["builds"] == 0
    assert not res.converged and "bottom pillar 3" in res.message
    assert "max_spread" in res.message
    with pytest.raises(ValueError, match="max_spread"):
        model.force_function(0.0, max_spread=0.0)


@pytest.mark.parametrize("k_bar", [0.0, 3.7])
def test_compliance_mass_weighting_is_f_minus_k_p_f_bit_for_bit(k_bar):
    # (I + k C)^-1 F = F - k P F with P = [K + k]^-1: written layer by layer into one
    # array, it must equal stacking P F first and scaling (the same float operations)
    iface = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5),
                                  lam=1.006, tol=1e-3, max_sites=20_000)
    model = Model(iface, fp.BeamLaw(h_c=8e-6), fp.Material(thickness=1e-3), mode="fft")
    F = np.random.default_rng(2).standard_normal((model.n_top + model.n_bottom, 2))
    P_u = model.preconditioner("stiffness", k_bar)(F)
    want = P_u * -k_bar + F
    got = model.preconditioner("compliance", k_bar)(F)
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))


# ------------------------------------------------------- fused compliance updates
def _fused_cases():
    """(label, model): a periodic cell (fused) and an open FFT patch (not fused)."""
    law = fp.BendingLaw(h_c=8e-6)
    per = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5), lam=1.006,
                                tol=1e-3, min_sites=800, max_sites=4000)
    opn = fp.Interface.open((9, 9), (13, 13), A, radius=R, height=HP,
                            theta=math.radians(5), lam=1.006)
    return [("periodic", Model(per, law, fp.Material(thickness=1e-3), mode="fft")),
            ("open", Model(opn, law, MAT, mode="fft"))]


def _euler_increment(model, drive, x0):
    """Euler, compliance form, pair mass weighting: (result, force-function stats)."""
    from fftpillar import relax
    k_bar = model.mean_pair_stiffness(*model.split(model.compliance(x0)), drive)
    precondition = model.preconditioner("compliance", k_bar)
    ff = model.force_function(drive, form="compliance", precondition=precondition)
    res = relax.euler(ff, x0, step=model.stable_step("compliance", k_bar=k_bar),
                      ftol=model.default_ftol(), max_iter=20_000,
                      precondition=precondition)
    return res, ff.stats


@pytest.mark.parametrize("case", [0, 1], ids=["periodic", "open"])
def test_fused_compliance_update_matches_the_transformed_one(case, monkeypatch):
    import fftpillar.model as model_module
    label, model = _fused_cases()[case]
    # the start of a slide: the equilibrium at Y = 0, then the increment to a/25
    x0 = np.zeros((model.n_top + model.n_bottom, 2))
    start, _ = _euler_increment(model, 0.0, x0)
    fused, stats = _euler_increment(model, A / 25, start.x)
    monkeypatch.setattr(model_module, "REFRESH_EVERY", 4)     # refreshed often
    often, often_stats = _euler_increment(model, A / 25, start.x)
    monkeypatch.setattr(model_module, "REFRESH_EVERY", 0)     # every state transformed
    plain, plain_stats = _euler_increment(model, A / 25, start.x)
    assert fused.converged and plain.converged and often.converged
    assert plain_stats["linear"] == 0
    if label == "open":
        # open patches: the mass weighting is approximate, nothing is fused, and the
        # iterates are the transformed ones to the bit
        assert stats["linear"] == 0
        np.testing.assert_array_equal(fused.x, plain.x)
        return
    # every Euler step is an update but the first state and the refreshes, one
    # after every REFRESH_EVERY updates
    for st, every in ((stats, 64), (often_stats, 4)):
        n = st["evaluations"] - 1
        assert st["linear"] == n - n // (every + 1) > 0
    # the updates change C x by rounding only, so the iterates agree to rounding
    # amplified by the increment's iterations (~1e-13 of the state), far inside the
    # solver tolerance: the same equilibrium, reached in the same iterations
    scale = np.abs(plain.x).max()
    for res in (fused, often):
        assert res.iterations == plain.iterations
        np.testing.assert_allclose(res.x, plain.x, rtol=0, atol=1e-11 * scale)
    ref = model.residual(fused.x, A / 25, form="compliance")
    assert np.sqrt((ref ** 2).sum(axis=1)).max() <= model.default_ftol()


def test_fused_update_falls_back_for_other_states():
    _, model = _fused_cases()[0]
    rng = np.random.default_rng(4)
    n = model.n_top + model.n_bottom
    x = model.stiffness(rng.standard_normal((n, 2)) * 0.05 * R)
    precondition = model.preconditioner("compliance", 2.0)
    ff = model.force_function(3e-6, form="compliance", precondition=precondition)
    F = ff(x)
    g = precondition(F)
    x1 = x + 0.3 * g                    # a move along g: updated
    got = ff(x1)
    assert ff.stats["linear"] == 1
    ref = model.residual(x1, 3e-6, form="compliance")
    # the contacts see C x to rounding (1e-15 of the displacements): the pair forces
    # agree to that over the pair stiffness, far below any tolerance
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # a move off g by 1e-9 of the state is not a move along g: transformed
    x2 = x1 + 0.3 * g
    x2[5, 0] += 1e-9 * np.abs(x2).max()
    F2 = ff(x2)
    np.testing.assert_allclose(F2, model.residual(x2, 3e-6, form="compliance"),
                               rtol=0, atol=1e-12 * np.abs(ref).max())
    assert ff.stats["linear"] == 1
    # a non-finite state is transformed, so the residual marks the node
    x3 = x2 + 0.3 * precondition(F2)
    x3[7, 1] = np.nan
    out = ff(x3)
    assert np.isnan(out[7]).all() and ff.stats["linear"] == 1


def test_fused_updates_are_refreshed_within_the_rounding_budget():
    # Each fused update adds a rounding of about u |C x| (u = 2^-53); the module
    # docstring budgets 64 of them (a few u log2 N, the transforms' own rounding)
    # before the state is transformed again.  Along 400 moves x += s P(F) (random
    # F, seeded) the tracker must transform at least once every 65 calls, and its
    # displacements stay within 4 u log2(N + M) of C x (measured 9 u with the
    # refreshes; 1e-14 would already be outside).
    _, model = _fused_cases()[0]
    rng = np.random.default_rng(11)
    n = model.n_top + model.n_bottom
    precondition = model.preconditioner("compliance", 2.0)
    stats = {"linear": 0}
    cx = precondition.tracker(stats)
    x = model.stiffness(rng.standard_normal((n, 2)) * 0.05 * R)
    streak, longest, transforms, worst = 0, 0, 0, 0.0
    for _ in range(400):
        before = stats["linear"]
        uv = cx(x)
        ref = model.compliance(x)
        worst = max(worst, np.abs(uv - ref).max() / np.abs(ref).max())
        if stats["linear"] > before:
            streak += 1
            longest = max(longest, streak)
        else:
            streak, transforms = 0, transforms + 1
        x = x + 0.01 * precondition(rng.standard_normal((n, 2)))
    assert 0 < longest <= 64 and transforms >= 400 // 65
    assert worst <= 4 * np.finfo(float).eps * math.log2(n)


def test_fused_slide_resumes_bit_identically():
    # the fused updates keep state in each increment's preconditioner (the last
    # direction) and force function; a slide resumed on a new model from a saved equilibrium must
    # still give the uninterrupted curve to the bit
    from fftpillar.sliding import Drive, Relaxation, islide

    def model():
        return _fused_cases()[0][1]

    drive = Drive(travel=4 * A / 25, step=A / 25)
    full = list(islide(model(), drive, Relaxation()))
    resumed = list(islide(model(), drive, Relaxation(), state=full[1].state))
    assert [i.index for i in resumed] == [2, 3, 4]
    for a, b in zip(full[2:], resumed):
        assert a.iterations == b.iterations
        assert a.shear_stress == b.shear_stress and a.normal_stress == b.normal_stress
        np.testing.assert_array_equal(a.state.f_top, b.state.f_top)
    # Euler steps on this model are fused (test_fused_compliance_update_matches_...)
    assert all(i.iterations > 1 and i.converged for i in full)


# ------------------------------------------------------------- one model, two slides
def _curve_bits(increments):
    """Per increment: index, iterations and the bytes of tau, sigma_n and f_top."""
    return [(i.index, i.iterations, np.float64(i.shear_stress).tobytes(),
             np.float64(i.normal_stress).tobytes(), i.state.f_top.tobytes())
            for i in increments]


def _interleaved(first, second):
    """Drain two generators in turns; their increments, each in its own order."""
    a, b = [], []
    for x, y in zip(first, second):
        a.append(x)
        b.append(y)
    return a, b


def test_two_slides_interleaved_on_one_model_give_the_bits_of_each_alone():
    # A Model keeps no state between the calls of its closures: two slides on one
    # model (the fused periodic case), advanced in turns, give each the bits of
    # that slide alone.  They differ in drive step and solver.
    from fftpillar.sliding import Drive, Relaxation, islide
    _, model = _fused_cases()[0]
    d1, d2 = Drive(travel=2 * A / 25, step=A / 25), Drive(travel=2 * A / 50, step=A / 50)
    r1, r2 = Relaxation(), Relaxation(solver="fire")
    alone1 = _curve_bits(islide(model, d1, r1))
    alone2 = _curve_bits(islide(model, d2, r2))
    both1, both2 = _interleaved(islide(model, d1, r1), islide(model, d2, r2))
    assert _curve_bits(both1) == alone1 and _curve_bits(both2) == alone2


def test_a_slide_leaves_the_model_as_it_found_it():
    # "State passed, never parked": once its spectral bounds are known (a cache of
    # fixed values, filled by the first stable_step), a slide changes no attribute
    # of the model -- none rebound, none added, the bounds unchanged.
    from fftpillar.sliding import Drive, Relaxation, islide
    _, model = _fused_cases()[0]
    list(islide(model, Drive(travel=A / 25, step=A / 25), Relaxation()))
    before = dict(vars(model))
    bounds = dict(model._bounds)
    list(islide(model, Drive(travel=2 * A / 25, step=A / 25), Relaxation(solver="fire")))
    after = vars(model)
    assert after.keys() == before.keys()
    assert all(after[k] is before[k] for k in before)
    assert model._bounds == bounds


def _euler_steps(model, drive, x0, k_bar, n):
    """A generator of n compliance-form Euler steps x += s P(F) (fused updates)."""
    P = model.preconditioner("compliance", k_bar)
    ff = model.force_function(drive, form="compliance", precondition=P)
    step = model.stable_step("compliance", k_bar=k_bar)
    x = x0
    for _ in range(n):
        x = x + step * P(ff(x))
        yield x.tobytes(), dict(ff.stats)


def test_two_relaxations_stepped_in_turns_on_one_model_give_the_bits_of_each_alone():
    # The finest interleaving: the Euler steps of two relaxations on one model
    # alternate, so that the preconditioner of one runs between a step and the next
    # force evaluation of the other.  Each force function follows its own
    # preconditioner's direction: the same bits and the same fused updates as alone.
    # (With the direction parked on the model, as before issue 22, each saw the
    # other's direction and fell back to transforms: other bits, no updates.)
    _, model = _fused_cases()[0]
    rng = np.random.default_rng(5)
    n = model.n_top + model.n_bottom
    x1 = model.stiffness(rng.standard_normal((n, 2)) * 0.05 * R)
    x2 = model.stiffness(rng.standard_normal((n, 2)) * 0.05 * R)
    alone1 = list(_euler_steps(model, 3e-6, x1, 2.0, 30))
    alone2 = list(_euler_steps(model, 5e-6, x2, 1.0, 30))
    both1, both2 = _interleaved(_euler_steps(model, 3e-6, x1, 2.0, 30),
                                _euler_steps(model, 5e-6, x2, 1.0, 30))
    assert both1 == alone1 and both2 == alone2
    assert alone1[-1][1]["linear"] == 29            # every step but the first fused


def test_residual_forms_are_objects_and_names_alike():
    # the strategy object and its name give the same bits in every model method;
    # the two forms' fields agree where they describe one state (u = C f, f = K u)
    from fftpillar.model import RESIDUAL_FORMS, ComplianceForm, residual_form
    _, model = _fused_cases()[0]
    rng = np.random.default_rng(8)
    n = model.n_top + model.n_bottom
    f = model.stiffness(rng.standard_normal((n, 2)) * 0.05 * R)
    for name, form in RESIDUAL_FORMS.items():
        assert residual_form(name) is form and residual_form(form) is form
        assert form.name == name
        x = f if name == "compliance" else model.compliance(f)
        np.testing.assert_array_equal(model.residual(x, 2e-6, form=form),
                                      model.residual(x, 2e-6, form=name))
        assert model.stable_step(form) == model.stable_step(name)
    uv_c, f_c = ComplianceForm().fields(model, f)
    uv_s, f_s = RESIDUAL_FORMS["stiffness"].fields(model, uv_c)
    assert uv_s is uv_c and f_c is f
    # periodic FFT: K C f = f to the transforms' rounding (~1e-15 relative)
    np.testing.assert_allclose(f_s, f, rtol=0, atol=1e-12 * np.abs(f).max())
    for bad in ("Compliance", None, 1):
        with pytest.raises(ValueError, match="^form: got"):
            residual_form(bad)
        with pytest.raises(ValueError, match="^form: got"):
            model.force_function(0.0, form=bad)


def test_with_law_shares_the_substrates_and_slides_side_by_side():
    # h_c changed by a new law on the same substrates: the copy slides as a model
    # built from scratch with that law, also in turns with the original
    from fftpillar.sliding import Drive, Relaxation, islide
    _, model = _fused_cases()[0]
    other = model.with_law(fp.BendingLaw(h_c=9e-6))
    assert other.top_substrate is model.top_substrate and other.law.h_c == 9e-6
    assert model.law.h_c == 8e-6
    fresh = Model(model.interface, fp.BendingLaw(h_c=9e-6), fp.Material(thickness=1e-3),
                  mode="fft")
    drive = Drive(travel=2 * A / 25, step=A / 25)
    want = _curve_bits(islide(fresh, drive, Relaxation()))
    want0 = _curve_bits(islide(model, drive, Relaxation()))
    got0, got = _interleaved(islide(model, drive, Relaxation()),
                             islide(other, drive, Relaxation()))
    assert _curve_bits(got) == want and _curve_bits(got0) == want0
    with pytest.raises(ValueError):
        model.with_law(fp.BendingLaw(h_c=-1e-6))
