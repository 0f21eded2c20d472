"""Adaptive, event-driven drive stepping between the recorded drive values.

A slide is recorded at the drive values the user asks for
(:meth:`fftpillar.sliding.Drive.values`).  With ``Drive(adaptive=True)`` the
interval between two recorded values, of length Delta, is crossed in as few
*sub-steps* as the error control allows; each sub-step is one quasi-static
relaxation (:func:`fftpillar.sliding.relax_increment`), warm-started from the
previous one, and only the equilibrium at the recorded value is recorded.

**Why it is exact between events.**  While the set of engaged pairs (those on
their loaded branch, :meth:`fftpillar.laws.PairLaw.engaged`) does not change, the
forces are smooth functions of the positions (the bending law is linear in delta_y,
which is smooth in the relative position) and the substrates are linear, so the
equilibrium is a single-valued, smooth function of the drive, with no hysteresis:
one long step reaches the same equilibrium as many short ones (to the solver
tolerance).  The
path depends on the step only through *events*, pairs that release or newly
engage within a step (the model document, section on relaxation: the path of a
law that releases abruptly is hysteretic).

**Sub-steps.**  A sub-step is Delta / 2^l with the level l in
``[0, log2(max_substeps)]``; sub-step ends lie on the dyadic grid of
``max_substeps`` points of the interval, computed from integers (no accumulated
round-off), and the last one is the recorded value itself.  A rejected sub-step
is retried from the same equilibrium with a shorter step: halved (l + 1) by
``"doubling"``; by ``"events"`` cut in one jump to the level whose share of the
events seen (at a uniform rate) fits the budget.  After two *easy* accepted
sub-steps in a row (no more than half the event budget; for ``"doubling"`` no
event or within tol / 4) the step doubles again (l - 1).  A sub-step at the
finest level is always accepted.  Each interval starts at the level of the previous
interval's sub-step count (``floor(log2(substeps))``), which a resumed run takes
from its checkpointed curve, so a resume is bit-identical.

**Error control** (``Drive.criterion``):

- ``"events"``: accept a sub-step when at most
  ``floor(event_fraction * n_engaged)`` pairs changed their engaged state over it
  (n_engaged at its start).  The budget is a fraction of the contacts, so it
  scales with the size of the interface (at 40,000 pillars every short step
  releases some pairs); with fewer than ``1 / event_fraction`` engaged pairs every
  event is bisected down to the finest level.  Cost: one relaxation and one
  contact evaluation per try.
- ``"doubling"``: a sub-step without events is accepted (exact, as above).  One
  with events is checked by step doubling: the same interval in two half steps;
  accepted (the two half steps are kept) when the shear stress of the two ends
  differ by at most ``tol * max(|tau_1|, |tau_2|)``, else bisected (the first half
  step becomes the next try).  Cost: three relaxations per checked try.

Both are local controls (per sub-step); the error of the recorded curve against a
fixed fine-step path is measured, not guaranteed, by ``tests/test_stepping.py``,
``benchmarks/bench_stepping.py`` and ``benchmarks/bench_experiment.py``; the
numbers, and why ``"events"`` is the default, are on the benchmarks page of the
documentation ("Adaptive stepping" and "Numbers behind the defaults").

Units: SI (m, N, Pa).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

__all__ = ["CRITERIA", "DEFAULTS", "check_parameters", "start_level", "relax_interval",
           "engaged_keys", "pair_keys"]

#: Error controls of the adaptive stepper (``Drive.criterion``).
CRITERIA = ("events", "doubling")

#: Defaults of the adaptive parameters of :class:`fftpillar.sliding.Drive`
#: [choice, measured by benchmarks/bench_stepping.py: on the 41^2/57^2 patch,
#: records every a/5, event_fraction 0.02 with 16 sub-steps at most stayed within
#: 4.6e-3 of max |tau| of the a/100 path at theta = 0 and 5 deg with 0.77-0.82 of
#: its relaxations; 64 sub-steps took 3-4x more relaxations for no gain; below
#: 1 / event_fraction engaged pairs every event is bisected].
DEFAULTS = {"criterion": "events", "tol": 0.01, "event_fraction": 0.02,
            "max_substeps": 16}


def check_parameters(adaptive, criterion, tol, event_fraction, max_substeps) -> None:
    """Raise ``ValueError`` naming the parameter unless the stepping values are valid.

    Parameters
    ----------
    adaptive : bool
    criterion : str
        One of :data:`CRITERIA`.
    tol : float
        > 0 and < 1, relative shear-stress tolerance of ``"doubling"``.
    event_fraction : float
        >= 0 and < 1, event budget of ``"events"`` per engaged pair.
    max_substeps : int
        A power of two >= 1, the most sub-steps per recorded interval.
    """
    if not isinstance(adaptive, (bool, np.bool_)):
        raise ValueError(f"adaptive: got {adaptive!r}; expected true or false")
    if criterion not in CRITERIA:
        raise ValueError(f"criterion: got {criterion!r}; expected one of {list(CRITERIA)}")
    for name, value, low_ok in (("tol", tol, False), ("event_fraction", event_fraction,
                                                      True)):
        good = (isinstance(value, (int, float)) and not isinstance(value, bool)
                and math.isfinite(value) and (value >= 0 if low_ok else value > 0)
                and value < 1)
        if not good:
            bound = ">= 0" if low_ok else "> 0"
            raise ValueError(f"{name}: got {value!r}; expected a number {bound} and < 1 "
                             "(a relative tolerance)")
    if (isinstance(max_substeps, bool) or not isinstance(max_substeps, (int, np.integer))
            or max_substeps < 1 or max_substeps & (max_substeps - 1)
            or max_substeps > 2 ** 20):
        raise ValueError(f"max_substeps: got {max_substeps!r}; expected a power of two "
                         "from 1 to 2^20 (sub-steps of an interval)")


def start_level(previous_substeps, max_substeps: int) -> int:
    """Level of the first try of an interval from the previous interval's count.

    ``floor(log2(previous_substeps))`` clipped to ``[0, log2(max_substeps)]``; 0
    (the whole interval) without a previous interval (None).
    """
    top = int(max_substeps).bit_length() - 1
    if previous_substeps is None or int(previous_substeps) < 1:
        return 0
    return min(top, int(previous_substeps).bit_length() - 1)


def engaged_keys(model, state, drive: float, sense: int) -> np.ndarray:
    """Sorted keys ``i * M + j`` (int64) of the pairs engaged at an equilibrium.

    Parameters
    ----------
    model : fftpillar.model.Model
    state : fftpillar.sliding.State
        Base displacements u (N, 2) and v (M, 2), m.
    drive : float
        Drive Y of the state, m.
    sense : {1, -1}
    """
    if not (np.isfinite(state.u).all() and np.isfinite(state.v).all()):
        return np.empty(0, np.int64)
    return pair_keys(model.contact(state.u, state.v, drive, sense=sense), model.n_bottom)


def pair_keys(contact_state, n_bottom: int) -> np.ndarray:
    """Sorted keys ``i * M + j`` (int64) of the engaged pairs of a
    :class:`fftpillar.model.ContactState` (``M = n_bottom``)."""
    c = contact_state
    on = np.asarray(c.pairs.engaged, dtype=bool)
    return np.sort(c.i[on].astype(np.int64) * np.int64(n_bottom) + c.j[on])


def _keys(model, inc, sense: int) -> np.ndarray:
    """The engaged keys of an increment's equilibrium: the ones
    :func:`fftpillar.sliding.relax_increment` recorded, else searched again."""
    if inc.engaged is not None:
        return inc.engaged
    return engaged_keys(model, inc.state, inc.drive, sense)


def _n_events(before: np.ndarray, after: np.ndarray) -> int:
    """Pairs engaged at one end of a sub-step and not at the other."""
    return int(np.setxor1d(before, after, assume_unique=True).size)


@dataclasses.dataclass
class _Tally:
    """Running totals of one interval."""

    relaxations: int = 0
    substeps: int = 0
    iterations: int = 0
    crossings: int = 0
    rejected: int = 0
    converged: bool = True
    message: str = ""

    def add(self, inc):
        self.relaxations += 1
        self.iterations += int(inc.iterations)
        self.crossings += int(inc.crossings)
        self.rejected += int(inc.rejected)

    def accept(self, inc):
        self.substeps += 1
        if not inc.converged and self.converged:
            self.converged, self.message = False, inc.message


def relax_interval(model, drive, relax, state, y0: float, y1: float, sense: int, *,
                   level: int = 0):
    """Cross one recorded interval [y0, y1] in adaptive sub-steps.

    Parameters
    ----------
    model : fftpillar.model.Model
        The model (for the engaged pairs of an equilibrium).
    drive : fftpillar.sliding.Drive
        Its ``criterion``, ``tol``, ``event_fraction`` and ``max_substeps``.
    relax : callable
        ``relax(state, y) -> Increment``: one relaxation from the equilibrium
        ``state`` to drive ``y`` (:func:`fftpillar.sliding.relax_increment` with the
        slide's settings and the recorded index).
    state : fftpillar.sliding.State
        The equilibrium at ``y0``.
    y0, y1 : float
        The two recorded drive values, m.
    sense : {1, -1}
    level : int, optional
        Level of the first try (:func:`start_level`).

    Returns
    -------
    fftpillar.sliding.Increment
        The equilibrium at ``y1`` (or the failed sub-step, with ``stop`` set),
        with ``iterations``, ``seconds``, ``crossings`` and ``rejected`` summed over
        every relaxation of the interval, ``converged`` False if an accepted
        sub-step was not, ``substeps`` the accepted sub-steps and ``relaxations``
        every relaxation (rejected tries included).
    """
    t0 = time.perf_counter()
    n = int(drive.max_substeps)
    top = n.bit_length() - 1
    level = min(max(int(level), 0), top)
    tally = _Tally()
    pos, streak, pending = 0, 0, None
    keys0 = engaged_keys(model, state, y0, sense)

    def y_at(p):
        return float(y1) if p == n else float(y0 + (y1 - y0) * (p / n))

    while pos < n:
        width = min(1 << (top - level), n - pos)
        if pending is not None and pending[0] == pos + width:
            inc = pending[1]
        else:
            inc = relax(state, y_at(pos + width))
            tally.add(inc)
        pending = None
        if inc.stop is not None:
            return _combined(inc, tally, t0, stopped=True)
        keys = _keys(model, inc, sense)
        events = _n_events(keys0, keys)
        finest = width == 1 or level == top
        if drive.criterion == "events":
            budget = math.floor(drive.event_fraction * keys0.size)
            ok = finest or events <= budget
            easy = events <= budget // 2
            # rejected: cut to the width whose share of the events (at a uniform
            # rate) fits the budget, in one jump
            jump = max(1, math.ceil(math.log2(max(events, 1) / (budget + 1))))
        else:
            ok, easy, jump = finest or events == 0, events == 0, 1
            if not ok:
                checked = _doubling(relax, tally, state, y_at(pos + width // 2),
                                    y_at(pos + width), inc, drive.tol)
                if checked[0].stop is not None:
                    return _combined(checked[0], tally, t0, stopped=True)
                ok, easy, first, second = checked[1:]
                if ok:
                    tally.accept(first)
                    inc = second
                    keys = _keys(model, inc, sense)
                else:
                    pending = (pos + width // 2, first)
        if ok:
            tally.accept(inc)
            state, keys0, pos = inc.state, keys, pos + width
            streak = streak + 1 if easy else 0
            if streak >= 2 and level > 0:  # two easy sub-steps in a row: double
                level, streak = level - 1, 0
        else:
            level, streak = min(top, level + jump), 0
    return _combined(inc, tally, t0, stopped=False)


def _doubling(relax, tally, state, y_half, y_end, one, tol):
    """Step doubling: the sub-step ``one`` (state -> y_end) against two half steps.

    Returns ``(failed or None-stop increment, ok, easy, first, second)``: ``ok`` when
    the two ends' shear stresses differ by at most ``tol * max(|tau|)``, ``easy``
    when by at most a quarter of that (the step may double).
    """
    first = relax(state, y_half)
    tally.add(first)
    if first.stop is not None:
        return first, False, False, first, first
    second = relax(first.state, y_end)
    tally.add(second)
    if second.stop is not None:
        return second, False, False, first, second
    scale = max(abs(one.shear_stress), abs(second.shear_stress))
    err = abs(second.shear_stress - one.shear_stress)
    return second, err <= tol * scale, err <= 0.25 * tol * scale, first, second


def _combined(inc, tally: _Tally, t0: float, *, stopped: bool):
    """The interval's record: the last relaxation with the interval's totals."""
    if stopped:
        tally.accept(inc)
    converged = tally.converged
    message = inc.message if (converged or stopped) else tally.message
    return dataclasses.replace(
        inc, iterations=tally.iterations, seconds=time.perf_counter() - t0,
        converged=converged, message=message, crossings=tally.crossings,
        rejected=tally.rejected, substeps=tally.substeps, relaxations=tally.relaxations)
