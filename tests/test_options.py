"""Behavioural tests of public options that had none (issue 16, "untested options").

Each option is exercised through what it changes: a slide's recorded values, the
solver's iterates, the pair searches made, or the built geometry, against an
independent computation where there is one.
"""

import math

import numpy as np
import pytest

from fftpillar import config, contact, sliding
from fftpillar.contact import BeamLaw
from fftpillar.greens import punch_self_compliance
from fftpillar.lattice import Interface, Layer
from fftpillar.model import Model
from fftpillar.relax import SOLVERS
from fftpillar.substrate import DenseSubstrate, Material

A, R, H = 20e-6, 5e-6, 16e-6
H_C = 8e-6


def _tiny(**kw):
    """The 3x3 over 6x6 case of tests/cases.py, through the API."""
    return Interface.open((3, 3), (6, 6), A, radius=R, height=H, theta=math.radians(5.0),
                          lam=1.006, offset=(6e-6, 4e-6), **kw)


DRIVE = sliding.Drive(travel=4e-6, step=0.5e-6)


# ------------------------------------------------------- normal stress of a slide
def _timoshenko_pair_stiffness(h_c, G=0.67e6, nu=0.5):
    """k = 1/(2 c_p), c_p of a Timoshenko cantilever at lever arm h_p - h_c/2."""
    ell = H - h_c / 2
    E = 2 * G * (1 + nu)
    inertia, area = math.pi * R**4 / 4, math.pi * R**2
    kappa = 6 * (1 + nu) / (7 + 6 * nu)
    c_p = ell**3 / (3 * E * inertia) + ell / (kappa * G * area)
    return 1.0 / (2 * c_p)


def test_normal_stress_of_a_slide_follows_the_paper_balance():
    # The beam law without in-plane friction: F = k (2R - d) per pair.  From the
    # recorded displacements of every increment, all pairs are found again by
    # brute force, and N = F (tan a - mu) / (1 + mu tan a), tan a = delta_y / 2L,
    # 2L = 2 h_p - h_c, summed over pairs and divided by the top area N a_t^2.
    mu = 0.4
    law = BeamLaw(h_c=H_C, mu=mu, friction=False)
    iface = _tiny()
    res = sliding.slide(iface, law, Material(), DRIVE, snapshot_every=1)
    assert res.all_converged
    k = _timoshenko_pair_stiffness(H_C)
    two_L = 2 * H - H_C
    area = iface.top.n_sites * (1.006 * A) ** 2
    e_s = np.array([0.0, 1.0])
    e_x = np.array([1.0, 0.0])
    signs = set()
    for idx, snap in res.snapshots.items():
        y = res.drive[idx]
        x_top = iface.top.positions + y * e_s + snap["u"]
        x_bot = iface.bottom.positions + snap["v"]
        total = 0.0
        for xt in x_top:
            for xb in x_bot:
                rel = xt - xb
                d = math.hypot(*rel)
                if d > 2 * R:
                    continue
                F = k * (2 * R - d)
                dx, dy = rel @ e_x, rel @ e_s
                delta_y = max(dy + math.sqrt(4 * R**2 - dx**2), 0.0)   # sense +1
                tan_a = delta_y / two_L
                total += F * (tan_a - mu) / (1 + mu * tan_a)
        want = total / area
        signs.add(np.sign(want))
        # the same sum in another order: rounding only (1e-12 of the largest term)
        assert res.normal_stress[idx] == pytest.approx(want, rel=1e-9, abs=1e-9 * abs(
            res.shear_stress).max())
    assert len(res.snapshots) == len(res.drive) and np.abs(res.normal_stress).max() > 0


# ---------------------------------------------------------------- bottom_material
def test_bottom_material_is_the_bottom_substrate_of_the_slide():
    top_m, bot_m = Material(shear_modulus=0.67e6), Material(shear_modulus=0.2e6, poisson=0.4)
    iface = _tiny()
    law = BeamLaw(h_c=H_C)
    res = sliding.slide(iface, law, top_m, sliding.Drive(travel=1e-6, step=0.5e-6),
                        bottom_material=bot_m)
    assert res.all_converged
    st = res.final
    # the recorded substrate forces are K u and K v of independent dense operators
    top = DenseSubstrate(iface.top, top_m, radius=R)
    bot = DenseSubstrate(iface.bottom, bot_m, radius=R)
    np.testing.assert_allclose(st.f_top, top.force(st.u), rtol=1e-9,
                               atol=1e-12 * np.abs(st.f_top).max())
    np.testing.assert_allclose(st.f_bottom, bot.force(st.v), rtol=1e-9,
                               atol=1e-12 * np.abs(st.f_bottom).max())
    # and the softer bottom moves more: same pair forces (action = reaction)
    assert np.abs(st.v).sum() > 1.5 * np.abs(st.u).sum()


