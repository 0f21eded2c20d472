"""Tests of fftpillar._pairloops: the compiled contact passes of the residual.

Every pass is compared with its numpy reference bit for bit (``view(np.int64)``
equality, so signed zeros and NaN payloads count too): the compiled loops claim the
same float64 operations in the same order, so any difference is a bug, not
rounding.  Random data are seeded.
"""

import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import _pairloops, contact
from fftpillar.model import Model, _max_norm, _minimum_image_function, _separations_function

A = 20e-6  # m
R = 5e-6  # m
HP = 16e-6  # m


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


def _layers():
    periodic = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5),
                                     lam=1.006, tol=1e-3, max_sites=20_000)
    open_ = fp.Interface.open((7, 9), (11, 13), A, radius=R, height=HP,
                              theta=math.radians(5), lam=1.006)
    return {"periodic": periodic, "open": open_}


@pytest.mark.parametrize("kind", ["periodic", "open"])
def test_separations_bit_identical_to_numpy_wrap(kind):
    iface = _layers()[kind]
    rng = np.random.default_rng(1)
    n, m = iface.top.n_sites, iface.bottom.n_sites
    # positions spread over several cells, so that the wrap really shifts
    span = 3 * A * math.sqrt(m)
    x_top = iface.top.positions + rng.uniform(-span, span, (n, 2))
    x_bot = iface.bottom.positions + rng.uniform(-span, span, (m, 2))
    p = 5000
    i = rng.integers(0, n, p).astype(np.int64)
    j = rng.integers(0, m, p).astype(np.int64)
    got = _separations_function(iface.bottom)(x_top, x_bot, i, j)
    want = _minimum_image_function(iface.bottom)(x_top[i] - x_bot[j])
    np.testing.assert_array_equal(_bits(got), _bits(want))
    if kind == "periodic":   # and it is the minimum image (the layer's own routine)
        np.testing.assert_allclose(got, iface.bottom.minimum_image(x_top[i] - x_bot[j]),
                                   rtol=0, atol=1e-9 * A)


def test_separations_of_no_pairs():
    iface = _layers()["periodic"]
    e = np.empty(0, np.int64)
    out = _separations_function(iface.bottom)(iface.top.positions,
                                              iface.bottom.positions, e, e)
    assert out.shape == (0, 2)


@pytest.mark.parametrize("p", [0, 1, 3000])
def test_residual_bit_identical_to_assemble(p):
    rng = np.random.default_rng(p)
    n_top, n_bot = 400, 350
    # repeated pillars (several pairs per pillar) in a random order; some zero
    # forces, to check the signs of zero sums
    i = rng.integers(0, n_top, p).astype(np.int64)
    j = rng.integers(0, n_bot, p).astype(np.int64)
    force = rng.standard_normal((p, 2)) * 1e-4
    force[::7] = 0.0
    restoring = rng.standard_normal((n_top + n_bot, 2)) * 1e-4
    restoring[::5] = 0.0
    f_top, f_bot = contact.assemble(i, j, force, n_top, n_bot)
    want = np.concatenate([f_top, f_bot], axis=0) - restoring
    got = _pairloops.residual(i, j, force, restoring, n_top)
    np.testing.assert_array_equal(_bits(got), _bits(want))
    # Newton's third law: the pair forces cancel in total (to rounding)
    total = got.sum(axis=0) + restoring.sum(axis=0)
    assert np.all(np.abs(total) <= 1e-12 * max(1e-4, np.abs(force).sum()))


def test_residual_takes_strided_inputs():
    rng = np.random.default_rng(3)
    i = rng.integers(0, 10, 50).astype(np.int64)
    j = rng.integers(0, 12, 50).astype(np.int64)
    big = rng.standard_normal((50, 4))
    force = big[:, ::2]                      # non-contiguous (P, 2) view
    restoring = np.asfortranarray(rng.standard_normal((22, 2)))
    f_top, f_bot = contact.assemble(i, j, force, 10, 12)
    want = np.concatenate([f_top, f_bot], axis=0) - restoring
    np.testing.assert_array_equal(_bits(_pairloops.residual(i, j, force, restoring, 10)),
                                  _bits(want))


@pytest.mark.parametrize("n, m", [(0, 5), (6, 0), (300, 200)])
def test_max_moved_bit_identical_to_max_norm(n, m):
    rng = np.random.default_rng(n + m)
    xt, rt = rng.standard_normal((n, 2)), rng.standard_normal((n, 2))
    xb, rb = rng.standard_normal((m, 2)), rng.standard_normal((m, 2))
    want = max(_max_norm(xt - rt), _max_norm(xb - rb))
    got = _pairloops.max_moved(xt, rt, xb, rb)
    assert _bits(np.array([got]))[0] == _bits(np.array([want]))[0]


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("form", ["compliance", "stiffness"])
def test_force_function_bit_identical_to_the_numpy_path(periodic, form):
    # The residual of force_function (compiled passes) against the same steps
    # written with the numpy references it replaced: wrap, law, assemble.
    iface = _layers()["periodic" if periodic else "open"]
    law = fp.BeamLaw(h_c=8e-6)
    if periodic:
        model = Model(iface, law, fp.Material(shear_modulus=0.67e6, poisson=0.5,
                                              thickness=1e-3), mode="fft")
    else:
        model = Model(iface, law, fp.Material(shear_modulus=0.67e6, poisson=0.5))
    y = 3e-6
    ff = model.force_function(y, form=form, skin=0.0)
    wrap = _minimum_image_function(iface.bottom)
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = rng.standard_normal((model.n_top + model.n_bottom, 2)) * 0.05 * R
        if form == "compliance":
            x = model.stiffness(x)
            uv, restoring = model.compliance(x), x
        else:
            uv, restoring = x, model.stiffness(x)
        x_top = model._x_top + y * iface.direction + uv[: model.n_top]
        x_bot = model._x_bottom + uv[model.n_top:]
        i, j, _ = contact.find_pairs(x_top, x_bot, iface.bottom, model.cutoff)
        rel = wrap(x_top[i] - x_bot[j])
        pairs = contact.pair_forces(law, rel, model.pillars, direction=iface.direction)
        f_top, f_bot = contact.assemble(i, j, pairs.force, model.n_top, model.n_bottom)
        want = np.concatenate([f_top, f_bot], axis=0) - restoring
        got = ff(x)
        assert i.size > 0
        np.testing.assert_array_equal(_bits(got), _bits(want))
