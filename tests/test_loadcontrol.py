"""fftpillar.loadcontrol: sliding at a prescribed normal stress (window and increment modes)."""

import dataclasses
import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import cli, config, loadcontrol, sliding
from fftpillar import io as fio

from cases import TINY as TINY_BEAM
from cases import TINY_CORE as TINY_CORE_BEAM

# The tiny case (3x3 over 6x6) with the default bending law: its mean normal
# stress over the steady window rises with h_c, from 0 at h_c = 0.05 h_p (every
# pair released at once) to ~9.9 kPa at h_p; ~3.0 kPa at h_c = 9.5 um (measured
# below in test_reachable_range..., not assumed).
TINY_CORE = TINY_CORE_BEAM.replace('law = "beam"', 'law = "bending"')
TINY = TINY_BEAM.replace('law = "beam"', 'law = "bending"')
assert TINY_CORE != TINY_CORE_BEAM and TINY != TINY_BEAM
TARGET = 3000.0  # Pa, inside that range


@pytest.fixture(scope="module")
def tiny():
    spec = config.loads(TINY_CORE)
    return spec, spec.interface()


def mean_sigma(spec, iface, h_c):
    law = dataclasses.replace(spec.law, h_c=h_c)
    r = fp.slide(iface, law, spec.material, spec.drive, relaxation=spec.relaxation)
    return loadcontrol.mean_over(r.drive, r.normal_stress,
                                 loadcontrol.steady_window(spec.drive))


def test_find_h_c_on_an_analytic_function():
    calls = []

    def f(h):
        calls.append(h)
        return 1e3 * h**2  # monotonic on (0, 2]
    h, trials = loadcontrol.find_h_c(f, 2000.0, (0.1, 2.0), rtol=1e-6)
    assert h == pytest.approx(math.sqrt(2.0), rel=1e-6)
    assert len(calls) == len(set(calls)) == len(trials)  # each value evaluated once
    assert len(calls) < 15
    with pytest.raises(ValueError, match="outside what the law reaches"):
        loadcontrol.find_h_c(f, 5000.0, (0.1, 2.0))


def test_reachable_range_and_window_mode_reproduces_the_target(tiny):
    spec, iface = tiny
    lo, hi = loadcontrol.h_c_bounds(spec.law, fp.Pillars(5e-6, 16e-6, 0.67e6, 0.5))
    assert (lo, hi) == (0.05 * 16e-6, 16e-6)
    s_lo, s_hi = mean_sigma(spec, iface, lo), mean_sigma(spec, iface, hi)
    assert s_lo < TARGET < s_hi           # the target is reachable: measured
    drive = dataclasses.replace(spec.drive, normal_stress=TARGET)
    res = fp.slide_at_normal_stress(iface, spec.law, spec.material, drive,
                                    relaxation=spec.relaxation)
    assert res.mode == "window" and res.held and res.message == ""
    assert res.trials[0].h_c == lo and res.trials[1].h_c == hi
    # an independent slide at the h_c found reproduces the target to 1 %
    # (the search stops within WINDOW_RTOL = 0.5 %)
    again = mean_sigma(spec, iface, res.h_c)
    assert again == pytest.approx(TARGET, rel=0.01)
    assert res.achieved == pytest.approx(again, rel=1e-12)
    assert np.all(res.h_c_curve == res.h_c)


def test_unreachable_target_is_refused(tiny):
    spec, iface = tiny
    assert spec.law.__class__.__name__ == "BendingLaw"
    drive = dataclasses.replace(spec.drive, normal_stress=1e6)
    with pytest.raises(ValueError, match=r"target 1000000.0 Pa is outside what the law "
                                         r"reaches between h_c = 8e-07 m and 1.6e-05 m"):
        fp.slide_at_normal_stress(iface, spec.law, spec.material, drive,
                                  relaxation=spec.relaxation)


def test_increment_mode_holds_every_increment(tiny):
    spec, iface = tiny
    drive = dataclasses.replace(spec.drive, normal_stress=TARGET, load_control="increment")
    res = fp.slide_at_normal_stress(iface, spec.law, spec.material, drive,
                                    relaxation=spec.relaxation)
    assert res.held                                      # the mean, within 2 %
    sig = res.result.normal_stress
    held = res.held_increments
    assert held.sum() >= 6 and len(set(res.h_c_curve.tolist())) > 3  # h_c really moves
    np.testing.assert_array_equal(held, np.abs(sig - TARGET)
                                  <= loadcontrol.INCREMENT_RTOL * TARGET)
    # An increment not held must sit on a jump of sigma_n(h_c) across the target
    # (the bending law releases pairs at an h_c-dependent delta_y), found to the
    # search's xtol (1e-6 of the h_c range = 1.5e-11 m): relaxed from the same
    # state 1 nm either side, sigma_n lies on either side of the target, beyond
    # the tolerance.
    model = fp.Model(iface, spec.law, spec.material)
    incs = list(loadcontrol.islide_at_normal_stress(model, drive, spec.relaxation))
    plain = dataclasses.replace(drive, normal_stress=None)
    for k in np.flatnonzero(~held):
        assert k > 0
        side = []
        for h in (res.h_c_curve[k] - 1e-9, res.h_c_curve[k] + 1e-9):
            m = loadcontrol.model_with_law(model, dataclasses.replace(spec.law, h_c=h))
            inc = next(sliding.islide(m, plain, spec.relaxation, state=incs[k - 1].state))
            side.append(inc.normal_stress - TARGET)
        assert side[0] * side[1] < 0
        assert min(abs(x) for x in side) > loadcontrol.INCREMENT_RTOL * TARGET
    # independent check of increment 0: a plain slide from rest at its h_c
    law0 = dataclasses.replace(spec.law, h_c=float(res.h_c_curve[0]))
    r0 = fp.slide(iface, law0, spec.material, sliding.Drive(travel=0.0),
                  relaxation=spec.relaxation)
    assert r0.normal_stress[0] == pytest.approx(sig[0], rel=1e-9)


