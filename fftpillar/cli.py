"""The ``fftpillar`` command line: run, plot, validate, sweep, fit-law, examples, info.

::

    fftpillar run CASE.toml [-o OUTDIR] [--force] [--quiet] [--max-increments N]
    fftpillar run --example small [-o OUTDIR]
    fftpillar run [CASE.toml] --resume OUTDIR
    fftpillar plot OUTDIR [--increments 0,20,-1] [--animate]
    fftpillar sweep SWEEP.toml [-o OUTDIR] [--workers 2] [--scheduler ADDRESS]
    fftpillar sweep --resume OUTDIR
    fftpillar fit-law DATA.csv -o OUTDIR [--alpha 300]
    fftpillar validate CASE.toml
    fftpillar examples [--show NAME]
    fftpillar info

``python -m fftpillar`` is the same program.  Errors are one line on stderr and
exit status 1 (2 for usage errors); an interrupted run exits with 128 + the
signal number after writing a checkpoint.

Robustness of ``fftpillar run``
-------------------------------
- Before anything is written: the whole run file is validated (one-line errors
  naming the key), the run's memory is estimated from the sizes alone and
  refused when the machine cannot hold it (before any lattice array is built;
  :mod:`fftpillar.resources`), the geometry and the drive are built, and a top
  patch that would leave the bottom patch during the slide gives a warning naming
  the increment (:func:`fftpillar.lattice.check_travel`; also in ``summary.json``
  ``warnings``).  Then OUTDIR is made and locked and the model is built; a run
  refused up to there leaves nothing on disk (a folder made for it is removed).
- One run at a time writes into OUTDIR: it holds an exclusive lock
  (:class:`fftpillar.io.OutdirLock`) for its lifetime; a second run into the
  same folder, or a resume of it, is refused with one line naming the pid.
- Files: a run writes only into OUTDIR and the cache (``$FFTPILLAR_CACHE``); a
  run file may only make fftpillar read files in its own folder
  (:mod:`fftpillar.config`).
- Errors are one line with exit status 1, also for an unusable OUTDIR, a
  read-only or full disk (the data already written stays readable) and the
  machine running out of memory.
- ``--resume`` of a completed run writes nothing (its ``fields.npz`` and
  ``summary.json`` stay as they are) and exits 0.
- SIGINT / SIGTERM: the current increment is finished, recorded and
  checkpointed; the run exits with 128 + the signal number and resumes with
  ``--resume``.  A second SIGINT interrupts at once (the last completed increment
  is still checkpointed).  The resumed run's ``curve.csv`` and ``fields.npz``
  snapshots equal an uninterrupted run's (the interrupted increment's fields are
  in ``fields.npz`` meanwhile, not among the stored snapshots).  A checkpoint
  truncated mid-write is detected (zip CRC) and the previous one is used, with a
  warning (shown with ``--quiet`` too, and in ``summary.json`` ``warnings``).
- A non-converged increment is marked in every output: ``converged = 0`` in
  ``curve.csv``, ``n_not_converged`` / ``not_converged_increments`` in
  ``summary.json``, a ``warning: increment K ... did not converge`` line on the
  terminal.  ``relaxation.on_fail = "continue"`` goes on from it (a warm start,
  checkpointed like any other increment); ``"stop"`` records it and stops with
  exit status 3.  A non-finite residual always stops; the message names the
  increment, the iteration and the node (as top or bottom pillar), in the
  terminal line, ``summary.json`` (``message``, ``failed_increment``) and the
  CSV row (``residual = nan``, ``converged = 0``).  So does a pillar pushed out
  of the pair search's range.  Which increment ends a run is decided in one
  place, :attr:`fftpillar.sliding.Increment.stop`; such a stop is reported as
  "stopped" (exit 3) even when ``--max-increments`` or a signal would have
  ended the session at the same increment.
- Resume after such a stop: the failed increment's state is not an equilibrium
  and is never checkpointed; the checkpoint holds the last good equilibrium (or
  the rest state when increment 0 failed) and the curve up to it, with
  ``stopped_at``.  ``--resume`` restarts at the failed increment.  Unchanged, it
  repeats the same computation (deterministically, so the same failure); the run
  file may differ from the original in its ``[relaxation]`` table only (e.g. a
  larger ``max_iter``), which is allowed only for a stopped run and recorded as
  ``relaxation_changed_at`` in ``summary.json``.

A run file with ``[drive] normal_stress`` runs under load control
(:func:`fftpillar.loadcontrol.execute`); sweeps are :mod:`fftpillar.sweep` (the
sweep file's format is in its docstring); ``fit-law`` is :mod:`fftpillar.fit`.

The run engine (recording, checkpoints, ``summary.json``) is
:mod:`fftpillar.runner`; this module parses arguments and calls it.  It is the
only place (with :mod:`fftpillar.plot`) that talks to the user: library code reports progress through the ``callback`` of
:func:`fftpillar.sliding.collect`, which :class:`Progress` turns into a tqdm bar on
a terminal, plain lines otherwise, or nothing with ``--quiet``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from . import config
from . import io as fio
from . import loadcontrol, runner, sliding
from . import sweep as sweep_mod
from .runner import (RunError, _signal_handlers, _StopFlag, execute, run_sweep_case,
                     versions)
from .runner import _law_summary  # noqa: F401 (tests of the law registry use it here)

__all__ = ["main", "build_parser", "execute", "Progress", "versions", "run_sweep_case"]


class CLIError(RunError):
    """A user-facing error: printed as one line, exit status 1."""


# ------------------------------------------------------------------- progress
class Progress:
    """Progress of a run: a tqdm bar, plain lines, or nothing.

    Parameters
    ----------
    total : int
        Number of increments of the whole run.
    initial : int
        Increments already done (resumed runs).
    mode : {"bar", "lines", "none"}
    stream : file, optional
        Where to write (default ``sys.stderr``).
    """

    def __init__(self, total: int, initial: int = 0, *, mode: str = "lines", stream=None):
        self.mode = mode
        self.stream = sys.stderr if stream is None else stream
        self._bar = None
        self.start(total, initial)

    def start(self, total: int, initial: int = 0) -> None:
        """(Re)start counting: ``total`` increments, ``initial`` of them done."""
        self.total, self.done, self.start_done = int(total), int(initial), int(initial)
        self.t0 = time.perf_counter()
        self._last_print = -math.inf
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self.mode == "bar" and self.total > 0:
            from tqdm import tqdm
            self._bar = tqdm(total=self.total, initial=self.done, unit="inc",
                             file=self.stream, dynamic_ncols=True, desc="sliding")

    @staticmethod
    def auto(total, initial=0, *, quiet=False, stream=None) -> "Progress":
        """Bar on a terminal, lines otherwise, nothing when ``quiet``."""
        stream = sys.stderr if stream is None else stream
        if quiet:
            mode = "none"
        elif hasattr(stream, "isatty") and stream.isatty():
            mode = "bar"
        else:
            mode = "lines"
        return Progress(total, initial, mode=mode, stream=stream)

    def note(self, text: str) -> None:
        """A one-line message (phases such as building the model)."""
        if self.mode == "none":
            return
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def __call__(self, inc) -> None:
        self.done = inc.index + 1
        if self.mode == "none":
            return
        flag = "" if inc.converged else " NOT CONVERGED"
        if not inc.converged:
            self.note(f"warning: increment {inc.index} (Y={inc.drive:.6g} m) did not "
                      f"converge: {inc.message}")
        if self._bar is not None:
            self._bar.set_postfix_str(f"it={inc.iterations} tau={inc.shear_stress:.4g} Pa"
                                      f"{flag}", refresh=False)
            self._bar.update(self.done - self._bar.n)
            return
        now = time.perf_counter()
        step = max(1, self.total // 20)
        if (now - self._last_print >= 10.0 or self.done == self.total
                or inc.index % step == 0 or not inc.converged):
            self._last_print = now
            elapsed = now - self.t0
            rate = (self.done - self.start_done) / elapsed if elapsed > 0 else 0.0
            eta = (self.total - self.done) / rate if rate > 0 else math.nan
            print(f"increment {inc.index}/{self.total - 1}  Y={inc.drive:.6g} m  "
                  f"tau={inc.shear_stress:.6g} Pa  iterations={inc.iterations}  "
                  f"residual={inc.residual:.3g} N  elapsed {elapsed:.1f} s  "
                  f"eta {eta:.1f} s{flag}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


# ---------------------------------------------------------------- subcommands
def _read_case(args):
    """(bytes, source, base_dir) of the run file named by CASE or --example."""
    if getattr(args, "example", None):
        if args.case:
            raise CLIError("give either a run file or --example, not both")
        try:
            path = config.example_path(args.example)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
        return path.read_bytes(), f"example {args.example!r} ({path})", path.parent
    if not args.case:
        return None
    path = Path(args.case)
    try:
        return path.read_bytes(), str(path), path.resolve().parent
    except OSError as exc:
        raise CLIError(f"{path}: cannot read run file ({exc.strerror})") from None


def _default_outdir(name: str) -> Path:
    return Path("runs") / name


def _clear_outdir(outdir: Path) -> None:
    """Remove what fftpillar wrote into a folder (``--force``); other files stay."""
    for name in fio.OUTPUT_FILES + ("sweep.toml", "sweep.csv", "sweep.json",
                                    "friction_vs_normal.png"):
        with contextlib.suppress(FileNotFoundError):
            (outdir / name).unlink()
    for pattern in ("shear_stress.png", "moire_*.png", "moire.gif"):
        for p in outdir.glob(pattern):
            p.unlink()
    for sub in (fio.SNAPSHOT_DIR, "cases", "trials", loadcontrol.TRIALS_DIR):
        if (outdir / sub).is_dir():
            shutil.rmtree(outdir / sub)


def _entries(outdir: Path) -> list:
    """What a folder holds besides a run's lock file."""
    return [p for p in outdir.iterdir() if p.name != fio.LOCK_FILE]


