"""The project's scalar validators (fftpillar._validate), and that the modules
that check numbers use them (one copy of each rule)."""

import math

import numpy as np
import pytest

from fftpillar import _checks, _validate, config, greens, lattice, laws, material, pillars


@pytest.mark.parametrize("bad", [True, np.bool_(True), None, "1.0", b"1", [1.0, 2.0],
                                 object()])
def test_non_numbers_are_refused_with_the_name_and_the_value(bad):
    for check in (_validate.finite, _validate.positive, _validate.nonnegative):
        with pytest.raises(ValueError, match=r"^spacing: got .*; expected a "):
            check("spacing", bad)


def test_number_rules_and_messages():
    assert _validate.finite("x", np.float32(2.5)) == 2.5
    assert _validate.positive("x", np.array(3e-6)) == 3e-6       # 0-d arrays count
    assert _validate.positive("h", math.inf, allow_inf=True) == math.inf
    assert _validate.nonnegative("k", 0) == 0.0
    with pytest.raises(ValueError, match=r"^h: got inf m; expected a positive finite "
                                         r"number$"):
        _validate.positive("h", math.inf, " m")
    with pytest.raises(ValueError, match="or math.inf"):
        _validate.positive("h", -1.0, allow_inf=True)
    for v in (0.0, -1e-300, math.nan):
        with pytest.raises(ValueError, match="positive"):
            _validate.positive("x", v)
    with pytest.raises(ValueError, match="non-negative"):
        _validate.nonnegative("x", -1e-300)
    with pytest.raises(ValueError, match="finite number"):
        _validate.finite("x", math.nan)
    assert _validate.count("n", np.int64(3)) == 3
    for v in (0, True, 2.0):
        with pytest.raises(ValueError, match="positive integer"):
            _validate.count("n", v)
    # Poisson's ratio: (-1, 0.5], both ends checked
    assert _validate.poisson(0.5) == 0.5 and _validate.poisson(-0.999) == -0.999
    for v in (-1.0, 0.5000001, math.nan, True):
        with pytest.raises(ValueError, match=r"^poisson: .*expected a number in "
                                             r"\(-1, 0\.5\]"):
            _validate.poisson(v)
    np.testing.assert_array_equal(_validate.finite_array("c", [1, 2]), [1.0, 2.0])
    with pytest.raises(ValueError, match="finite values"):
        _validate.finite_array("c", [1.0, math.inf])


def test_the_modules_use_the_one_copy():
    # issue 16: the number checks were written in about nine places
    assert _checks.check_positive is _validate.positive
    assert _checks.check_count is _validate.count
    assert greens.check_poisson is _validate.poisson
    assert greens._check_positive is _validate.positive
    assert lattice._check_positive is _validate.positive
    assert lattice._check_finite is _validate.finite_array
    assert (laws._finite, laws._positive, laws._nonnegative) == (
        _validate.finite, _validate.positive, _validate.nonnegative)
    assert pillars._poisson is _validate.poisson   # Pillars moved to pillars.py
    assert config._is_number is _validate.is_real and config._is_int is _validate.is_int
    assert material.is_real is _validate.is_real
    # and through the public entry points: a bool is not a length or a modulus
    with pytest.raises(ValueError, match="^spacing: got True"):
        lattice.Layer.patch((2, 2), True)
    with pytest.raises(ValueError, match="^radius: got True"):
        laws.Pillars(radius=True, height=1e-5, shear_modulus=1e6, poisson=0.5)
    with pytest.raises(ValueError, match=r"^poisson: got 0\.6; expected a number in"):
        laws.Pillars(radius=5e-6, height=1e-5, shear_modulus=1e6, poisson=0.6)
    with pytest.raises(ValueError, match="^shear_modulus: got True"):
        greens.cerruti(np.array([[1e-5, 0.0]]), True, 0.5)
