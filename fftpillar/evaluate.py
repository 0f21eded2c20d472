"""Load control in memory, on disk and in sweeps: the evaluators of the window search.

:mod:`fftpillar.loadcontrol` holds the physics: the search
(:func:`~fftpillar.loadcontrol.search_window`, over any evaluator) and the
per-increment controller.  This module has the three
evaluators ``h_c -> TrialRun`` (:mod:`fftpillar.trials`) and what uses them:

:class:`ModelEvaluator`
    In memory: the Python API :func:`slide_at_normal_stress`
    (``fftpillar.slide_at_normal_stress``, returning a :class:`LoadControlResult`).
:class:`DiskEvaluator`
    ``fftpillar run`` in "window" mode: one run folder per evaluated h_c,
    ``OUTDIR/load_control/hc_<h_c>/`` (checkpointed, resumed, reused when
    complete; a damaged trial summary is named and rebuilt from its checkpoint).
:class:`MemoryEvaluator`
    A sweep case: in memory, its finished slides shared through a trial cache
    (``<sha256>.json``) by the cases of a sweep.

Every trial is a new law on a model that shares the substrates
(:func:`fftpillar.loadcontrol.model_with_law`): the h_c changes in this one way.
:func:`execute` is the one entry of a run in a session
(:class:`fftpillar.session.RunSession`): a plain run, or load control in either
mode.

Units: SI (m, N, Pa).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import config
from . import io as fio
from . import loadcontrol as lc
from . import progress as progress_mod
from . import runner, sliding
from .lattice import check_travel
from .model import Model

__all__ = ["ModelEvaluator", "DiskEvaluator", "MemoryEvaluator", "LoadControlResult",
           "slide_at_normal_stress", "load_control_summary", "not_held_message",
           "execute", "trial_plan", "trial_key", "finish_summary", "run_case_in_memory",
           "TRIALS_DIR"]

TRIALS_DIR = fio.TRIALS_DIR


def execute(session, plan, *, checkpoint=None):
    """Run (or resume) ``plan`` in ``session``: a plain run
    (:func:`fftpillar.runner.execute_plan`) or, with ``[drive] normal_stress``,
    load control ("window": :func:`run_window`; "increment": :func:`run_increment`).
    """
    drive = plan.spec.drive
    if drive.normal_stress is None:
        return runner.execute_plan(session, plan, checkpoint=checkpoint)
    if drive.load_control == "increment":
        return run_increment(session, plan, checkpoint=checkpoint)
    return run_window(session, plan)


# ------------------------------------------------------------ in memory: the API
class ModelEvaluator:
    """Evaluate h_c by sliding in memory: a new law on a model sharing its substrates.

    The one way h_c changes: :func:`fftpillar.loadcontrol.model_with_law` with the law's ``h_c``
    replaced; the substrates (kernels, FFT plans) are built once.

    Parameters
    ----------
    model : Model
    drive : Drive
        The drive; its ``normal_stress`` is ignored (each trial is a plain slide).
    relaxation : Relaxation
    window : pair of float
        Steady window, m.
    slide : callable, optional
        ``slide(model, drive) -> SlideResult`` (default: :func:`fftpillar.sliding.collect`
        of :func:`fftpillar.sliding.islide` with ``relaxation``).
    """

    def __init__(self, model, drive, relaxation, window, *, slide=None):
        self.model, self.window = model, tuple(window)
        self.drive = dataclasses.replace(drive, normal_stress=None)
        self.relaxation = relaxation
        self._slide = slide

    def model_at(self, h_c: float):
        """The model with the law at ``h_c`` (m); substrates shared."""
        return lc.model_with_law(self.model, dataclasses.replace(self.model.law, h_c=h_c))

    def __call__(self, h_c: float) -> lc.TrialRun:
        m = self.model_at(h_c)
        if self._slide is None:
            res = sliding.collect(sliding.islide(m, self.drive, self.relaxation))
        else:
            res = self._slide(m, self.drive)
        mean = lc.mean_over(res.drive, res.normal_stress, self.window)
        # a slide the solver stopped still gives its mean (as in fftpillar 0.1)
        return lc.TrialRun(float(h_c), mean, True, res)


@dataclass
class LoadControlResult:
    """A load-controlled slide.

    Attributes
    ----------
    result : SlideResult
        The slide at the chosen h_c ("window") or with h_c per increment
        ("increment").
    mode : {"window", "increment"}
    target : float
        Target normal stress, Pa.
    achieved : float
        Mean normal stress over the steady window, Pa.
    held : bool
        ``|achieved - target| <= ACCEPT_RTOL * target`` (:func:`fftpillar.loadcontrol.accepted`).
    h_c : float
        The h_c used, m: the chosen one ("window"), the mean over the steady
        window ("increment").
    h_c_final : float
        The h_c of the last increment, m.
    h_c_curve : ndarray, shape (n,)
        h_c per increment, m (constant in "window" mode).
    window : pair of float
        The steady window, m.
    trials : list of fftpillar.loadcontrol.Trial
        "window": every slide evaluated by the search.
    message : str
        Empty when held; otherwise why not.
    held_increments : ndarray of bool, shape (n,) or None
        "increment": whether each increment held the target.
    drive, shear_stress, normal_stress : ndarray, shape (n,)
        The curves of :attr:`result` (m, Pa, Pa per increment), as on a
        :class:`~fftpillar.sliding.SlideResult`: ``normal_stress`` is the
        normal stress of each increment, :attr:`achieved` its mean over the
        steady window.
    """

    result: sliding.SlideResult
    mode: str
    target: float
    achieved: float
    held: bool
    h_c: float
    h_c_final: float
    h_c_curve: np.ndarray
    window: tuple
    trials: list = field(default_factory=list)
    message: str = ""
    held_increments: np.ndarray | None = None

    @property
    def drive(self) -> np.ndarray:
        """Drive Y per increment, m (``result.drive``)."""
        return self.result.drive

    @property
    def shear_stress(self) -> np.ndarray:
        """Shear stress per increment, Pa (``result.shear_stress``)."""
        return self.result.shear_stress

    @property
    def normal_stress(self) -> np.ndarray:
        """Normal stress per increment, Pa (``result.normal_stress``)."""
        return self.result.normal_stress

    def summary(self) -> dict:
        """The ``load_control`` block of ``summary.json`` (plain types)."""
        n_not_held = (None if self.held_increments is None
                      else int(np.count_nonzero(~self.held_increments)))
        return load_control_summary(self.mode, self.target, self.achieved, self.h_c,
                                    self.h_c_final, self.trials, n_not_held=n_not_held)


def load_control_summary(mode, target, achieved, h_c, h_c_final, trials, *,
                         n_not_held=None) -> dict:
    """``summary.json`` ``load_control`` block (see :class:`LoadControlResult`)."""
    err = (achieved - target) / target if math.isfinite(achieved) else math.nan
    held = lc.accepted(target, achieved)
    out = {"mode": mode, "target_normal_stress": target,
           "achieved_mean_normal_stress": achieved, "relative_error": err,
           "held": held, "accept_rtol": lc.ACCEPT_RTOL, "h_c": h_c, "h_c_final": h_c_final,
           "trials": [{"h_c": t.h_c, "mean_normal_stress": t.mean_normal_stress}
                      for t in trials]}
    if n_not_held is not None:
        out["n_increments_not_held"] = n_not_held
    if not held:
        out["message"] = not_held_message(target, achieved)
    return out


def not_held_message(target, achieved) -> str:
    """One line: the achieved mean normal stress misses the target."""
    return (f"load control: the mean normal stress over the steady window is "
            f"{achieved:.6g} Pa, not within {100 * lc.ACCEPT_RTOL:g} % of the target "
            f"{target:.6g} Pa")


def slide_at_normal_stress(interface, law, material, drive: sliding.Drive, *,
                           relaxation: sliding.Relaxation = sliding.Relaxation(),
                           mode: str = "auto", bottom_material=None,
                           pillar_material=None, substrate_options=None,
                           snapshot_every: int = 0, callback=None, window=None,
                           bounds=None, progress: bool = False) -> LoadControlResult:
    """Slide at the prescribed normal stress ``drive.normal_stress`` (load control).

    Same parameters as :func:`fftpillar.slide`; ``drive.normal_stress`` (Pa) is
    the target and ``drive.load_control`` the mode (see the module docstring).
    The law's h_c is the starting value ("increment") and is otherwise replaced.

    Parameters
    ----------
    window : pair of float, optional
        Steady window (Y_min, Y_max), m; default the second half of the travel.
    bounds : pair of float, optional
        h_c range searched, m; default :func:`fftpillar.loadcontrol.h_c_bounds`.
    callback : callable, optional
        Called with each increment of every slide run (window mode: of every
        trial).
    progress : bool, optional
        A tqdm bar on ``sys.stderr``, restarted for every slide of the search
        (:func:`fftpillar.progress.reporting`); off by default.

    Returns
    -------
    LoadControlResult

    Raises
    ------
    ValueError
        ``drive.normal_stress`` not set, or ("window") a target outside what the
        law reaches over the h_c range.
    """
    if drive.normal_stress is None:
        raise ValueError("drive: normal_stress is not set; expected a target (Pa) for "
                         "load control (or use fftpillar.slide)")
    check_travel(interface, drive.values(interface.bottom.spacing))
    with progress_mod.reporting(len(drive.values(interface.bottom.spacing)), callback,
                                show=progress) as report:
        model = Model(interface, law, material, bottom_material=bottom_material,
                      pillar_material=pillar_material, mode=mode,
                      substrate_options=substrate_options)
        return _at_normal_stress(model, drive, relaxation, snapshot_every, report,
                                 window, bounds)


def _at_normal_stress(model, drive, relaxation, snapshot_every, callback, window,
                      bounds) -> LoadControlResult:
    """:func:`slide_at_normal_stress` on a built model."""
    bounds = lc.h_c_bounds(model.law, model.pillars) if bounds is None else tuple(bounds)
    window = lc.steady_window(drive) if window is None else tuple(window)
    target = drive.normal_stress
    if drive.load_control == "window":
        def slide(m, plain):
            return sliding.collect(sliding.islide(m, plain, relaxation),
                                   snapshot_every=snapshot_every, callback=callback)

        evaluator = ModelEvaluator(model, drive, relaxation, window, slide=slide)
        h, trials, chosen = lc.search_window(evaluator, target, bounds)
        res = chosen.result
        h_curve = np.full(len(res.drive), h)
        held_inc = None
        h_mean = h
    else:
        h_list, held_list = [], []

        def gen():
            for inc in lc.islide_at_normal_stress(model, drive, relaxation, bounds=bounds):
                h_list.append(inc.h_c)
                held_list.append(inc.held)
                yield inc

        res = sliding.collect(gen(), snapshot_every=snapshot_every, callback=callback)
        trials = []
        h_curve = np.array(h_list)
        held_inc = np.array(held_list, dtype=bool)
        h_mean = lc.mean_over(res.drive, h_curve, window)
    achieved = lc.mean_over(res.drive, res.normal_stress, window)
    held = lc.accepted(target, achieved)
    out = LoadControlResult(result=res, mode=drive.load_control, target=target,
                            achieved=achieved, held=held, h_c=float(h_mean),
                            h_c_final=float(h_curve[-1]) if len(h_curve) else math.nan,
                            h_c_curve=h_curve, window=window, trials=trials,
                            message="" if held else not_held_message(target, achieved),
                            held_increments=held_inc)
    return out


# ------------------------------------------------------------- the trials
def trial_plan(plan, h_c: float):
    """The plan of the trial slide at ``h_c`` (m): the spec's law at that h_c, no
    load control, the model sharing ``plan``'s substrates, its own fingerprint."""
    spec = plan.spec
    law = dataclasses.replace(spec.law, h_c=float(h_c))
    drive = dataclasses.replace(spec.drive, normal_stress=None)
    tspec = dataclasses.replace(spec, law=law, drive=drive,
                                source=f"{spec.source} [load control: h_c = "
                                       f"{h_c:.6g} m]")
    model = lc.model_with_law(plan.build(), law)
    return dataclasses.replace(plan, spec=tspec, model=model, wisdom=None,
                               fingerprint=trial_key(plan.spec, h_c))