@pytest.mark.parametrize("soft", ["top", "bottom"])
def test_max_move_caps_the_base_displacement_of_both_layers(soft):
    # The cap is given in m of base displacement; in the compliance form the state
    # is the substrate force, so the cap is converted with a punch compliance.  It
    # must hold for the layer with the larger compliance too (a softer bottom).
    stiff, weak = Material(shear_modulus=0.67e6), Material(shear_modulus=0.1e6)
    mats = (weak, stiff) if soft == "top" else (stiff, weak)
    model = Model(_tiny(), BeamLaw(h_c=H_C), mats[0], bottom_material=mats[1])
    relax = sliding.Relaxation(max_move=R / 10)
    cap = sliding._max_move(model, relax, "compliance", "fire")  # N per node
    c_top = punch_self_compliance(R, mats[0].shear_modulus, mats[0].poisson)
    c_bot = punch_self_compliance(R, mats[1].shear_modulus, mats[1].poisson)
    # a force move of `cap` on a pillar base moves it by about c_self * cap (the
    # punch term dominates the self compliance): never more than max_move
    assert max(c_top, c_bot) * cap <= R / 10 * (1 + 1e-12)
    assert max(c_top, c_bot) * cap == pytest.approx(R / 10, rel=1e-12)


# --------------------------------------------------------- bottom_mask in a slide
def test_masked_bottom_patch_through_a_slide():
    # A non-rectangular bottom patch (a 2 x 2 corner removed, and two holes right
    # under the sliding top patch): the sites are the masked subset of the full
    # patch, and at every recorded state the model's pairs are those of an all-pairs
    # search over the remaining pillars.
    mask = np.ones((6, 6), bool)
    mask[4:, 4:] = False
    mask[3, 3] = mask[1, 2] = False           # at (1, 1) a and (-1, 0) a
    iface = _tiny(bottom_mask=mask)
    full = Layer.patch((6, 6), A)
    keep = mask[full.indices[:, 0] - full.indices[:, 0].min(),
                full.indices[:, 1] - full.indices[:, 1].min()]
    np.testing.assert_allclose(iface.bottom.positions, full.positions[keep], atol=1e-20)
    assert iface.bottom.n_sites == 30
    model = Model(iface, BeamLaw(h_c=H_C), Material())
    res = sliding.collect(sliding.islide(model, DRIVE), snapshot_every=1)
    assert res.all_converged
    e_s = iface.direction
    n_pairs = 0
    for idx, snap in res.snapshots.items():
        y = res.drive[idx]
        c = model.contact(snap["u"], snap["v"], y)
        x_top = iface.top.positions + y * e_s + snap["u"]
        x_bot = iface.bottom.positions + snap["v"]
        d = np.hypot(*(x_top[:, None, :] - x_bot[None, :, :]).transpose(2, 0, 1))
        want = sorted(zip(*np.nonzero(d <= 2 * R)))
        assert sorted(zip(c.i.tolist(), c.j.tolist())) == [tuple(map(int, p)) for p in want]
        n_pairs += len(want)
        # the top pillars reach the holes' neighbourhood: pairs with the sites
        # numbered after the first hole exist (a numbering error would show)
        assert (c.j > 8).any()
    assert n_pairs > 0


