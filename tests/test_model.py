"""End-to-end checks of the model against known answers (MODEL section 9)."""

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
