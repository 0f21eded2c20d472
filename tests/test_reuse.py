"""One pair search per increment: the Verlet list of fftpillar.model.Candidates is
shared by the k_bar estimate, the solver's force function and the observables.

The reused pairs must be those of a new search, bit for bit (pairs, separations,
forces), wherever the list covers the state, and a state it does not cover must be
searched again.  Random data are seeded.
"""

import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import contact, sliding
from fftpillar.model import Candidates, Model

A = 20e-6  # m
R = 5e-6  # m
HP = 16e-6  # m


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


def _models():
    periodic = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5),
                                     lam=1.006, tol=1e-3, max_sites=3000)
    open_ = fp.Interface.open((7, 9), (11, 13), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    law = fp.BendingLaw(h_c=8e-6)
    return {"periodic": Model(periodic, law, fp.Material(thickness=1e-3), mode="fft"),
            "open": Model(open_, law, fp.Material())}


def _same_contact(a, b):
    assert np.array_equal(a.i, b.i) and np.array_equal(a.j, b.j)
    assert np.array_equal(_bits(a.rel), _bits(b.rel))
    assert np.array_equal(_bits(a.force_top), _bits(b.force_top))
    assert np.array_equal(_bits(a.force_bottom), _bits(b.force_bottom))
    assert np.array_equal(a.pairs.active, b.pairs.active)


@pytest.mark.parametrize("kind", ["periodic", "open"])
def test_contact_from_a_covering_list_is_the_searched_contact(kind, monkeypatch):
    model = _models()[kind]
    rng = np.random.default_rng(2)
    u = rng.uniform(-0.1, 0.1, (model.n_top, 2)) * A
    v = rng.uniform(-0.1, 0.1, (model.n_bottom, 2)) * A
    y, skin = 0.3 * A, 0.2 * R
    cands = model.candidates(u, v, y, skin=skin)
    assert isinstance(cands, Candidates) and cands.i.size > 0
    # moved by up to (just under) skin / 2: covered, the pairs of a new search
    step = rng.standard_normal((model.n_top, 2))
    step *= 0.499 * skin / np.hypot(step[:, 0], step[:, 1]).max()
    searched = []
    real = contact.find_pairs
    monkeypatch.setattr(contact, "find_pairs", lambda *a, **k: (
        k.get("candidates") is None and searched.append(1)) or real(*a, **k))
    for du in (np.zeros_like(u), step):
        want = model.contact(u + du, v, y, sense=1)
        got = model.contact(u + du, v, y, sense=1, candidates=cands)
        _same_contact(got, want)
        assert (model.mean_pair_stiffness(u + du, v, y, candidates=cands)
                == model.mean_pair_stiffness(u + du, v, y))
    assert len(searched) == 4                 # only the reference calls searched
    # one base moved by more than skin / 2: not covered, searched again
    far = u.copy()
    far[0] += (0.6 * skin, 0.0)
    assert not cands.covers(model._x_top + y * model.interface.direction + far,
                            model._x_bottom + v)
    searched.clear()
    _same_contact(model.contact(far, v, y, candidates=cands), model.contact(far, v, y))
    assert len(searched) == 2


@pytest.mark.parametrize("kind", ["periodic", "open"])
def test_force_function_started_from_a_list_is_bit_identical(kind):
    model = _models()[kind]
    rng = np.random.default_rng(3)
    n = model.n_top + model.n_bottom
    x0 = rng.uniform(-1, 1, (n, 2)) * 1e-7 * (1 if kind == "open" else 0.3)
    uv0 = model.compliance(x0)
    u, v = model.split(uv0)
    y = 0.2 * A
    steps = [x0 + k * 1e-9 * rng.standard_normal((n, 2)) for k in range(4)]
    plain = model.force_function(y)
    primed = model.force_function(y, candidates=model.candidates(u, v, y))
    for x in steps:
        assert np.array_equal(_bits(plain(x)), _bits(primed(x)))
    assert primed.stats["builds"] == plain.stats["builds"]
    c = primed.candidates()
    assert np.array_equal(c.i, plain.candidates().i)
    with pytest.raises(ValueError, match="skin"):
        model.force_function(y, skin=0.1 * R, candidates=model.candidates(u, v, y))


def test_a_slide_searches_once_per_increment_and_matches_fresh_searches(monkeypatch):
    # the default solver of the bending law on a periodic cell (k_bar, fused
    # updates): the curve equals one where every consumer searches afresh
    model = _models()["periodic"]
    drive = sliding.Drive(travel=3 * A / 100, step=A / 100)
    reused = sliding.collect(sliding.islide(model, drive))
    real_contact = Model.contact
    monkeypatch.setattr(Model, "contact", lambda self, u, v, y, sense=1, candidates=None:
                        real_contact(self, u, v, y, sense=sense))
    monkeypatch.setattr(Model, "candidates", lambda self, *a, **k: None)
    fresh = sliding.collect(sliding.islide(model, drive))
    for name in ("shear_stress", "normal_stress", "residual", "n_contacts", "iterations"):
        assert np.array_equal(getattr(reused, name), getattr(fresh, name)), name
    assert np.array_equal(_bits(reused.final.u), _bits(fresh.final.u))
