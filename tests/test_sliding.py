"""Tests of the quasi-static driver: every solver reaches the reference equilibrium,
increments warm-start and resume bit-identically, failures are reported."""

import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar.model import Model
from fftpillar.relax import SOLVERS
from fftpillar.sliding import PRECONDITIONERS
from intercept import Intercepted

A = 20e-6  # m
R = 5e-6  # m
HP = 16e-6  # m
LAW = fp.BeamLaw(h_c=8e-6)
FTOL = 1e-13  # N; the pair forces below are ~1e-7 .. 1e-6 N

# Every (solver, form, mass weighting) the driver offers.
VARIANTS = [(s, f, p) for s in sorted(SOLVERS) for f in ("compliance", "stiffness")
            for p in PRECONDITIONERS]


def _open_model():
    # theta = 5 deg, lam = 1.006 on a small open patch (half-space, dense reference)
    iface = fp.Interface.open((5, 5), (9, 9), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    return Model(iface, LAW, fp.Material(), mode="dense")


def _periodic_model():
    # 4 x 4 aligned cell; the offset puts every top pillar in contact with one bottom
    # pillar, loses it near Y = 0.3 a and regains it near 0.5 a (no drive sampled at
    # exact tangency, where friction makes two equilibria).  A 0.1 mm layer (periodic
    # cells need a finite thickness; thinner keeps the Euler reference fast).
    iface = fp.Interface.periodic(A, radius=R, height=HP, theta=0.0, lam=1.0, repeat=4,
                                  offset=(0.3 * A, 0.13 * A))
    return Model(iface, LAW, fp.Material(thickness=1e-4), mode="fft")


MODELS = {"open": _open_model, "periodic": _periodic_model}
_CACHE = {}


def _model(kind):
    if kind not in _CACHE:
        _CACHE[kind] = MODELS[kind]()
    return _CACHE[kind]


def _contact_sets(model, result_states, drives):
    sets = []
    for state, y in zip(result_states, drives):
        c = model.contact(state.u, state.v, y)
        act = c.pairs.active
        sets.append(set(zip(c.i[act].tolist(), c.j[act].tolist())))
    return sets


def _run(model, relaxation, drive):
    incs = list(fp.islide(model, drive, relaxation))
    return incs


def _reference(kind):
    key = ("ref", kind)
    if key not in _CACHE:
        model = _model(kind)
        drive = fp.Drive(travel=0.6 * A, step=0.1 * A)
        rel = fp.Relaxation(solver="euler", form="stiffness", precondition="none",
                            ftol=FTOL)
        _CACHE[key] = (drive, _run(model, rel, drive))
    return _CACHE[key]


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_reference_slide_opens_and_closes_contacts(kind):
    model = _model(kind)
    drive, incs = _reference(kind)
    assert all(inc.converged for inc in incs)
    sets = _contact_sets(model, [inc.state for inc in incs], [inc.drive for inc in incs])
    opened = any(b - a for a, b in zip(sets, sets[1:]))
    closed = any(a - b for a, b in zip(sets, sets[1:]))
    assert opened and closed and any(sets)


@pytest.mark.parametrize("kind", sorted(MODELS))
@pytest.mark.parametrize("solver, form, precondition", VARIANTS)
def test_every_solver_reaches_the_euler_equilibrium(kind, solver, form, precondition):
    model = _model(kind)
    drive, ref = _reference(kind)
    rel = fp.Relaxation(solver=solver, form=form, precondition=precondition, ftol=FTOL)
    incs = _run(model, rel, drive)
    assert len(incs) == len(ref) and all(inc.converged for inc in incs)
    # Both end points have |F| <= ftol on every node; their distance is at most
    # ~2 ftol / lambda_min(K + J_p) ~ 2e-13 N / 1e-2 N/m here (the softest mode of the
    # 1 mm layer is stiffened by the contacts).  1e-10 m is 2e-5 R.
    for a, b in zip(incs, ref):
        np.testing.assert_allclose(a.state.u, b.state.u, rtol=0, atol=1e-10)
        np.testing.assert_allclose(a.state.v, b.state.v, rtol=0, atol=1e-10)
        # tau sums N_top pair forces, each at a residual <= ftol: a few N ftol / A
        tol = 4 * model.n_top * FTOL / model.interface.area
        assert a.shear_stress == pytest.approx(b.shear_stress, rel=0, abs=tol)
    assert _contact_sets(model, [i.state for i in incs], [i.drive for i in incs]) == \
        _contact_sets(model, [i.state for i in ref], [i.drive for i in ref])


@pytest.mark.parametrize("solver", sorted(SOLVERS))
def test_resume_is_bit_identical(solver):
    model = _model("periodic")
    drive = fp.Drive(travel=0.5 * A, step=0.1 * A)
    rel = fp.Relaxation(solver=solver)
    full = list(fp.islide(model, drive, rel))
    head = list(fp.islide(model, fp.Drive(travel=0.2 * A, step=0.1 * A), rel))
    tail = list(fp.islide(model, drive, rel, state=head[-1].state))
    assert [i.index for i in tail] == [i.index for i in full[len(head):]]
    for a, b in zip(full, head + tail):
        assert a.iterations == b.iterations
        assert a.shear_stress == b.shear_stress
        np.testing.assert_array_equal(a.state.u, b.state.u)
        np.testing.assert_array_equal(a.state.f_bottom, b.state.f_bottom)


def test_default_relaxation_is_the_measured_one():
    rel = fp.Relaxation()
    assert (rel.solver, rel.form, rel.precondition) == ("auto", "compliance", "pair")
    iface = fp.Interface.open((2, 2), (4, 4), A, radius=R, height=HP)
    # auto: overdamped Euler for laws that release abruptly, FIRE for the beam law
    bending = Model(iface, fp.BendingLaw(h_c=8e-6), fp.Material(), mode="dense")
    beam = Model(iface, fp.BeamLaw(h_c=8e-6), fp.Material(), mode="dense")
    assert fp.sliding.resolve_solver(rel, bending) == "euler"
    assert fp.sliding.resolve_solver(rel, beam) == "fire"
    assert fp.sliding.resolve_solver(fp.Relaxation(solver="fire"), bending) == "fire"
    with pytest.raises(ValueError, match="explicit solver"):
        fp.Relaxation(options={"n_delay": 3})


def test_default_slide_with_a_releasing_law_is_the_overdamped_euler_path():
    # "auto" resolves to Euler: the default slide is the Euler slide, bit for bit
    model = _lattice_model(6, 12, 5.0)
    drive = fp.Drive(travel=0.3 * A, step=A / 25)
    default = _run(model, fp.Relaxation(), drive)
    euler = _run(model, fp.Relaxation(solver="euler"), drive)
    for a, b in zip(default, euler):
        np.testing.assert_array_equal(a.state.f_top, b.state.f_top)
        assert a.iterations == b.iterations


def test_iteration_cap_one_reports_every_solver_not_converged():
    model = _model("open")
    for solver in SOLVERS:
        incs = list(fp.islide(model, fp.Drive(travel=0.2 * A, step=0.1 * A),
                              fp.Relaxation(solver=solver, max_iter=1)))
        assert all(not i.converged and i.iterations == 1 for i in incs)
        assert all("not converged" in i.message for i in incs)


def test_non_finite_state_stops_the_slide_naming_the_node():
    model = _model("open")
    nan_state = fp.State(-1, np.zeros((model.n_top, 2)), np.zeros((model.n_bottom, 2)),
                         np.zeros((model.n_top, 2)), np.zeros((model.n_bottom, 2)))
    nan_state.f_top[2, 0] = np.nan
    incs = list(fp.islide(model, fp.Drive(travel=0.3 * A, step=0.1 * A),
                          fp.Relaxation(precondition="none"), state=nan_state))
    assert len(incs) == 1 and not incs[0].converged
    assert "iteration 0" in incs[0].message and "node" in incs[0].message


def test_state_out_of_range_stops_the_slide_even_with_on_fail_continue(monkeypatch):
    # A pillar beyond the pair search's range: the solver returns the last state it
    # accepted, flagged out_of_range; the slide must stop there (the next increment
    # would start out of range too), whatever on_fail says.
    model = _model("open")
    real = SOLVERS["fire"]
    calls = {"n": 0}

    def solver(force_fn, x0, **kw):
        calls["n"] += 1
        res = real(force_fn, x0, **kw)
        if calls["n"] == 2:
            res = type(res)(res.x, res.force, res.residual, res.iterations, False,
                            "state out of range at iteration 7: pair search: ...",
                            out_of_range=True)
        return res
    monkeypatch.setitem(fp.sliding.SOLVERS, "fire", Intercepted(real, solver))
    result = fp.slide(model.interface, model.law, model.material,
                      fp.Drive(travel=0.5 * A, step=0.1 * A),
                      relaxation=fp.Relaxation(on_fail="continue"), mode=model.mode)
    assert len(result.drive) == 2 and not result.converged[1]
    assert result.stopped.startswith("state out of range")
    assert np.isfinite(result.shear_stress).all()


def test_relaxation_validation():
    with pytest.raises(ValueError, match="precondition"):
        fp.Relaxation(precondition="magic")
    with pytest.raises(ValueError, match="skin"):
        fp.Relaxation(skin=-1.0)
    with pytest.raises(ValueError, match="max_move"):
        fp.Relaxation(max_move=0.0)
    with pytest.raises(ValueError, match="options"):
        fp.Relaxation(solver="euler", options={"dt0_factor": 1.0})
    with pytest.raises(ValueError, match="options"):
        fp.Relaxation(options={"ftol": 1.0})
    with pytest.raises(ValueError, match="options"):
        fp.Relaxation(options={"branch": None})
    with pytest.raises(ValueError, match="release_guard"):
        fp.Relaxation(release_guard="yes")
    assert fp.Relaxation().release_guard
    fp.Relaxation(solver="fire", options={"dt0_factor": 1.0})


def _quartic_runaway_case():
    """Fuzz case (tests/test_robustness.py, seed 2, case 61): a synthetic quartic law
    (NOT the paper's fits) with a falling lobe, an auxetic half-space, a 4x4 patch on
    7x5.  FIRE with the pair mass weighting once wandered to u ~ 123 a here."""
    iface = fp.Interface.open(
        (4, 4), (7, 5), 2.2171191456158234e-05, radius=6.680847820086177e-06,
        height=5.602404615974048e-05, theta=-1.583592631441004, lam=1.0008080758190685,
        offset=(-1.8529377760865766e-05, 1.8459685172950475e-05),
        direction=(1.2718759345559085, 0.0890065930090965))
    table = [[1.6238593716973508, -0.003357320480144095, -0.012457119939420822,
              -1.959822603971466, 8.790639843199463],
             [1.6873616952815174, -0.003199790509853244, 0.021780315083026205,
              -2.9947881279096054, 3.5587805927014697]]
    law = fp.QuarticLaw(h_c=2.8329661127831418e-05, table=np.array(table),
                        alpha=57.3201128093287, mu=0.06436788847091968,
                        cutoff_rule="never", transverse="zero")
    material = fp.Material(shear_modulus=7471252.1740143495, poisson=-0.664347091393727)
    drive = fp.Drive(travel=8.081318709044923e-06, step=4.040659354522462e-06,
                     start=2.041841824079945e-05)
    return Model(iface, law, material, mode="dense"), drive


@pytest.mark.parametrize("solver, form, precondition", VARIANTS)
def test_quartic_fuzz_case_every_solver_reaches_the_euler_equilibrium(
        solver, form, precondition):
    # Cause of the runaway: FIRE clipped each node's move but not its velocity, so
    # v grew while the moves stayed capped, and the half step back of the next
    # restart (x -= dt v / 2) jumped by hundreds of spacings.
    model, drive = _quartic_runaway_case()
    a = model.interface.bottom.spacing
    ref = _run(model, fp.Relaxation(solver="euler", form="stiffness",
                                    precondition="none"), drive)
    assert all(inc.converged for inc in ref)
    assert 0.5 * a < np.abs(ref[0].state.u).max() < a
    rel = fp.Relaxation(solver=solver, form=form, precondition=precondition,
                        max_iter=1000)
    incs = _run(model, rel, drive)
    assert all(inc.converged for inc in incs), [inc.message for inc in incs]
    # default ftol 1e-6 k_sii R; the pair stiffness (~k_sii) is of the order of the
    # softest stiffness here, so the end points agree to ~1e-6 R: allow 1e-5 a
    for inc, r in zip(incs, ref):
        np.testing.assert_allclose(inc.state.u, r.state.u, rtol=0, atol=1e-5 * a)
        np.testing.assert_allclose(inc.state.v, r.state.v, rtol=0, atol=1e-5 * a)


# ------------------------------------------------ the quasi-static (overdamped) path
EULER = fp.Relaxation(solver="euler", form="stiffness", precondition="none")


def _bistable_pair_model():
    # One top pillar over one bottom pillar, offset 1.3 R across the sliding
    # direction, touching at Y = 0: the bending law's P = k delta_y resists until
    # the pillars part (d > 2R, before its bending limit at this offset), then drops
    # to 0.  Past Y ~ 3.04 R both the released state and the loaded one are
    # equilibria.
    dx = 1.3 * R
    iface = fp.Interface.open((1, 1), (1, 1), A, radius=R, height=HP,
                              offset=(dx, -math.sqrt(4 * R * R - dx * dx)))
    return Model(iface, fp.BendingLaw(h_c=8e-6), fp.Material(), mode="dense")


def test_bistable_single_pair_guarded_fire_stays_on_the_euler_branch():
    model = _bistable_pair_model()
    drive = fp.Drive(travel=3.4 * R, step=0.2 * R)
    ftol = model.default_ftol()
    ref = _run(model, EULER, drive)
    default = _run(model, fp.Relaxation(solver="fire"), drive)
    plain = _run(model, fp.Relaxation(solver="fire", release_guard=False), drive)
    auto = _run(model, fp.Relaxation(), drive)           # the default: Euler
    assert all(a.n_contacts == b.n_contacts for a, b in zip(auto, ref))
    k = 16                                      # Y = 3.2 R
    assert ref[k].drive == pytest.approx(3.2 * R)
    # both branches are equilibria there: the released state (no displacement,
    # d = 2.12 R > 2R) has zero residual, and Euler keeps the pair loaded
    assert np.abs(model.residual(np.zeros((2, 2)), ref[k].drive)).max() == 0.0
    assert ref[k].n_contacts == 1 and ref[k].shear_stress > 2e4
    # without the guard FIRE overshoots the release and lands on the other branch
    assert plain[k].converged and plain[k].shear_stress == 0.0
    assert all(i.converged for i in ref + default)
    assert any(i.rejected for i in default)
    for a, b in zip(default, ref):
        # Two states with |F| <= ftol on the same branch: the pair force differs by
        # at most ~2 ftol times k / (k + k_sii) < 1 (the pair spring in series with
        # two punch springs), the displacements by ~2 ftol / k_sii = 2e-6 R
        # (ftol = 1e-6 k_sii R).  Measured: 0.03 and 0.15 of these bounds.
        assert a.shear_stress == pytest.approx(b.shear_stress, rel=0,
                                               abs=2 * ftol / model.interface.area)
        np.testing.assert_allclose(a.state.u, b.state.u, rtol=0, atol=2e-6 * R)
        assert a.n_contacts == b.n_contacts


def _lattice_model(n_top, n_bottom, theta_deg):
    iface = fp.Interface.open((n_top, n_top), (n_bottom, n_bottom), A, radius=R,
                              height=HP, theta=math.radians(theta_deg), lam=1.006)
    return Model(iface, fp.BendingLaw(h_c=8e-6), fp.Material(), mode="fft")


def _tau_deviation(model, drive, relaxation, reference):
    incs = _run(model, relaxation, drive)
    assert all(i.converged for i in incs)
    tau = np.array([i.shear_stress for i in incs])
    tau_ref = np.array([i.shear_stress for i in reference])
    return np.abs(tau - tau_ref).max() / np.abs(tau_ref).max(), incs


# The reference of the lattice slides: overdamped Euler with the default form and
# mass weighting, i.e. the flow x' = P F whose steps the release guard takes when it
# accepts a crossing.  Where releases are nearly simultaneous the branch depends on
# the mobility of the flow itself: on the 14 x 14 patch below the paper's
# stiffness-form Euler (identity mobility) ends 9e-3 (of max |tau|) from this one,
# and on the slow 24 x 24 patch at theta = 0 the C-weighted compliance form 1.8e-3;
# the default solver follows the flow of its own mass weighting (measured: 1.4e-6
# and 4.7e-6 from it; 1.1e-6 and 1.8e-3 from the C-weighted one).
REFERENCE = fp.Relaxation(solver="euler")


def test_lattice_slide_guarded_fire_follows_the_euler_path():
    # 14 x 14 over 26 x 26, theta = 5 deg, two bottom spacings in steps of a / 25:
    # ~200 pairs, ~4 crossings of the engaged set per increment.
    model = _lattice_model(14, 26, 5.0)
    drive = fp.Drive(travel=2 * A, step=A / 25)
    ref = _run(model, REFERENCE, drive)
    assert all(i.converged for i in ref)
    dev, incs = _tau_deviation(model, drive, fp.Relaxation(solver="fire"), ref)
    # measured 1.4e-6, the default ftol (1e-6 of the punch force at R) on each end
    # point; 1e-3 is the bar
    assert dev <= 1e-3
    assert sum(i.crossings for i in incs) > 0 and sum(i.rejected for i in incs) > 0
    # the guard is what keeps it there (measured: 2.6e-2 without it)
    dev_plain, _ = _tau_deviation(model, drive,
                                  fp.Relaxation(solver="fire", release_guard=False), ref)
    assert dev_plain > 1e-2


@pytest.mark.slow
@pytest.mark.parametrize("theta_deg", [0.0, 5.0, 15.0])
def test_larger_lattice_slide_guarded_fire_follows_the_euler_path(theta_deg):
    # 24 x 24 over 40 x 40, four spacings in steps of a / 25 (~1 min per angle).
    model = _lattice_model(24, 40, theta_deg)
    drive = fp.Drive(travel=4 * A, step=A / 25)
    ref = _run(model, REFERENCE, drive)
    dev, _ = _tau_deviation(model, drive, fp.Relaxation(solver="fire"), ref)
    assert dev <= 1e-3


def test_resume_with_the_release_guard_is_bit_identical():
    # The guard keeps no state between increments: a resumed slide repeats every
    # rejection and crossing of the uninterrupted one.
    model = _lattice_model(6, 12, 5.0)
    drive = fp.Drive(travel=0.6 * A, step=A / 25)
    fire = fp.Relaxation(solver="fire")
    full = _run(model, fire, drive)
    head = _run(model, fire, fp.Drive(travel=0.32 * A, step=A / 25))
    tail = list(fp.islide(model, drive, fire, state=head[-1].state))
    assert sum(i.rejected for i in full) > 0
    for a, b in zip(full, head + tail):
        assert (a.iterations, a.rejected, a.crossings) == (b.iterations, b.rejected,
                                                           b.crossings)
        np.testing.assert_array_equal(a.state.f_top, b.state.f_top)


def test_slide_observers_see_every_solver_iteration_and_change_nothing():
    model = _model("open")
    drive = fp.Drive(travel=0.2 * A, step=0.1 * A)
    for rel in (fp.Relaxation(), fp.Relaxation(solver="lbfgs", form="stiffness")):
        plain = _run(model, rel, drive)
        seen = []
        watched = list(fp.islide(model, drive, rel,
                                 observers=[lambda it, x, F, r: seen.append((it, r))]))
        for a, b in zip(plain, watched, strict=True):
            assert (a.iterations, a.residual, a.shear_stress) == \
                (b.iterations, b.residual, b.shear_stress)
            np.testing.assert_array_equal(a.state.f_top, b.state.f_top)
        # each increment's relaxation counts from 0 and ends at its final residual
        starts = [k for k, (it, _) in enumerate(seen) if it == 0]
        assert np.diff(starts + [len(seen)]).tolist() == [i.iterations + 1 for i in plain]
        assert [seen[k - 1][1] for k in starts[1:] + [len(seen)]] == \
            [i.residual for i in plain]


@pytest.mark.parametrize("change", ["driver_defaults", "driver_max_move"])
def test_the_slide_takes_a_solvers_defaults_from_the_solver(monkeypatch, change):
    # No solver name is special to the driver: a FIRE whose declared defaults are
    # the literature values (or a tighter step cap) slides as Relaxation options
    # with those values do.
    import dataclasses
    model = _model("open")
    drive = fp.Drive(travel=0.2 * A, step=0.1 * A)
    fire = SOLVERS["fire"]
    if change == "driver_defaults":
        literature = dict(dt0_factor=0.3, n_delay=20, alpha0=0.25)
        declared = dataclasses.replace(fire, driver_defaults=literature)
        explicit = fp.Relaxation(solver="fire", options=literature)
    else:
        declared = dataclasses.replace(fire, driver_max_move=0.002)
        explicit = fp.Relaxation(solver="fire", max_move=0.002 * R)
    default = _run(model, fp.Relaxation(solver="fire"), drive)
    by_hand = _run(model, explicit, drive)
    monkeypatch.setitem(fp.sliding.SOLVERS, "fire", declared)
    by_solver = _run(model, fp.Relaxation(solver="fire"), drive)
    assert [i.iterations for i in by_hand] != [i.iterations for i in default]
    for a, b in zip(by_solver, by_hand, strict=True):
        assert a.iterations == b.iterations
        np.testing.assert_array_equal(a.state.f_top, b.state.f_top)
