"""Load control: slide at a prescribed normal stress instead of a fixed h_c.

In the experiments the normal load is held by a PID loop and friction stress is
plotted against normal stress; in the model the height of contact h_c is an input
and the normal stress an output (the model document, section normal force).  With
``Drive(normal_stress=...)`` (or ``[drive] normal_stress`` in a run file, Pa) h_c
becomes the unknown, found in one of two ways (``Drive.load_control``):

``"window"`` (default)
    The h_c whose mean normal stress over the steady window equals the target.
    Each evaluation is a whole slide of the same case at one h_c; the root is
    bracketed between the ends of the law's h_c range (:func:`h_c_bounds`) and
    found with Brent's method (:func:`scipy.optimize.brentq`), stopped as soon
    as an evaluated slide is within :data:`WINDOW_RTOL` of the target.  A
    target outside the values the two ends reach is refused with the reachable
    range.  The search (:func:`search_window`) asks one evaluator
    ``h_c -> TrialRun``; the evaluators, in memory and on disk, are in
    :mod:`fftpillar.evaluate`.
``"increment"``
    h_c is adjusted at every increment so that the instantaneous normal stress
    holds the target, the analogue of the experiment's PID loop: from the
    previous equilibrium and h_c, the increment is relaxed at trial values of
    h_c (secant steps, then Brent once bracketed) until its normal stress is
    within :data:`INCREMENT_RTOL` of the target.  Each increment depends only on
    the previous equilibrium and h_c, so a resumed slide equals an
    uninterrupted one.  Increments where no h_c in range reaches the target
    (e.g. no pillar in contact, or the normal stress jumps across the target
    as h_c crosses a release threshold of the law) keep the h_c nearest it and
    are flagged (``held = False``).  The per-increment h_c is the ``h_c`` column of the
    curve.

Either way the achieved mean normal stress over the steady window is compared
with the target: :func:`accepted` within :data:`ACCEPT_RTOL` (2 %).  h_c changes
only the pair law (its stiffness through the lever arm, the bending angle through
the gap 2L = 2 h_p - h_c, the quartic's interpolated row): the substrates are
built once and shared by all values (:func:`model_with_law`).  The Python API
(:func:`fftpillar.slide_at_normal_stress`) is :mod:`fftpillar.evaluate`'s.

Units: SI (m, N, Pa).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from . import contact, sliding
from ._window import window_mean
from .model import Model
from .trials import TargetUnreachable, TrialRun, TrialStopped

__all__ = ["H_C_MIN_FRACTION", "WINDOW_RTOL", "INCREMENT_RTOL", "ACCEPT_RTOL",
           "ControlledIncrement", "Trial", "TrialRun", "TrialStopped",
           "TargetUnreachable", "h_c_bounds", "model_with_law", "find_h_c",
           "search_window", "islide_at_normal_stress", "steady_window", "mean_over",
           "accepted"]

#: Smallest h_c tried for laws without a tabulated range, as a fraction of the
#: pillar height h_p [choice: "small h_c"; below it the pair law barely depends
#: on h_c any more].
H_C_MIN_FRACTION = contact.H_C_MIN_FRACTION
#: The window search stops at a slide whose mean normal stress is within this
#: fraction of the target [choice: 4x inside ACCEPT_RTOL].
WINDOW_RTOL = 0.005
#: Per-increment tolerance of the "increment" mode (fraction of the target).
INCREMENT_RTOL = 0.005
#: The achieved mean normal stress is accepted within this fraction of the target.
ACCEPT_RTOL = 0.02
#: Most relaxations of one increment in the "increment" mode (about; the last
#: Brent step may add a few).
MAX_INCREMENT_TRIALS = 16


def h_c_bounds(law, pillars: contact.Pillars) -> tuple[float, float]:
    """The range of h_c load control searches, m: the law's own
    :meth:`~fftpillar.laws.PairLaw.h_c_range` (quartic law: the table's h_c range at
    the simulation scale, capped at h_p; bending, beam, rod:
    ``[H_C_MIN_FRACTION h_p, h_p]``).

    Raises
    ------
    ValueError
        If the range is empty (a table law of one h_c, a quartic table with fewer
        than two rows within h_p).
    """
    lo, hi = contact.h_c_range(law, pillars)
    if not lo < hi:
        raise ValueError(f"h_c: the {contact.law_name(law)} law covers h_c in [{lo!r}, "
                         f"{hi!r}] m; load control needs a range of h_c")
    return lo, hi


def model_with_law(model: Model, law) -> Model:
    """A shallow copy of ``model`` with another pair law (substrates shared)."""
    contact.check_law(law, model.pillars)
    m = copy.copy(model)
    m.law = law
    return m


def accepted(target: float, achieved: float) -> bool:
    """Whether a mean normal stress ``achieved`` holds ``target`` (both Pa): within
    :data:`ACCEPT_RTOL` of it (NaN never does)."""
    err = (achieved - target) / target if math.isfinite(achieved) else math.nan
    return bool(math.isfinite(err) and abs(err) <= ACCEPT_RTOL)


def steady_window(drive: sliding.Drive) -> tuple[float, float]:
    """The default steady window: the second half of the travel, m."""
    return (drive.start + 0.5 * drive.travel, drive.start + drive.travel)


def mean_over(drive_values, values, window) -> float:
    """Mean of ``values`` over the increments whose drive lies in ``window`` (NaN if none).

    The window edges are widened by 1e-12 relative, as in
    :func:`fftpillar.runner.steady_means` (both use :func:`fftpillar._window.window_mean`).
    """
    return window_mean(drive_values, values, window)


# ------------------------------------------------------------- window mode
@dataclass(frozen=True)
class Trial:
    """One slide of the window search: its h_c (m) and mean normal stress (Pa)."""

    h_c: float
    mean_normal_stress: float


class _Found(Exception):
    def __init__(self, h):
        super().__init__(h)
        self.h = h


def find_h_c(evaluate, target: float, bounds, *, rtol: float = WINDOW_RTOL):
    """The h_c at which ``evaluate(h_c)`` (a mean normal stress, Pa) is ``target``.

    Parameters
    ----------
    evaluate : callable
        ``h_c (m) -> mean normal stress (Pa)``; called at most once per value.
    target : float
        Pa (> 0).
    bounds : pair of float
        (h_lo, h_hi), m.
    rtol : float, optional
        Stop at the first evaluation within ``rtol * target`` of the target.

    Returns
    -------
    h_c : float
        The evaluated h_c nearest the target (m).
    trials : list of Trial
        Every evaluation, in order.

    Raises
    ------
    ValueError
        When the target is not between the values at the two ends (one line,
        naming the reachable range: :class:`TargetUnreachable`).
    """
    lo, hi = (float(b) for b in bounds)
    trials = []
    cache = {}

    def g(h):
        h = float(h)
        if h not in cache:
            cache[h] = float(evaluate(h))
            trials.append(Trial(h, cache[h]))
        value = cache[h] - target
        if math.isfinite(value) and abs(value) <= rtol * abs(target):
            raise _Found(h)
        return value

    try:
        g_lo, g_hi = g(lo), g(hi)
        if not (math.isfinite(g_lo) and math.isfinite(g_hi)):
            raise ValueError(f"normal_stress: the slide at an end of the h_c range gave "
                             f"no mean normal stress (h_c = {lo!r} m: {cache[lo]!r} Pa, "
                             f"h_c = {hi!r} m: {cache[hi]!r} Pa); check the steady window")
        if g_lo * g_hi > 0:
            s_lo, s_hi = cache[lo], cache[hi]
            raise TargetUnreachable(
                f"normal_stress: target {target!r} Pa is outside what the law reaches "
                f"between h_c = {lo:.4g} m and {hi:.4g} m: mean normal stress "
                f"{s_lo:.4g} Pa to {s_hi:.4g} Pa over the steady window; choose a target "
                "in that range (or another law / geometry)")
        xtol = 1e-6 * (hi - lo)
        brentq(g, lo, hi, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=60)
    except _Found as found:
        return found.h, trials
    best = min(trials, key=lambda t: abs(t.mean_normal_stress - target)
               if math.isfinite(t.mean_normal_stress) else math.inf)
    return best.h_c, trials


# ------------------------------------------------------------- evaluators
def search_window(evaluate, target: float, bounds, *, rtol: float = WINDOW_RTOL):
    """The window search, over any evaluator: ``(h_c, trials, chosen TrialRun)``.

    Parameters
    ----------
    evaluate : callable
        ``h_c (m) -> TrialRun`` (:mod:`fftpillar.trials`; the evaluators in memory
        and on disk are :mod:`fftpillar.evaluate`'s).
    target, bounds, rtol
        As for :func:`find_h_c`.

    Raises
    ------
    TargetUnreachable
        (a ``ValueError``) a target outside what the law reaches.
    TrialStopped
        A trial that did not complete (the search can be resumed).
    """
    runs = {}

    def mean(h):
        run = evaluate(h)
        runs[h] = run
        if not run.complete:
            raise TrialStopped(run)
        return run.mean_normal_stress

    h, trials = find_h_c(mean, target, bounds, rtol=rtol)
    return h, trials, runs[h]


# ---------------------------------------------------------- increment mode
@dataclass(frozen=True)
class ControlledIncrement(sliding.Increment):
    """An :class:`~fftpillar.sliding.Increment` of a load-controlled slide.

    It has every attribute of an Increment, and these.

    Attributes
    ----------
    h_c : float
        The h_c this increment was relaxed with, m.
    held : bool
        Whether its normal stress is within :data:`INCREMENT_RTOL` of the target.
    trials : int
        Relaxations spent on it (the seconds and iterations are their sums).
    """

    h_c: float = math.nan
    held: bool = False
    trials: int = 0


def islide_at_normal_stress(model: Model, drive: sliding.Drive,
                            relaxation: sliding.Relaxation = sliding.Relaxation(), *,
                            state: sliding.State | None = None, h_c: float | None = None,
                            bounds=None, rtol: float = INCREMENT_RTOL):
    """Generate the increments of a slide whose h_c holds ``drive.normal_stress``.

    Parameters
    ----------
    model : Model
        The assembled model; its law gives the starting h_c.
    drive : Drive
        With ``normal_stress`` (Pa) set.
    relaxation : Relaxation, optional
    state : State, optional
        Resume after this equilibrium.
    h_c : float, optional
        The h_c of ``state`` (resume), m; default the law's.
    bounds : pair of float, optional
        h_c range, m (default :func:`h_c_bounds`).
    rtol : float, optional
        Per-increment tolerance (fraction of the target).

    Yields
    ------
    ControlledIncrement
        One per drive value after ``state.index``, relaxed at its chosen h_c.
        The generator returns after an increment with ``stop`` set.
    """
    target = drive.normal_stress
    if target is None:
        raise ValueError("drive: normal_stress is not set; expected a target (Pa) for "
                         "load control")
    lo, hi = h_c_bounds(model.law, model.pillars) if bounds is None else bounds
    h = float(model.law.h_c if h_c is None else h_c)
    h = min(max(h, lo), hi)
    ys = drive.values(model.interface.bottom.spacing)
    hold = _Hold(model, dataclasses.replace(drive, normal_stress=None), relaxation,
                 lo, hi, target, rtol)
    for k in range(-1 if state is None else state.index, len(ys) - 1):
        inc, h_new, held, n = _hold_increment(hold, state, h)
        values = {f.name: getattr(inc, f.name) for f in dataclasses.fields(inc)}
        values["iterations"], values["seconds"] = n["iterations"], n["seconds"]
        yield ControlledIncrement(**values, h_c=h_new, held=held, trials=n["trials"])
        if inc.stop is not None:
            return
        state, h = inc.state, h_new


@dataclass(frozen=True)
class _Hold:
    """What every increment of a load-controlled slide shares: the model, the plain
    drive, the relaxation, the h_c range (m), the target (Pa) and its tolerance."""

    model: Model
    drive: sliding.Drive
    relaxation: sliding.Relaxation
    lo: float
    hi: float
    target: float
    rtol: float


def _hold_increment(hold: _Hold, state, h0):
    """Relax the increment after ``state`` at the h_c that holds the target."""
    model, drive, relaxation = hold.model, hold.drive, hold.relaxation
    lo, hi, target, rtol = hold.lo, hold.hi, hold.target, hold.rtol
    done = {}
    totals = {"iterations": 0, "seconds": 0.0, "trials": 0}
    tol = rtol * abs(target)

    def relax(h):
        h = float(min(max(h, lo), hi))
        if h not in done:
            m = model_with_law(model, dataclasses.replace(model.law, h_c=h))
            inc = next(sliding.islide(m, drive, relaxation, state=state))
            done[h] = inc
            totals["iterations"] += int(inc.iterations)
            totals["seconds"] += float(inc.seconds)
            totals["trials"] += 1
            if inc.stop is not None:
                raise _Found(h)
            if abs(inc.normal_stress - target) <= tol:
                raise _Found(h)
        return done[h].normal_stress - target

    def best():
        h = min(done, key=lambda x: abs(done[x].normal_stress - target)
                if math.isfinite(done[x].normal_stress) else math.inf)
        inc = done[h]
        held = inc.stop is None and abs(inc.normal_stress - target) <= tol
        return inc, h, held, totals

    try:
        g0 = relax(h0)
        if done[float(min(max(h0, lo), hi))].n_contacts == 0:
            return best()              # no contact: h_c changes nothing
        # secant steps from a small probe; stop once bracketed
        span = hi - lo
        h1 = h0 + 0.02 * span if h0 + 0.02 * span <= hi else h0 - 0.02 * span
        pts = [(float(min(max(h0, lo), hi)), g0)]
        a = b = None
        for _ in range(MAX_INCREMENT_TRIALS - 4):
            g1 = relax(h1)
            h1 = float(min(max(h1, lo), hi))
            pts.append((h1, g1))
            pts.sort()
            for (xa, ga), (xb, gb) in zip(pts[:-1], pts[1:]):
                if ga * gb < 0:
                    a, b = xa, xb
                    break
            if a is not None:
                break
            (xp, gp), (xq, gq) = sorted(_last_two(pts, h1))
            slope = (gq - gp) / (xq - xp) if xq != xp else 0.0
            if not math.isfinite(slope) or slope == 0:
                break
            step = -g1 / slope
            step = max(-0.5 * span, min(0.5 * span, step))   # at most half the range
            nxt = float(min(max(h1 + step, lo), hi))
            if nxt in done:
                # the secant points at a bound already tried: no root in range
                break
            h1 = nxt
        if a is not None:
            brentq(relax, a, b, xtol=1e-6 * span, rtol=4 * np.finfo(float).eps,
                   maxiter=max(1, MAX_INCREMENT_TRIALS - totals["trials"]))
    except _Found:
        pass
    except RuntimeError:   # brentq's maxiter: keep the best value found
        pass
    return best()


def _last_two(pts, h1):
    """The point just evaluated at ``h1`` and the nearest other evaluated point."""
    this = next(p for p in pts if p[0] == h1)
    others = [p for p in pts if p[0] != h1]
    near = min(others, key=lambda p: abs(p[0] - h1))
    return [near, this]
