"""Pair search, pair law and assembly on a patch against an all-pairs brute force.

Replaces ``test_forces_on_a_patch_balance`` (which compared sum(F_top) with
-sum(F_bot), true by construction of the assembly): here every pillar's total pair
force is compared with an independent computation: all top-bottom separations
(a Python double loop, no lattice indexing), each pair within 2R evaluated alone
by the law, and the forces accumulated pillar by pillar in Python.
"""

import math

import numpy as np

from fftpillar.contact import BeamLaw, Pillars, assemble, find_pairs, pair_forces
from fftpillar.lattice import Layer

R = 5e-6
A = 4 * R
PILLARS = Pillars(radius=R, height=16e-6, shear_modulus=0.67e6, poisson=0.5)
BEAM = BeamLaw(h_c=8e-6, mu=0.3)


def test_forces_on_a_patch_equal_an_all_pairs_brute_force():
    bottom = Layer.patch((15, 15), A)
    top = Layer.patch((8, 8), 1.006 * A, math.radians(15), center=(A / 2, A / 2))
    rng = np.random.default_rng(3)
    # random base displacements up to R / 4 (seeded), so the pairs are not all alike
    x_top = top.positions + rng.uniform(-R / 4, R / 4, (top.n_sites, 2))
    x_bot = bottom.positions + rng.uniform(-R / 4, R / 4, (bottom.n_sites, 2))
    i, j, rel = find_pairs(x_top, x_bot, bottom, 2 * R)
    pf = pair_forces(BEAM, rel, PILLARS)
    F_top, F_bot = assemble(i, j, pf.force, top.n_sites, bottom.n_sites)

    ref_top = [[0.0, 0.0] for _ in range(top.n_sites)]
    ref_bot = [[0.0, 0.0] for _ in range(bottom.n_sites)]
    n_pairs = 0
    for a in range(top.n_sites):
        for b in range(bottom.n_sites):
            d = x_top[a] - x_bot[b]
            if math.hypot(*d) > 2 * R:
                continue
            n_pairs += 1
            one = pair_forces(BEAM, d[None, :], PILLARS)
            fx, fy = one.force[0]
            ref_top[a][0] += fx
            ref_top[a][1] += fy
            ref_bot[b][0] -= fx
            ref_bot[b][1] -= fy
    assert n_pairs == i.size
    assert (np.abs(pf.force).max(axis=1) > 0).sum() > 5      # pairs that push
    scale = np.abs(pf.force).max()
    # sums of at most a few pair forces each, in another order: rounding ~1e-15 scale
    np.testing.assert_allclose(F_top, ref_top, rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(F_bot, ref_bot, rtol=0, atol=1e-13 * scale)
