"""Why the fused compliance update is periodic-only (fftpillar.model docstring).

The update replaces the transform of a compliance-form Euler move by the identity
``C (F - k P F) = P F``, exact when ``P = [C^-1 + k I]^-1``.  On periodic cells
``precondition`` is that inverse (``precondition_inverts``), and the identity
holds to the transforms' rounding; on open patches it is the periodic formula
on the padded embedding restricted to the sites, and the identity fails by far
more than rounding, so an update there would change the iterates.  Seeded random
forces.
"""

import math

import numpy as np
import pytest

import fftpillar as fp
from fftpillar.model import Model

A, R, HP = 20e-6, 5e-6, 16e-6          # m


def _model(kind):
    material = fp.Material(shear_modulus=0.67e6, poisson=0.5, thickness=1e-3)
    if kind == "periodic":
        iface = fp.Interface.periodic(A, radius=R, height=HP, theta=math.radians(5),
                                      lam=1.006, tol=1e-3, max_sites=3000)
    else:
        iface = fp.Interface.open((9, 11), (13, 15), A, radius=R, height=HP,
                                  theta=math.radians(5), lam=1.006)
    return Model(iface, fp.BendingLaw(h_c=8e-6), material, mode="fft")


@pytest.mark.parametrize("kind", ["periodic", "open"])
def test_displacement_of_the_weighted_direction(kind):
    sub = _model(kind).top_substrate
    rng = np.random.default_rng(2)
    F = rng.standard_normal((sub.n_sites, 2)) * 1e-6          # N
    k = 0.3                                                      # N/m, k_bar scale
    pf = sub.precondition(F, k)
    cg = sub.displacement(F - k * pf)
    gap = np.abs(cg - pf).max() / np.abs(pf).max()
    if kind == "periodic":
        assert sub.precondition_inverts
        # the transforms' rounding (measured 6.5e-16); 1e-12 is ~1e4 u
        # (u = 1.1e-16), far above the few u log2(N) of two transform pairs
        assert gap <= 1e-12
    else:
        assert not sub.precondition_inverts
        # the restriction to the sites breaks the identity (measured 8.7e-3 of
        # |P F| here, 9e-4 to 5e-2 for k = 0.03 to 3 N/m); 1e-6 is 1e10 u, so
        # the gap is no rounding
        assert gap > 1e-6