def _check_outdir(outdir: Path, force: bool) -> None:
    """Refuse an output folder that cannot be used, before anything is written."""
    if outdir.exists() and not outdir.is_dir():
        raise CLIError(f"{outdir}: exists and is not a folder")
    for parent in outdir.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise CLIError(f"{outdir}: cannot create the output folder ({parent} is "
                               "not a folder)")
            break
    try:
        busy = outdir.is_dir() and _entries(outdir)
    except OSError as exc:
        raise CLIError(f"{outdir}: cannot read the output folder ({exc.strerror})") from None
    if busy and not force:
        raise CLIError(f"{outdir}: output folder exists and is not empty; use "
                       "--force to overwrite it or --resume to continue its run")


def _open_outdir(outdir: Path, force: bool):
    """Create (or clear, with ``force``) and lock an output folder.

    Returns ``(lock, created)``: the held :class:`fftpillar.io.OutdirLock` and
    the folders made here (the output folder and missing parents, innermost
    first).  The emptiness check is repeated under the lock (another run may have
    written into it meanwhile).
    """
    _check_outdir(outdir, force)
    created = [d for d in (outdir, *outdir.parents) if not d.exists()]
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"{outdir}: cannot create the output folder "
                       f"({exc.strerror or exc})") from None
    try:
        lock = fio.OutdirLock(outdir).acquire()
    except OSError as exc:
        _remove_empty(created)
        raise CLIError(f"{outdir}: cannot write into the output folder "
                       f"({exc.strerror or exc})") from None
    try:
        if _entries(outdir):
            if not force:
                raise CLIError(f"{outdir}: output folder exists and is not empty; use "
                               "--force to overwrite it or --resume to continue its run")
            _clear_outdir(outdir)
    except BaseException:
        lock.release()
        raise
    return lock, created


def _prepare_outdir(outdir: Path, force: bool) -> None:
    """Create (or clear) an output folder without holding a lock (sweeps)."""
    lock, _ = _open_outdir(outdir, force)
    lock.release()


def _remove_empty(folders) -> None:
    """Remove the folders made for a run that left nothing in them."""
    for d in folders:
        try:
            d.rmdir()
        except OSError:
            return


def _undo_outdir(outdir: Path) -> None:
    """After a run that failed before recording anything: remove what it wrote."""
    if any((outdir / name).exists() for name in ("curve.csv", fio.CHECKPOINT)):
        return
    with contextlib.suppress(OSError):
        (outdir / "run.toml").unlink()
    with contextlib.suppress(OSError):
        shutil.rmtree(outdir / fio.SNAPSHOT_DIR)


def _note(args, text: str) -> None:
    if not args.quiet:
        print(f"fftpillar run: note: {text}", file=sys.stderr)