# ------------------------------------------------------------ Relaxation options
def test_relaxation_step_sets_the_euler_step():
    # Overdamped Euler converges linearly at a rate ~ 1 - step * lambda_min: halving
    # the step about doubles the iterations (asymptotically 2; measured 22 -> 55 at
    # ftol 1e-4 of the default, 2.4, the rest is the transient), and a step far
    # beyond 2 / lambda_max diverges (not converged, or a non-finite residual).
    model = Model(_tiny(), BeamLaw(h_c=H_C), Material())
    base = model.stable_step("compliance", k_bar=0.0)
    drive = sliding.Drive(travel=0.5e-6, step=0.5e-6)

    def run(step, **kw):
        relax = sliding.Relaxation(solver="euler", precondition="none", step=step,
                                   ftol=1e-4 * model.default_ftol(), **kw)
        return sliding.collect(sliding.islide(model, drive, relax))

    full, half = run(base), run(base / 2)
    assert full.all_converged and half.all_converged
    ratio = half.iterations[-1] / full.iterations[-1]
    assert 1.7 < ratio < 2.8, (full.iterations, half.iterations)
    wild = run(50 * base, max_iter=2000)
    assert not wild.converged[-1]


def test_relaxation_skin_sets_how_often_pairs_are_searched(monkeypatch):
    # searches that run the cell list (find_pairs without a candidate list); the
    # k_bar estimate and the observables reuse the Verlet lists of the increment
    calls = []
    real = contact.find_pairs
    monkeypatch.setattr(contact, "find_pairs",
                        lambda *a, **k: (k.get("candidates") is None and calls.append(1))
                        or real(*a, **k))
    model = Model(_tiny(), BeamLaw(h_c=H_C), Material())
    out = {}
    for skin, pre in ((0.0, "none"), (10 * R, "none"), (10 * R, "pair")):
        calls.clear()
        relax = sliding.Relaxation(skin=skin, precondition=pre)
        res = sliding.collect(sliding.islide(model, DRIVE, relax))
        out[skin, pre] = (res, len(calls))
    res0, n0 = out[0.0, "none"]
    # skin 0: one search per force evaluation (iterations + 1 per increment), none
    # for the observables (the last evaluation's positions, bit for bit)
    assert n0 == int((res0.iterations + 1).sum())
    # a skin of 10 R is never exhausted here: one search per increment, shared by
    # k_bar, the solver and the observables
    for pre in ("none", "pair"):
        res1, n1 = out[10 * R, pre]
        assert n1 == len(res1.drive)
    # the candidate list is exact either way
    res1 = out[10 * R, "none"][0]
    np.testing.assert_allclose(res1.shear_stress, res0.shear_stress, rtol=1e-9)


def test_relaxation_max_move_caps_each_step():
    # Stiffness form: the state is the base displacement itself, in m.
    model = Model(_tiny(), BeamLaw(h_c=H_C), Material())
    drive = sliding.Drive(travel=0.0, start=2e-6)
    for solver in ("fire", "lbfgs"):
        for cap in (1e-9, 1e-8):
            relax = sliding.Relaxation(solver=solver, form="stiffness", max_move=cap,
                                       max_iter=1)
            st = sliding.collect(sliding.islide(model, drive, relax)).final
            moves = np.hypot(*np.vstack([st.u, st.v]).T)
            assert moves.max() <= cap * (1 + 1e-12)
            assert moves.max() >= 0.99 * cap              # the cap was binding


def test_relaxation_options_reach_the_solver():
    model = Model(_tiny(), BeamLaw(h_c=H_C), Material())
    drive = sliding.Drive(travel=1e-6, step=0.5e-6)

    def run(**options):
        return sliding.collect(sliding.islide(model, drive,
                                              sliding.Relaxation(solver="fire",
                                                                 options=options)))
    default = run()
    same = run(**SOLVERS["fire"].driver_defaults)        # the driver's own values
    np.testing.assert_array_equal(same.shear_stress, default.shear_stress)
    np.testing.assert_array_equal(same.iterations, default.iterations)
    lit = run(dt0_factor=0.3, n_delay=20, alpha0=0.25)   # the literature values
    assert not np.array_equal(lit.iterations, default.iterations)
    np.testing.assert_allclose(lit.shear_stress, default.shear_stress, rtol=1e-4)
    memory = sliding.collect(sliding.islide(model, drive, sliding.Relaxation(
        solver="lbfgs", options={"memory": 1})))
    memory8 = sliding.collect(sliding.islide(model, drive, sliding.Relaxation(
        solver="lbfgs", options={"memory": 8})))
    assert not np.array_equal(memory.shear_stress, memory8.shear_stress)


