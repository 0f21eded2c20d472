"""Tests of fftpillar.fe, the finite-element reference of one pillar on a block.

The solver tests skip when scikit-fem (the optional ``fe`` extra) is absent; the
install message, the closed-form rod terms and the input checks run without it.
"""

import builtins
import importlib
import math

import numpy as np
import pytest

from fftpillar import fe      # importable without scikit-fem (see the first test)
from fftpillar.pillars import Pillars

try:
    import skfem  # noqa: F401
except ImportError:               # the optional extra is absent
    skfem = None
needs_skfem = pytest.mark.skipif(skfem is None, reason='needs the optional extra: '
                                 'pip install "fftpillar[fe]"')

PIL = Pillars(radius=5e-6, height=16e-6, shear_modulus=0.67e6, poisson=0.5)


def test_missing_package_raises_import_error_with_install_line(monkeypatch):
    real = builtins.__import__

    def no_skfem(name, *args, **kw):
        if name == "skfem" or name.startswith("skfem."):
            raise ImportError("No module named 'skfem'")
        return real(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_skfem)
    importlib.reload(fe)          # the module itself imports without scikit-fem
    with pytest.raises(ImportError, match=r'pip install "fftpillar\[fe\]"'):
        fe.uniaxial_bar(0.1)


@needs_skfem
def test_uniaxial_linear_patch():
    # A homogeneous strain is represented exactly by the isoparametric Q2 mesh (the
    # curved O-grid included), so the solution is exact to round-off: 1e-10.
    T = 0.3
    axial, (lat, spread) = fe.uniaxial_bar(T, refinement=1)
    assert axial == pytest.approx(1 + T / 3, abs=1e-10)     # E = 3G, nu = 1/2
    assert lat == pytest.approx(1 - T / 6, abs=1e-10)
    assert spread < 1e-10


@needs_skfem
def test_uniaxial_neo_hookean_closed_form():
    # Incompressible neo-Hookean uniaxial dead load: lambda - lambda^-2 = T.  Exact on
    # the mesh (homogeneous); Newton converged to 1e-10 of the load: tolerance 1e-9.
    from scipy.optimize import brentq
    T = 1.0
    lam = brentq(lambda x: x - x**-2 - T, 1.0, 3.0, xtol=1e-14)
    axial, (lat, spread) = fe.uniaxial_bar(T, refinement=1, model="neo-hookean",
                                           steps=4)
    assert axial == pytest.approx(lam, abs=1e-9)
    assert lat == pytest.approx(lam**-0.5, abs=1e-9)
    assert spread < 1e-9


def test_rod_compliance_terms():
    # The closed-form terms, written out independently here.
    ell, R, G, nu = 12e-6, 5e-6, 0.67e6, 0.5
    E = 2 * G * (1 + nu)
    c = fe.rod_compliance(ell, PIL)
    assert c["bending"] == pytest.approx(ell**3 / (3 * E * math.pi * R**4 / 4), rel=1e-14)
    assert c["shear"] == pytest.approx(ell / (0.9 * G * math.pi * R**2), rel=1e-14)
    assert c["rotation"] == pytest.approx(3 * 0.5 * ell**2 / (8 * G * R**3), rel=1e-14)
    assert c["self"] == pytest.approx(1.5 / (8 * G * R), rel=1e-14)


@pytest.fixture(scope="module")
def coarse():
    """Linear solutions at F = +-1 uN, h_c = 8 um, on the coarsest mesh."""
    plus = fe.pillar_on_block(PIL, 8e-6, 1e-6, refinement=1)
    minus = fe.pillar_on_block(PIL, 8e-6, -1e-6, refinement=1)
    return plus, minus


@needs_skfem
def test_load_reversal_symmetry(coarse):
    # Linear: the mirror x -> -x maps the +F solution onto the -F one; exact up to
    # the solver's round-off (1e-9 relative).
    plus, minus = coarse
    assert minus.deflection == pytest.approx(-plus.deflection, rel=1e-9)
    assert minus.base_rotation == pytest.approx(-plus.base_rotation, rel=1e-9)
    assert minus.base_translation == pytest.approx(-plus.base_translation, rel=1e-9)
    # no axial displacement of the load point to first order (odd in F, even by
    # symmetry): below 1e-9 of the deflection
    assert abs(plus.shortening) < 1e-9 * abs(plus.deflection)


@needs_skfem
def test_small_load_compliance_against_rod_formula(coarse):
    # Study 14 (validation/results/study_14.json) measured the pillar compliance
    # (load point minus base translation): refinement 2 lies 4.3-5.3 % below the
    # rod formula, refinement 1 (here) 0.3-0.5 % lower still, 4.6-5.8 % below it
    # (block 10 R, free sides).  So the coarse mesh must lie within 8 % of the
    # formula (a 2 % margin over the measured value); the FE base rotation per moment within 10 % of the
    # half-space punch value 3(1 - nu)/(8 G R^3) (finite clamped block, flexible
    # base; study 14: +3.4..4.5 % at refinement 2, 1.4 % less at refinement 1).
    plus, _ = coarse
    rc = fe.rod_compliance(plus.lever_arm, PIL)
    pillar = (plus.deflection - plus.base_translation) / plus.load
    assert pillar == pytest.approx(rc["total"], rel=0.08)
    rot = plus.base_rotation / (plus.load * plus.lever_arm)
    assert rot == pytest.approx(rc["rotation_per_moment"], rel=0.10)
    assert plus.dofs > 0 and plus.n_elements > 0 and plus.seconds > 0


def test_bad_input():
    with pytest.raises(ValueError, match="model"):
        fe.pillar_on_block(PIL, 8e-6, 1e-6, model="hooke")
    with pytest.raises(ValueError, match="h_c"):
        fe.pillar_on_block(PIL, -1.0, 1e-6)
    with pytest.raises(ValueError, match="poisson"):
        fe.pillar_on_block(Pillars(5e-6, 16e-6, 0.67e6, 0.45), 8e-6, 1e-6)
    with pytest.raises(ValueError, match="lateral"):
        fe.pillar_on_block(PIL, 8e-6, 1e-6, lateral="sliding")
    with pytest.raises(ValueError, match="block_radius"):
        fe.pillar_on_block(PIL, 8e-6, 1e-6, block_radius=6e-6)


@needs_skfem
def test_neo_hookean_small_load_matches_linear():
    # At F = 1e-3 of the load that bends w ~ l, the neo-Hookean path is linear up to
    # O(F^2) (the deflection is odd in F; study 14: 9 % at w/l = 0.55, so ~3e-7
    # here): deflections agree to 1e-5 relative.  At
    # this load the residual reaches its round-off floor above 1e-10 of the load, so
    # Newton must stop on its vanishing correction instead (it raised before).
    lin = fe.pillar_on_block(PIL, 8e-6, 1e-8, refinement=1)
    nh = fe.pillar_on_block(PIL, 8e-6, 1e-8, refinement=1, model="neo-hookean",
                            steps=1)
    assert nh.deflection == pytest.approx(lin.deflection, rel=1e-5)
    assert np.all(nh.newton_iterations <= 4)
