"""The evaluator interface of the load-control window search.

An evaluator is any callable ``h_c (m) -> TrialRun``: one whole slide of a case at
that height of contact, and its mean normal stress over the steady window.
:func:`fftpillar.loadcontrol.search_window` asks one evaluator and is written
once; :mod:`fftpillar.evaluate` has the evaluators (in memory, on disk, a sweep's
shared trial cache).  This module is a leaf: it imports no fftpillar module.

Units: SI (m, Pa).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TargetUnreachable", "TrialRun", "TrialStopped"]


class TargetUnreachable(ValueError):
    """The target normal stress lies outside what the law reaches over the h_c range."""


@dataclass(frozen=True)
class TrialRun:
    """What an evaluator returns for one h_c: a whole slide at it.

    Attributes
    ----------
    h_c : float
        m.
    mean_normal_stress : float
        Over the steady window, Pa (NaN when no increment lies in it).
    complete : bool
        Whether the slide ran to its end (an interrupted or stopped slide ends the
        search: :class:`TrialStopped`).
    result : object
        The evaluator's record of the slide: a :class:`~fftpillar.sliding.SlideResult`
        (:class:`fftpillar.evaluate.ModelEvaluator`), a run folder's summary, a sweep case's
        ``{"curve", "summary"}`` (:mod:`fftpillar.evaluate`).
    """

    h_c: float
    mean_normal_stress: float
    complete: bool
    result: object = None


class TrialStopped(Exception):
    """A trial slide of the window search did not complete (interrupted or stopped).

    Attributes
    ----------
    trial : TrialRun
    """

    def __init__(self, trial: TrialRun):
        super().__init__(f"the slide at h_c = {trial.h_c:.6g} m did not complete")
        self.trial = trial
