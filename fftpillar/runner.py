"""The run engine: one case into an output folder, with checkpoints and a summary.

:func:`execute` runs (or resumes) a case into an output folder: it builds the
model, drains :func:`fftpillar.sliding.islide` through a :class:`_Recorder` (the
curve, the snapshots, the checkpoints, the progress) and writes ``curve.csv``,
``fields.npz`` and ``summary.json`` (:func:`summarise`).  :func:`run_sweep_case`
runs one case in memory (a sweep worker).  The command line
(:mod:`fftpillar.cli`, :mod:`fftpillar.commands`) parses arguments and calls
these; nothing here prints.

When a run stops is decided in one place: :func:`fftpillar.sliding.islide`
sets :attr:`fftpillar.sliding.Increment.stop` (``"non-finite"``,
``"out-of-range"`` or ``"on_fail"``) on the increment after which it returns.
That increment is recorded (``curve.csv``, ``summary.json`` ``failed_increment``
and ``message``) but its state is not an equilibrium and is never checkpointed:
the checkpoint keeps the last good equilibrium (or the rest state before
increment 0), so ``--resume`` retries the failed increment.

Units: SI (m, N, Pa).
"""

from __future__ import annotations

import contextlib
import math
import re
import signal
import sys
import time
import uuid
import warnings
import zipfile
import dataclasses
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from . import advice, config
from . import io as fio
from . import lattice
from . import sliding
from ._version import __version__
from ._window import in_window, window_mean

__all__ = ["RunError", "Plan", "prepare", "completed", "results_intact", "execute",
           "execute_plan", "Recorder", "summarise", "load_run", "RunResult",
           "failure_message", "versions", "run_in_memory", "run_sweep_case",
           "steady_means", "STOP_REASONS"]


class RunError(ValueError):
    """A user-facing error of a run (one line; the command line exits with 1).

    A ``ValueError``, as every refusal of the Python API is."""


#: Why :func:`fftpillar.sliding.islide` ended a run early, by ``Increment.stop``.
STOP_REASONS = {
    "non-finite": "a non-finite residual always stops",
    "out-of-range": "a pillar left the pair search's range; the state is not an "
                    "equilibrium",
    "on_fail": "relaxation.on_fail = 'stop'",
    "stagnated": "a stagnated relaxation always stops",
}


# ----------------------------------------------------------------- versions
def versions() -> dict:
    """Versions of fftpillar, Python and the numerical stack (None if absent)."""
    out = {"fftpillar": __version__, "python": sys.version.split()[0]}
    for dist in ("numpy", "scipy", "pyFFTW", "numba", "matplotlib", "tqdm", "dask",
                 "distributed"):
        try:
            out[dist.lower()] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist.lower()] = None
    return out


# --------------------------------------------------------------- running a case
class _Stop(Exception):
    """Raised by the increment callback to end a run early (resumable)."""

    def __init__(self, reason, signum=None):
        super().__init__(reason)
        self.signum = signum


def _empty_curve() -> dict:
    curve = {name: [] for name in fio.CURVE_COLUMNS}
    curve["seconds"] = []
    curve["messages"] = []
    return curve