def trial_key(spec, h_c: float) -> str:
    """SHA-256 naming the trial slide of ``spec`` at ``h_c``: the run file's physics
    without its load target and h_c (so the cases of a sweep at several targets
    share their slides), the files it refers to and ``h_c``."""
    data = json.loads(json.dumps(spec.data))
    data.get("drive", {}).pop("normal_stress", None)
    data.get("drive", {}).pop("load_control", None)
    data.get("contact", {}).pop("h_c", None)
    data.pop("description", None)
    base = config.fingerprint(config.dumps(data).encode(), spec.referenced_files())
    return hashlib.sha256(f"{base}\0h_c={float(h_c)!r}".encode()).hexdigest()


def _mean(summary) -> float:
    m = summary.get("mean_normal_stress")
    return math.nan if m is None else float(m)


class DiskEvaluator:
    """Window-search trials as run folders ``root/hc_<h_c>/`` of one session.

    A folder with a complete summary of the same trial is reused; one with a
    checkpoint of it is resumed (also a finished one whose summary is damaged or
    missing: it is rebuilt, and a warning names the file); anything else of
    fftpillar's in it is replaced.
    """

    def __init__(self, session, plan, root: Path):
        self.session, self.plan, self.root = session, plan, Path(root)
        self.count = 0
        self.slides = 0                  # slides asked for (reused ones included)
        self.relax_seconds = 0.0         # and their relaxation time, s

    def _used(self, run: lc.TrialRun) -> lc.TrialRun:
        """Count ``run``'s slide in :attr:`slides` and :attr:`relax_seconds`."""
        summary = run.result[1]
        self.slides += 1
        with contextlib.suppress(AttributeError, TypeError, ValueError):
            self.relax_seconds += float(summary["timings"]["relax_seconds"])
        return run

    def __call__(self, h_c: float) -> lc.TrialRun:
        tdir = self.root / f"hc_{h_c:.9e}"
        tplan = trial_plan(self.plan, h_c)
        s = self._finished(tdir, tplan.fingerprint)
        if s is not None:
            return self._used(lc.TrialRun(h_c, _mean(s), True, (tdir, s, 0)))
        ck = None
        if (tdir / fio.CHECKPOINT).is_file():
            try:
                c = fio.read_checkpoint(tdir)
            except ValueError as exc:
                self.session.warn(f"{' '.join(str(exc).split())}; the slide at h_c = "
                                  f"{h_c:.6g} m is recomputed")
            else:
                ck = c if c.meta.get("fingerprint") == tplan.fingerprint else None
        if ck is None and tdir.is_dir():
            fio.clear_outputs(tdir)
        tdir.mkdir(parents=True, exist_ok=True)
        self.count += 1
        if self.session.progress is not None:
            self.session.progress.note(
                f"load control: slide at h_c = {h_c:.6g} m (evaluation {self.count}; "
                f"target {self.plan.spec.drive.normal_stress:.6g} Pa)")
        s, code = runner.execute_plan(self.session.sub(tdir), tplan, checkpoint=ck)
        return self._used(lc.TrialRun(h_c, _mean(s), s["status"] == "complete",
                                      (tdir, s, code)))

    def _finished(self, tdir, fp):
        """The complete summary of this trial in ``tdir``, or None."""
        path = tdir / "summary.json"
        if not path.is_file():
            return None
        try:
            s = fio.read_summary(tdir)
            if not isinstance(s, dict):
                raise ValueError(f"got JSON {type(s).__name__}; expected an object")
        except (OSError, ValueError) as exc:
            self.session.warn(f"{path}: damaged ({' '.join(str(exc).split())}); "
                              "rebuilt from the trial's checkpoint")
            return None
        if s.get("fingerprint") == fp and s.get("status") == "complete":
            return s
        return None


