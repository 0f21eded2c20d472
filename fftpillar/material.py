"""The substrate material and the compliances both substrate operators are built from.

Below :mod:`fftpillar.substrate` (the dense operator and the registry) and
:mod:`fftpillar.fftsubstrate` (the FFT operators): both take :class:`Material`,
the self compliance of a pillar base (:func:`self_compliance`) and the point
compliance between two distinct bases (:func:`pair_compliance`, or its
component form on integer lattice vectors, :func:`lattice_pair_components`) from
here, so that neither operator imports the other.  The formulas themselves are in
:mod:`fftpillar.greens`.

Units: SI throughout; compliances in m/N, separations in m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import greens
from ._validate import is_real

__all__ = ["Material", "self_compliance", "pair_compliance", "lattice_pair_components"]

# Lattice vectors whose point kernel is formed at once in
# :func:`lattice_pair_components` (bounds the temporaries to ~ 200 bytes x this).
_CHUNK = 1 << 20


@dataclass(frozen=True)
class Material:
    """Elastic substrate (and pillar) material.

    Parameters
    ----------
    shear_modulus : float
        Shear modulus G, Pa (PDMS: 0.67e6).
    poisson : float
        Poisson's ratio nu, in (-1, 0.5] (PDMS: 0.5, incompressible).
    thickness : float
        Substrate thickness h, m, bonded to a rigid backing; ``math.inf`` for an
        elastic half-space (the paper's dense model).
    """

    shear_modulus: float = 0.67e6  # Pa
    poisson: float = 0.5  # -
    thickness: float = math.inf  # m

    def __post_init__(self):
        for name in ("shear_modulus", "poisson", "thickness"):
            value = getattr(self, name)
            if not is_real(value):
                raise ValueError(f"{name}: got {value!r}; expected a number")
            object.__setattr__(self, name, float(value))  # numpy scalars: plain floats
        for name in ("shear_modulus", "poisson"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name}: got {value!r}; expected a finite number")
        if not self.shear_modulus > 0:
            raise ValueError(f"shear_modulus: got {self.shear_modulus!r} Pa; "
                             "expected a positive modulus")
        greens.check_poisson(self.poisson)
        t = self.thickness
        if not isinstance(t, (int, float)) or math.isnan(t) or not t > 0:
            raise ValueError(f"thickness: got {t!r} m; expected a positive thickness "
                             "or math.inf for a half-space")

    @property
    def half_space(self) -> bool:
        """True for an infinitely thick substrate."""
        return math.isinf(self.thickness)


def self_compliance(material: Material, radius: float) -> float:
    """Self compliance of one pillar base, m/N.

    The rigid-punch value :func:`greens.punch_self_compliance`, plus the layer
    correction :func:`greens.layer_origin_difference` on a finite thickness.
    """
    c = greens.punch_self_compliance(radius, material.shear_modulus, material.poisson)
    if not material.half_space:
        c += greens.layer_origin_difference(material.thickness, material.shear_modulus,
                                            material.poisson)
    return c


def pair_compliance(r, material: Material) -> np.ndarray:
    """Compliance tensor between two distinct bases at separations r (..., 2), m.

    Returns shape (..., 2, 2), m/N: :func:`greens.cerruti` on a half-space,
    :func:`greens.layer_real_space` on a finite thickness.
    """
    if material.half_space:
        return greens.cerruti(r, material.shear_modulus, material.poisson)
    return greens.layer_real_space(r, material.thickness, material.shear_modulus,
                                   material.poisson)


def lattice_pair_components(n, spacing: float, material: Material):
    """``C(a n)`` in the lattice frame for integer vectors ``n != 0``, as components.

    The same kernel as :func:`pair_compliance` at ``r = a n``, in the form the FFT
    kernels are built from, vectorised in chunks.  Half-space:
    :func:`greens.cerruti_components`; finite thickness: ``C = A(r) I + B(r) rh
    rh^T`` with A and B from :func:`greens.layer_real_space` at each distinct radius
    (one Hankel quadrature per distinct ``|n|^2``).

    Parameters
    ----------
    n : array_like of int, shape (P, 2)
        Non-zero lattice vectors.
    spacing : float
        Lattice spacing a, m.
    material : Material

    Returns
    -------
    tuple of ndarray
        ``(xx, xy, yy)``, each shape (P,), m/N.
    """
    g, nu, h = material.shear_modulus, material.poisson, material.thickness
    n = np.asarray(n, dtype=np.int64)
    if material.half_space:
        out = np.empty((3, n.shape[0]))
        for s in range(0, n.shape[0], _CHUNK):
            sl = slice(s, s + _CHUNK)
            out[:, sl] = greens.cerruti_components(spacing * n[sl].astype(float), g, nu)
        return out[0], out[1], out[2]
    key = n[:, 0] ** 2 + n[:, 1] ** 2
    uniq, inverse = np.unique(key, return_inverse=True)
    rho = spacing * np.sqrt(uniq.astype(float))
    ab = np.empty((uniq.size, 2))
    for s in range(0, uniq.size, _CHUNK // 8):
        sl = slice(s, s + _CHUNK // 8)
        r = np.stack([rho[sl], np.zeros_like(rho[sl])], axis=-1)
        c = greens.layer_real_space(r, h, g, nu)           # along x: xx = A + B, yy = A
        ab[sl, 0] = c[:, 1, 1]
        ab[sl, 1] = c[:, 0, 0] - c[:, 1, 1]
    A = ab[inverse, 0]
    B = ab[inverse, 1] / key            # B / |n|^2; times n_a n_b gives B rh_a rh_b
    nx = n[:, 0].astype(float)
    ny = n[:, 1].astype(float)
    return A + B * nx * nx, B * nx * ny, A + B * ny * ny