class Recorder:
    """The increment callback of a run: curve, snapshots, checkpoints, progress.

    Parameters
    ----------
    plan : Plan
        The run (its spec, model and number of increments).
    session : fftpillar.session.RunSession, optional
        The output folder, progress, stop flag and increment budget; None records
        in memory only (no files, no progress, no stop on request).
    curve : dict, optional
        The curve of a resumed run so far.
    meta : dict, optional
        Stored with every checkpoint.

    A request to stop (a signal, ``max_increments``) after the last planned
    increment ends nothing: the run is complete.  The last planned increment's
    fields are also stored as a snapshot, so that a run killed after its last
    checkpoint can still be finished by a resume (:func:`execute_plan`).
    """

    def __init__(self, plan, session=None, *, curve=None, meta=None):
        self.plan, self.spec, self.model = plan, plan.spec, plan.model
        self.outdir = None if session is None else session.outdir
        self.curve = _empty_curve() if curve is None else curve
        self.meta = meta or {}
        self.progress = None if session is None else session.progress
        self.flag = None if session is None else session.flag
        self.max_new = None if session is None else session.max_increments
        self.new = 0
        self.last = None  # last Increment seen in this session
        self.last_state = None
        self.last_checkpoint = None
        self.timings = None  # callable -> dict, stored with each checkpoint
        self.failed = None  # the Increment that ended the run (its .stop is set)

    def __call__(self, inc):
        c = self.curve
        for name in fio.CURVE_COLUMNS:
            c[name].append(getattr(inc, name))
        for name in fio.OPTIONAL_COLUMNS:   # e.g. h_c of load-controlled increments
            if getattr(inc, name, None) is not None:
                c.setdefault(name, []).append(getattr(inc, name))
        c["seconds"].append(inc.seconds)
        c["messages"].append(inc.message)
        self.last = inc
        self.new += 1
        if inc.stop is not None:
            # islide stops here (inc.stop says why); this state is not an
            # equilibrium and is never checkpointed: the checkpoint keeps the last
            # good one (or the rest state before increment 0), so a resume retries
            # this increment.
            self.failed = inc
            self.meta["stopped_at"] = int(inc.index)
            if self.last_state is None and self.last_checkpoint is None:
                n_t, n_b = self.model.n_top, self.model.n_bottom
                z_t, z_b = np.zeros((n_t, 2)), np.zeros((n_b, 2))
                self.last_state = sliding.State(-1, z_t, z_b, z_t, z_b)
        else:
            self.last_state = inc.state
        out = self.spec.output
        last = inc.index + 1 >= self.plan.planned
        if self.outdir is not None:
            if (out.snapshot_every and inc.index % out.snapshot_every == 0) or (
                    last and inc.stop is None):
                fio.write_snapshot(self.outdir, inc.index, inc.drive, inc.state.u,
                                   inc.state.v, inc.relative_shear,
                                   run_id=self.meta.get("run_id"))
            if (out.checkpoint_every and inc.index % out.checkpoint_every == 0
                    and self.failed is None):
                self.checkpoint()
        if self.progress is not None:
            self.progress(inc)
        if inc.stop is not None or last:
            return  # a failure outranks a stop on request; after the last: complete
        if self.flag is not None and self.flag.signum is not None:
            raise _Stop(f"interrupted by {signal.Signals(self.flag.signum).name}",
                        self.flag.signum)
        if self.max_new is not None and self.new >= self.max_new:
            raise _Stop(f"stopped after --max-increments {self.max_new}")

    def checkpoint(self):
        if self.outdir is None or self.last_state is None:
            return
        if self.last_checkpoint == self.last_state.index:
            return
        if self.timings is not None:
            self.meta["timings"] = self.timings()
        # the checkpoint's curve ends at its state (a failed last row is left out)
        n = len(self.curve["index"])
        while n and self.curve["index"][n - 1] > self.last_state.index:
            n -= 1
        curve = {k: v[:n] for k, v in self.curve.items()}
        fio.write_checkpoint(self.outdir, self.last_state, curve, meta=self.meta)
        fio.write_curve(self.outdir / "curve.csv", self.curve)
        self.last_checkpoint = self.last_state.index


def failure_message(inc, n_top: int) -> str:
    """One line naming the increment, drive and (for a non-finite residual) node.

    The solvers number nodes in the stacked state ``[top; bottom]``; the node is
    translated to its layer and site here.
    """
    msg = inc.message
    m = re.search(r"\bnode (\d+)", msg)
    if m:
        node = int(m.group(1))
        where = (f"top pillar {node}" if node < n_top
                 else f"bottom pillar {node - n_top}")
        msg = f"{msg[:m.end()]} = {where}{msg[m.end():]}"
    return f"increment {inc.index} (Y={inc.drive:.6g} m): {msg}"


