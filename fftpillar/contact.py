"""Pillar-pillar contact: pair search, pair force laws and per-pillar sums.

Conventions
-----------
SI units throughout: lengths in m, forces in N, moduli in Pa, stiffnesses in N/m,
angles in rad.  Per-site arrays are float64 of shape (N, 2), in-plane (x, y).

"Top" pillars ``i`` belong to the upper substrate (layer II), "bottom" pillars ``j``
to the lower one (layer III).  For a pair (i, j)

    rel = x_i - x_j                                             (m)

is the in-plane vector from the bottom pillar's current base position to the top
one's (minimum image in periodic cells), ``d = |rel|`` and ``n = rel / d``.  The
sliding direction is the unit vector ``e_s`` (default +y) and the sliding sense is
``s = +1`` or ``-1``.  "y" components are along ``e_s`` and "x" components across
it, along ``e_x = e_s`` rotated by -90 degrees (``e_s = (0, 1)`` gives
``e_x = (1, 0)``):

    dy = rel . e_s,   dx = rel . e_x.

Every force returned for a pair is the force ON THE TOP pillar; the bottom pillar
receives minus it (:func:`assemble`), so Newton's third law holds by construction.
A pair is active when ``d <= 2R`` (:ref:`model-contact`).

The pair force laws, their protocol :class:`~fftpillar.laws.PairLaw`, the per-pair
geometry, the normal-force balance and the registry :data:`LAWS` live in
:mod:`fftpillar.laws` (the tabulated laws in :mod:`fftpillar.tablelaw`) and are
re-exported here:

:class:`RodLaw` (``"rod"``, the default)
    Ours: the table of the geometrically exact single-pair solver, with its own
    normal force (:mod:`fftpillar.tablelaw`).
:class:`BendingLaw` (``"bending"``)
    Ours, of the paper's class (the former default): Timoshenko pair
    stiffness through the encounter, released at a mechanical limit from beam
    mechanics.
:class:`BeamLaw` (``"beam"``)
    Ours, an option: central repulsion plus Coulomb friction.
:class:`QuarticLaw` (``"quartic"``)
    The paper's empirical law (Kaur et al., Langmuir 2026) with user-supplied
    fit coefficients (the paper's values are not public; no table is shipped),
    optionally with a fitted normal force.
:class:`TableLaw` (``"table"``)
    A single-pair table given as data.

The normal force of a pair is the law's (:meth:`PairLaw.normal_forces`); the
bending, beam and quartic laws take it from the balance :class:`NormalBalance`.

References
----------
Kaur, Xiao, Karnal, Hui, Jagota, "A Layer-Based Model for Frictional Sliding of
Pillar Arrays", Langmuir (2026), doi:10.1021/acs.langmuir.5c05261.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from . import _contactpass, _search
from ._validate import positive as _positive
from ._validate import vectors as _vectors
from .tablelaw import offset_buckets
from .laws import (H_C_MIN_FRACTION, LAWS, BeamLaw, BendingLaw, NormalBalance, PairForces,
                   PairGeometry, PairLaw, Pillars, QuarticLaw, RodLaw, TableLaw,
                   beam_compliance, check_law, gap_length, h_c_range, law_name,
                   law_stiffness, normal_force, pair_forces, pair_geometry, timoshenko)

__all__ = [
    "Pillars",
    "PairLaw",
    "PairGeometry",
    "BendingLaw",
    "BeamLaw",
    "QuarticLaw",
    "RodLaw",
    "TableLaw",
    "NormalBalance",
    "LAWS",
    "law_name",
    "PairForces",
    "check_law",
    "beam_compliance",
    "timoshenko",
    "gap_length",
    "normal_force",
    "h_c_range",
    "H_C_MIN_FRACTION",
    "find_pairs",
    "pair_geometry",
    "pair_forces",
    "law_stiffness",
    "assemble",
    "relative_shear",
    "FusedLaw",
    "fused_law",
]

# Most bins of the candidate search per bottom pillar [choice]: cells of ~2R
# hold ~0.8 pillars at R = a/4; more bins than pillars only cost memory.
_BINS_PER_PILLAR = 4

# Coordinates below this (m) give a finite spread D in find_pairs (the squares of
# the minimum-image sums stay far from overflow), so without max_spread D is not
# computed: it could only fail the finiteness test.
_SURELY_FINITE = 1e150


# ----------------------------------------------------------------- pair search
def find_pairs(x_top, x_bot, bottom, cutoff: float, *, max_spread: float | None = None,
               candidates=None):
    """All (top, bottom) pillar pairs closer than ``cutoff``, in O(N).

    A compiled cell list (:mod:`fftpillar._search`) proposes candidates: the bottom
    pillars are sorted into bins of about ``cutoff`` (in the cell's own frame for
    periodic layers, so every image is reached; over the bottom pillars' bounding
    box for open patches), and each top pillar visits the bins its disk of radius
    ``cutoff`` (widened by 1e-9 relative) touches.  Of these, a pair is kept when
    ``np.hypot`` of its minimum-image separation (``bottom.minimum_image``) is at
    most ``cutoff``: the pairs and separations are those of that one exact test,
    whatever the bins (the widening is far above rounding, so no pair is missed).
    Cost O(N + M) whatever the displacements; works for open patches (any mask)
    and periodic layers of any cell shape (a pair reached through several images
    is kept once, with the minimum-image separation).  No all-pairs search.

    Parameters
    ----------
    x_top : array_like, shape (N, 2)
        Current base positions of the top pillars, m.
    x_bot : array_like, shape (M, 2)
        Current base positions of the bottom pillars, m; row j belongs to site j
        of ``bottom``.
    bottom : Layer
        The bottom layer (anything with ``positions``, ``spacing``,
        ``minimum_image`` and ``cell_vectors``, None for an open patch, as in
        :class:`fftpillar.lattice.Layer`).
    cutoff : float
        Search radius, m (2R for the contact laws).  In periodic cells it should be
        below half the cell size, so that the minimum image is the only candidate.
    max_spread : float, optional
        Largest D accepted, m (None: no limit), D the largest distance of one
        bottom pillar's displacement from its reference site (minimum image) from
        the mean of these displacements.  Beyond it the search raises
        ``OverflowError``: a diverging solver is stopped here instead of
        continuing from an absurd state.
    candidates : (ndarray, ndarray), optional
        Candidate pairs ``(i, j)`` (int64, sorted by (i, j), no repeats) known to
        contain every pair within ``cutoff``, e.g. a Verlet list of a larger cutoff
        built where no pillar has since moved by more than half the difference:
        the exact test is applied to them instead of a new cell-list pass (the
        result is the same).

    Returns
    -------
    i : ndarray of int64, shape (P,)
        Top pillar of each pair.
    j : ndarray of int64, shape (P,)
        Bottom pillar of each pair.
    rel : ndarray of float64, shape (P, 2)
        ``x_i - x_j`` (minimum image), m, with ``|rel| <= cutoff``.
        Pairs are sorted by (i, j).
    """
    cutoff = _positive("cutoff", cutoff)
    ref = np.asarray(bottom.positions, dtype=float)
    x_top = _vectors("x_top", x_top)
    x_bot = _vectors("x_bot", x_bot, ref.shape[0])
    n_top, n_bot = x_top.shape[0], x_bot.shape[0]
    empty = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty((0, 2)))
    if n_top == 0 or n_bot == 0:
        return empty

    cell = bottom.cell_vectors
    if max_spread is not None or not (np.abs(x_bot).max() < _SURELY_FINITE
                                      and np.abs(ref).max() < _SURELY_FINITE):
        if not _spread_surely_within(x_bot, ref, cell, max_spread):
            _check_spread(x_bot, ref, bottom, max_spread)
    if candidates is None:
        i, j = _candidate_pairs(x_top, x_bot, cell, cutoff)
    else:
        i, j = (np.ascontiguousarray(c, dtype=np.int64) for c in candidates)
    r = np.asarray(bottom.minimum_image(_search.differences(x_top, x_bot, i, j)),
                   dtype=float)
    keep = np.hypot(r[:, 0], r[:, 1]) <= cutoff
    return i[keep], j[keep], r[keep]


def _spread_surely_within(x_bot, ref, cell_vectors, max_spread) -> bool:
    """Whether the spread D of :func:`find_pairs` is surely finite and at most
    ``max_spread`` (None: no limit), from the compiled estimate
    :func:`fftpillar._search.spread` and a bound on its rounding; False when it
    cannot tell (the exact evaluation, :func:`_check_spread`, decides then).

    The estimate skips the minimum image, exact where every displacement is below
    half the shortest cell vector (lambda_1 >= max_k min(|b_k|, area / |b_k|)).
    Its difference from D is rounding: of the mean of M terms (M u max|d|, u =
    2^-53, for either summation order) and of a minimum image (a few u (|d| +
    |V|)); the bound used, 1e-15 (M + 100) (max|d| + |V|), is above both.
    """
    if cell_vectors is None:
        reach, size = math.inf, 0.0
    else:
        V = np.asarray(cell_vectors, dtype=float)
        area = abs(float(np.linalg.det(V)))
        norms = np.hypot(V[0], V[1])                   # column lengths, m
        reach = 0.5 * (1 - 1e-6) * max(min(b, area / b) for b in norms)
        size = float(norms.sum())
    est, big, ok = _search.spread(x_bot, ref, reach)
    if not ok:
        return False
    tol = 1e-15 * (x_bot.shape[0] + 100) * (big + size)
    limit = math.inf if max_spread is None else max_spread
    return math.isfinite(est) and est + tol < limit


def _check_spread(x_bot, ref, bottom, max_spread):
    """``OverflowError`` if the spread D of :func:`find_pairs` exceeds ``max_spread``
    (None: if it is not finite)."""
    a = float(bottom.spacing)
    disp = np.asarray(bottom.minimum_image(x_bot - ref), dtype=float)
    shift = disp.mean(axis=0)
    disp -= shift
    spread = float(np.max(np.hypot(disp[:, 0], disp[:, 1])))
    if not math.isfinite(spread) or (max_spread is not None and spread > max_spread):
        worst = int(np.nanargmax(np.where(np.isfinite(disp).all(axis=1),
                                          np.hypot(disp[:, 0], disp[:, 1]), np.inf)))
        raise OverflowError(
            f"pair search: bottom pillar {worst} is displaced {spread:.3e} m from the "
            f"layer's mean displacement, beyond max_spread {max_spread!r} m "
            f"({spread / a:.3g} spacings); the state is out of range")


def _candidate_pairs(x_top, x_bot, cell_vectors, cutoff):
    """Sorted candidate pairs (i, j) of :func:`find_pairs` (a superset of the pairs).

    Sets up the frame and bins of :func:`fftpillar._search.candidates`: the cell
    (``cell_vectors``, columns, m) or the bottom pillars' bounding box (None), cut
    into bins of at least ``cutoff`` across, at most ``_BINS_PER_PILLAR`` per
    bottom pillar.
    """
    lo = x_bot.min(axis=0)
    hi = x_bot.max(axis=0)
    if cell_vectors is None:
        ext = np.maximum(hi - lo, cutoff)
        W = np.diag(1.0 / ext)
        V = np.diag(ext)
        origin = lo
        periodic = False
    else:
        V = np.asarray(cell_vectors, dtype=float)
        W = np.linalg.inv(V)
        origin = np.zeros(2)
        periodic = True
    width = np.hypot(W[:, 0], W[:, 1]) * cutoff          # one cutoff in frame units
    most = _BINS_PER_PILLAR * x_bot.shape[0] + 16
    n = np.clip(np.floor(1.0 / width), 1, most).astype(np.int64)
    while int(n[0]) * int(n[1]) > most:
        n = np.maximum(1, n // 2)
    scale = float(np.abs(np.concatenate([lo, hi])).max() + np.abs(V).sum())
    return _search.candidates(
        np.ascontiguousarray(x_top), np.ascontiguousarray(x_bot),
        float(origin[0]), float(origin[1]), np.ascontiguousarray(W.ravel()),
        np.ascontiguousarray(V.ravel()), periodic, float(cutoff), scale,
        int(n[0]), int(n[1]))


# -------------------------------------------------------------- per-node sums
def assemble(i, j, force, n_top: int, n_bot: int):
    """Sum pair forces onto the pillars (Newton's third law by construction).

    Parameters
    ----------
    i, j : array_like of int, shape (P,)
        Top and bottom pillar of each pair.
    force : array_like, shape (P, 2)
        Force on the top pillar of each pair, N.
    n_top, n_bot : int
        Number of top and bottom pillars.

    Returns
    -------
    F_top : ndarray, shape (n_top, 2)
        Total pair force on each top pillar, N.
    F_bot : ndarray, shape (n_bot, 2)
        Total pair force on each bottom pillar (the reactions), N.
    """
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    force = _vectors("force", force, i.shape[0])
    if j.shape != i.shape:
        raise ValueError(f"j: got shape {j.shape}; expected {i.shape} like i")
    F_top = np.stack([np.bincount(i, weights=force[:, c], minlength=n_top)
                      for c in range(2)], axis=1)
    F_bot = -np.stack([np.bincount(j, weights=force[:, c], minlength=n_bot)
                       for c in range(2)], axis=1)
    if F_top.shape[0] != n_top or F_bot.shape[0] != n_bot:
        raise ValueError("i, j: pillar index out of range for n_top, n_bot")
    return F_top, F_bot


def relative_shear(i, delta_y, active, n_top: int) -> np.ndarray:
    """Relative shear displacement of each top pillar to its partner (moire maps).

    For each top pillar, the shear displacement delta_y of its active pair with
    the largest delta_y; 0 for pillars without an active pair (:ref:`model-observables`).

    Parameters
    ----------
    i : array_like of int, shape (P,)
        Top pillar of each pair.
    delta_y : array_like, shape (P,)
        Shear displacement of each pair, m (``PairForces.delta_y``).
    active : array_like of bool, shape (P,)
        Pairs that interact (``PairForces.active``).
    n_top : int
        Number of top pillars.

    Returns
    -------
    ndarray, shape (n_top,)
        Relative shear displacement, m.
    """
    i = np.asarray(i, dtype=np.int64)
    delta_y = np.asarray(delta_y, dtype=float)
    active = np.asarray(active, dtype=bool)
    for name, arr in (("delta_y", delta_y), ("active", active)):
        if arr.shape != i.shape:
            raise ValueError(f"{name}: got shape {arr.shape}; expected {i.shape} like i")
    out = np.full(int(n_top), -np.inf)
    np.maximum.at(out, i[active], delta_y[active])
    out[np.isinf(out)] = 0.0
    return out


# ------------------------------------------------------- the fused contact pass
class FusedLaw(NamedTuple):
    """A pair law as the compiled contact pass takes it (:func:`fused_law`).

    Attributes
    ----------
    kind : int
        :data:`fftpillar._contactpass.BENDING`, ``BEAM``, ``QUARTIC`` or ``TABLE``.
    prm : ndarray, shape (n,)
        The law's parameters (:mod:`fftpillar._contactpass`), SI units.
    offsets, fractions, release : ndarray, shapes (K,), (M,), (K,)
        The table of a tabulated law (m, -, m); placeholders otherwise.
    buckets : ndarray of int64, shape (B,)
        The offsets' bucket table (:func:`fftpillar.tablelaw.offset_buckets`);
        a placeholder for the other laws.
    force, normal : ndarray, shape (K, M)
        Its tabulated P and N, N; placeholders otherwise.
    """

    kind: int
    prm: np.ndarray
    offsets: np.ndarray
    buckets: np.ndarray
    fractions: np.ndarray
    release: np.ndarray
    force: np.ndarray
    normal: np.ndarray


_NO_TABLE = (np.zeros(2), np.zeros(2, dtype=np.int64), np.zeros(2), np.zeros(2),
             np.zeros((2, 2)), np.zeros((2, 2)))


def fused_law(law, pillars: Pillars) -> FusedLaw | None:
    """The parameters of ``law`` for :func:`fftpillar._contactpass.contact_pass`.

    The built-in laws (bending, beam, quartic, rod, table) have them: the numbers
    their ``forces``, ``engaged`` and ``stiffness`` use, computed by the law's own
    methods (the same floats), so that the compiled pass reproduces the law bit for
    bit.  None for a law registered in :data:`LAWS` later (the numpy path, which
    calls the law's own methods, evaluates it).

    Parameters
    ----------
    law : PairLaw
        A registered law (:func:`check_law`).
    pillars : Pillars

    Returns
    -------
    FusedLaw or None
    """
    check_law(law, pillars)
    cp = _contactpass
    if isinstance(law, BendingLaw):
        prm = [law.pair_stiffness(pillars), law.release_displacement(pillars),
               law.stick_offset(pillars), float(law.transverse == "contact")]
        return FusedLaw(cp.BENDING, np.array(prm, dtype=float), *_NO_TABLE)
    if isinstance(law, BeamLaw):
        prm = [law.pair_stiffness(pillars), float(law.friction), law.friction_mu,
               law.eps**2]
        return FusedLaw(cp.BEAM, np.array(prm, dtype=float), *_NO_TABLE)
    if isinstance(law, QuarticLaw):
        p1, p2, p3, p4 = law.coefficients
        lo, hi = law.lobe
        rule = {"never": 0.0, "offset_gt_radius": 1.0, "overlap_gt_radius": 2.0}
        side = {"zero": 0.0, "contact": 1.0, "ratio": 2.0}
        alpha = law.alpha
        # 4 * p1, 3 * p2, 2 * p3: the scalar products of laws._quartic_slope
        prm = [1e3 * alpha, p1, p2, p3, p4, lo, hi, rule[law.cutoff_rule],
               side[law.transverse], alpha**2, alpha, 4 * p1, 3 * p2, 2 * p3]
        return FusedLaw(cp.QUARTIC, np.array(prm, dtype=float), *_NO_TABLE)
    if not isinstance(law, (RodLaw, TableLaw)):
        return None
    table = law.table(pillars) if isinstance(law, RodLaw) else law.table
    return FusedLaw(cp.TABLE, np.zeros(1), table.offsets, offset_buckets(table),
                    table.fractions, table.release, table.force, table.normal)
