"""Elastic kernels of the substrate: point kernels, self terms, layer kernels.

Conventions
-----------
SI units throughout: lengths in m, forces in N, moduli in Pa, compliances in m/N.
A compliance tensor ``C`` maps a tangential surface force ``f`` (N) applied at the
origin to the in-plane surface displacement ``u = C @ f`` (m).  Tensors are returned
with the 2x2 axes last, i.e. shape ``(..., 2, 2)``.

Fourier convention (used by the layer and lattice kernels):
``f_hat(q) = integral f(r) exp(-i q.r) d^2 r``.

References
----------
K. L. Johnson, *Contact Mechanics*, CUP 1985, section 3.2 (Cerruti) and 3.7
(tangential loading of a rigid circular punch); R. D. Mindlin, J. Appl. Mech. 16 (1949).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["cerruti", "punch_self_compliance"]


def cerruti(r, shear_modulus: float, poisson: float) -> np.ndarray:
    """Cerruti surface compliance of a half-space for a tangential point force.

    ``C_ab(r) = [(1 - nu) delta_ab / |r| + nu r_a r_b / |r|^3] / (2 pi G)``.

    Parameters
    ----------
    r : array_like, shape (..., 2)
        Separation vectors from the loaded point to the observation point, m.
        Must be non-zero (the kernel is singular at the origin; use
        :func:`punch_self_compliance` for the self term).
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu.

    Returns
    -------
    ndarray, shape (..., 2, 2)
        Compliance tensor, m/N.  Symmetric; isotropic in the sense
        ``C(Q r) = Q C(r) Q^T`` for rotations ``Q``.
    """
    r = np.asarray(r, dtype=float)
    rr = np.sqrt(np.einsum("...a,...a->...", r, r))
    if np.any(rr == 0.0):
        raise ValueError("r: the Cerruti kernel is singular at r = 0; "
                         "expected non-zero separation vectors")
    inv = 1.0 / rr
    out = np.einsum("...a,...b->...ab", r, r) * (poisson * inv**3)[..., None, None]
    diag = (1.0 - poisson) * inv
    out[..., 0, 0] += diag
    out[..., 1, 1] += diag
    return out / (2.0 * math.pi * shear_modulus)


def punch_self_compliance(radius: float, shear_modulus: float, poisson: float) -> float:
    """Self compliance of a pillar base: rigid circular punch under tangential load.

    ``c_self = (2 - nu) / (8 G R)``, so that the paper's substrate self stiffness is
    ``k_sii = 8 G R / (2 - nu)`` (17.9 N/m for G = 0.67 MPa, nu = 0.5, R = 5 um).

    Parameters
    ----------
    radius : float
        Pillar (punch) radius R, m.
    shear_modulus : float
        Shear modulus G, Pa.
    poisson : float
        Poisson's ratio nu.

    Returns
    -------
    float
        Compliance, m/N (isotropic: the self tensor is ``c_self * I``).
    """
    return (2.0 - poisson) / (8.0 * shear_modulus * radius)