def _travel_warnings(iface, drive_values) -> list:
    """Messages of :func:`lattice.check_travel` (also re-issued as warnings)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", lattice.TravelWarning)
        lattice.check_travel(iface, drive_values)
    return [str(w.message) for w in caught if issubclass(w.category, lattice.TravelWarning)]


def _geometry_summary(iface) -> dict:
    out = {"kind": "periodic" if iface.is_periodic else "open",
           "theta_deg": math.degrees(iface.theta), "lam": float(iface.lam),
           "n_top": iface.top.n_sites, "n_bottom": iface.bottom.n_sites,
           "top_spacing": iface.top.spacing, "bottom_spacing": iface.bottom.spacing,
           "radius": iface.radius, "height": iface.height,
           "direction": list(map(float, iface.direction)), "area": iface.area}
    sc = getattr(iface, "supercell", None)
    if sc is not None:
        out["supercell"] = {"w_bottom": list(sc.w_bottom), "w_top": list(sc.w_top),
                            "strain": sc.strain,
                            "moire_period": sc.period * iface.bottom.spacing,
                            "theta_deg_requested": math.degrees(sc.theta_requested),
                            "lam_requested": sc.lam_requested,
                            "grid_top": list(sc.grid_top),
                            "grid_bottom": list(sc.grid_bottom),
                            "fft_cost": sc.fft_cost}
    return out


def _law_summary(law) -> dict:
    """Every parameter of the pair law, with its registry name (``law.summary()``)."""
    return law.summary()


def steady_means(curve, window) -> dict:
    """Means of the shear and normal stress over the steady drive window.

    Parameters
    ----------
    curve : dict
        Recorded curve with ``drive`` (m), ``shear_stress`` and ``normal_stress``
        (Pa), one entry per increment.
    window : pair of float
        (Y_min, Y_max), m; the edges are widened by 1e-12 relative so that drive
        values accumulated in floating point on an edge count
        (:func:`fftpillar._window.in_window`, shared with load control).

    Returns
    -------
    dict
        ``friction_stress`` and ``mean_normal_stress`` (Pa, None when no increment
        lies in the window) and ``n_steady``, the number of increments in it.
    """
    n = int(np.count_nonzero(in_window(curve["drive"], window)))
    if n == 0:
        return {"friction_stress": None, "mean_normal_stress": None, "n_steady": 0}
    return {"friction_stress": window_mean(curve["drive"], curve["shear_stress"], window),
            "mean_normal_stress": window_mean(curve["drive"], curve["normal_stress"],
                                              window),
            "n_steady": n}


def summarise(plan, curve, *, status, message, timings, extra=None) -> dict:
    """The ``summary.json`` content of a run (or of a sweep case).

    Parameters
    ----------
    plan : Plan
        The run (its spec, interface and number of increments).
    curve : dict
        The recorded curve.
    status, message : str
    timings : dict
        Seconds by phase.
    extra : dict, optional
        More entries (they replace those of the same name).
    """
    spec, iface, planned = plan.spec, plan.interface, plan.planned
    conv = np.asarray(curve["converged"], dtype=bool)
    bad = np.asarray(curve["index"], dtype=np.int64)[~conv]
    window = spec.output.window(spec.drive)
    out = {
        "status": status,
        "message": message,
        "description": spec.description,
        "geometry": _geometry_summary(iface),
        "mode": spec.substrate.mode,
        "substrate_options": dict(spec.substrate.options),
        "material": _material_summary(spec.material),
        **({} if spec.bottom_material is None
           else {"bottom_material": _material_summary(spec.bottom_material)}),
        **({} if spec.pillar_material is None
           else {"pillar_material": _material_summary(spec.pillar_material)}),
        "contact": _law_summary(spec.law),
        "n_increments": len(curve["index"]),
        "n_increments_planned": planned,
        "last_drive": float(curve["drive"][-1]) if curve["drive"] else None,
        "n_not_converged": int(bad.size),
        "not_converged_increments": bad[:1000].tolist(),
        "failed_increment": None,
        "steady_window": list(window),
        **steady_means(curve, window),
        "timings": timings,
        "versions": versions(),
        "units": fio.SUMMARY_UNITS,
    }
    if extra:
        out.update(extra)
    return out


def _material_summary(material) -> dict:
    """Pa, 1, m; an infinite thickness (a half-space) as the string "inf" (JSON has
    no infinity)."""
    t = material.thickness
    return {"shear_modulus": material.shear_modulus, "poisson": material.poisson,
            "thickness": "inf" if math.isinf(t) else t}


@dataclass
class Plan:
    """A run checked and ready to build: everything :func:`prepare` found.

    Attributes
    ----------
    spec : config.RunSpec
    interface : fftpillar.lattice.Interface
    drive_values : ndarray, shape (n_increments,)
        Y of every increment, m.
    warnings : list of str
        Suspicious values (:meth:`config.RunSpec.warnings`) and travel warnings
        (:func:`fftpillar.lattice.check_travel`).
    memory : dict
        The memory estimate, bytes by part.
    started : float
        ``time.perf_counter()`` when the preparation started (build timings).
    model : fftpillar.model.Model or None
        Set by :meth:`build`.
    wisdom : dict or None
        FFT mode: the FFTW wisdom a checkpoint stored
        (:func:`fftpillar.fftsubstrate.export_wisdom`); :meth:`build` then plans
        the transforms with it, so that a resume computes with the interrupted
        run's plans whatever the wisdom cache holds.
    fingerprint : str or None
        SHA-256 of the run file's bytes and the files it refers to
        (:func:`fftpillar.config.fingerprint`; stored in checkpoints and
        ``summary.json``); None when prepared without the bytes.
    """

    spec: object
    interface: object
    drive_values: np.ndarray
    warnings: list
    memory: dict
    started: float
    model: object = None
    wisdom: dict | None = None
    fingerprint: str | None = None

    @property
    def planned(self) -> int:
        """Number of increments of the whole run."""
        return len(self.drive_values)

    def build(self):
        """Build (once) and return the model; errors are one-line ``ValueError``."""
        if self.model is None:
            spec = self.spec
            if self.wisdom is not None and spec.substrate.mode == "fft":
                options = {**spec.substrate.options, "wisdom": self.wisdom}
                spec = dataclasses.replace(
                    spec, substrate=dataclasses.replace(spec.substrate, options=options))
            self.model = spec.model(self.interface)
        return self.model


def prepare(spec, *, build: bool = False, run_bytes: bytes | None = None) -> Plan:
    """Check a whole run before anything is written: sizes, memory, geometry, drive.

    In this order: the memory estimate from the sizes alone
    (:meth:`config.RunSpec.check_memory`; nothing is built yet), the geometry
    (:meth:`config.RunSpec.interface`), the drive values, the warnings; with
    ``build`` also the model (the substrates check their options then).  Every
    error is a one-line ``ValueError`` naming the file and table.  The sizes (a
    periodic cell's supercell search) are computed once
    (:meth:`config.Geometry.sizes` keeps them).

    Parameters
    ----------
    spec : config.RunSpec
    build : bool, optional
        Also build the model (:meth:`Plan.build`).
    run_bytes : bytes, optional
        The run file's bytes: the plan's :attr:`Plan.fingerprint`.

    Returns
    -------
    Plan
    """
    t0 = time.perf_counter()
    spec.check_memory()
    iface = spec.interface()
    try:
        drive_values = spec.drive.values(iface.bottom.spacing)
    except ValueError as exc:
        raise ValueError(f"{spec.source}: [drive] {' '.join(str(exc).split())}") from None
    memory = spec.check_memory(spec.memory_estimate(iface))
    fp = (None if run_bytes is None
          else config.fingerprint(run_bytes, spec.referenced_files()))
    plan = Plan(spec, iface, drive_values,
                spec.warnings() + advice.input_warnings(spec, iface, drive_values)
                + _travel_warnings(iface, drive_values), memory, t0, fingerprint=fp)
    if build:
        plan.build()
    return plan


def completed(checkpoint, plan: Plan) -> bool:
    """True when ``checkpoint`` holds the last increment of a run that did not stop
    on a failure (nothing is left to compute)."""
    return (checkpoint is not None and checkpoint.meta.get("stopped_at") is None
            and checkpoint.index + 1 >= plan.planned)


def results_intact(outdir) -> bool:
    """True when a folder holds the finished results of a complete run: a readable
    ``summary.json`` with status complete, a readable ``curve.csv`` of as many rows
    as it says, and a readable ``fields.npz`` (else a resume rewrites them from the
    checkpoint)."""
    outdir = Path(outdir)
    try:
        summary = fio.read_summary(outdir)
        curve = fio.read_curve(outdir / "curve.csv")      # readable, all columns
        fio.read_fields(outdir / "fields.npz")            # every member's CRC
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return False
    return (isinstance(summary, dict) and summary.get("status") == "complete"
            and summary.get("n_increments") == len(curve["index"]))


class _FolderOnly:
    """What :func:`execute_plan` reads of a session, for the deprecated
    :func:`execute` (which takes no lock: its caller held one)."""

    def __init__(self, outdir, progress, max_increments, flag):
        self.outdir, self.progress, self.max_increments = Path(outdir), progress, \
            max_increments
        self.flag, self.warnings = flag, []

    def warn(self, text, *, record=None):
        self.warnings.append(text if record is None else record)


def execute(spec, outdir, **legacy):
    """Deprecated: use :func:`fftpillar.session.run` (or :func:`execute_plan` in a
    :class:`fftpillar.session.RunSession`).

    Runs ``spec`` into the existing folder ``outdir`` with the keyword arguments
    of fftpillar 0.1 (``run_bytes``, ``checkpoint``, ``progress``,
    ``max_increments``, ``flag``, ``plan``, ``warnings``, ``increments``); the
    caller holds the folder's lock and has written ``run.toml``.
    """
    warnings.warn("fftpillar.runner.execute is deprecated; use fftpillar.session.run",
                  DeprecationWarning, stacklevel=2)
    session = _FolderOnly(outdir, legacy.get("progress"), legacy.get("max_increments"),
                          legacy.get("flag"))
    session.warnings += list(legacy.get("warnings", ()))
    plan = legacy.get("plan")
    if plan is None:
        plan = prepare(spec, run_bytes=legacy.get("run_bytes", b""))
    elif plan.fingerprint is None:
        plan.fingerprint = config.fingerprint(legacy.get("run_bytes", b""),
                                              spec.referenced_files())
    return execute_plan(session, plan, checkpoint=legacy.get("checkpoint"),
                        increments=legacy.get("increments"))


def execute_plan(session, plan: Plan, *, checkpoint=None, increments=None):
    """Run (or resume) one case into its session's output folder.

    Parameters
    ----------
    session : fftpillar.session.RunSession
        The open session (folder locked, ``run.toml`` written): the output folder,
        progress, stop flag, increment budget and warnings.
    plan : Plan
        From :func:`prepare`, with its fingerprint.
    checkpoint : io.Checkpoint, optional
        Resume from it.  When it holds the last increment (:func:`completed`)
        nothing is computed: ``curve.csv``, ``fields.npz`` and ``summary.json``
        are written from it and the stored snapshots.
    increments : callable, optional
        ``(model, state) -> iterator of Increment`` replacing
        :func:`fftpillar.sliding.islide` (load control,
        :mod:`fftpillar.evaluate`); ``state`` is None or the resumed one.

    Returns
    -------
    summary : dict
    status : int
        Exit status: 0 done (or stopped on request), 3 the solver stopped the
        run, 128 + signal number when interrupted.
    """
    spec, progress, outdir = plan.spec, session.progress, session.outdir
    if checkpoint is not None and plan.wisdom is None:
        wisdom = checkpoint.meta.get("fftw_wisdom")
        if wisdom is not None:
            plan.wisdom, plan.model = wisdom, None    # (re)build with the stored plans
    finish_only = completed(checkpoint, plan)
    if progress is not None:
        if plan.model is None and not finish_only:
            progress.note(f"building the model ({spec.mode_note()})")
        cell = advice.cell_note(spec, plan.interface)
        if cell is not None:
            progress.note(cell)
        for text in plan.warnings:
            progress.note(f"warning: {text}")
    if not finish_only:
        plan.build()
    t_built = time.perf_counter()
    meta = _checkpoint_meta(plan, checkpoint)
    state, curve, prior = _from_checkpoint(checkpoint, plan, outdir, meta)
    if progress is not None:
        progress.start(plan.planned, 0 if state is None else state.index + 1)
    rec = Recorder(plan, session, curve=curve, meta=meta)
    if checkpoint is not None:
        rec.last_checkpoint = state.index

    def timings():
        return {"build_seconds": (t_built - plan.started) + prior.get("build_seconds", 0.0),
                "relax_seconds": float(np.sum(rec.curve["seconds"])),
                "wall_seconds": (time.perf_counter() - plan.started)
                + prior.get("wall_seconds", 0.0),
                "sessions": 1 + prior.get("sessions", 0)}
    rec.timings = timings
    status, message, code = _drain(plan, rec, state, increments, finish_only)
    if status != "incomplete":    # what the finished curve says about the run
        for text in advice.result_warnings(rec.curve):
            session.warn(text)
    timings = rec.timings()
    rec.last_checkpoint = None if rec.new else rec.last_checkpoint
    if rec.new:
        rec.checkpoint()
    snaps = _gather_snapshots(session, plan, rec)
    extra = {"source": spec.source, "fingerprint": plan.fingerprint,
             "resumed_from": None if checkpoint is None else checkpoint.index,
             "failed_increment": None if rec.failed is None else int(rec.failed.index),
             "warnings": list(plan.warnings) + list(session.warnings),
             "memory_estimate_bytes": plan.memory}
    if checkpoint is not None and checkpoint.meta.get("relaxation_changed_at"):
        extra["relaxation_changed_at"] = checkpoint.meta["relaxation_changed_at"]
    summary = summarise(plan, rec.curve, status=status, message=message,
                        timings=timings, extra=extra)
    _write_results(outdir, plan.interface, rec, snaps, summary)
    return summary, code


def _drain(plan, rec, state, increments, finish_only):
    """Slide from ``state`` through ``rec``; ``(status, message, exit code)``."""
    status, message, code = "complete", "", 0
    progress = rec.progress
    try:
        if not finish_only:
            model, spec = plan.model, plan.spec
            gen = (sliding.islide(model, spec.drive, spec.relaxation, state=state,
                                  substeps=_last_substeps(rec.curve))
                   if increments is None else increments(model, state))
            sliding.collect(gen, snapshot_every=0, callback=rec)
        n = len(rec.curve["index"])
        if rec.failed is not None:       # also when the last increment failed
            status, code = "stopped", 3
            why = STOP_REASONS.get(rec.failed.stop, rec.failed.stop)
            message = f"{failure_message(rec.failed, plan.interface.top.n_sites)} ({why})"
        elif n < plan.planned:  # islide returned early without flagging a stop
            status, code = "stopped", 3
            message = rec.curve["messages"][-1] if n else "no increment"
    except _Stop as stop:
        status, message = "incomplete", str(stop)
        code = 0 if stop.signum is None else 128 + stop.signum
    except KeyboardInterrupt:
        status, message, code = "incomplete", "interrupted (KeyboardInterrupt)", 130
    except Exception:
        # save what was finished, then report the error
        with contextlib.suppress(Exception):
            rec.checkpoint()
        raise
    finally:
        if progress is not None:
            progress.close()
    return status, message, code


def _last_substeps(curve):
    """The ``substeps`` of the last recorded increment (adaptive stepping), or None.

    A resumed adaptive slide sizes its next interval from it
    (:func:`fftpillar.stepping.start_level`), as the uninterrupted slide did.
    """
    col = curve.get("substeps") or []
    return int(col[-1]) if col and len(col) == len(curve["index"]) else None


def _checkpoint_meta(plan, checkpoint) -> dict:
    """What every checkpoint of this run stores besides the state and the curve.

    ``run_id`` names the run across its sessions (kept from the checkpoint it
    resumes); its snapshots carry it, so a snapshot of another run is recognised.
    """
    spec, iface = plan.spec, plan.interface
    run_id = None if checkpoint is None else checkpoint.meta.get("run_id")
    meta = {"fingerprint": plan.fingerprint,
            "physics_fingerprint": config.physics_fingerprint(spec),
            "source": spec.source,
            "base_dir": None if spec.base_dir is None else str(spec.base_dir),
            "n_top": iface.top.n_sites, "n_bottom": iface.bottom.n_sites,
            "n_increments_planned": plan.planned, "fftpillar": __version__,
            "run_id": run_id or uuid.uuid4().hex, "mode": spec.substrate.mode}
    if spec.substrate.mode == "fft" and plan.model is not None:
        from .fftsubstrate import export_wisdom    # pyfftw: only for fft runs
        meta["fftw_wisdom"] = export_wisdom()      # the plans, for a resume
    elif checkpoint is not None and "fftw_wisdom" in checkpoint.meta:
        meta["fftw_wisdom"] = checkpoint.meta["fftw_wisdom"]
    return meta


def _from_checkpoint(checkpoint, plan, outdir, meta):
    """``(state, curve, prior timings)`` to resume from (all None/empty without)."""
    if checkpoint is None:
        return None, None, {}
    n_top, n_bottom = plan.interface.top.n_sites, plan.interface.bottom.n_sites
    if (checkpoint.meta.get("n_top"), checkpoint.meta.get("n_bottom")) != (n_top, n_bottom):
        raise RunError(f"{outdir}: checkpoint has {checkpoint.meta.get('n_top')} + "
                       f"{checkpoint.meta.get('n_bottom')} sites but the run file "
                       f"builds {n_top} + {n_bottom}; cannot resume")
    curve = {k: list(v.tolist()) if isinstance(v, np.ndarray) else list(v)
             for k, v in checkpoint.curve.items()}
    if checkpoint.meta.get("relaxation_changed_at"):
        meta["relaxation_changed_at"] = list(checkpoint.meta["relaxation_changed_at"])
    return checkpoint.state(), curve, checkpoint.meta.get("timings", {})


def _gather_snapshots(session, plan, rec) -> dict:
    """The snapshots of the stored increments for ``fields.npz``, each checked.

    A snapshot that is damaged, missing or written by another run (its ``run_id``)
    is left out, and a warning says so (on screen and in ``summary.json``).  The
    last increment of this session is taken from memory.
    """
    last_index = rec.curve["index"][-1] if rec.curve["index"] else None
    problems = []
    snaps = fio.read_snapshots(session.outdir, upto=last_index,
                               run_id=rec.meta.get("run_id"), problems=problems)
    if rec.last is not None:
        inc = rec.last
        snaps[inc.index] = {"drive": inc.drive, "u": inc.state.u, "v": inc.state.v,
                            "relative_shear": inc.relative_shear}
    if last_index is not None and not (session.outdir / fio.SNAPSHOT_DIR).is_dir():
        # a finished run removed its snapshot files: they live in its fields.npz
        for k, snap in fio.fields_snapshots(session.outdir, plan.fingerprint).items():
            if k <= last_index:
                snaps.setdefault(k, snap)
    every = plan.spec.output.snapshot_every
    if last_index is not None and every:
        found = {p[0] for p in problems}
        for k in range(0, int(last_index) + 1, every):
            if k not in snaps and k not in found:
                problems.append((k, "missing"))
    if last_index is not None and last_index not in snaps and (
            rec.failed is None and last_index + 1 >= plan.planned):
        if last_index not in {p[0] for p in problems}:
            problems.append((int(last_index), "missing"))
    for k, why in sorted(problems):
        session.warn(f"snapshot {k} ({fio.SNAPSHOT_DIR}/{k:08d}.npz): {why}; "
                     f"fields.npz holds no fields of increment {k}")
    return snaps


def _write_results(outdir, iface, rec, snaps, summary) -> None:
    """``curve.csv``, ``fields.npz`` and ``summary.json`` at the end of a session."""
    fio.write_curve(outdir / "curve.csv", rec.curve)
    fio.write_fields(outdir / "fields.npz", snaps, iface, seconds=rec.curve["seconds"],
                     messages=rec.curve["messages"],
                     metadata={k: summary[k] for k in ("status", "source", "fingerprint",
                                                        "geometry", "mode", "contact",
                                                        "material", "versions")})
    fio.write_json(outdir / "summary.json", summary)
    if summary["status"] == "complete":
        fio.remove_snapshots(outdir)


def run_in_memory(plan: Plan, *, increments=None) -> dict:
    """Run a prepared case in memory (no files): ``{"curve": {...}, "summary": {...}}``
    with plain Python types (a sweep case; picklable).

    ``increments`` as for :func:`execute_plan` (load control).
    """
    model = plan.build()
    t1 = time.perf_counter()
    rec = Recorder(plan)
    spec = plan.spec
    gen = (sliding.islide(model, spec.drive, spec.relaxation) if increments is None
           else increments(model, None))
    sliding.collect(gen, callback=rec)
    t2 = time.perf_counter()
    ok = len(rec.curve["index"]) == plan.planned and rec.failed is None
    curve = {k: [x.item() if isinstance(x, np.generic) else x for x in v]
             for k, v in rec.curve.items()}
    summary = summarise(plan, curve, status="complete" if ok else "stopped",
                        message="" if ok else curve["messages"][-1],
                        timings={"build_seconds": t1 - plan.started,
                                 "relax_seconds": t2 - t1,
                                 "wall_seconds": t2 - plan.started, "sessions": 1},
                        extra={"warnings": plan.warnings,
                               "failed_increment": None if rec.failed is None
                               else int(rec.failed.index)})
    if rec.failed is not None:
        summary["message"] = failure_message(rec.failed, model.n_top)
    return {"curve": curve, "summary": summary}


def run_sweep_case(text: str, base_dir: str | None) -> dict:
    """Run one case in memory (a sweep worker; picklable arguments and result).

    Returns ``{"curve": {...}, "summary": {...}}`` with plain Python types
    (:func:`run_in_memory`).
    """
    spec = config.loads(text, source="<sweep case>", base_dir=base_dir)
    return run_in_memory(prepare(spec))




# ------------------------------------------------------------ reading a run back
_RESULT_FIELDS = [f.name for f in dataclasses.fields(sliding.SlideResult)]
#: The per-increment curves of a SlideResult (its fields before ``messages``).
_RESULT_CURVES = tuple(_RESULT_FIELDS[:_RESULT_FIELDS.index("messages")])
#: Curves of adaptive stepping only (optional curve columns a SlideResult has).
_RESULT_ADAPTIVE = tuple(n for n in fio.OPTIONAL_COLUMNS
                         if n in _RESULT_FIELDS and n not in _RESULT_CURVES)
@dataclass
class RunResult(sliding.SlideResult):
    """A :class:`fftpillar.sliding.SlideResult` read back from an output folder.

    The curves (``drive`` in m, stresses in Pa, ``residual`` in N, ...) and
    ``messages`` as recorded; ``snapshots`` ``{increment: {"u", "v",
    "relative_shear"}}`` (m; arrays (N, 2), (M, 2), (N,)) as stored in
    ``fields.npz``; ``final`` the last checkpointed equilibrium; ``stopped`` the
    message of a run that did not complete.

    Attributes
    ----------
    spec : config.RunSpec or None
        The run specification (``run.toml``); None when it can no longer be read
        (e.g. a quartic table that was moved), with the reason in ``notes``.
    summary : dict
        ``summary.json`` (empty while a run is in progress).
    fields : dict
        ``fields.npz`` as read by :func:`fftpillar.io.read_fields`: the reference
        positions, spacings, cell, ... (empty when absent).
    outdir : Path
        The folder it was read from.
    notes : list of str
        What could not be read.
    """

    spec: object = None
    summary: dict = None
    fields: dict = None
    outdir: Path = None
    notes: list = None


def load_run(outdir) -> RunResult:
    """Read a run's results back from its output folder.

    Parameters
    ----------
    outdir : str or Path
        A folder written by ``fftpillar run`` (finished, stopped or in progress).

    Returns
    -------
    RunResult
        A :class:`fftpillar.sliding.SlideResult` (``shear_stress``,
        ``friction_stress(window)``, ...) with the snapshots of ``fields.npz``,
        plus ``spec`` (the :class:`fftpillar.config.RunSpec` of ``run.toml``),
        ``summary`` and ``fields``.

    Raises
    ------
    ValueError
        When ``outdir`` holds no ``curve.csv``.
    """
    outdir = Path(outdir)
    if not (outdir / "curve.csv").is_file():
        raise ValueError(f"outdir: {str(outdir)!r} holds no curve.csv; expected a run's "
                         "output folder")
    damage = (zipfile.BadZipFile, EOFError, KeyError, IndexError, AttributeError,
              TypeError, ValueError)
    name = "curve.csv"                  # the file being read, for a damaged one
    try:
        curve = fio.read_curve(outdir / "curve.csv")
        n = len(curve["index"])
        notes = []
        name = "summary.json"
        summary = fio.read_summary(outdir) if (outdir / "summary.json").is_file() else {}
        if not isinstance(summary, dict):
            raise TypeError(f"a JSON {type(summary).__name__}, not an object")
        fields, snapshots = {}, {}
        name = "fields.npz"
        if (outdir / "fields.npz").is_file():
            fields = fio.read_fields(outdir / "fields.npz")
            for k, index in enumerate(fields["snapshot_index"].tolist()):
                snapshots[int(index)] = {key: fields[key][k]
                                         for key in ("u", "v", "relative_shear")}
    except damage as exc:
        what = (" ".join(str(exc).split()) or type(exc).__name__).removeprefix(
            f"{outdir / name}: ")
        raise ValueError(f"{outdir / name}: damaged or not written by fftpillar "
                         f"({what}); fftpillar run --resume {outdir} rewrites it from "
                         "the run's checkpoint") from None
    seconds = fields.get("seconds", np.full(n, np.nan))
    messages = [str(m) for m in fields.get("messages", [])]
    if len(seconds) != n or len(messages) != n:
        seconds, messages = np.full(n, np.nan), [""] * n
        notes.append("fields.npz is older than curve.csv: seconds and messages not read")
    final = None
    try:
        ck = fio.read_checkpoint(outdir)
        final = ck.state()
        base = ck.meta.get("base_dir")
    except ValueError as exc:
        base = None
        notes.append(f"no checkpoint: {' '.join(str(exc).split())}")
    spec = None
    try:
        spec = config.loads((outdir / "run.toml").read_bytes(),
                            source=str(outdir / "run.toml"),
                            base_dir=base if base is not None else outdir)
    except (OSError, ValueError) as exc:
        notes.append(f"run.toml: {' '.join(str(exc).split())}")
    status = summary.get("status")
    stopped = None if status == "complete" else (summary.get("message") or status
                                                 or "in progress")
    arrays, missing = {}, []
    for name in _RESULT_CURVES:          # the SlideResult curves
        if name == "seconds":
            continue
        if name in curve:
            arrays[name] = curve[name]
        else:                            # not stored in curve.csv (solver counters)
            arrays[name] = np.zeros(n, dtype=np.int64)
            missing.append(name)
    if missing:
        notes.append(f"{', '.join(missing)}: not stored in curve.csv (zeros here)")
    for name in _RESULT_ADAPTIVE:        # adaptive stepping only
        if name in curve:
            arrays[name] = np.asarray(curve[name], dtype=np.int64)
    return RunResult(**arrays, seconds=np.asarray(seconds, dtype=float),
                     messages=messages, snapshots=snapshots, final=final, stopped=stopped,
                     spec=spec, summary=summary, fields=fields, outdir=outdir,
                     notes=notes)