def _resume_spec(args, case, outdir: Path):
    """(spec, run_bytes, checkpoint, warnings) of ``--resume OUTDIR`` (lock held)."""
    try:
        ck = fio.read_checkpoint(outdir)
    except ValueError as exc:
        raise CLIError(f"{exc}; nothing to resume (start the run again with "
                       "--force)") from None
    if case is None:
        stored = outdir / "run.toml"
        try:
            run_bytes = stored.read_bytes()
        except OSError:
            raise CLIError(f"{stored}: missing; give the run file: fftpillar run "
                           f"CASE.toml --resume {outdir}") from None
        base = ck.meta.get("base_dir")
        source = str(stored)
    else:
        run_bytes, source, base = case
    spec = config.loads(run_bytes, source=source, base_dir=base)
    fp = config.fingerprint(run_bytes, spec.referenced_files())
    stopped_at = ck.meta.get("stopped_at")
    if fp != ck.meta.get("fingerprint"):
        same_physics = (ck.meta.get("physics_fingerprint") is not None and
                        config.physics_fingerprint(spec)
                        == ck.meta.get("physics_fingerprint"))
        if not (stopped_at is not None and same_physics):
            only = (" (only [relaxation] may change, and only when resuming a run "
                    "that stopped on a failed increment)" if same_physics else "")
            raise CLIError(
                f"{source}: differs from the run file {outdir} was started with "
                f"(sha256 {fp[:12]} != {str(ck.meta.get('fingerprint'))[:12]}, run "
                f"file or its quartic table changed){only}; refusing to resume -- "
                "start a new run with -o NEWDIR, or overwrite with --force")
        ck.meta["relaxation_changed_at"] = (
            list(ck.meta.get("relaxation_changed_at", [])) + [int(stopped_at)])
        _note(args, f"[relaxation] changed; the run stopped at increment {stopped_at} "
                    f"resumes there with the new settings (increments up to {ck.index} "
                    "keep the old ones)")
    elif stopped_at is not None:
        _note(args, f"the run stopped at increment {stopped_at}; retrying it unchanged "
                    f"from the equilibrium of increment {ck.index} (change [relaxation], "
                    "e.g. max_iter, to get past it)")
    warnings = []
    if ck.warning:
        # shown even with --quiet: the run goes on from an older checkpoint
        print(f"fftpillar run: warning: {ck.warning}", file=sys.stderr)
        warnings.append(f"checkpoint: {ck.warning}")
    return spec, run_bytes, ck, warnings


def _run_session(args, spec, outdir, run_bytes, ck, plan, warnings) -> dict:
    progress = Progress.auto(0, quiet=args.quiet)
    flag = _StopFlag()
    # [drive] normal_stress: load control (fftpillar.loadcontrol)
    run = execute if spec.drive.normal_stress is None else loadcontrol.execute
    with _signal_handlers(flag):
        return run(spec, outdir, run_bytes=run_bytes, checkpoint=ck,
                   progress=progress, max_increments=args.max_increments,
                   flag=flag, plan=plan, warnings=warnings)


def _resume_window_spec(case, outdir: Path):
    """(spec, run_bytes) of ``--resume`` of a window-mode load-controlled run.

    Such a run has no checkpoint of its own (its slides, in
    ``OUTDIR/load_control/``, have theirs); its ``control.json`` holds the run
    file's fingerprint and folder.
    """
    import json
    control = json.loads((outdir / loadcontrol.TRIALS_DIR / "control.json").read_text())
    stored = outdir / "run.toml"
    if case is None:
        try:
            run_bytes = stored.read_bytes()
        except OSError:
            raise CLIError(f"{stored}: missing; cannot resume") from None
        source, base = str(stored), control.get("base_dir")
    else:
        run_bytes, source, base = case
    spec = config.loads(run_bytes, source=source, base_dir=base)
    fp = config.fingerprint(run_bytes, spec.referenced_files())
    if fp != control.get("fingerprint"):
        raise CLIError(f"{source}: differs from the run file {outdir} was started with "
                       f"(sha256 {fp[:12]} != {str(control.get('fingerprint'))[:12]}); "
                       "refusing to resume -- start a new run with -o NEWDIR, or "
                       "overwrite with --force")
    return spec, run_bytes


def cmd_run(args) -> int:
    case = _read_case(args)
    if args.resume:
        if args.output:
            raise CLIError("--resume OUTDIR names the output folder; drop -o")
        outdir = Path(args.resume)
        if not outdir.is_dir():
            raise CLIError(f"{outdir}: no such output folder to resume")
        try:
            lock = fio.OutdirLock(outdir).acquire()
        except OSError as exc:
            raise CLIError(f"{outdir}: cannot write into the output folder "
                           f"({exc.strerror or exc})") from None
        try:
            if (outdir / loadcontrol.TRIALS_DIR / "control.json").is_file():
                spec, run_bytes = _resume_window_spec(case, outdir)
                summary, code = _run_session(args, spec, outdir, run_bytes, None, None, [])
                return _report(args, summary, outdir, code)
            spec, run_bytes, ck, warnings = _resume_spec(args, case, outdir)
            plan = runner.prepare(spec)
            if runner.completed(ck, plan):
                _note(args, f"the run in {outdir} is complete ({plan.planned} "
                            "increments); nothing to resume, nothing written")
                return 0
            plan.build()
            if case is not None:
                fio.write_bytes(outdir / "run.toml", run_bytes)
            summary, code = _run_session(args, spec, outdir, run_bytes, ck, plan,
                                         warnings)
        finally:
            lock.release()
    else:
        if case is None:
            raise CLIError("give a run file, --example NAME, or --resume OUTDIR")
        run_bytes, source, base = case
        spec = config.loads(run_bytes, source=source, base_dir=base)
        name = args.example if args.example else Path(args.case).stem
        outdir = Path(args.output) if args.output else _default_outdir(name)
        # the whole run is checked before anything is written, and its model is
        # built before run.toml is; a failure before the first increment is
        # recorded leaves nothing behind (a folder made here is removed)
        _check_outdir(outdir, args.force)
        plan = runner.prepare(spec)
        lock, created = _open_outdir(outdir, args.force)
        try:
            if not args.quiet:
                print(f"building the model ({spec.substrate.mode} mode)",
                      file=sys.stderr, flush=True)
            plan.build()
            fio.write_bytes(outdir / "run.toml", run_bytes)
            summary, code = _run_session(args, spec, outdir, run_bytes, None, plan, [])
        except BaseException:
            _undo_outdir(outdir)
            raise
        finally:
            lock.release()
            _remove_empty(created)
    return _report(args, summary, outdir, code)


