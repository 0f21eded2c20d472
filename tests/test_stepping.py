"""Adaptive, event-driven drive stepping (fftpillar.stepping, Drive(adaptive=True)).

The error-control tests compare the curve recorded at the user's drive values with
the fixed fine-step path (a/100) of the same case and the default law, on an open
patch and on a periodic cell, and count the relaxations.
"""

import dataclasses
import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import cli, config, stepping
from fftpillar import io as fio
from fftpillar.model import Model
from fftpillar.sliding import Drive, Relaxation, collect, islide, relax_increment

from cases import TINY_CORE

A = 20e-6


# ----------------------------------------------------------------- parameters
@pytest.mark.parametrize("kw, name", [
    (dict(adaptive="yes"), "adaptive"),
    (dict(adaptive=True, criterion="bisect"), "criterion"),
    (dict(tol=0.0), "tol"),
    (dict(tol=1.0), "tol"),
    (dict(tol=math.nan), "tol"),
    (dict(event_fraction=-0.1), "event_fraction"),
    (dict(event_fraction=True), "event_fraction"),
    (dict(max_substeps=3), "max_substeps"),
    (dict(max_substeps=0), "max_substeps"),
    (dict(max_substeps=True), "max_substeps"),
    (dict(max_substeps=2 ** 21), "max_substeps"),
])
def test_bad_stepping_parameters_name_the_key(kw, name):
    with pytest.raises(ValueError, match=rf"^{name}: got "):
        Drive(travel=1e-6, **kw)


def test_run_file_keys_are_validated_with_the_table_named():
    text = TINY_CORE.replace("step = 0.5e-6", "step = 0.5e-6\nadaptive = true\n"
                             "max_substeps = 12")
    with pytest.raises(ValueError, match=r"\[drive\] max_substeps: got 12"):
        config.loads(text, source="case.toml")
    text = TINY_CORE.replace("step = 0.5e-6", "step = 0.5e-6\nadaptive = true\n"
                             "criterion = 'doubling'\ntol = 0.05")
    d = config.loads(text, source="case.toml").drive
    assert (d.adaptive, d.criterion, d.tol) == (True, "doubling", 0.05)


def test_start_level_follows_the_previous_count():
    assert stepping.start_level(None, 64) == 0
    assert [stepping.start_level(n, 64) for n in (1, 2, 3, 4, 7, 8, 64, 200)] == \
        [0, 1, 1, 2, 2, 3, 6, 6]


# ------------------------------------------------------------ the stepping itself
def _open_model(theta_deg=0.0, n=(14, 26)):
    iface = fp.Interface.open((n[0], n[0]), (n[1], n[1]), A, radius=5e-6, height=16e-6,
                              theta=math.radians(theta_deg), lam=1.006)
    return Model(iface, fp.BendingLaw(h_c=8e-6), fp.Material(), mode="fft")


def _compare(model, travel, record, **kw):
    """(adaptive result, fine result, dev): dev = max |tau - tau_fine| at the
    recorded values over max |tau_fine|."""
    fine = collect(islide(model, Drive(travel=travel, step=A / 100)))
    res = collect(islide(model, Drive(travel=travel, step=record, adaptive=True, **kw)))
    j = np.rint(res.drive / (A / 100)).astype(int)
    np.testing.assert_allclose(res.drive, fine.drive[j], rtol=0, atol=1e-15)
    dev = np.abs(res.shear_stress - fine.shear_stress[j]).max()
    return res, fine, dev / np.abs(fine.shear_stress).max()