def test_drive_validation_and_slide_refuses_load_control(tiny):
    spec, iface = tiny
    with pytest.raises(ValueError, match="normal_stress: got -5.0 Pa"):
        sliding.Drive(travel=1e-6, normal_stress=-5.0)
    with pytest.raises(ValueError, match="load_control: got 'pid'"):
        sliding.Drive(travel=1e-6, normal_stress=5.0, load_control="pid")
    with pytest.raises(ValueError, match="use fftpillar.slide_at_normal_stress"):
        fp.slide(iface, spec.law, spec.material,
                 dataclasses.replace(spec.drive, normal_stress=TARGET))
    s = config.loads(TINY_CORE.replace("step = 0.5e-6", "step = 0.5e-6\nnormal_stress "
                                       "= 12.5e3\nload_control = \"increment\""))
    assert s.drive.normal_stress == 12.5e3 and s.drive.load_control == "increment"
    with pytest.raises(ValueError, match=r"\[drive\] normal_stress"):
        config.loads(TINY_CORE.replace("step = 0.5e-6", "step = 0.5e-6\nnormal_stress "
                                       "= \"high\""))


# ------------------------------------------------------------------------ CLI
def run(*argv):
    return cli.main([str(a) for a in argv])


@pytest.mark.parametrize("mode", ["window", "increment"])
def test_cli_resume_equals_uninterrupted(tmp_path, mode):
    case = tmp_path / "case.toml"
    case.write_text(TINY.replace("step = 0.5e-6", f"step = 0.5e-6\nnormal_stress = "
                                 f"{TARGET!r}\nload_control = \"{mode}\""))
    full, part = tmp_path / "full", tmp_path / "part"
    assert run("run", case, "-o", full, "-q") == 0
    assert run("run", case, "-o", part, "-q", "--max-increments", "4") == 0
    assert fio.read_summary(part)["status"] == "incomplete"
    assert run("run", "--resume", part, "-q") == 0
    a, b = fio.read_summary(full), fio.read_summary(part)
    assert b["status"] == "complete"
    assert (full / "curve.csv").read_bytes() == (part / "curve.csv").read_bytes()
    lc = b["load_control"]
    assert lc["held"] and abs(lc["relative_error"]) <= 0.02
    assert lc == a["load_control"]
    assert b["contact"]["h_c"] == lc["h_c_final"]
    curve = fio.read_curve(part / "curve.csv")
    if mode == "increment":
        assert "h_c" in curve and b["contact"]["h_c"] == curve["h_c"][-1]
        assert b["contact"]["h_c_mean"] == pytest.approx(
            curve["h_c"][curve["drive"] >= 2e-6 - 1e-18].mean(), rel=1e-12)
    else:
        assert "h_c" not in curve and len(lc["trials"]) >= 3
        assert abs(lc["achieved_mean_normal_stress"] - TARGET) <= 0.005 * TARGET


def test_cli_unreachable_target_one_line(tmp_path, capsys):
    case = tmp_path / "case.toml"
    case.write_text(TINY.replace("step = 0.5e-6", "step = 0.5e-6\nnormal_stress = 1e6"))
    assert run("run", case, "-o", tmp_path / "o", "-q") == 1
    err = capsys.readouterr().err
    assert "outside what the law reaches" in err and err.count("\n") == 1


def test_a_mean_normal_stress_five_percent_off_the_target_is_not_held():
    # the acceptance band is ACCEPT_RTOL = 2 % of the target (the module docstring):
    # kills the mutant ACCEPT_RTOL 0.02 -> 0.2 (issue 22).  Values on either side of
    # the band, far from its edge (1 % and 5 %; no rounding question at 2 %)
    from fftpillar import evaluate
    inside = evaluate.load_control_summary("window", 1000.0, 1010.0, 8e-6, 8e-6, [])
    outside = evaluate.load_control_summary("window", 1000.0, 1050.0, 8e-6, 8e-6, [])
    below = evaluate.load_control_summary("window", 1000.0, 950.0, 8e-6, 8e-6, [])
    assert inside["held"] and "message" not in inside
    assert not outside["held"] and "2 %" in outside["message"]
    assert not below["held"]
    assert loadcontrol.accepted(1000.0, 1019.0) and not loadcontrol.accepted(1000.0, 1021.0)
    assert not loadcontrol.accepted(1000.0, math.nan)


def test_one_window_search_behind_every_evaluator(tiny):
    # the in-memory evaluator and the search: a new law on a model that shares the
    # substrates (the same substrate objects); the chosen trial is the best of the
    # trials (exact: it is one of them)
    spec, iface = tiny
    model = fp.Model(iface, spec.law, spec.material)
    window = loadcontrol.steady_window(spec.drive)
    from fftpillar import evaluate
    ev = evaluate.ModelEvaluator(model, spec.drive, spec.relaxation, window)
    m = ev.model_at(6e-6)
    assert m.law.h_c == 6e-6 and m.top_substrate is model.top_substrate
    target = TARGET
    h, trials, chosen = loadcontrol.search_window(
        ev, target, loadcontrol.h_c_bounds(spec.law, model.pillars))
    assert chosen.h_c == h and chosen.complete
    best = min(abs(t.mean_normal_stress - target) for t in trials)
    assert abs(chosen.mean_normal_stress - target) == best