def _report(args, summary, outdir, code) -> int:
    """The terminal lines after a run; returns ``code``."""
    if not args.quiet:
        curve_file = outdir / "curve.csv"
        if curve_file.exists():
            print(curve_table(fio.read_curve(curve_file)))
        fs = summary["friction_stress"]
        fs_text = "n/a" if fs is None else f"{fs:.6g} Pa"
        print(f"{summary['status']}: {summary['n_increments']}/"
              f"{summary['n_increments_planned']} increments, "
              f"{summary['n_not_converged']} not converged, friction stress {fs_text}, "
              f"{summary['timings']['wall_seconds']:.1f} s -> {outdir}"
              + (f" ({summary['message']})" if summary["message"] else ""))
        lc = summary.get("load_control")
        if lc and "achieved_mean_normal_stress" in lc:
            print(f"load control ({lc['mode']}): h_c = {lc['h_c_final']:.6g} m"
                  + (f" (mean {lc['h_c']:.6g} m)" if lc["mode"] == "increment" else "")
                  + f", mean normal stress {lc['achieved_mean_normal_stress']:.6g} Pa for "
                  f"target {lc['target_normal_stress']:.6g} Pa "
                  f"({'held' if lc['held'] else 'NOT held'}, "
                  f"{100 * lc['relative_error']:+.2f} %)")
        if summary["status"] == "incomplete":
            print(f"resume with: fftpillar run --resume {outdir}")
        elif summary["status"] == "stopped":
            print(f"to continue, change [relaxation] (e.g. max_iter) in {outdir}/run.toml"
                  f" or a copy, then: fftpillar run [CASE.toml] --resume {outdir} "
                  f"(restarts at increment {summary['failed_increment']})")
    return code


def curve_table(curve: dict, *, rows: int = 11) -> str:
    """A short text table of a recorded curve: drive vs shear and normal stress.

    Parameters
    ----------
    curve : dict
        As read by :func:`fftpillar.io.read_curve` (``drive`` in m, stresses in Pa).
    rows : int, optional
        Largest number of increments shown, evenly spaced, first and last included.

    Returns
    -------
    str
        Lines ``drive_um  shear_stress_Pa  normal_stress_Pa  contacts  iterations
        converged``.
    """
    n = len(curve["drive"])
    if n == 0:
        return "(no increments recorded)"
    picks = sorted(set(np.linspace(0, n - 1, min(rows, n)).round().astype(int).tolist()))
    lines = [f"{'drive_um':>10} {'shear_stress_Pa':>16} {'normal_stress_Pa':>17} "
             f"{'contacts':>9} {'iterations':>10} {'converged':>9}"]
    for k in picks:
        lines.append(f"{1e6 * curve['drive'][k]:10.3f} {curve['shear_stress'][k]:16.6g} "
                     f"{curve['normal_stress'][k]:17.6g} {int(curve['n_contacts'][k]):9d} "
                     f"{int(curve['iterations'][k]):10d} "
                     f"{'yes' if curve['converged'][k] else 'NO':>9}")
    return "\n".join(lines)


def cmd_plot(args) -> int:
    from . import plot
    outdir = Path(args.outdir)
    if (outdir / "sweep.csv").exists() and not (outdir / "curve.csv").exists():
        print(plot.plot_sweep(outdir, dpi=args.dpi))
        return 0
    if not (outdir / "curve.csv").exists():
        raise CLIError(f"{outdir}: no curve.csv or sweep.csv (not a run or sweep "
                       "output folder?)")
    increments = None
    if args.increments:
        try:
            increments = [int(x) for x in args.increments.split(",") if x.strip()]
        except ValueError:
            raise CLIError(f"--increments: got {args.increments!r}; expected "
                           "comma-separated integers (negative counts from the end)") from None
    files = plot.plot_run(outdir, increments=increments, animate=args.animate,
                          dpi=args.dpi)
    for f in files["written"]:
        print(f)
    for note in files["notes"]:
        print(f"fftpillar plot: note: {note}", file=sys.stderr)
    return 0


def cmd_fit_law(args) -> int:
    import warnings

    from . import fit, plot
    data_path = Path(args.data)
    data = fit.read_pair_data(data_path)
    if not (math.isfinite(args.alpha) and args.alpha > 0):
        raise CLIError(f"--alpha: got {args.alpha!r}; expected a positive scale factor")
    report, notes = {"source": str(data_path)}, []
    fits = {}
    for key, column in (("force", "force_N"), ("normal_force", "normal_force_N")):
        if data.get(column) is None:
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", fit.FitWarning)
            try:
                fits[key] = fit.fit_quartic(data["h_c_mm"], data["delta_mm"], data[column])
            except ValueError as exc:
                raise CLIError(f"{data_path}: column {column}: {exc}") from None
        notes += [f"{column}: {w.message}" for w in caught]
        report[key] = fits[key].to_dict()
        report[key]["column"] = column
    report["points"] = {name: (None if v is None else v.tolist()) for name, v in data.items()}
    outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise CLIError(f"{outdir}: exists and is not a folder")
    outdir.mkdir(parents=True, exist_ok=True)
    law = fits["force"]
    fio.write_text(outdir / "law.toml", fit.law_toml(law, alpha=args.alpha,
                                                     source=data_path.name))
    fio.write_text(outdir / "law.csv",
                   "# quartic table fitted by fftpillar fit-law from " + data_path.name
                   + "\nh_c_mm,p1,p2,p3,p4\n"
                   + "".join(",".join(repr(float(x)) for x in row) + "\n"
                             for row in law.table))
    fio.write_json(outdir / "fit.json", report)
    png = plot.plot_fit(outdir)
    if not args.quiet:
        for note in notes:
            print(f"fftpillar fit-law: warning: {note}", file=sys.stderr)
        print(f"{'h_c_mm':>8} {'p1':>12} {'p2':>12} {'p3':>12} {'p4':>12} {'n':>4} "
              f"{'rms_N':>10} {'R^2':>8} {'lobe_end_mm':>11}")
        for k, row in enumerate(law.table):
            print(f"{row[0]:8.4g} " + " ".join(f"{x:12.5g}" for x in row[1:])
                  + f" {law.n_points[k]:4d} {law.rms[k]:10.3g} {law.r_squared[k]:8.5f} "
                  f"{law.lobes[k][1]:11.4g}")
        for name in ("law.toml", "law.csv", "fit.json"):
            print(outdir / name)
        print(png)
    return 0