def run_window(session, plan):
    """A window-mode load-controlled run in ``session`` (resumed from its trials).

    The chosen trial's ``curve.csv`` and ``fields.npz`` are copied into the output
    folder; ``summary.json`` gets the ``load_control`` block
    (:func:`finish_summary`).  A target the law cannot reach is refused with a
    one-line ``ValueError``; the trial folders this session made are removed
    again, the ones of an earlier session stay.
    """
    spec, outdir = plan.spec, session.outdir
    root = outdir / TRIALS_DIR
    before = set(root.glob("hc_*")) if root.is_dir() else set()
    made_root = not root.exists()
    root.mkdir(parents=True, exist_ok=True)
    fio.write_json(root / "control.json", {
        "source": spec.source, "fingerprint": plan.fingerprint,
        "base_dir": None if spec.base_dir is None else str(spec.base_dir)})
    target = spec.drive.normal_stress
    model = plan.build()
    t_built = time.perf_counter()
    evaluator = DiskEvaluator(session, plan, root)
    try:
        h, trials, chosen = lc.search_window(evaluator, target,
                                             lc.h_c_bounds(model.law, model.pillars))
    except lc.TargetUnreachable:
        _remove_trials(root, before, made_root)         # refused: leave nothing new
        raise
    except lc.TrialStopped as stop:
        trial = stop.trial
        s = dict(trial.result[1])
        s["message"] = (f"load control (window): the slide at h_c = {trial.h_c:.6g} m "
                        f"stopped: {s.get('message', '')}")
        s["load_control"] = {"mode": "window", "target_normal_stress": target,
                             "trials_dir": TRIALS_DIR, "interrupted_h_c": trial.h_c}
        fio.write_json(outdir / "summary.json", s)
        code = trial.result[2]
        return s, code if code else (3 if s["status"] == "stopped" else 0)
    tdir, s, _ = chosen.result
    for name in ("curve.csv", "fields.npz"):
        fio.write_bytes(outdir / name, (tdir / name).read_bytes())
    s = dict(s)
    s["source"] = spec.source
    s["fingerprint"] = plan.fingerprint
    s["load_control_trial_dir"] = str(tdir.relative_to(outdir))
    s["warnings"] = list(s.get("warnings", [])) + [
        w for w in session.warnings if w not in s.get("warnings", [])]
    finish_summary(s, "window", target, h, h, trials)
    s["timings"] = command_timings(plan, t_built, evaluator, s.get("timings", {}))
    fio.write_json(outdir / "summary.json", s)
    return s, 0