def test_an_interval_without_events_is_one_exact_step():
    """With no pair released or engaged, the equilibrium is affine in the drive (the
    law is linear on a fixed engaged set): one step over the interval reaches the
    equilibrium of the fixed fine path.  On this 4 x 4 over 8 x 8 patch the engaged
    set stays the same from Y = 11.25 to 13.25 um (found by the fine path)."""
    model = _open_model(5.0, (4, 8))
    fine = list(islide(model, Drive(travel=13e-6, step=0.25e-6)))
    quiet = fine[46:53]                                  # Y = 11.5 ... 13.0 um
    assert quiet[0].drive == pytest.approx(11.5e-6) and quiet[-1].drive == \
        pytest.approx(13e-6)
    sets = {tuple(stepping.engaged_keys(model, i.state, i.drive, 1)) for i in quiet}
    assert len(sets) == 1 and len(next(iter(sets))) > 0     # no event on the way
    drive = Drive(travel=1.5e-6, step=1.5e-6, adaptive=True, event_fraction=0.0)

    def relax(state, y):
        return relax_increment(model, Relaxation(), state, 53, y, 1)
    out = stepping.relax_interval(model, drive, relax, quiet[0].state, quiet[0].drive,
                                  quiet[-1].drive, 1)
    assert (out.substeps, out.relaxations) == (1, 1)
    # 1e-6 of the stress: both end within ftol (1e-6 k_s R) of the same equilibrium
    assert abs(out.shear_stress - quiet[-1].shear_stress) <= 1e-6 * abs(
        quiet[-1].shear_stress)


def _fixed_dev(model, travel, record, fine):
    res = collect(islide(model, Drive(travel=travel, step=record)))
    j = np.rint(res.drive / (A / 100)).astype(int)
    return np.abs(res.shear_stress - fine.shear_stress[j]).max() / np.abs(
        fine.shear_stress).max()


@pytest.mark.parametrize("criterion", ["events", "doubling"])
@pytest.mark.parametrize("theta_deg", [0.0, 5.0])
def test_open_patch_tracks_the_fine_path_with_fewer_relaxations(theta_deg, criterion):
    """6 x 6 over 12 x 12, recorded every a/5 over a, against the fixed a/100 path.

    Measured: dev <= 1e-6 for both criteria and angles, with 26-90 relaxations
    against 101; the fixed a/5 path is 3.7e-2 (5 deg) and 0.19 (0 deg) off.  The
    bound 1e-3 leaves room for the solver tolerance and stays well below the fixed
    a/5 error, which is asserted too (the adaptive steps must matter here).
    """
    model = _open_model(theta_deg, (6, 12))
    kw = (dict(event_fraction=0.0) if criterion == "events" else dict(tol=0.01))
    res, fine, dev = _compare(model, A, A / 5, criterion=criterion, max_substeps=16,
                              **kw)
    assert dev <= 1e-3
    assert _fixed_dev(model, A, A / 5, fine) >= 1e-2
    assert res.relaxations.sum() < len(fine.drive)
    assert res.all_converged and res.substeps.max() <= 16


@pytest.mark.slow
@pytest.mark.parametrize("theta_deg", [0.0, 5.0])
def test_larger_open_patch_events_criterion_tracks_the_fine_path(theta_deg):
    """10 x 10 over 20 x 20 over 2a (bench_stepping measures the same on 14/26 and
    41/57: dev <= 4.6e-3 with event_fraction <= 0.02, finest a/80)."""
    model = _open_model(theta_deg, (10, 20))
    res, fine, dev = _compare(model, 2 * A, A / 5, criterion="events",
                              event_fraction=0.0, max_substeps=16)
    assert dev <= 1e-2
    assert res.relaxations.sum() < len(fine.drive)


def _periodic_model(lam):
    iface = fp.Interface.periodic(A, theta=0.0, lam=lam, radius=5e-6, height=16e-6,
                                  tol=1e-3, max_sites=3000)
    return Model(iface, fp.BendingLaw(h_c=8e-6), fp.Material(thickness=1e-3),
                 mode="fft")