def cmd_examples(args) -> int:
    if args.show:
        try:
            sys.stdout.write(config.example_path(args.show).read_text())
        except ValueError as exc:
            raise CLIError(str(exc)) from None
        return 0
    names = config.example_names()
    width = max(map(len, names))
    for name in names:
        print(f"{name:<{width}}  {config.example_description(name)}")
    print(f"\nrun one with: fftpillar run --example NAME [-o OUTDIR]; "
          f"copy one with: fftpillar examples --show NAME > case.toml")
    return 0


def _fft_available() -> tuple[bool, str]:
    try:
        import fftpillar.fftsubstrate  # noqa: F401
    except Exception as exc:  # ImportError, or a half-written module
        return False, f"{type(exc).__name__}: {exc}"
    return True, ""


def cmd_info(args) -> int:
    v = versions()
    print("versions:")
    for k, val in v.items():
        print(f"  {k:<12} {val if val is not None else '(not installed)'}")
    ok, why = _fft_available()
    from .substrate import SUBSTRATE_MODES
    print(f"substrate modes: {', '.join(sorted(SUBSTRATE_MODES))}"
          + ("" if ok else f"  (fft not importable: {why})"))
    threads = None
    try:
        import pyfftw
        threads = getattr(pyfftw.config, "NUM_THREADS", None)
        effort = getattr(pyfftw.config, "PLANNER_EFFORT", None)
    except Exception:  # pragma: no cover - pyfftw is a dependency
        effort = None
    print(f"FFTW threads: fftpillar substrates use 1 below 2**19 grid points and all "
          f"cores above (set [substrate] options = {{threads = N}}); pyfftw.config "
          f"default {threads}")
    print(f"FFTW planner effort: FFTW_MEASURE for fftpillar substrates (plans kept in the "
          f"wisdom file below; set [substrate] options = {{planner_effort = ...}} to "
          f"change, FFTW_ESTIMATE is bit-reproducible without wisdom; pyfftw.config "
          f"default {effort})")
    from . import resources
    avail = resources.available_memory()
    avail_text = "unknown, not checked" if avail is None else resources.format_bytes(avail)
    print(f"memory available: {avail_text} (${resources.MEMORY_ENV} or MemAvailable; runs "
          "that need more are refused)")
    cache = config.cache_dir()
    env = os.environ.get(config.CACHE_ENV)
    if cache is None:
        print(f"cache: disabled (${config.CACHE_ENV}={env!r})")
    else:
        how = f"${config.CACHE_ENV}" if env else \
            f"default; set ${config.CACHE_ENV} to move it, 'off' to disable"
        print(f"cache folder: {cache} ({how})"
              f"{'' if cache.exists() else ' [does not exist yet]'}")
        kc, wp = config.kernel_cache_dir(), config.wisdom_path()
        n_k = len(list(kc.glob("kernel-*.npy"))) if kc.is_dir() else 0
        print(f"  FFT kernel cache: {kc} ({n_k} kernel(s); used by fft runs unless "
              "[substrate] options sets cache_dir)")
        print(f"  FFTW wisdom file: {wp} ({'exists' if wp.exists() else 'none yet'}; "
              "used by fft runs unless [substrate] options sets wisdom_file)")
    print(f"cpu count: {os.cpu_count()}")
    return 0


# ------------------------------------------------------------------ validate
_VALIDATE_MAX_SITES = 1000
#: Periodic cases: most sites (n_top + n_bottom) of the cell the dense image sum is
#: built for, and the thickest layer, in bottom spacings, whose image sum stays
#: affordable (its cost grows like h^2: ~10 s at 5 a_b on one core, measured).
_VALIDATE_PERIODIC_SITES = 400
_VALIDATE_MAX_THICKNESS = 5.0


def _shrink(data: dict) -> dict:
    """A copy of an open case's data small enough for the dense mode (same layers)."""
    import copy
    d = copy.deepcopy(data)
    g = d["geometry"]
    nb = int(np.prod(g["bottom_shape"]))
    nt = int(np.prod(g["top_shape"]))
    s = math.sqrt(_VALIDATE_MAX_SITES / max(nb, nt))
    if s < 1:
        g["bottom_shape"] = [max(1, int(n * s)) for n in g["bottom_shape"]]
        g["top_shape"] = [max(1, int(n * s)) for n in g["top_shape"]]
    return d


def _shrink_periodic(data: dict, iface) -> tuple[dict, list]:
    """A periodic case's data with a cell and layers small enough for the image sum.

    The cell is kept when it has at most :data:`_VALIDATE_PERIODIC_SITES` sites;
    otherwise the smallest commensurate cell of the case's realised theta and
    lambda within that budget is used (any strain: the operator, not the
    geometry, is checked).  Thicknesses above :data:`_VALIDATE_MAX_THICKNESS`
    bottom spacings are reduced to it.  Returns the data and notes saying what
    was changed.
    """
    import copy
    from .lattice import find_supercell
    d, notes = copy.deepcopy(data), []
    g = d["geometry"]
    n = iface.top.n_sites + iface.bottom.n_sites
    if n > _VALIDATE_PERIODIC_SITES:
        for k in ("max_sites", "tol", "repeat", "supercell"):
            g.pop(k, None)
        theta, lam = iface.theta, iface.lam
        for tol in (1e-3, 1e-2, 0.05, 0.2, 1.0):
            try:
                sc = find_supercell(theta, lam, max_sites=_VALIDATE_PERIODIC_SITES,
                                    tol=tol)
                break
            except ValueError:
                continue
        g["supercell"] = [list(sc.w_bottom), list(sc.w_top)]
        g.pop("theta_deg", None)
        g.pop("lam", None)
        notes.append(f"cell shrunk from {n} to {sc.n_top + sc.n_bottom} sites "
                     f"(w_bottom = {sc.w_bottom}, w_top = {sc.w_top})")
    h_max = _VALIDATE_MAX_THICKNESS * iface.bottom.spacing
    for table in ("material", "bottom_material"):
        if table in d and d[table].get("thickness", math.inf) > h_max:
            notes.append(f"[{table}] thickness {d[table]['thickness']:.3g} m reduced to "
                         f"{h_max:.3g} m for the image sum")
            d[table]["thickness"] = h_max
    return d, notes