def command_timings(plan, t_built: float, evaluator: DiskEvaluator, chosen: dict) -> dict:
    """``summary.json`` ``timings`` of a window search: the whole command, every
    slide of it (issue 23: not only the chosen one's).

    ``wall_seconds`` from the preparation (``plan.started``) to now;
    ``build_seconds`` to the model built (``t_built``, ``time.perf_counter()``);
    ``relax_seconds`` the sum over the slides of the search
    (:attr:`DiskEvaluator.relax_seconds`; those reused from an earlier session
    included, as their results are); ``slides`` their number; ``chosen_slide``
    the timings of the slide whose curve is the result (``chosen``, its own
    summary's)."""
    return {"build_seconds": t_built - plan.started,
            "relax_seconds": evaluator.relax_seconds,
            "wall_seconds": time.perf_counter() - plan.started,
            "slides": evaluator.slides,
            "sessions": int(chosen.get("sessions", 1)) if isinstance(chosen, dict) else 1,
            "chosen_slide": dict(chosen) if isinstance(chosen, dict) else {}}


def _remove_trials(root: Path, before: set, made_root: bool) -> None:
    for tdir in set(root.glob("hc_*")) - before:
        fio.clear_outputs(tdir)
        with contextlib.suppress(OSError):
            tdir.rmdir()
    if made_root:
        with contextlib.suppress(OSError):
            (root / "control.json").unlink()
        with contextlib.suppress(OSError):
            root.rmdir()


