"""The pillars of both arrays: their geometry and material (a leaf module).

SI units: lengths in m, moduli in Pa.  :class:`Pillars` is read by the pair laws
(:mod:`fftpillar.laws`) and the single-pair mechanics (:mod:`fftpillar.pairmech`);
it is re-exported by :mod:`fftpillar.laws` and :mod:`fftpillar.contact`.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._validate import poisson as _poisson
from ._validate import positive as _positive

__all__ = ["Pillars", "H_C_MIN_FRACTION", "check_h_c"]

#: The smallest height of contact a pair law offers load control by default, as a
#: fraction of h_p (:meth:`fftpillar.laws.PairLaw.h_c_range`) [choice].
H_C_MIN_FRACTION = 0.05


@dataclass(frozen=True)
class Pillars:
    """Geometry and material of the pillars (both arrays are taken identical).

    Parameters
    ----------
    radius : float
        Pillar radius R, m (micro-scale default of the paper: 5e-6).
    height : float
        Pillar height h_p, m (paper: 16e-6).
    shear_modulus : float
        Shear modulus G of the pillar material (PDMS), Pa (paper: 0.67e6).
    poisson : float
        Poisson's ratio nu, in (-1, 0.5] (paper: 0.5).
    """

    radius: float          # R, m
    height: float          # h_p, m
    shear_modulus: float   # G, Pa
    poisson: float         # nu, dimensionless, (-1, 0.5]

    def __post_init__(self):
        for name in ("radius", "height", "shear_modulus"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        object.__setattr__(self, "poisson", _poisson(self.poisson))


def check_h_c(h_c: float, pillars) -> float:
    """``h_c`` (m) of a pair law checked against its ``pillars``: these must be
    :class:`Pillars` and ``0 < h_c <= h_p``.  Returns ``h_c``."""
    if not isinstance(pillars, Pillars):
        raise ValueError(f"pillars: got {type(pillars).__name__}; expected Pillars")
    if not 0 < h_c <= pillars.height:
        raise ValueError(f"h_c: got {h_c!r} m; expected a value in (0, h_p] = "
                         f"(0, {pillars.height!r}] m")
    return h_c
