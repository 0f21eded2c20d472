"""The single-pair table: in-plane and normal force of one pillar pair along its path.

A :class:`PairTable` is what a tabulated pair law reads in a slide: for one height
of contact h_c, on a grid of lateral offsets ``|dx|`` and of the engagement fraction
``t = delta_y / delta_rel(|dx|)``, the in-plane force that resists the sliding, the
normal (vertical) force of the same equilibrium and the contact state, with the
release ``delta_rel`` where the contact slides off a tip.  It is produced by the
single-pair mechanics solver (:mod:`fftpillar.pairmech`) or from data, and holds
nothing but arrays and a JSON-able record of the parameters that made it.

Conventions
-----------
SI units: m, N.  ``delta_y = s dy + sqrt(4R^2 - dx^2)`` (0 at incipient contact) as
in :mod:`fftpillar.laws`.  ``force[k, m] >= 0`` is the magnitude P of the in-plane
force on the top pillar, which acts along ``-s e_s`` (it resists the sliding);
``normal[k, m]`` is the vertical force, positive where it pushes the two arrays
apart.  A pair with offset ``|dx| = offsets[k]`` is engaged while
``0 <= delta_y < release[k]``; ``release[k] = 0`` means the pair never engages.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validate import positive

__all__ = ["PairTable"]


def _grid(name, value, *, shape=None):
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: got {value!r}; expected a numeric array") from None
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: got shape {arr.shape}; expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got non-finite entries; expected finite values")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class PairTable:
    """Force, normal force and contact state of one pillar pair, tabulated.

    Parameters
    ----------
    h_c : float
        Height of contact, m.
    radius : float
        Pillar radius R, m (the offsets lie in ``[0, 2R]``).
    offsets : array_like, shape (K,)
        Lateral offsets ``|dx|``, m, strictly increasing from 0, at most 2R; K >= 2.
    fractions : array_like, shape (M,)
        Engagement fractions ``t = delta_y / release``, strictly increasing from 0
        to 1; M >= 2.
    release : array_like, shape (K,)
        ``delta_rel`` at each offset, m, in ``[0, 2 sqrt(4R^2 - dx^2)]``.
    force : array_like, shape (K, M)
        In-plane force magnitude P >= 0 on the top pillar (along ``-s e_s``), N.
    normal : array_like, shape (K, M)
        Normal force, N; positive pushes the arrays apart.
    stick : array_like of bool, shape (K, M)
        True where the contact sticks (Coulomb), False where it slips.
    parameters : dict, optional
        JSON-able record of what made the table (solver, pillars, material, mu...).
    """

    h_c: float
    radius: float
    offsets: np.ndarray
    fractions: np.ndarray
    release: np.ndarray
    force: np.ndarray
    normal: np.ndarray
    stick: np.ndarray
    parameters: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "h_c", positive("h_c", self.h_c, " m"))
        R = positive("radius", self.radius, " m")
        object.__setattr__(self, "radius", R)
        offsets = _grid("offsets", self.offsets)
        fractions = _grid("fractions", self.fractions)
        if offsets.ndim != 1 or offsets.size < 2:
            raise ValueError(f"offsets: got shape {offsets.shape}; expected (K,), K >= 2")
        if fractions.ndim != 1 or fractions.size < 2:
            raise ValueError(f"fractions: got shape {fractions.shape}; expected (M,), "
                             "M >= 2")
        if offsets[0] != 0 or np.any(np.diff(offsets) <= 0) or offsets[-1] > 2 * R:
            raise ValueError(f"offsets: got [{offsets[0]!r} ... {offsets[-1]!r}] m; "
                             f"expected strictly increasing from 0 to at most 2R = "
                             f"{2 * R!r} m")
        if fractions[0] != 0 or fractions[-1] != 1 or np.any(np.diff(fractions) <= 0):
            raise ValueError(f"fractions: got [{fractions[0]!r} ... {fractions[-1]!r}]; "
                             "expected strictly increasing from 0 to 1")
        K, M = offsets.size, fractions.size
        release = _grid("release", self.release, shape=(K,))
        chord2 = 2 * np.sqrt(np.maximum(4 * R * R - offsets**2, 0.0))
        if np.any(release < 0) or np.any(release > chord2 * (1 + 1e-12)):
            raise ValueError("release: got values outside [0, 2 sqrt(4R^2 - dx^2)]; "
                             "expected the release displacement of each offset, m")
        force = _grid("force", self.force, shape=(K, M))
        if np.any(force < 0):
            raise ValueError("force: got negative entries; expected the magnitude P >= 0 "
                             "of the force that resists the sliding, N")
        normal = _grid("normal", self.normal, shape=(K, M))
        stick = np.array(self.stick, dtype=bool)
        if stick.shape != (K, M):
            raise ValueError(f"stick: got shape {stick.shape}; expected {(K, M)}")
        stick.setflags(write=False)
        if not isinstance(self.parameters, dict):
            raise ValueError(f"parameters: got {type(self.parameters).__name__}; "
                             "expected a dict")
        for name, value in (("offsets", offsets), ("fractions", fractions),
                            ("release", release), ("force", force),
                            ("normal", normal), ("stick", stick)):
            object.__setattr__(self, name, value)

    @property
    def shape(self) -> tuple:
        """(K, M): offsets by fractions."""
        return self.force.shape

    def max_release(self) -> float:
        """Largest release displacement over the offsets, m."""
        return float(self.release.max())

    def __repr__(self) -> str:
        K, M = self.shape
        return (f"PairTable(h_c={self.h_c!r}, radius={self.radius!r}, {K} offsets x "
                f"{M} fractions, max release {self.max_release()!r} m)")