def _rel(a, b) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def validate_case(spec, *, seed: int = 0) -> dict:
    """Check a case's own substrate operator against an independent dense one.

    Open cases: the dense compliance matrix vs the FFT operator, and one relaxed
    increment in both modes, on a copy of the case with patches shrunk to at most
    :data:`_VALIDATE_MAX_SITES` sites per layer (same materials and thickness).
    Periodic cases: the periodic FFT operator vs the periodic dense reference (a
    brute-force real-space image sum, :mod:`fftpillar._reference`) on the case's
    cell, or on a shrunken copy (see :func:`_shrink_periodic`; ``notes`` says
    what was changed).

    Returns
    -------
    dict
        ``kind``, the sizes used, ``notes``, and the largest relative differences
        (keys ending in ``_rel``) of ``C f`` and ``K u`` on random forces per layer
        (and, for open cases, of the relaxed u, v and shear stress).
    """
    from .model import Model
    from .substrate import DenseSubstrate, make_substrate
    periodic = spec.geometry.kind == "periodic"
    notes = []
    if periodic:
        data, notes = _shrink_periodic(spec.data, spec.interface())
    else:
        data = _shrink(spec.data)
    small = config.from_dict(data, source=spec.source + " (shrunk)", base_dir=spec.base_dir)
    iface = small.interface()
    opts = spec.substrate_options() if spec.substrate.mode == "fft" else {}
    if spec.substrate.mode != "fft":
        kc = config.kernel_cache_dir()
        opts = {} if kc is None else {"cache_dir": str(kc)}
    rng = np.random.default_rng(seed)
    mats = {"top": small.material, "bottom": small.bottom_material or small.material}
    report = {"kind": "periodic" if periodic else "open",
              "n_top": iface.top.n_sites, "n_bottom": iface.bottom.n_sites,
              "theta_deg": math.degrees(iface.theta), "lam": iface.lam,
              "thickness": {k: m.thickness for k, m in mats.items()}, "notes": notes}
    if periodic:
        from ._reference import PeriodicDenseSubstrate as reference
    else:
        reference = DenseSubstrate
    for name, layer in (("top", iface.top), ("bottom", iface.bottom)):
        dense = reference(layer, mats[name], radius=iface.radius)
        fft = make_substrate(layer, mats[name], radius=iface.radius, mode="fft", **opts)
        f = rng.standard_normal((layer.n_sites, 2)) * 1e-6
        ud = dense.displacement(f)
        report[f"{name}_displacement_rel"] = _rel(fft.displacement(f), ud)
        try:
            report[f"{name}_force_rel"] = _rel(fft.force(ud), dense.force(ud))
        except (NotImplementedError, AttributeError):
            report[f"{name}_force_rel"] = None
    if periodic:
        return report
    # One relaxed increment (the equilibrium at Y_0, from rest) in both modes, to a
    # tolerance 1e-6 of the default so that the solver tolerance does not hide the
    # operator difference: both runs stop within ftol of the same equilibrium (at
    # 1e-4 a 1e-4 m layer's increment differed by 3e-9 from the solver alone).
    drive = sliding.Drive(travel=0.0, start=small.drive.start)
    results = {}
    for mode, o in (("dense", {}), ("fft", opts)):
        model = Model(iface, small.law, small.material, bottom_material=small.bottom_material,
                      mode=mode, substrate_options=o or None)
        ftol = (small.relaxation.ftol or model.default_ftol()) * 1e-6
        relax = dataclasses.replace(small.relaxation, ftol=ftol,
                                    max_iter=max(small.relaxation.max_iter, 1_000_000))
        results[mode] = sliding.collect(sliding.islide(model, drive, relax))
    report["increment_ftol"] = ftol
    d, f = results["dense"], results["fft"]
    scale = max(np.max(np.abs(d.final.u)), np.max(np.abs(d.final.v)), 1e-300)
    report["increment_u_rel"] = float(np.max(np.abs(d.final.u - f.final.u)) / scale)
    report["increment_v_rel"] = float(np.max(np.abs(d.final.v - f.final.v)) / scale)
    tau = max(abs(d.shear_stress[-1]), 1e-300)
    report["increment_shear_stress_rel"] = float(abs(d.shear_stress[-1] - f.shear_stress[-1])
                                                 / tau)
    report["increment_converged"] = bool(d.all_converged and f.all_converged)
    return report


def cmd_validate(args) -> int:
    case = _read_case(args)
    if case is None:
        raise CLIError("give a run file or --example NAME")
    run_bytes, source, base = case
    spec = config.loads(run_bytes, source=source, base_dir=base)
    runner.prepare(spec)  # the full case must pass the checks of a run (and build)
    ok, why = _fft_available()
    if not ok:
        raise CLIError(f"the FFT substrate is not available in this installation "
                       f"(fftpillar.fftsubstrate: {why}); the run file itself is valid")
    try:
        report = validate_case(spec)
    except (ImportError, NotImplementedError) as exc:
        raise CLIError(f"the FFT substrate cannot be used: {exc}") from None
    h = report["thickness"]
    what = ("periodic FFT operator vs the periodic dense image sum"
            if report["kind"] == "periodic" else "dense vs FFT")
    print(f"{source}: valid run file; {what} on {report['n_top']} top + "
          f"{report['n_bottom']} bottom sites, thickness {h['top']:.3g} m (top), "
          f"{h['bottom']:.3g} m (bottom)")
    for note in report["notes"]:
        print(f"  shrunken copy: {note}")
    for k, v in report.items():
        if k.endswith("_rel"):
            print(f"  {k:<30} {'n/a' if v is None else f'{v:.3e}'}")
    if "increment_converged" in report:
        print(f"  increment converged            {report['increment_converged']} "
              f"(one increment relaxed to ftol = {report['increment_ftol']:.3g} N)")
    worst = max(v for k, v in report.items() if k.endswith("_rel") and v is not None)
    passed = worst <= args.tol and report.get("increment_converged", True)
    print(f"{'PASS' if passed else 'FAIL'}: largest relative difference {worst:.3e} "
          f"{'<=' if worst <= args.tol else '>'} tolerance {args.tol:.3g}")
    return 0 if passed else 4


# -------------------------------------------------------------------- sweep
# The sweep itself lives in fftpillar.sweep (file format in its docstring); these
# names stay here for callers of the command line's module.
SWEEP_COLUMNS = sweep_mod.SWEEP_COLUMNS
sweep_csv = sweep_mod.sweep_csv
run_sweep_case = sweep_mod.run_case
_map_dask = sweep_mod.map_dask


def _map_local(texts, base_dir, workers, **options):
    return sweep_mod.map_local(texts, base_dir, workers, **options)