def test_periodic_cell_events_criterion_tracks_the_fine_path():
    """100 + 121 pillars at theta = 0, lambda = 1.1 (1 mm layers), recorded every a/5
    over a: measured dev 9e-8 with 95 relaxations against 101; fixed a/5: 0.11."""
    model = _periodic_model(1.1)
    assert (model.n_top, model.n_bottom) == (100, 121)
    res, fine, dev = _compare(model, A, A / 5, criterion="events", event_fraction=0.0,
                              max_substeps=16)
    assert dev <= 1e-3
    assert _fixed_dev(model, A, A / 5, fine) >= 1e-2
    assert res.relaxations.sum() < len(fine.drive)


@pytest.mark.slow
def test_larger_periodic_cell_events_criterion_tracks_the_fine_path():
    """400 + 441 pillars at theta = 0, lambda = 1.05 over 2a: measured dev 3.8e-7,
    166 relaxations against 201 (benchmarks/bench_stepping.py)."""
    model = _periodic_model(1.05)
    res, fine, dev = _compare(model, 2 * A, A / 5, criterion="events",
                              event_fraction=0.0, max_substeps=16)
    assert dev <= 1e-3
    assert res.relaxations.sum() < len(fine.drive)


def _fake_relax(inc0, model):
    """relax(state, y): the state carries its drive in u; the shear stress is
    1 + 10 (y - y_start)^2, so one step h and two of h/2 differ by 7.5 h^2."""
    calls = []

    def relax(state, y):
        calls.append(y)
        y_start = float(state.u[0, 0])
        u = np.full((model.n_top, 2), y)
        # engaged=None: the fabricated state has no recorded pairs, so the stepper
        # asks stepping.engaged_keys (which the tests replace)
        return dataclasses.replace(inc0, drive=y, shear_stress=1 + 10 * (y - y_start) ** 2,
                                   state=dataclasses.replace(inc0.state, u=u),
                                   engaged=None)
    return relax, calls


def test_doubling_accepts_quiet_steps_and_halves_where_halves_disagree(monkeypatch):
    model = _open_model(5.0, (4, 8))
    inc0 = next(islide(model, Drive(travel=0.0)))
    start = dataclasses.replace(inc0.state, u=np.zeros((model.n_top, 2)))
    drive = Drive(travel=1.0, step=1.0, adaptive=True, criterion="doubling", tol=0.01,
                  max_substeps=64)
    # no event (the engaged set never changes): one step, accepted unchecked
    monkeypatch.setattr(stepping, "engaged_keys",
                        lambda m, s, y, sense: np.array([7], np.int64))
    relax, calls = _fake_relax(inc0, model)
    out = stepping.relax_interval(model, drive, relax, start, 0.0, 1.0, 1)
    assert (out.substeps, out.relaxations, calls) == (1, 1, [1.0])
    # an event in every try: accepted only where 7.5 h^2 <= 0.01 tau (h <= 0.0365),
    # i.e. as two half steps of 1/64 after a check at h = 1/32
    flips = iter(range(100_000))
    monkeypatch.setattr(stepping, "engaged_keys",
                        lambda m, s, y, sense: np.array([next(flips)], np.int64))
    relax, calls = _fake_relax(inc0, model)
    out = stepping.relax_interval(model, drive, relax, start, 0.0, 1.0, 1)
    assert out.substeps == 64 and out.drive == 1.0
    assert out.relaxations == len(calls)
    assert np.all(np.diff([c for c in calls]) != 0)


def _event_relax(inc0, replaced):
    """relax(state, y): every relaxation swaps ``replaced`` of the 10 engaged keys
    for new ones (``2 * replaced`` events), recorded on the increment."""
    calls, fresh = [], iter(range(100, 100_000))

    def relax(state, y):
        calls.append(y)
        keys = np.sort(np.concatenate([state.engaged_now[replaced:],
                                       [next(fresh) for _ in range(replaced)]]))
        st = _KeyedState(state.u, state.v, state.f_top, state.f_bottom,
                         keys.astype(np.int64))
        return dataclasses.replace(inc0, drive=y, state=st, engaged=st.engaged_now)
    return relax, calls