def _controlled(spec, bounds, h0=None):
    def increments(model, state):
        return lc.islide_at_normal_stress(model, spec.drive, spec.relaxation,
                                          state=state, h_c=h0, bounds=bounds)
    return increments


def _increment_block(summary, curve, spec):
    target = spec.drive.normal_stress
    window = spec.output.window(spec.drive)
    h = np.asarray(curve.get("h_c", []), dtype=float)
    h_mean = lc.mean_over(curve["drive"], h, window) if len(h) else math.nan
    h_final = float(h[-1]) if len(h) else math.nan
    miss = np.abs(np.asarray(curve["normal_stress"], dtype=float) - target) > (
        lc.INCREMENT_RTOL * target)
    return finish_summary(summary, "increment", target, h_mean, h_final, [],
                          n_not_held=int(np.count_nonzero(miss)))


def run_increment(session, plan, *, checkpoint=None):
    """An "increment"-mode load-controlled run: one run whose ``curve.csv`` has an
    ``h_c`` column, checkpointed and resumed like any run."""
    h0 = None
    if checkpoint is not None and len(checkpoint.curve.get("h_c", ())):
        h0 = float(checkpoint.curve["h_c"][-1])
    model = plan.build() if not runner.completed(checkpoint, plan) else None
    pillars = model.pillars if model is not None else _pillars(plan.spec)
    increments = _controlled(plan.spec, lc.h_c_bounds(plan.spec.law, pillars), h0)
    summary, code = runner.execute_plan(session, plan, checkpoint=checkpoint,
                                        increments=increments)
    curve = fio.read_curve(session.outdir / "curve.csv")
    _increment_block(summary, curve, plan.spec)
    fio.write_json(session.outdir / "summary.json", summary)
    return summary, code


def _pillars(spec):
    return spec.pillars()          # [pillar_material], else [material]