def _sweep_workers_that_fit(specs, workers, quiet) -> int:
    """Local sweeps: no more simultaneous cases than fit in memory together.

    Each worker checks its own case against the memory available when it starts,
    which does not see the cases starting beside it; here the ``workers`` largest
    estimates (of the parsed cases ``specs``) must fit together
    (:func:`fftpillar.resources.concurrent_runs`).
    """
    from . import resources
    wanted = min(workers, len(specs))
    avail = resources.available_memory()
    if avail is None:                        # checks disabled: nothing to estimate
        return wanted
    estimates = [spec.memory_estimate()["total"] for spec in specs]
    k = resources.concurrent_runs(estimates, wanted, avail)
    if k == 0:
        raise CLIError(
            f"memory: the largest sweep case needs about "
            f"{resources.format_bytes(max(estimates))} but only "
            f"{resources.format_bytes(avail)} is available; use smaller cases "
            f"(set {resources.MEMORY_ENV}=off to skip this check)")
    if k < wanted and not quiet:
        print(f"sweep: memory: {wanted} cases at once would need more than the "
              f"{resources.format_bytes(avail)} available; running {k} at a time",
              file=sys.stderr)
    return k


def _format_seconds(t: float) -> str:
    if not math.isfinite(t):
        return "?"
    t = int(round(t))
    return f"{t // 3600}h{t % 3600 // 60:02d}m" if t >= 3600 else (
        f"{t // 60}m{t % 60:02d}s" if t >= 60 else f"{t}s")


def cmd_sweep(args) -> int:
    if args.resume:
        if args.sweep or args.output:
            raise CLIError("--resume DIR names the sweep folder; give no SWEEP.toml or -o")
        outdir = Path(args.resume)
        if not outdir.is_dir():
            raise CLIError(f"{outdir}: no such sweep folder to resume")
        state = sweep_mod.read_state(outdir)
        try:
            raw = (outdir / "sweep.toml").read_bytes()
        except OSError:
            raise CLIError(f"{outdir / 'sweep.toml'}: missing; cannot resume") from None
        plan = sweep_mod.parse_sweep(raw, source=str(outdir / "sweep.toml"),
                                     folder=state.get("folder", outdir))
    else:
        if not args.sweep:
            raise CLIError("give a sweep file, or --resume DIR")
        path = Path(args.sweep)
        if not path.is_file():
            raise CLIError(f"{path}: no such sweep file")
        plan = sweep_mod.load_sweep(path)
        outdir = Path(args.output) if args.output else _default_outdir(path.stem)
        _check_outdir(outdir, args.force)
    workers = plan.workers if args.workers is None else args.workers
    # load control: the slides of the h_c searches are shared by the cases
    options = ({"trial_cache": str((outdir / "trials").resolve())}
               if any(s.drive.normal_stress is not None for s in plan.specs) else {})
    if not args.scheduler:
        workers = _sweep_workers_that_fit(plan.specs, workers, args.quiet)
    for spec in plan.specs:              # every case is checked before anything is written
        runner.prepare(spec)
    if not args.resume:
        _prepare_outdir(outdir, args.force)
    if not args.scheduler:
        def mapper(texts, base_dir):
            return _map_local(texts, base_dir, workers, **options)
    else:
        def mapper(texts, base_dir):
            return _map_dask(texts, base_dir, args.scheduler, **options)
    total = len(plan.cases)
    if not args.quiet:
        where = f"Dask cluster {args.scheduler}" if args.scheduler else \
            f"{workers} local process(es)"
        print(f"sweep: {total} case(s) on {where} -> {outdir}", file=sys.stderr)

    def on_case(ev):
        if args.quiet:
            return
        s = ev["summary"]
        fs = s.get("friction_stress")
        extra = ""
        lc = s.get("load_control")
        if lc and lc.get("h_c") is not None:
            extra = (f", h_c {lc['h_c']:.4g} m, normal stress "
                     f"{lc['achieved_mean_normal_stress']:.4g} Pa"
                     f"{'' if lc['held'] else ' (target NOT held)'}")
        print(f"  [{ev['done']}/{ev['total']}] {ev['case'].name}: friction stress "
              f"{'n/a' if fs is None else f'{fs:.6g} Pa'}{extra}, {s['status']}"
              + (f" ({s['message']})" if s["status"] != "complete" and s.get("message")
                 else "")
              + f"; elapsed {_format_seconds(ev['elapsed'])}, "
              f"eta {_format_seconds(ev['eta'])}", file=sys.stderr, flush=True)

    try:
        rows, skipped = sweep_mod.run_sweep(plan, outdir, mapper=mapper,
                                            resume=bool(args.resume), on_case=on_case)
    except KeyboardInterrupt:
        import csv
        with open(outdir / "sweep.csv", newline="") as f:
            n = len(list(csv.DictReader(f)))
        print(f"fftpillar sweep: interrupted: {n}/{total} cases done (in "
              f"{outdir / 'sweep.csv'}); resume with: fftpillar sweep --resume {outdir}",
              file=sys.stderr)
        return 130
    if args.resume and not args.quiet and skipped:
        print(f"sweep: {skipped} case(s) were already done", file=sys.stderr)
    from . import plot
    png = plot.plot_sweep(outdir)
    if not args.quiet:
        print(outdir / "sweep.csv")
        print(png)
    return 0 if all(r["status"] == "complete" for r in rows) else 3