@dataclasses.dataclass(frozen=True)
class _KeyedState:
    """A State stand-in that carries the engaged keys the fake relaxation evolves."""
    u: np.ndarray
    v: np.ndarray
    f_top: np.ndarray
    f_bottom: np.ndarray
    engaged_now: np.ndarray


@pytest.mark.parametrize("replaced, substeps", [(1, 3), (2, 4)])
def test_events_step_doubles_only_after_two_steps_within_half_the_budget(
        monkeypatch, replaced, substeps):
    """The "events" control doubles the step after two accepted sub-steps with at
    most half the event budget (module docstring).  10 engaged pairs and
    event_fraction 0.4 give a budget of 4 events per sub-step: 2 events (one pair
    swapped) are easy, 4 (two swapped) are accepted but not easy.  From level 2 of
    max_substeps = 4: easy sub-steps double after two (1/4, 1/4, then 1/2: 3
    sub-steps); the others never do (4 sub-steps of 1/4)."""
    model = _open_model(5.0, (4, 8))
    inc0 = next(islide(model, Drive(travel=0.0)))
    keys0 = np.arange(10, dtype=np.int64)
    start = _KeyedState(inc0.state.u, inc0.state.v, inc0.state.f_top,
                        inc0.state.f_bottom, keys0)
    monkeypatch.setattr(stepping, "engaged_keys", lambda m, s, y, sense: s.engaged_now)
    drive = Drive(travel=1.0, step=1.0, adaptive=True, criterion="events",
                  event_fraction=0.4, max_substeps=4)
    relax, calls = _event_relax(inc0, replaced)
    out = stepping.relax_interval(model, drive, relax, start, 0.0, 1.0, 1, level=2)
    assert (out.substeps, out.relaxations) == (substeps, substeps)
    want = [0.25, 0.5, 1.0] if substeps == 3 else [0.25, 0.5, 0.75, 1.0]
    np.testing.assert_array_equal(calls, want)      # dyadic grid points: exact
    assert out.drive == 1.0 and out.converged


# ------------------------------------------------------------------ runs and resume
def test_adaptive_run_writes_the_columns_and_resumes_bit_identically(tmp_path,
                                                                      monkeypatch):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    text = TINY_CORE.replace("law = \"beam\"", "law = \"bending\"").replace(
        "step = 0.5e-6", "step = 1e-6\nadaptive = true\nevent_fraction = 0.0\n"
        "max_substeps = 8").replace("travel = 4e-6", "travel = 10e-6") + (
        "[output]\ncheckpoint_every = 3\n")
    case = tmp_path / "case.toml"
    case.write_text(text)
    full, part = tmp_path / "full", tmp_path / "part"
    assert cli.main(["run", str(case), "-o", str(full), "-q"]) == 0
    curve = fio.read_curve(full / "curve.csv")
    assert {"substeps", "relaxations"} <= set(curve)
    assert (curve["relaxations"] >= curve["substeps"]).all()
    assert curve["substeps"].max() > 1      # some interval was bisected
    assert cli.main(["run", str(case), "-o", str(part), "-q", "--max-increments",
                     "5"]) == 0
    ck = fio.read_checkpoint(part)
    assert ck.index == 4
    # the resume sizes its first interval from the checkpointed count
    assert ck.curve["substeps"][-1] == curve["substeps"][4] > 1
    assert cli.main(["run", "--resume", str(part), "-q"]) == 0
    assert (part / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()
    run = fp.load_run(full)
    np.testing.assert_array_equal(run.substeps, curve["substeps"])


def test_fixed_step_curves_have_no_stepping_columns():
    model = _open_model(5.0, (4, 8))
    res = collect(islide(model, Drive(travel=2e-6, step=1e-6)))
    assert res.substeps is None and res.relaxations is None
    inc = next(islide(model, Drive(travel=0.0), Relaxation()))
    assert inc.substeps is None