def finish_summary(summary, mode, target, h_c, h_final, trials, n_not_held=None):
    """Add the ``load_control`` block (:func:`load_control_summary`)
    to a summary; ``contact.h_c`` becomes the h_c used (the final one) and
    ``contact.h_c_mean`` the mean over the steady window."""
    block = load_control_summary(mode, target, _mean(summary), h_c, h_final, trials,
                                    n_not_held=n_not_held)
    summary["load_control"] = block
    summary.setdefault("contact", {})
    summary["contact"]["h_c"] = h_final
    summary["contact"]["h_c_mean"] = h_c
    if not block["held"] and summary.get("status") == "complete":
        msg = block["message"]
        summary["message"] = f"{summary['message']}; {msg}" if summary.get("message") \
            else msg
    return summary


# ---------------------------------------------------------------- sweeps
class MemoryEvaluator:
    """Window-search trials of a sweep case, in memory, shared through a cache.

    Parameters
    ----------
    plan : runner.Plan
    trial_cache : str or Path, optional
        Folder of finished trial slides (``<trial_key>.json``) shared by the cases
        of a sweep: the cases of one geometry at several targets evaluate the same
        slides at the ends of the h_c range.
    """

    def __init__(self, plan, trial_cache=None):
        self.plan = plan
        self.cache = None if trial_cache is None else Path(trial_cache)

    def __call__(self, h_c: float) -> lc.TrialRun:
        path = (None if self.cache is None
                else self.cache / f"{trial_key(self.plan.spec, h_c)}.json")
        res = None
        if path is not None:
            with contextlib.suppress(OSError, ValueError):
                res = json.loads(path.read_text())
            if not (isinstance(res, dict) and isinstance(res.get("summary"), dict)):
                res = None
        if res is None:
            res = runner.run_in_memory(trial_plan(self.plan, h_c))
            if path is not None and res["summary"]["status"] == "complete":
                path.parent.mkdir(parents=True, exist_ok=True)
                fio.write_json(path, res)
        s = res["summary"]
        return lc.TrialRun(h_c, _mean(s), s["status"] == "complete", res)


def run_case_in_memory(spec, base_dir=None, *, trial_cache=None) -> dict:
    """A load-controlled case in memory (a sweep worker): ``{"curve", "summary"}``.

    The counterpart of :func:`fftpillar.runner.run_sweep_case`.  A target the law
    cannot reach gives ``status = "refused"`` with the message (a sweep goes on
    with its other cases).  ``base_dir`` is unused (the spec's own is used; kept
    for the callers of fftpillar 0.1).
    """
    plan = runner.prepare(spec)
    target = spec.drive.normal_stress
    if spec.drive.load_control != "window":
        model = plan.build()
        res = runner.run_in_memory(
            plan, increments=_controlled(spec, lc.h_c_bounds(spec.law, model.pillars)))
        _increment_block(res["summary"], res["curve"], spec)
        return res
    t0 = time.perf_counter()
    try:
        h, trials, chosen = lc.search_window(MemoryEvaluator(plan, trial_cache), target,
                                             lc.h_c_bounds(spec.law, _pillars(spec)))
    except lc.TargetUnreachable as exc:
        return _refused(spec, str(exc), time.perf_counter() - t0)
    except lc.TrialStopped as stop:
        res = stop.trial.result
        res["summary"]["message"] = (f"load control (window): the slide at h_c = "
                                     f"{stop.trial.h_c:.6g} m stopped: "
                                     f"{res['summary'].get('message', '')}")
        return res
    res = chosen.result
    s = res["summary"]
    s["timings"] = dict(s["timings"], wall_seconds=time.perf_counter() - t0,
                        evaluations=len(trials))
    finish_summary(s, "window", target, h, h, trials)
    return res


def _refused(spec, message, seconds) -> dict:
    curve = {name: [] for name in fio.CURVE_COLUMNS}
    curve["seconds"], curve["messages"] = [], []
    summary = {"status": "refused", "message": message, "description": spec.description,
               "friction_stress": None, "mean_normal_stress": None, "n_increments": 0,
               "n_increments_planned": 0, "n_not_converged": 0,
               "contact": {"h_c": None},
               "load_control": {"mode": spec.drive.load_control,
                                "target_normal_stress": spec.drive.normal_stress,
                                "held": False, "message": message},
               "timings": {"wall_seconds": seconds}}
    return {"curve": curve, "summary": summary}