# ---------------------------------------------------- SlideResult.friction_stress
def test_friction_stress_window_is_the_mean_over_the_window():
    res = sliding.slide(_tiny(), BeamLaw(h_c=H_C), Material(), DRIVE)
    y, tau = res.drive, res.shear_stress
    assert res.friction_stress() == pytest.approx(sum(tau) / len(tau), rel=1e-14)
    lo, hi = y[2], y[5]                                 # edges on drive values
    want = sum(t for yy, t in zip(y, tau) if lo <= yy <= hi) / 4
    assert res.friction_stress((lo, hi)) == pytest.approx(want, rel=1e-14)
    assert res.friction_stress((lo, hi)) != pytest.approx(res.friction_stress())
    with pytest.raises(ValueError, match="window"):
        res.friction_stress((y[-1] + 1e-6, y[-1] + 2e-6))


# -------------------------------------------------------------------- Drive(start)
def test_drive_start_offsets_every_increment():
    start = 3e-6
    res = sliding.slide(_tiny(), BeamLaw(h_c=H_C), Material(),
                        sliding.Drive(travel=1e-6, step=0.5e-6, start=start))
    np.testing.assert_allclose(res.drive, start + 0.5e-6 * np.arange(3), rtol=1e-15)
    # the first equilibrium is the one at Y = start (from rest): the model's own
    # evaluation at that drive gives the recorded stress back
    model = Model(_tiny(), BeamLaw(h_c=H_C), Material())
    first = sliding.collect(sliding.islide(model, sliding.Drive(travel=0.0, start=start)))
    assert first.shear_stress[0] == pytest.approx(res.shear_stress[0], rel=1e-12)
    c = model.contact(first.final.u, first.final.v, start)
    assert model.observables(c, first.final.f_top)["shear_stress"] == pytest.approx(
        res.shear_stress[0], rel=1e-9)
    at_zero = sliding.collect(sliding.islide(model, sliding.Drive(travel=0.0)))
    assert at_zero.shear_stress[0] != pytest.approx(res.shear_stress[0], rel=1e-3)


# ----------------------------------------------------- TOML supercell and repeat
def test_toml_supercell_and_repeat_build_that_cell():
    wb, wt, r = (5, 1), (4, 2), 2            # Gaussian integers of the two lattices
    text = ('[geometry]\nkind = "periodic"\nspacing = 20e-6\nradius = 4e-6\n'
            f'height = 16e-6\nsupercell = [[{wb[0]}, {wb[1]}], [{wt[0]}, {wt[1]}]]\n'
            f'repeat = {r}\n[material]\nthickness = 1e-3\n[contact]\nlaw = "beam"\n'
            'h_c = 8e-6\n[drive]\ntravel = 1e-6\n[substrate]\nmode = "fft"\n')
    spec = config.loads(text.encode(), source="sc.toml")
    iface = spec.interface()
    # |w|^2 sites per cell, times r^2
    assert iface.bottom.n_sites == r * r * (wb[0] ** 2 + wb[1] ** 2)
    assert iface.top.n_sites == r * r * (wt[0] ** 2 + wt[1] ** 2)
    # the cell is r (p, q) a_b; the top lattice is rotated by arg(wb) - arg(wt) and
    # scaled by |wb| / |wt| so that its r (p', q') lands on the same vector
    theta = math.atan2(wb[1], wb[0]) - math.atan2(wt[1], wt[0])
    lam = math.hypot(*wb) / math.hypot(*wt)
    assert iface.theta == pytest.approx(theta, abs=1e-14)
    assert iface.lam == pytest.approx(lam, rel=1e-14)
    v = iface.bottom.cell_vectors[:, 0]
    np.testing.assert_allclose(v, r * 20e-6 * np.array(wb, float), rtol=1e-14)
    a_t = lam * 20e-6
    c, s = math.cos(theta), math.sin(theta)
    vt = r * a_t * np.array([c * wt[0] - s * wt[1], s * wt[0] + c * wt[1]])
    np.testing.assert_allclose(vt, v, rtol=1e-13, atol=1e-20)
    assert iface.area == pytest.approx(r * r * (wb[0] ** 2 + wb[1] ** 2) * 20e-6 ** 2,
                                       rel=1e-13)
    # the size estimate of the run file agrees with the built cell
    (nt, _), (nb, _) = spec.geometry.sizes()
    assert (nt, nb) == (iface.top.n_sites, iface.bottom.n_sites)