# ------------------------------------------------------------------- parser
class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` after an option's help, except for flags and for
    options whose default is computed (None); those say so in their help."""

    def _get_help_string(self, action):
        if action.default is None or action.nargs == 0 or not action.help:
            return action.help
        return super()._get_help_string(action)


def _add_run(sub) -> None:
    """The ``run`` subcommand."""
    r = sub.add_parser("run", help="run a case from a TOML run file",
                       description="Run a case: writes curve.csv, fields.npz, "
                                   "summary.json, run.toml and checkpoints into OUTDIR.")
    r.add_argument("case", nargs="?", metavar="CASE.toml", help="run file")
    r.add_argument("--example", metavar="NAME", help="run a built-in example instead")
    r.add_argument("-o", "--output", metavar="OUTDIR",
                   help="output folder (default runs/<name of the run file>)")
    r.add_argument("--resume", metavar="OUTDIR",
                   help="continue the run in OUTDIR from its last checkpoint")
    r.add_argument("--force", action="store_true", help="overwrite an existing OUTDIR")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress output")
    r.add_argument("--max-increments", type=_positive_int, metavar="N",
                   help="stop (resumably) after N increments of this session "
                        "(default: no limit)")
    r.set_defaults(func=cmd_run)


def _add_plot(sub) -> None:
    """The ``plot`` subcommand."""
    pl = sub.add_parser("plot", help="PNG figures of a run's results",
                        description="Shear stress vs displacement and moire maps of a "
                                    "run folder; friction vs normal stress of a sweep "
                                    "folder.  The figures are written into OUTDIR.")
    pl.add_argument("outdir", metavar="OUTDIR", help="output folder of a run or a sweep")
    pl.add_argument("--increments", metavar="LIST",
                    help="comma-separated increments for moire maps (nearest stored "
                         "snapshot; negative counts from the end; default first, "
                         "middle, last)")
    pl.add_argument("--animate", action="store_true",
                    help="also write moire.gif over all snapshots (needs pillow)")
    pl.add_argument("--dpi", type=_positive_int, default=150,
                    help="resolution of the PNG figures, dots per inch")
    pl.set_defaults(func=cmd_plot)


def _add_validate(sub) -> None:
    """The ``validate`` subcommand."""
    v = sub.add_parser("validate", help="the case's substrate operator vs an independent "
                                        "dense one, on a small copy of the case",
                       description="Check the substrate operator a case uses against an "
                                   "independent dense reference: periodic cases the "
                                   "periodic FFT operator against the periodic dense "
                                   "image sum, open cases dense vs FFT with the case's "
                                   "own thickness, on the case or a shrunken copy of it; "
                                   "prints PASS or FAIL with the tolerance and the "
                                   "measured value (status 4 on FAIL).")
    v.add_argument("case", nargs="?", metavar="CASE.toml", help="run file")
    v.add_argument("--example", metavar="NAME", help="validate a built-in example instead")
    v.add_argument("--tol", type=float, default=1e-8,
                   help="relative difference above which validate prints FAIL and "
                        "exits with status 4")
    v.set_defaults(func=cmd_validate)


def _add_sweep(sub) -> None:
    """The ``sweep`` subcommand."""
    s = sub.add_parser("sweep", help="run a grid over theta, lambda, h_c or normal stress",
                       description="Run the cases of a sweep file (format: "
                                   "fftpillar.sweep's docstring / the CLI reference) in "
                                   "parallel; writes OUTDIR/sweep.csv after every case "
                                   "and friction_vs_normal.png at the end.  Ctrl-C "
                                   "keeps the finished cases; --resume DIR runs the "
                                   "missing ones.")
    s.add_argument("sweep", metavar="SWEEP.toml", nargs="?",
                   help="sweep file (not with --resume)")
    s.add_argument("--resume", metavar="DIR",
                   help="finish the sweep in DIR (only the cases not done yet)")
    s.add_argument("-o", "--output", metavar="OUTDIR",
                   help="output folder (default: runs/<name of the sweep file>)")
    s.add_argument("--workers", type=_positive_int, default=None,
                   help="local worker processes (default: the file's workers, or 2)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="send the cases to this Dask distributed scheduler")
    s.add_argument("--force", action="store_true",
                   help="overwrite an existing OUTDIR (default: refuse)")
    s.add_argument("--quiet", "-q", action="store_true",
                   help="no progress lines (default: one line per finished case)")
    s.set_defaults(func=cmd_sweep)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    p = argparse.ArgumentParser(
        prog="fftpillar", formatter_class=_HelpFormatter,
        description="Frictional sliding of interdigitated micropillar arrays "
                    "(layer-based model, dense or FFT substrates).",
        epilog="Start with: fftpillar examples; fftpillar run --example small. "
               "'fftpillar COMMAND --help' shows the options of one command.")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    for add in (_add_run, _add_plot, _add_validate, _add_sweep):
        add(sub)

    fl = sub.add_parser(
        "fit-law", help="fit the quartic pair law to single-pair shear data",
        description="Least-squares quartic through the origin, P = p1 d^4 + p2 d^3 + "
                    "p3 d^2 + p4 d (N, d in mm), per height of contact, from a CSV with "
                    "the header columns h_c_mm, delta_mm, force_N (extra columns ignored; "
                    "normal_force_N is fitted the same way when present).  Writes "
                    "OUTDIR/law.toml (a [contact] table for a run file), law.csv (the "
                    "table, for table = \"law.csv\"), fit.json and fit.png.")
    fl.add_argument("data", metavar="DATA.csv",
                    help="single-pair shear data (header h_c_mm, delta_mm, force_N)")
    fl.add_argument("-o", "--output", metavar="OUTDIR", required=True,
                    help="output folder (created; existing law files are overwritten)")
    fl.add_argument("--alpha", type=float, default=300.0,
                    help="fit scale / simulation scale written into law.toml "
                         "(default: %(default)s, the paper's)")
    fl.add_argument("--quiet", "-q", action="store_true",
                    help="print nothing (default: the fitted table and the files)")
    fl.set_defaults(func=cmd_fit_law)

    e = sub.add_parser("examples", help="list the built-in examples",
                       description="List the built-in example cases, or print one's "
                                   "run file to copy it.")
    e.add_argument("--show", metavar="NAME", help="print an example's run file")
    e.set_defaults(func=cmd_examples)

    i = sub.add_parser("info", help="versions, FFTW threads, cache locations",
                       description="Print the versions of fftpillar and its libraries, "
                                   "the FFTW threads, the memory limit and the cache "
                                   "locations.")
    i.set_defaults(func=cmd_info)
    for sp in sub.choices.values():
        sp.formatter_class = _HelpFormatter
    return p


def _positive_int(text):
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"got {text!r}; expected a positive integer") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"got {text!r}; expected a positive integer")
    return n


def main(argv=None) -> int:
    """Entry point of ``fftpillar`` and ``python -m fftpillar``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # a bare ``fftpillar``
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except (RunError, ValueError) as exc:
        return _error(args, str(exc))
    except OSError as exc:          # read-only or full disk, a folder that vanished...
        where = f"{exc.filename}: " if exc.filename else ""
        return _error(args, f"{where}{exc.strerror or exc}")
    except MemoryError:
        return _error(args, "out of memory (the estimate before the run was too low; "
                            f"set {resources_env()} to the memory this machine can give)")
    except KeyboardInterrupt:
        print(f"fftpillar {args.command}: interrupted", file=sys.stderr)
        return 130


def _error(args, text: str) -> int:
    print(f"fftpillar {args.command}: error: {' '.join(text.split())}", file=sys.stderr)
    return 1


def resources_env() -> str:
    from .resources import MEMORY_ENV
    return MEMORY_ENV


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
