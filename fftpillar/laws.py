"""Pillar-pair force laws: the :class:`PairLaw` protocol, its laws and its registry.

Conventions
-----------
SI units throughout: lengths in m, forces in N, moduli in Pa, stiffnesses in N/m,
angles in rad.  Per-pair arrays are float64 of shape (P,) or (P, 2), in-plane (x, y).

For a pair (i top, j bottom) ``rel = x_i - x_j`` (minimum image), ``d = |rel|``; the
sliding direction is the unit vector ``e_s`` and ``e_x`` is ``e_s`` rotated by -90
degrees; the sliding sense is ``s = +1`` (top array moves along +e_s) or ``-1``;
``dy = rel . e_s``, ``dx = rel . e_x``.  A pair is active when ``d <= 2R``.  Its shear
displacement is

    delta_y = s dy + sqrt(4 R^2 - dx^2)                          (m)

0 at incipient contact and at most ``2 sqrt(4R^2 - dx^2)`` for an active pair.
Every force is the force ON THE TOP pillar; the bottom pillar receives minus it.

The normal force of a pair is the law's own (:meth:`PairLaw.normal_forces`).  A law
without mechanics of its own for it uses the normal-force balance
:class:`NormalBalance` (the model document, section on the normal force):

    N = F (tan(alpha) - mu) / (1 + mu tan(alpha)),   tan(alpha) = delta_y / (2L),

with F the in-plane pair-force magnitude and ``mu`` the balance's friction
coefficient.  2L is ``gap_length`` when given, else by ``gap_rule``:
``"tilt"`` ``2L = 2 h_p - h_c`` (two rigid pillars tilting about their bases) or
``"cantilever"`` ``2L = (2 h_p - h_c) / 1.5`` (elastic cantilevers, whose tip slope
is 1.5 times the chord slope).  N is not clipped (negative while tan(alpha) < mu).
The bending, beam and quartic laws use it (their fields ``mu``, ``gap_length``,
``gap_rule`` are the balance's); the quartic law with a measured ``normal_table``
and the tabulated laws (:mod:`fftpillar.tablelaw`) supply N themselves.

A pair law is one object implementing :class:`PairLaw`; :data:`LAWS` maps its TOML
name to its class.  A new law is one class plus one registry line; no module asks
which class a law is.

Laws
----
:class:`~fftpillar.tablelaw.RodLaw` (``"rod"``, the default)
    Ours: the table of the geometrically exact single-pair solver
    (:mod:`fftpillar.pairmech`), with its normal force.  The default because a
    finite-element pillar confirms it (the model document's pair mechanics).
:class:`BendingLaw` (``"bending"``; the former default)
    Ours, of the paper's class: a linear resistance with the Timoshenko pair
    stiffness through the encounter, released at a mechanical limit (bending
    shortening uses up h_c, or Coulomb stick fails).
:class:`BeamLaw` (``"beam"``)
    Ours, an option: central linear repulsion plus Coulomb friction.
:class:`QuarticLaw` (``"quartic"``)
    The paper's empirical quartic fits (user-supplied coefficient tables), with an
    optional fitted normal force.
:class:`~fftpillar.tablelaw.TableLaw` (``"table"``)
    A single-pair table given as data.

References
----------
Kaur, Xiao, Karnal, Hui, Jagota, "A Layer-Based Model for Frictional Sliding of
Pillar Arrays", Langmuir (2026), doi:10.1021/acs.langmuir.5c05261.
S. P. Timoshenko, J. M. Gere, *Mechanics of Materials* (cantilever compliance);
G. R. Cowper, J. Appl. Mech. 33 (1966) (shear coefficient of a circular section).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ._validate import finite, nonnegative, positive
from ._validate import vectors as _vectors
from .pillars import H_C_MIN_FRACTION, Pillars, check_h_c
from .tablelaw import RodLaw, TableLaw

__all__ = [
    "Pillars", "PairGeometry", "PairLaw", "PairForces", "NormalBalance", "BendingLaw",
    "BeamLaw", "QuarticLaw", "RodLaw", "TableLaw", "LAWS", "law_name", "check_law",
    "pair_geometry", "pair_forces", "law_stiffness", "beam_compliance", "timoshenko",
    "gap_length", "normal_force", "h_c_range", "first_lobe", "H_C_MIN_FRACTION",
]


# --------------------------------------------------------------------- checks
# The project's validators (fftpillar._validate).
_finite, _positive, _nonnegative = finite, positive, nonnegative


def _optional_positive(name, value):
    return None if value is None else _positive(name, value)


def _bool(name, value):
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name}: got {value!r}; expected True or False")
    return bool(value)


def _choice(name, value, options):
    if value not in options:
        raise ValueError(f"{name}: got {value!r}; expected one of {sorted(options)}")
    return value


def _direction(direction):
    e = np.asarray(direction, dtype=float).reshape(-1)
    norm = float(np.hypot(*e)) if e.shape == (2,) and np.all(np.isfinite(e)) else 0.0
    if not norm > 0:
        raise ValueError(f"direction: got {direction!r}; expected a finite non-zero "
                         "in-plane vector (it is normalised)")
    return e / norm


def _sense(sense):
    if sense not in (1, -1):
        raise ValueError(f"sense: got {sense!r}; expected +1 or -1")
    return int(sense)


# ------------------------------------------------------------ pair geometry
@dataclass(frozen=True, eq=False)
class PairGeometry:
    """Per-pair geometry shared by every law (P pairs), built by :func:`pair_geometry`.

    Attributes
    ----------
    rel : ndarray, shape (P, 2)
        ``x_i - x_j`` (top minus bottom, minimum image), m.
    dist : ndarray, shape (P,)
        ``|rel|``, m.
    dx, dy : ndarray, shape (P,)
        ``rel . e_x`` and ``rel . e_s``, m.
    delta_y : ndarray, shape (P,)
        ``s dy + sqrt(4R^2 - dx^2)`` clipped at 0, m; 0 for inactive pairs.
    active : ndarray of bool, shape (P,)
        ``dist <= 2R``.
    e_s, e_x : ndarray, shape (2,)
        Unit sliding direction and its -90 degree rotation.
    s : int
        Sliding sense, +1 or -1.
    pillars : Pillars
        Pillar geometry and material (``pillars.radius`` is R).
    """

    rel: np.ndarray
    dist: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    delta_y: np.ndarray
    active: np.ndarray
    e_s: np.ndarray
    e_x: np.ndarray
    s: int
    pillars: Pillars

    @property
    def radius(self) -> float:
        """Pillar radius R, m."""
        return self.pillars.radius

    @property
    def chord(self) -> np.ndarray:
        """``sqrt(4R^2 - dx^2)`` (0 where |dx| >= 2R), m, shape (P,)."""
        R = self.pillars.radius
        return np.sqrt(np.maximum(4 * R * R - self.dx * self.dx, 0.0))


def pair_geometry(rel, pillars: Pillars, direction=(0.0, 1.0), sense: int = 1
                  ) -> PairGeometry:
    """Build the :class:`PairGeometry` of P pairs (validates its input).

    Parameters
    ----------
    rel : array_like, shape (P, 2)
        ``x_i - x_j`` for each pair, m.
    pillars : Pillars
    direction : array_like, shape (2,)
        Sliding direction e_s (normalised here).
    sense : {1, -1}
        Sliding sense s.
    """
    if not isinstance(pillars, Pillars):
        raise ValueError(f"pillars: got {type(pillars).__name__}; expected Pillars")
    rel = _vectors("rel", rel)
    e_s = _direction(direction)
    s = _sense(sense)
    e_x = np.array([e_s[1], -e_s[0]])
    R = pillars.radius
    dist = np.hypot(rel[:, 0], rel[:, 1])
    dx = rel @ e_x
    dy = rel @ e_s
    active = dist <= 2 * R
    delta_y = np.where(active, s * dy + np.sqrt(np.maximum(4 * R * R - dx * dx, 0.0)),
                       0.0)
    delta_y = np.maximum(delta_y, 0.0)  # rounding at incipient contact
    return PairGeometry(rel=rel, dist=dist, dx=dx, dy=dy, delta_y=delta_y,
                        active=active, e_s=e_s, e_x=e_x, s=s, pillars=pillars)


# ------------------------------------------------------------------ protocol
@runtime_checkable
class PairLaw(Protocol):
    """What every pair force law provides (registered in :data:`LAWS`).

    A law is a frozen dataclass (run files map the keys of ``[contact]`` onto its
    fields, type-checked by their annotations, so write them as text: ``from
    __future__ import annotations``) registered with one line in :data:`LAWS`.
    :func:`pair_forces` builds one :class:`PairGeometry` and calls ``forces``,
    ``normal_forces``, ``stiffness`` and ``engaged`` on it.  The normal force is
    the law's: from its own mechanics or data, or from a :class:`NormalBalance`
    (the bending, beam and quartic laws carry its ``mu``, ``gap_length`` and
    ``gap_rule`` as fields and expose it as ``law.balance``).

    Attributes
    ----------
    h_c : float
        Height of contact, m, in (0, h_p].
    abrupt_release : bool, optional
        A class attribute (not a field): whether the pair force can jump where a
        pair engages or releases (:attr:`fftpillar.model.Model.abrupt_release`
        picks the solver and the release guard from it).  A law without it counts
        as abrupt (True), the safe side; :class:`BeamLaw`, whose force vanishes
        continuously at ``d = 2R``, sets False.

    Methods
    -------
    forces(geom) -> ndarray (P, 2)
        Force on the top pillar, N.
    normal_forces(geom, force) -> ndarray (P,)
        Normal force of each pair, N, positive pushing the arrays apart; ``force``
        is ``forces(geom)`` (a balance law reads it, a law with its own N may not).
    stiffness(geom) -> ndarray (P,)
        Pair stiffness estimate |dF/d delta|, N/m; 0 where no force acts.
    engaged(geom) -> ndarray of bool (P,)
        True where the pair is on its loaded branch (carries force).
    stiffness_bound(pillars) -> float
        Upper bound of the pair stiffness for stable explicit steps, N/m.
    summary() -> dict
        JSON-able record of the law: ``"law"`` (its registry name) and every
        parameter.
    check(pillars) -> None
        Raise ValueError if the law does not fit the pillars (h_c in (0, h_p] ...).
    h_c_range(pillars) -> (float, float)
        The range of h_c (m) this law's family covers, which load control may
        search (``dataclasses.replace(law, h_c=...)`` gives the law at another h_c).
    from_run_file(values, context) -> dict, optional classmethod
        The run-file hook: turns the ``[contact]`` keys (without ``law``) into
        keyword values, reading the files they name.  ``context`` offers
        ``rows(key, value)`` (inline rows or a CSV file -> ndarray),
        ``path(key, value)`` (a path relative to the run file, inside its folder),
        ``material`` (the ``[material]`` table's :class:`~fftpillar.material.Material`)
        and ``cache_dir`` (the kernels' cache folder, or None).  A law without it
        takes the keys as they are.
    """

    h_c: float

    def forces(self, geom: PairGeometry) -> np.ndarray: ...

    def normal_forces(self, geom: PairGeometry, force: np.ndarray) -> np.ndarray: ...

    def stiffness(self, geom: PairGeometry) -> np.ndarray: ...

    def engaged(self, geom: PairGeometry) -> np.ndarray: ...

    def stiffness_bound(self, pillars: Pillars) -> float: ...

    def summary(self) -> dict: ...

    def check(self, pillars: Pillars) -> None: ...

    def h_c_range(self, pillars: Pillars) -> tuple: ...


_GAP_RULES = ("tilt", "cantilever")
_CANTILEVER_GAP = 1.5  # tip slope / chord slope of a tip-loaded cantilever


def _check_common(law):
    """Validate and normalise h_c, mu, gap_length, gap_rule of a law dataclass."""
    object.__setattr__(law, "h_c", _positive("h_c", law.h_c))
    _check_balance(law)


@dataclass(frozen=True)
class NormalBalance:
    """The normal-force balance of an inclined contact (the model document, section
    on the normal force): ``N = |F| (tan a - mu) / (1 + mu tan a)``,
    ``tan a = delta_y / (2L)``.

    Parameters
    ----------
    mu : float, optional
        Friction coefficient of the balance (0.4, the paper's FE value), >= 0.
    gap_length : float or None, optional
        2L, m; None: by ``gap_rule``.
    gap_rule : {"tilt", "cantilever"}, optional
        ``2L = 2 h_p - h_c`` (default: two rigid pillars tilting about their bases)
        or ``(2 h_p - h_c) / 1.5`` (a cantilever's tip slope is 1.5 times its chord
        slope).
    """

    mu: float = 0.4                  # friction coefficient of the balance
    gap_length: float | None = None  # 2L, m; None -> gap_rule
    gap_rule: str = "tilt"           # tilt | cantilever

    def __post_init__(self):
        _check_balance(self)

    def gap(self, pillars: Pillars, h_c: float) -> float:
        """2L, m: ``gap_length``, else by ``gap_rule`` from h_p and ``h_c`` (m)."""
        if self.gap_length is not None:
            return self.gap_length
        tilt = 2 * pillars.height - h_c
        return tilt / _CANTILEVER_GAP if self.gap_rule == "cantilever" else tilt

    def normal(self, force, delta_y, pillars: Pillars, h_c: float) -> np.ndarray:
        """Normal force of each pair, N, shape (P,) (:func:`normal_force` with this
        balance's 2L and mu).

        Parameters
        ----------
        force : ndarray, shape (P, 2)
            In-plane pair force, N.
        delta_y : ndarray, shape (P,)
            Shear displacement, m.
        pillars : Pillars
        h_c : float
            Height of contact, m.
        """
        return normal_force(force, delta_y, self.gap(pillars, h_c), self.mu)


def _check_balance(obj):
    """Validate and normalise mu, gap_length, gap_rule of a balance or a law."""
    object.__setattr__(obj, "mu", _nonnegative("mu", obj.mu))
    object.__setattr__(obj, "gap_length", _optional_positive("gap_length",
                                                             obj.gap_length))
    _choice("gap_rule", obj.gap_rule, _GAP_RULES)


class _Balanced:
    """What a law that takes its normal force from a :class:`NormalBalance` shares
    (its fields ``h_c``, ``mu``, ``gap_length``, ``gap_rule``)."""

    @property
    def balance(self) -> NormalBalance:
        """The law's normal-force balance."""
        return NormalBalance(self.mu, self.gap_length, self.gap_rule)

    def normal_forces(self, geom: PairGeometry, force) -> np.ndarray:
        """Normal force of each pair by the balance, N, shape (P,)."""
        return self.balance.normal(force, geom.delta_y, geom.pillars, self.h_c)

    def h_c_range(self, pillars: Pillars) -> tuple:
        """``(H_C_MIN_FRACTION h_p, h_p)``, m."""
        return H_C_MIN_FRACTION * pillars.height, pillars.height


class _Cantilever(_Balanced):
    """The shared base of :class:`BendingLaw` and :class:`BeamLaw`: two Timoshenko
    cantilevers of lever arm ``lever_arm`` (None: ``h_p - h_c/2``) in series, with the
    normal-force balance.  Adds no fields (each law keeps its own field order)."""

    def _check_cantilever(self):
        _check_common(self)
        object.__setattr__(self, "lever_arm",
                           _optional_positive("lever_arm", self.lever_arm))

    def check(self, pillars: Pillars) -> None:
        """Raise ValueError unless h_c and the lever arm lie in (0, h_p]."""
        _check_lever(self, pillars)

    def pair_stiffness(self, pillars: Pillars) -> float:
        """k = 1 / (2 c_p), N/m."""
        return _pair_stiffness(self, pillars)


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def _summary(law) -> dict:
    """``{"law": name, field: value, ...}`` over every dataclass field of ``law``."""
    out = {"law": law_name(law)}
    for f in dataclasses.fields(law):
        out[f.name] = _jsonable(getattr(law, f.name))
    return out


# ------------------------------------------------------------ beam mechanics
@functools.lru_cache(maxsize=256)
def timoshenko(pillars: Pillars, h_c: float, lever_arm: float | None = None) -> tuple:
    """Timoshenko cantilever of one pillar loaded at its lever arm.

    Parameters
    ----------
    pillars : Pillars
    h_c : float
        Height of contact, m; the lever arm is ``l = h_p - h_c / 2`` (the middle of
        the contact zone) unless ``lever_arm`` is given.
    lever_arm : float or None
        Lever arm l, m.

    Returns
    -------
    c_p : float
        Compliance ``l^3/(3 E I) + l/(kappa_s G A)``, m/N, with ``E = 2G(1+nu)``,
        ``I = pi R^4/4``, ``A = pi R^2``, ``kappa_s = 6(1+nu)/(7+6nu)`` (Cowper).
    f_b, f_s : float
        Bending and shear fractions of c_p (``f_b + f_s = 1``).
    ell : float
        The lever arm l, m.
    """
    R, G, nu = pillars.radius, pillars.shear_modulus, pillars.poisson
    ell = lever_arm if lever_arm is not None else pillars.height - h_c / 2
    E = 2 * G * (1 + nu)
    inertia = math.pi * R**4 / 4
    area = math.pi * R**2
    kappa_s = 6 * (1 + nu) / (7 + 6 * nu)
    bending = ell**3 / (3 * E * inertia)
    shear = ell / (kappa_s * G * area)
    c_p = bending + shear
    return c_p, bending / c_p, shear / c_p, ell


def beam_compliance(law, pillars: Pillars) -> float:
    """Timoshenko cantilever compliance c_p of one pillar, m/N (see :func:`timoshenko`).

    Uses ``law.h_c`` and ``law.lever_arm`` (None: ``h_p - h_c/2``); the pair stiffness
    of :class:`BendingLaw` and :class:`BeamLaw` is ``1 / (2 c_p)``.
    """
    check_law(law, pillars)
    return timoshenko(pillars, law.h_c, getattr(law, "lever_arm", None))[0]


def _check_lever(law, pillars):
    check_h_c(law.h_c, pillars)
    if law.lever_arm is not None and law.lever_arm > pillars.height:
        raise ValueError(f"lever_arm: got {law.lever_arm!r} m; expected a value in "
                         f"(0, h_p] = (0, {pillars.height!r}] m")


def _pair_stiffness(law, pillars):
    return 1.0 / (2.0 * timoshenko(pillars, law.h_c, law.lever_arm)[0])


def _contact_x(p, geom):
    """F_x of a frictionless contact at the touching tips: ``P dx / sqrt(4R^2 - dx^2)``.

    The tips touch at distance 2R with the top tip behind the bottom one, so the
    contact normal is ``(dx, -s sqrt(4R^2 - dx^2)) / 2R``; a force with component
    ``-s P`` along e_s has ``P dx / sqrt(4R^2 - dx^2)`` along e_x.  Where the chord
    vanishes (|dx| = 2R) delta_y = 0, so P = 0 and F_x = 0.
    """
    chord = geom.chord
    return np.divide(p * geom.dx, chord, out=np.zeros_like(p), where=chord > 0)


#: Why each transverse rule other than "zero" has no equilibrium on compliant
#: substrates (the model document, section on pair laws, has the measurements).
_NO_EQUILIBRIUM = {
    "contact": "the tip-contact F_x = P dx / sqrt(4R^2 - dx^2) pushes a pair across "
               "the abrupt release (outward through d = 2R where |dx| > sqrt(2) R, and "
               "through any |dx| cut-off), where the force drops to 0, so no "
               "equilibrium exists for pairs near it (measured on the paper's 41x41 "
               "over 57x57 patch: no increment converged)",
    "ratio": "F_x = sign(dx) (P/delta) delta_x jumps to p4 delta_x as delta_y -> 0+, "
             "so no equilibrium exists just past incipient contact (measured on the "
             "paper's 41x41 over 57x57 patch: no increment converged)",
}


def _check_transverse(law, options):
    """Refuse (ValueError) or, with allow_no_equilibrium, warn of a rule without
    equilibria."""
    _choice("transverse", law.transverse, options)
    object.__setattr__(law, "allow_no_equilibrium",
                       _bool("allow_no_equilibrium", law.allow_no_equilibrium))
    why = _NO_EQUILIBRIUM.get(law.transverse)
    if why is None:
        return
    name = type(law).__name__
    if not law.allow_no_equilibrium:
        raise ValueError(f"transverse: got {law.transverse!r}; {why}; expected 'zero', "
                         f"or {name}(..., allow_no_equilibrium=True) to accept it (e.g. "
                         "on rigid substrates)")
    warnings.warn(f"{name}(transverse={law.transverse!r}): {why}; relaxations on "
                  "compliant substrates are expected not to converge", UserWarning,
                  stacklevel=4)


_TRANSVERSE_BENDING = ("zero", "contact")
_RELEASES = ("shortening", "stick", "both")


# --------------------------------------------------------------- BendingLaw
@dataclass(frozen=True)
class BendingLaw(_Cantilever):
    """Two bending cantilevers resisting through an encounter, then released [ours].

    The default pair law of fftpillar, a mechanistic law of the paper's class (the
    pillars "start bending to accommodate the imposed sliding displacement ...
    until reaching a mechanical limit"), not the paper's fitted law.

    **Load.**  Each pillar is a Timoshenko cantilever of radius R loaded at the
    lever arm ``l = h_p - h_c/2`` (the middle of the contact zone), with compliance
    ``c_p = c_b + c_s``, ``c_b = l^3/(3EI)`` (bending), ``c_s = l/(kappa_s G A)``
    (shear), ``E = 2G(1+nu)``, ``I = pi R^4/4``, ``A = pi R^2``,
    ``kappa_s = 6(1+nu)/(7+6nu)``.  The pair is the two in series,
    ``k = 1/(2 c_p)``, and the force on the top pillar is

        F_y = -s P,   P = k delta_y >= 0                       (along e_s)

    resisting the sliding through the whole encounter (delta_y grows from 0 at
    incipient contact).  Across the sliding direction (along e_x):
    ``transverse="zero"`` (default): F_x = 0; ``"contact"``: the frictionless
    contact normal at the touching tips, ``F_x = P dx / sqrt(4R^2 - dx^2)``, which
    vanishes at incipient contact and is bounded by ``2k|dx|`` (as
    ``delta_y <= 2 sqrt(4R^2 - dx^2)``); with it F = -grad(k delta_y^2 / 2).
    "contact" has no equilibrium near the release on compliant substrates: its
    F_x pushes a pair outward through ``d = 2R`` (where |dx| > sqrt(2) R) or
    through the stick limit, where the force drops to 0, and the substrate pushes
    it back (measured on the paper's 41x41 over 57x57 patch, theta = 5 deg: no
    increment converged with any release).  It is therefore refused unless
    ``allow_no_equilibrium=True`` (then it warns); "zero" pushes only along e_s,
    i.e. back into the engaged region at every release, and converges.

    **Release.**  The force drops abruptly to 0 at a mechanical limit:

    - ``"shortening"`` (default): each cantilever deflects ``w = delta_y/2`` at
      the load point, ``w = w_b + w_s`` with ``w_b = f_b w``, ``w_s = f_s w``,
      ``f_b = c_b/c_p``, ``f_s = c_s/c_p``.  Its load point moves down (towards
      its base) by half the integral over the length of the squared centre-line
      slope ``theta + gamma`` (theta the bending slope
      ``(3 w_b / l^3)(l x - x^2/2)``, gamma = w_s / l the shear strain):

          s(w) = (0.6 f_b^2 + f_b f_s + 0.5 f_s^2) w^2 / l = c_sh w^2 / l,

      which is ``0.6 w^2 / l`` for pure bending.  Contact is lost when the two
      shortenings use up the height of contact, ``2 s(delta_y / 2) = h_c``:

          delta_rel = 2 sqrt(h_c l / (2 c_sh)).

      The pair is engaged while ``0 <= delta_y < delta_rel``.
    - ``"stick"``: Coulomb sticking at the contact holds only while the in-plane
      contact normal is within ``atan(friction_mu)`` of the sliding direction,
      i.e. while ``|dx| <= 2R sin(atan(friction_mu))``; a pair with a larger
      offset slips and carries no force.
    - ``"both"``: engaged only while both conditions hold.

    Every active pair (``d <= 2R``) is also released when it leaves contact, at
    ``delta_y = 2 sqrt(4R^2 - dx^2)``.  The law is a function of the current
    geometry (no history): a released pair re-engages if delta_y falls back.

    Parameters
    ----------
    h_c : float
        Height of contact (vertical overlap of the two arrays), m, in (0, h_p].
    mu : float, optional
        Friction coefficient of the normal-force balance only (0.4, the paper's FE
        value).
    release : {"shortening", "stick", "both"}, optional
        The mechanical limit (default ``"shortening"``).
    transverse : {"zero", "contact"}, optional
        The F_x rule (default ``"zero"``; ``"contact"`` needs
        ``allow_no_equilibrium=True``).
    friction_mu : float, optional
        Coulomb coefficient of the pillar contact for the ``"stick"`` release
        (0.4).
    lever_arm : float or None, optional
        Lever arm l, m; None for ``h_p - h_c/2``.
    gap_length : float or None, optional
        2L of the normal-force balance, m; None: by ``gap_rule``.
    gap_rule : {"tilt", "cantilever"}, optional
        ``2L = 2h_p - h_c`` (default) or ``(2h_p - h_c)/1.5``.
    allow_no_equilibrium : bool, optional
        Accept ``transverse="contact"`` (with a UserWarning) instead of raising
        ValueError (default False); meant for rigid substrates, where the bases
        do not move and every state is an equilibrium.

    Notes
    -----
    At the paper's micro scale (R = 5 um, h_p = 16 um, PDMS, nu = 0.5), h_c = 8 um
    gives l = 12 um, f_b = 0.697, c_sh = 0.549 and delta_rel = 18.7 um, below the
    head-on maximum 4R = 20 um.  See the model document, section on pair laws.
    """

    h_c: float                          # height of contact, m, in (0, h_p]
    mu: float = 0.4                     # normal-balance friction coefficient
    release: str = "shortening"         # shortening | stick | both
    transverse: str = "zero"            # zero | contact
    friction_mu: float = 0.4            # Coulomb coefficient of the stick release
    lever_arm: float | None = None      # l, m; None -> h_p - h_c/2
    gap_length: float | None = None     # 2L, m; None -> gap_rule
    gap_rule: str = "tilt"              # tilt | cantilever
    allow_no_equilibrium: bool = False  # accept transverse="contact" (it warns)

    def __post_init__(self):
        self._check_cantilever()
        _choice("release", self.release, _RELEASES)
        _check_transverse(self, _TRANSVERSE_BENDING)
        object.__setattr__(self, "friction_mu",
                           _nonnegative("friction_mu", self.friction_mu))

    def shortening_coefficient(self, pillars: Pillars) -> float:
        """c_sh = 0.6 f_b^2 + f_b f_s + 0.5 f_s^2 (dimensionless)."""
        _, f_b, f_s, _ = timoshenko(pillars, self.h_c, self.lever_arm)
        return 0.6 * f_b * f_b + f_b * f_s + 0.5 * f_s * f_s

    def release_displacement(self, pillars: Pillars) -> float:
        """delta_rel = 2 sqrt(h_c l / (2 c_sh)), m (inf for ``release="stick"``)."""
        if self.release == "stick":
            return math.inf
        ell = timoshenko(pillars, self.h_c, self.lever_arm)[3]
        c_sh = self.shortening_coefficient(pillars)
        return 2.0 * math.sqrt(self.h_c * ell / (2.0 * c_sh))

    def stick_offset(self, pillars: Pillars) -> float:
        """Largest |dx| of a sticking contact, ``2R sin(atan(friction_mu))``, m
        (inf for ``release="shortening"``)."""
        if self.release == "shortening":
            return math.inf
        return 2 * pillars.radius * math.sin(math.atan(self.friction_mu))

    def engaged(self, geom: PairGeometry) -> np.ndarray:
        """True where the pair carries force (see the class docstring), shape (P,)."""
        on = geom.active & (geom.delta_y < self.release_displacement(geom.pillars))
        return on & (np.abs(geom.dx) <= self.stick_offset(geom.pillars))

    def forces(self, geom: PairGeometry) -> np.ndarray:
        """Force on the top pillar, N, shape (P, 2)."""
        k = self.pair_stiffness(geom.pillars)
        p = np.where(self.engaged(geom), k * geom.delta_y, 0.0)
        f_x = _contact_x(p, geom) if self.transverse == "contact" else np.zeros_like(p)
        return (-geom.s * p)[:, None] * geom.e_s + f_x[:, None] * geom.e_x

    def stiffness(self, geom: PairGeometry) -> np.ndarray:
        """|dF_y / d delta_y| = k where engaged, else 0, N/m, shape (P,)."""
        return np.where(self.engaged(geom), self.pair_stiffness(geom.pillars), 0.0)

    def stiffness_bound(self, pillars: Pillars) -> float:
        """k for ``transverse="zero"``, 4k for ``"contact"``, N/m.

        "zero": the Jacobian of F with respect to (dx, dy) is triangular with
        eigenvalues 0 and -k.  "contact": F = -grad(k delta_y^2/2) has the symmetric
        Jacobian ``-k (1 + t^2) v v^T / |v|^2 + (positive geometric term)``,
        ``t = dx / sqrt(4R^2 - dx^2)``; its negative eigenvalue ``-k 4R^2/(4R^2 - dx^2)``
        is at most 4k in magnitude for ``|dx| <= sqrt(3) R`` (contact normals within
        60 degrees of e_s) and grows without bound towards grazing contacts.
        """
        self.check(pillars)
        k = self.pair_stiffness(pillars)
        return 4.0 * k if self.transverse == "contact" else k

    def summary(self) -> dict:
        """``{"law": "bending", <every parameter>}`` (JSON-able)."""
        return _summary(self)


# ------------------------------------------------------------------ BeamLaw
@dataclass(frozen=True)
class BeamLaw(_Cantilever):
    """Linear repulsion of two Timoshenko cantilevers, plus Coulomb friction [ours].

    Each pillar is the Timoshenko cantilever of :class:`BendingLaw` (same ``k =
    1/(2 c_p)``, :func:`timoshenko`).  For an overlap ``g = 2R - d > 0`` the force on
    the top pillar is

        F = P n - friction_mu P t_hat,   P = k g,
        t_hat = t_s / sqrt(|t_s|^2 + eps^2),   t_s = s (e_s - (e_s . n) n),

    i.e. a central repulsion along ``n = rel/d`` plus Coulomb friction
    ``friction_mu P`` along the unit tangent ``t_s/|t_s|`` (the tangential part of
    the sliding direction), regularised near head-on contacts (|t_s| = |sin phi|
    -> 0, phi the angle of n to e_s) so that the force stays continuous:
    ``|t_hat| = |t_s| / sqrt(|t_s|^2 + eps^2)`` is within 1 % of 1 once
    ``|t_s| > 7 eps``.  At ``d = 0`` exactly, ``n`` is taken as ``-s e_s``.  The
    repulsion alone is conservative: it returns on the second half of a passage
    the work taken on the first; all its friction comes from the Coulomb term.
    An option of fftpillar, not the paper's law.

    Parameters
    ----------
    h_c : float
        Height of contact, m, in (0, h_p].
    mu : float, optional
        Friction coefficient of the normal-force balance only (0.4).
    friction : bool, optional
        Include the in-plane Coulomb friction (default True).
    friction_mu : float, optional
        Coulomb coefficient of the in-plane friction (0.4, the paper's FE value).
    eps : float, optional
        Regularisation of the unit tangent (dimensionless, > 0; default 0.05).
    lever_arm : float or None, optional
        Lever arm l, m; None for ``h_p - h_c/2``.
    gap_length : float or None, optional
        2L of the normal-force balance, m; None: by ``gap_rule``.
    gap_rule : {"tilt", "cantilever"}, optional
        ``2L = 2h_p - h_c`` (default) or ``(2h_p - h_c)/1.5``.
    """

    #: Not a field: the force ``k (2R - d)`` (and its friction term) vanishes
    #: continuously at ``d = 2R`` (see :class:`PairLaw`).
    abrupt_release = False

    h_c: float                        # height of contact, m, in (0, h_p]
    mu: float = 0.4                   # normal-balance friction coefficient
    friction: bool = True             # in-plane friction force on/off
    friction_mu: float = 0.4          # Coulomb coefficient of the in-plane friction
    eps: float = 0.05                 # unit-tangent regularisation, dimensionless
    lever_arm: float | None = None    # l, m; None -> h_p - h_c/2
    gap_length: float | None = None   # 2L, m; None -> gap_rule
    gap_rule: str = "tilt"            # tilt | cantilever

    def __post_init__(self):
        self._check_cantilever()
        object.__setattr__(self, "friction", _bool("friction", self.friction))
        object.__setattr__(self, "friction_mu",
                           _nonnegative("friction_mu", self.friction_mu))
        object.__setattr__(self, "eps", _positive("eps", self.eps))

    def engaged(self, geom: PairGeometry) -> np.ndarray:
        """True where the pillars overlap (``d < 2R``), shape (P,)."""
        return geom.active & (geom.dist < 2 * geom.radius)

    def forces(self, geom: PairGeometry) -> np.ndarray:
        """Force on the top pillar, N, shape (P, 2)."""
        k = self.pair_stiffness(geom.pillars)
        dist, s, e_s = geom.dist, geom.s, geom.e_s
        safe = np.where(dist > 0, dist, 1.0)
        n = np.where((dist > 0)[:, None], geom.rel / safe[:, None], -s * e_s)
        push = np.where(geom.active, k * (2 * geom.radius - dist), 0.0)
        force = push[:, None] * n
        if self.friction and self.friction_mu > 0:
            t_s = s * (e_s - (n @ e_s)[:, None] * n)
            norm = np.sqrt(np.einsum("pk,pk->p", t_s, t_s) + self.eps**2)
            force = force - (self.friction_mu * push / norm)[:, None] * t_s
        return force

    def stiffness(self, geom: PairGeometry) -> np.ndarray:
        """|dP/dg| = k for active pairs, else 0, N/m, shape (P,)."""
        return np.where(geom.active, self.pair_stiffness(geom.pillars), 0.0)

    def stiffness_bound(self, pillars: Pillars) -> float:
        """``k (1 + friction_mu (1 + 1/eps))`` with friction, ``k`` without, N/m.

        The Jacobian of F with respect to rel, in the basis (n, perpendicular):
        radial repulsion -k; geometric (rotation) stiffness P/d; friction
        ``friction_mu P |t_hat|`` whose radial derivative is at most
        ``friction_mu k`` and whose rotational derivative is at most
        ``friction_mu (P/d)(1 + 1/eps)`` (the unit tangent turns with n, and
        ``d|t_hat|/dphi <= 1/eps``).  For overlaps ``g <= R`` (``P/d <= k``) the
        restoring eigenvalues are bounded by ``k + friction_mu k (1 + 1/eps)``; the
        positive geometric eigenvalue is the physical softening of a central
        repulsion, not a step limit.  Deeper overlaps can exceed the bound.
        """
        self.check(pillars)
        k = self.pair_stiffness(pillars)
        if not (self.friction and self.friction_mu > 0):
            return k
        return k * (1.0 + self.friction_mu * (1.0 + 1.0 / self.eps))

    def summary(self) -> dict:
        """``{"law": "beam", <every parameter>}`` (JSON-able)."""
        return _summary(self)


# --------------------------------------------------------------- QuarticLaw
_CUTOFF_RULES = ("never", "offset_gt_radius", "overlap_gt_radius")
_TRANSVERSE_QUARTIC = ("zero", "contact", "ratio")


@dataclass(frozen=True, eq=False)
class QuarticLaw(_Balanced):
    """The paper's empirical quartic pair law, with user-supplied coefficients.

    At the fit (mm) scale the shear force of a pillar pair is

        P(delta) = p1 delta^4 + p2 delta^3 + p3 delta^2 + p4 delta    (N, delta in mm)

    with coefficients tabulated per height of contact and interpolated linearly
    in h_c.  On the micro scale, lengths are divided by alpha and forces by
    alpha^2 (stress invariance).  With ``delta_mm = 1e3 alpha delta_y``
    (delta_y in m), the force on the top pillar along e_s is

        F_y = -s P(delta_mm) / alpha^2.

    P is used only on its first positive lobe: clipped to 0 where the fit is
    negative and set to 0 past the end of the first interval of delta > 0 on which
    P > 0 (its first root after the hump).

    Across the sliding direction (``transverse``):

    - ``"zero"`` (default): F_x = 0;
    - ``"contact"``: the frictionless contact normal at the touching tips,
      ``F_x = (P/alpha^2) dx / sqrt(4R^2 - dx^2)`` (as in :class:`BendingLaw`);
      continuous and 0 at incipient contact, but it pushes pairs across the
      abrupt releases (the exit at d = 2R for |dx| > sqrt(2) R, any |dx|
      cut-off), so compliant substrates have no equilibrium there;
    - ``"ratio"`` (the old rule): ``F_x = sign(dx) (P/delta_mm)(1e3 alpha
      delta_x)/alpha^2`` with ``delta_x = 2R - |dx|``.  It tends to
      ``sign(dx) p4 delta_x 1e3/alpha`` as delta_y -> 0+, so it switches on with a
      jump, and no equilibrium exists just past incipient contact.  P/delta is
      evaluated as a cubic, nothing is divided by delta_y.

    Measured on the paper's 41x41 over 57x57 patch (lambda = 1.006, theta = 5
    deg, SYNTHETIC table, ``validation/study_9_quartic_options.py``): "zero"
    converges with every cut-off, "contact" and "ratio" converge with none.  Both
    are therefore refused at construction (ValueError) unless
    ``allow_no_equilibrium=True``, which accepts them with a UserWarning (e.g. for
    rigid substrates, or to reproduce the old rule).

    The cut-off (``cutoff_rule``) switches P off:

    - ``"never"``;
    - ``"offset_gt_radius"`` (the slip reading of the paper's "delta_x > R"):
      off when ``|dx| > R`` (the contact normal is more than 30 degrees off e_s,
      so Coulomb sticking with mu ~ 0.4-0.6 fails);
    - ``"overlap_gt_radius"`` (the literal reading): off when
      ``delta_x = 2R - |dx| > R``; it removes every head-on contact (zero force in
      the paper's own FE validation geometry) and is never the default.

    With ``"ratio"`` the cut-off acts on F_y only (the old behaviour); otherwise
    on both components.

    The coefficient table is **user input**: the paper's fits are not public and
    no built-in table is provided.

    **Normal force.**  Without ``normal_table`` it is the normal-force balance
    (``mu``, ``gap_length``, ``gap_rule``; :class:`NormalBalance`).  With it (the
    paper's single-pair experiments measured N too; ``fftpillar fit-law`` fits it),
    the pair's normal force is the fitted quartic scaled like the force,

        N = N_fit(delta_mm) / alpha^2,   N_fit(d) = q1 d^4 + q2 d^3 + q3 d^2 + q4 d,

    with (q1..q4) interpolated linearly in h_c like the force table, where the pair
    is engaged (:meth:`engaged`), and 0 elsewhere; ``mu`` and the gap are then
    unused.  N may be negative (it is not clipped).

    Parameters
    ----------
    h_c : float
        Height of contact at the simulation scale, m, in (0, h_p]; its
        ``h_c_mm = 1e3 alpha h_c`` must lie within the table's range.
    table : array_like, shape (K, 5)
        Rows ``[h_c_mm, p1, p2, p3, p4]``: h_c at the fit scale in mm (strictly
        increasing), coefficients in N/mm^4, N/mm^3, N/mm^2, N/mm.
    alpha : float, optional
        Scale factor fit scale / simulation scale (paper: 300).
    mu : float, optional
        Friction coefficient of the normal-force balance only (0.4).
    cutoff_rule : {"never", "offset_gt_radius", "overlap_gt_radius"}, optional
        When P is switched off (default ``"never"``).
    transverse : {"zero", "contact", "ratio"}, optional
        The F_x rule (default ``"zero"``).
    gap_length : float or None, optional
        2L of the normal-force balance, m; None: by ``gap_rule``.
    gap_rule : {"tilt", "cantilever"}, optional
        ``2L = 2h_p - h_c`` (default) or ``(2h_p - h_c)/1.5``.
    allow_no_equilibrium : bool, optional
        Accept ``transverse="contact"`` or ``"ratio"`` with a UserWarning instead
        of raising ValueError (default False).
    normal_table : array_like or None, optional
        Rows ``[h_c_mm, q1, q2, q3, q4]`` of the fitted normal force (N, delta in
        mm; shaped like ``table``, its own h_c column, which must cover h_c too);
        None (default): the normal-force balance.

    Attributes
    ----------
    coefficients : ndarray, shape (4,)
        (p1, p2, p3, p4) interpolated at this h_c (mm-scale units).
    lobe : tuple of float
        (start, end) of the first positive lobe of P, mm (end may be inf).
    """

    h_c: float                           # height of contact, m (simulation scale)
    table: np.ndarray                    # (K, 5): h_c_mm, p1..p4 (N, mm)
    alpha: float = 300.0                 # fit scale / simulation scale
    mu: float = 0.4                      # normal-balance friction coefficient
    cutoff_rule: str = "never"           # never | offset_gt_radius | overlap_gt_radius
    transverse: str = "zero"             # zero | contact | ratio
    gap_length: float | None = None      # 2L, m; None -> gap_rule
    gap_rule: str = "tilt"               # tilt | cantilever
    allow_no_equilibrium: bool = False   # accept "contact" / "ratio" (they warn)
    normal_table: np.ndarray | None = None  # (K', 5): h_c_mm, q1..q4; None: balance

    def __post_init__(self):
        _check_common(self)
        object.__setattr__(self, "alpha", _positive("alpha", self.alpha))
        _choice("cutoff_rule", self.cutoff_rule, _CUTOFF_RULES)
        _check_transverse(self, _TRANSVERSE_QUARTIC)
        table = _check_table(self.table)
        object.__setattr__(self, "table", table)
        coef = _interpolate_coefficients(table, self.h_c, self.alpha)
        coef.setflags(write=False)
        object.__setattr__(self, "_coef", coef)
        object.__setattr__(self, "_lobe", first_lobe(coef))
        if self._lobe[1] <= self._lobe[0]:
            h_mm = 1e3 * self.alpha * self.h_c
            raise ValueError(f"table: at h_c = {self.h_c!r} m ({h_mm:.4g} mm at the fit "
                             f"scale) the interpolated P(delta) (p1..p4 = "
                             f"{[float(x) for x in coef]}) is nowhere positive for "
                             "delta > 0; expected a fit with a positive first lobe (P > 0 "
                             "resists the sliding)")
        normal_coef = None
        if self.normal_table is not None:
            normal = _check_table(self.normal_table, "normal_table")
            object.__setattr__(self, "normal_table", normal)
            normal_coef = _interpolate_coefficients(normal, self.h_c, self.alpha,
                                                    "normal_table")
            normal_coef.setflags(write=False)
        object.__setattr__(self, "_normal_coef", normal_coef)

    @classmethod
    def from_run_file(cls, values: dict, context) -> dict:
        """Run-file keys -> keyword values: ``table`` and ``normal_table`` are inline
        rows or the path of a CSV file (``context.rows``)."""
        values = dict(values)
        for key in ("table", "normal_table"):
            if key in values:
                values[key] = context.rows(key, values[key])
        return values

    def h_c_range(self, pillars: Pillars) -> tuple:
        """The table's h_c range at the simulation scale (``h_c_mm 1e-3 / alpha``),
        capped at h_p (and within the normal table's range when there is one), m.

        Raises
        ------
        ValueError
            If that leaves no range (fewer than two rows within h_p).
        """
        hp = pillars.height
        lo = float(self.table[0, 0]) * 1e-3 / self.alpha
        hi = min(float(self.table[-1, 0]) * 1e-3 / self.alpha, hp)
        if self.normal_table is not None:
            lo = max(lo, float(self.normal_table[0, 0]) * 1e-3 / self.alpha)
            hi = min(hi, float(self.normal_table[-1, 0]) * 1e-3 / self.alpha)
        if not lo < hi:
            raise ValueError(f"h_c: the quartic table covers h_c in [{lo!r}, {hi!r}] m "
                             f"(with h_p = {hp!r} m); load control needs a range of h_c "
                             "(at least two table rows within h_p)")
        return lo, hi

    @property
    def normal_coefficients(self):
        """(q1, q2, q3, q4) of the normal force at this h_c, shape (4,), or None."""
        return None if self._normal_coef is None else self._normal_coef.copy()

    def normal_forces(self, geom: PairGeometry, force) -> np.ndarray:
        """Normal force of each pair, N, shape (P,): the fitted ``N_fit / alpha^2``
        where engaged (0 elsewhere) with a ``normal_table``, else the balance."""
        if self._normal_coef is None:
            return self.balance.normal(force, geom.delta_y, geom.pillars, self.h_c)
        d_mm = 1e3 * self.alpha * geom.delta_y
        n = _cubic(self._normal_coef, d_mm) * d_mm / self.alpha**2
        return np.where(self.engaged(geom), n, 0.0)

    @property
    def coefficients(self) -> np.ndarray:
        """(p1, p2, p3, p4) at this h_c, shape (4,), N/mm^4 ... N/mm."""
        return self._coef.copy()

    @property
    def lobe(self) -> tuple:
        """(start, end) of the first positive lobe of P(delta), mm."""
        return self._lobe

    def check(self, pillars: Pillars) -> None:
        """Raise ValueError unless h_c lies in (0, h_p]."""
        check_h_c(self.h_c, pillars)

    def _load(self, geom):
        """(P / delta in N/mm, delta in mm, lobe mask, cut mask)."""
        lo, hi = self._lobe
        d_mm = 1e3 * self.alpha * geom.delta_y
        ratio = _cubic(self._coef, d_mm)
        on = geom.active & (d_mm > lo) & (d_mm < hi) & (ratio > 0)
        R = geom.radius
        if self.cutoff_rule == "overlap_gt_radius":
            cut = 2 * R - np.abs(geom.dx) > R
        elif self.cutoff_rule == "offset_gt_radius":
            cut = np.abs(geom.dx) > R
        else:
            cut = np.zeros_like(on)
        return np.where(on, ratio, 0.0), d_mm, on, cut

    def engaged(self, geom: PairGeometry) -> np.ndarray:
        """True where P > 0 on the first lobe and not cut off (with "ratio", whose
        cut-off leaves F_x on: where P > 0 on the first lobe), shape (P,)."""
        _, _, on, cut = self._load(geom)
        return on if self.transverse == "ratio" else on & ~cut

    def forces(self, geom: PairGeometry) -> np.ndarray:
        """Force on the top pillar, N, shape (P, 2)."""
        ratio, d_mm, _, cut = self._load(geom)
        alpha = self.alpha
        p = ratio * d_mm / alpha**2                    # P / alpha^2 >= 0, N
        if self.transverse == "ratio":
            delta_x = 2 * geom.radius - np.abs(geom.dx)
            f_x = np.sign(geom.dx) * ratio * (1e3 * alpha * delta_x) / alpha**2
            f_y = np.where(cut, 0.0, -geom.s * p)
        else:
            p = np.where(cut, 0.0, p)
            f_y = -geom.s * p
            f_x = _contact_x(p, geom) if self.transverse == "contact" else 0.0 * p
        return f_y[:, None] * geom.e_s + f_x[:, None] * geom.e_x

    def stiffness(self, geom: PairGeometry) -> np.ndarray:
        """``|dP/d delta| 1e3 / alpha`` where engaged, else 0, N/m, shape (P,)."""
        _, d_mm, on, cut = self._load(geom)
        keep = on if self.transverse == "ratio" else on & ~cut
        slope = np.abs(_quartic_slope(self._coef, d_mm)) * 1e3 / self.alpha
        return np.where(keep, slope, 0.0)

    def stiffness_bound(self, pillars: Pillars) -> float:
        """``max |dP/d delta| 1e3 / alpha`` (times 4 for ``"contact"``), N/m.

        The maximum is over ``[0, min(lobe end, 1e3 alpha 4R)]`` (the geometric
        maximum of delta_y is 4R).  By the mean-value theorem it also bounds
        ``P / delta``, the slope of the "ratio" F_x in delta_x.  The factor 4 of
        "contact" is that of :meth:`BendingLaw.stiffness_bound` (contact normals
        within 60 degrees of e_s).
        """
        self.check(pillars)
        coef = self._coef
        lo, hi = self._lobe
        if hi <= lo:
            return 0.0
        top = min(hi, 1e3 * self.alpha * 4 * pillars.radius)
        p1, p2, p3, _ = coef
        candidates = [0.0, top]
        candidates += [r for r in _positive_real_roots([12 * p1, 6 * p2, 2 * p3])
                       if r < top]
        slope = max(abs(_quartic_slope(coef, x)) for x in candidates)
        factor = 4.0 if self.transverse == "contact" else 1.0
        return float(factor * slope * 1e3 / self.alpha)

    def summary(self) -> dict:
        """``{"law": "quartic", <every parameter>}`` (JSON-able; table as rows)."""
        return _summary(self)


def _check_table(table, name="table"):
    try:
        arr = np.array(table, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: got {table!r}; expected a numeric array of shape "
                         "(K, 5)") from None
    if arr.ndim != 2 or arr.shape[1] != 5 or arr.shape[0] < 1:
        raise ValueError(f"{name}: got shape {arr.shape}; expected (K, 5) with K >= 1 "
                         "rows [h_c_mm, p1, p2, p3, p4]")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: got non-finite entries; expected finite values")
    big = np.abs(arr[:, 1:]) > MAX_COEFFICIENT
    if big.any():
        r, c = (int(i) for i in np.argwhere(big)[0])
        column = ("p" if name == "table" else "q") + str(c + 1)
        raise ValueError(f"{name}: got {float(arr[r, c + 1])!r} in column {column} (row "
                         f"h_c_mm = {float(arr[r, 0])!r}); expected |coefficient| <= "
                         f"{MAX_COEFFICIENT:.0e} (a fit in N and mm: the forces and "
                         "their squares must stay finite)")
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise ValueError(f"{name}: got h_c column {arr[:, 0].tolist()}; expected "
                         "strictly increasing h_c (no duplicates)")
    if arr[0, 0] <= 0:
        raise ValueError(f"{name}: got h_c = {arr[0, 0]!r} mm; expected positive h_c")
    arr.setflags(write=False)
    return arr


#: Largest magnitude of a quartic coefficient (N/mm^k): fits of single-pair tests
#: are ~1e-3 to 1e-1; far larger ones overflow the forces (and np.roots).
MAX_COEFFICIENT = 1e100


def _interpolate_coefficients(table, h_c, alpha, name="table"):
    h_mm = 1e3 * alpha * h_c
    lo, hi = float(table[0, 0]), float(table[-1, 0])
    rtol = 1e-9  # absorbs the rounding of the m -> mm conversion
    if not (lo * (1 - rtol) <= h_mm <= hi * (1 + rtol)):
        what = "table's" if name == "table" else f"{name}'s"
        raise ValueError(
            f"h_c: got {h_c!r} m, i.e. {h_mm!r} mm at the fit scale (alpha = {alpha}); "
            f"expected a value within the {what} range [{lo}, {hi}] mm, i.e. "
            f"[{lo * 1e-3 / alpha!r}, {hi * 1e-3 / alpha!r}] m")
    h_mm = min(max(h_mm, lo), hi)
    return np.array([np.interp(h_mm, table[:, 0], table[:, k]) for k in range(1, 5)])


def _cubic(coef, x):
    """P(delta) / delta = p1 x^3 + p2 x^2 + p3 x + p4."""
    p1, p2, p3, p4 = coef
    return ((p1 * x + p2) * x + p3) * x + p4


def _quartic_slope(coef, x):
    """dP/d delta = 4 p1 x^3 + 3 p2 x^2 + 2 p3 x + p4."""
    p1, p2, p3, p4 = coef
    return ((4 * p1 * x + 3 * p2) * x + 2 * p3) * x + p4


def _positive_real_roots(poly):
    """Sorted distinct positive real roots of a polynomial (highest power first)."""
    poly = np.asarray(poly, dtype=float)
    if not np.any(poly):
        return np.empty(0)
    r = np.roots(poly / np.max(np.abs(poly)))      # scaled: no overflow in the ratios
    scale = np.maximum(1.0, np.abs(r))
    real = r.real[(np.abs(r.imag) <= 1e-7 * scale) & (r.real > 0)]
    return np.unique(real)


def first_lobe(coef):
    """(start, end) in mm of the first interval of delta > 0 with P(delta) > 0.

    ``coef`` = (p1, p2, p3, p4) of ``P = p1 d^4 + p2 d^3 + p3 d^2 + p4 d``; end may be
    inf, and (0, 0) means P has no positive lobe.
    """
    edges = np.concatenate([[0.0], _positive_real_roots(coef), [np.inf]])
    for a, b in zip(edges[:-1], edges[1:]):
        mid = 2 * a + 1 if np.isinf(b) else 0.5 * (a + b)
        if _cubic(coef, mid) > 0:
            return (float(a), float(b))
    return (0.0, 0.0)


# ------------------------------------------------------------------ registry
#: TOML name -> law class.  A new law: one class implementing PairLaw + one line here.
LAWS = {"bending": BendingLaw, "beam": BeamLaw, "quartic": QuarticLaw, "rod": RodLaw,
        "table": TableLaw}


def law_name(law) -> str:
    """Registry name of a law (or of a law class); the class name if unregistered."""
    cls = law if isinstance(law, type) else type(law)
    for name, c in LAWS.items():
        if c is cls:
            return name
    return cls.__name__


def check_law(law, pillars: Pillars) -> None:
    """Check that ``law`` is a registered pair law fitting the pillar geometry.

    Raises
    ------
    ValueError
        If ``type(law)`` is not in :data:`LAWS`, ``pillars`` is not Pillars, or
        the law's own :meth:`PairLaw.check` fails (h_c not in (0, h_p], ...).
    """
    if type(law) not in LAWS.values():
        raise ValueError(f"law: got {type(law).__name__}; expected one of "
                         f"{[t.__name__ for t in LAWS.values()]} (registered in "
                         "fftpillar.contact.LAWS)")
    if not isinstance(pillars, Pillars):
        raise ValueError(f"pillars: got {type(pillars).__name__}; expected Pillars")
    law.check(pillars)


def gap_length(law, pillars: Pillars) -> float:
    """2L of a law's normal-force balance, m: ``law.gap_length``, else by
    ``law.gap_rule`` (``"tilt"``: ``2h_p - h_c``; ``"cantilever"``:
    ``(2h_p - h_c)/1.5``); :meth:`NormalBalance.gap` of ``law.balance``.

    Raises
    ------
    ValueError
        If the law has no normal-force balance (its N is its own).
    """
    check_law(law, pillars)
    balance = getattr(law, "balance", None)
    if not isinstance(balance, NormalBalance):
        raise ValueError(f"law: got {law_name(law)!r}, whose normal force is its own; "
                         "expected a law with a normal-force balance (bending, beam, "
                         "quartic)")
    return balance.gap(pillars, law.h_c)


def normal_force(force, delta_y, gap, mu) -> np.ndarray:
    """Normal force of each pair, N, shape (P,): ``|F| (t - mu)/(1 + mu t)``,
    ``t = delta_y / gap`` (positive pushes the arrays apart).

    Parameters
    ----------
    force : ndarray, shape (P, 2)
        In-plane pair force, N.
    delta_y : ndarray, shape (P,)
        Shear displacement, m.
    gap : float
        2L, m.
    mu : float
        Normal-balance friction coefficient.
    """
    magnitude = np.hypot(force[:, 0], force[:, 1])
    tan_a = delta_y / gap
    return magnitude * (tan_a - mu) / (1 + mu * tan_a)


# --------------------------------------------------------------- pair forces
@dataclass(frozen=True, eq=False)
class PairForces:
    """Per-pair results of :func:`pair_forces` (P pairs).

    Attributes
    ----------
    force : ndarray, shape (P, 2)
        In-plane force on the top pillar, N (the bottom pillar gets minus it).
    normal : ndarray, shape (P,)
        Normal force of the pair (:meth:`PairLaw.normal_forces`: the law's own, or
        the balance's), N; positive pushes the arrays apart; 0 where no force acts.
    delta_y : ndarray, shape (P,)
        Shear displacement ``s dy + sqrt(4R^2 - dx^2)``, m; 0 for inactive pairs.
    stiffness : ndarray, shape (P,)
        Pair stiffness estimate |dF/d delta|, N/m (:meth:`PairLaw.stiffness`).
    active : ndarray of bool, shape (P,)
        True where ``d <= 2R``.
    engaged : ndarray of bool, shape (P,)
        True where the pair is on its loaded branch (:meth:`PairLaw.engaged`).
    """

    force: np.ndarray
    normal: np.ndarray
    delta_y: np.ndarray
    stiffness: np.ndarray
    active: np.ndarray
    engaged: np.ndarray


def pair_forces(law, rel, pillars: Pillars, *, direction=(0.0, 1.0),
                sense: int = 1) -> PairForces:
    """Pair forces on the top pillars, normal forces and pair stiffnesses.

    Parameters
    ----------
    law : PairLaw
        A registered pair force law (:data:`LAWS`).
    rel : array_like, shape (P, 2)
        ``x_i - x_j`` for each pair (top minus bottom, minimum image), m.
    pillars : Pillars
        Pillar geometry and material.
    direction : array_like, shape (2,), keyword-only
        Sliding direction e_s (normalised here); default +y.
    sense : {1, -1}, keyword-only
        Sliding sense s: +1 when the top array moves along +e_s.

    Returns
    -------
    PairForces
        ``force`` (P, 2) N on the top pillar, ``normal`` (P,) N, ``delta_y`` (P,) m,
        ``stiffness`` (P,) N/m, ``active`` and ``engaged`` (P,) bool.
    """
    check_law(law, pillars)
    geom = pair_geometry(rel, pillars, direction, sense)
    force = np.asarray(law.forces(geom), dtype=float)
    normal = np.asarray(_normal_forces(law)(geom, force), dtype=float)
    return PairForces(force=force, normal=normal, delta_y=geom.delta_y,
                      stiffness=np.asarray(law.stiffness(geom), dtype=float),
                      active=geom.active,
                      engaged=np.asarray(law.engaged(geom), dtype=bool))


def _normal_forces(law):
    """``law.normal_forces``; for a law written to the old protocol (attributes
    ``mu``, ``gap_length``, ``gap_rule``, no ``normal_forces``) the balance of those
    attributes, with a DeprecationWarning."""
    method = getattr(law, "normal_forces", None)
    if method is not None:
        return method
    warnings.warn(f"{type(law).__name__}: a pair law without normal_forces(geom, force) "
                  "is deprecated; the normal-force balance of its mu, gap_length and "
                  "gap_rule is used (give it normal_forces, e.g. through "
                  "fftpillar.laws.NormalBalance)", DeprecationWarning, stacklevel=3)
    balance = NormalBalance(law.mu, law.gap_length, law.gap_rule)
    return lambda geom, force: balance.normal(force, geom.delta_y, geom.pillars, law.h_c)


def h_c_range(law, pillars: Pillars) -> tuple:
    """``law.h_c_range(pillars)`` (m); for a law without it (deprecated, with a
    DeprecationWarning) ``(H_C_MIN_FRACTION h_p, h_p)``."""
    check_law(law, pillars)
    method = getattr(law, "h_c_range", None)
    if method is not None:
        lo, hi = method(pillars)
        return float(lo), float(hi)
    warnings.warn(f"{type(law).__name__}: a pair law without h_c_range(pillars) is "
                  "deprecated; (H_C_MIN_FRACTION h_p, h_p) is used",
                  DeprecationWarning, stacklevel=2)
    return H_C_MIN_FRACTION * pillars.height, pillars.height


def law_stiffness(law, pillars: Pillars) -> float:
    """Upper bound of the pair stiffness, N/m, for stable explicit time steps
    (:meth:`PairLaw.stiffness_bound` of ``law``)."""
    check_law(law, pillars)
    return float(law.stiffness_bound(pillars))
