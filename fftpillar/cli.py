"""The ``fftpillar`` command line: run, plot, validate, sweep, examples, info.

::

    fftpillar run CASE.toml [-o OUTDIR] [--force] [--quiet] [--max-increments N]
    fftpillar run --example small [-o OUTDIR]
    fftpillar run [CASE.toml] --resume OUTDIR
    fftpillar plot OUTDIR [--increments 0,20,-1] [--animate]
    fftpillar sweep SWEEP.toml [-o OUTDIR] [--workers 2] [--scheduler ADDRESS]
    fftpillar validate CASE.toml
    fftpillar examples [--show NAME]
    fftpillar info

``python -m fftpillar`` is the same program.  Errors are one line on stderr and
exit status 1 (2 for usage errors); an interrupted run exits with 128 + the
signal number after writing a checkpoint.

Robustness of ``fftpillar run``
-------------------------------
- Before any work: the run file is validated (one-line errors naming the key),
  the whole run's memory is estimated and refused when the machine cannot hold
  it (:mod:`fftpillar.resources`), and a top patch that would leave the bottom
  patch during the slide gives a warning naming the increment
  (:func:`fftpillar.lattice.check_travel`; also in ``summary.json`` ``warnings``).
- SIGINT / SIGTERM: the current increment is finished, recorded and
  checkpointed; the run exits with 128 + the signal number and resumes with
  ``--resume``.  A second SIGINT interrupts at once (the last completed increment
  is still checkpointed).  A checkpoint truncated mid-write is detected (zip CRC)
  and the previous one is used, with a warning.
- A non-converged increment is marked in every output: ``converged = 0`` in
  ``curve.csv``, ``n_not_converged`` / ``not_converged_increments`` in
  ``summary.json``, a ``warning: increment K ... did not converge`` line on the
  terminal.  ``relaxation.on_fail = "continue"`` goes on from it (a warm start,
  checkpointed like any other increment); ``"stop"`` records it and stops with
  exit status 3.  A non-finite residual always stops; the message names the
  increment, the iteration and the node (as top or bottom pillar), in the
  terminal line, ``summary.json`` (``message``, ``failed_increment``) and the
  CSV row (``residual = nan``, ``converged = 0``).
- Resume after such a stop: the failed increment's state is not an equilibrium
  and is never checkpointed; the checkpoint holds the last good equilibrium (or
  the rest state when increment 0 failed) and the curve up to it, with
  ``stopped_at``.  ``--resume`` restarts at the failed increment.  Unchanged, it
  repeats the same computation (deterministically, so the same failure); the run
  file may differ from the original in its ``[relaxation]`` table only (e.g. a
  larger ``max_iter``), which is allowed only for a stopped run and recorded as
  ``relaxation_changed_at`` in ``summary.json``.

This module is the only place (with :mod:`fftpillar.plot`) that talks to the
user: library code reports progress through the ``callback`` of
:func:`fftpillar.sliding.collect`, which :class:`Progress` turns into a tqdm bar on
a terminal, plain lines otherwise, or nothing with ``--quiet``.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import itertools
import math
import os
import shutil
import signal
import sys
import threading
import time
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np

from . import config
from . import io as fio
from . import sliding

__all__ = ["main", "build_parser", "execute", "Progress", "versions", "run_sweep_case"]


class CLIError(Exception):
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


# ----------------------------------------------------------------- versions
def versions() -> dict:
    """Versions of fftpillar, Python and the numerical stack (None if absent)."""
    from . import __version__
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


class _StopFlag:
    """Set from a signal handler; checked between increments."""

    def __init__(self):
        self.signum = None


@contextlib.contextmanager
def _signal_handlers(flag: _StopFlag):
    """SIGINT/SIGTERM: finish the current increment, checkpoint, stop.

    A second SIGINT interrupts at once (KeyboardInterrupt); the last completed
    increment is still checkpointed.  Only installed in the main thread.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        if flag.signum is not None and signum == signal.SIGINT:
            raise KeyboardInterrupt
        flag.signum = signum

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _empty_curve() -> dict:
    curve = {name: [] for name in fio.CURVE_COLUMNS}
    curve["seconds"] = []
    curve["messages"] = []
    return curve


class _Recorder:
    """The increment callback of a run: curve, snapshots, checkpoints, progress."""

    def __init__(self, spec, model, *, outdir=None, curve=None, meta=None, progress=None,
                 flag=None, max_new=None):
        self.spec, self.model, self.outdir = spec, model, outdir
        self.curve = _empty_curve() if curve is None else curve
        self.meta = meta or {}
        self.progress, self.flag, self.max_new = progress, flag, max_new
        self.new = 0
        self.last = None  # last Increment seen in this session
        self.last_state = None
        self.last_checkpoint = None
        self.timings = None  # callable -> dict, stored with each checkpoint
        self.failed = None  # the Increment that ended the run (on_fail / non-finite)

    def __call__(self, inc):
        c = self.curve
        for name in fio.CURVE_COLUMNS:
            c[name].append(getattr(inc, name))
        c["seconds"].append(inc.seconds)
        c["messages"].append(inc.message)
        self.last = inc
        self.new += 1
        if _ends_run(inc, self.spec.relaxation):
            # The run stops here; this state is not an equilibrium and is never
            # checkpointed: the checkpoint keeps the last good one (or the rest
            # state before increment 0), so a resume retries this increment.
            self.failed = inc
            self.meta["stopped_at"] = int(inc.index)
            if self.last_state is None and self.last_checkpoint is None:
                n_t, n_b = self.model.n_top, self.model.n_bottom
                z_t, z_b = np.zeros((n_t, 2)), np.zeros((n_b, 2))
                self.last_state = sliding.State(-1, z_t, z_b, z_t, z_b)
        else:
            self.last_state = inc.state
        out = self.spec.output
        if self.outdir is not None:
            if out.snapshot_every and inc.index % out.snapshot_every == 0:
                fio.write_snapshot(self.outdir, inc.index, inc.drive, inc.state.u,
                                   inc.state.v, inc.relative_shear)
            if (out.checkpoint_every and inc.index % out.checkpoint_every == 0
                    and self.failed is None):
                self.checkpoint()
        if self.progress is not None:
            self.progress(inc)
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


def _ends_run(inc, relaxation) -> bool:
    """True for an increment after which :func:`sliding.islide` stops."""
    if inc.converged:
        return False
    return relaxation.on_fail == "stop" or not math.isfinite(inc.residual)


def failure_message(inc, n_top: int) -> str:
    """One line naming the increment, drive and (for a non-finite residual) node.

    The solvers number nodes in the stacked state ``[top; bottom]``; the node is
    translated to its layer and site here.
    """
    import re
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
    import warnings
    from . import lattice
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", lattice.TravelWarning)
        lattice.check_travel(iface, drive_values)
    return [str(w.message) for w in caught if issubclass(w.category, lattice.TravelWarning)]


def _geometry_summary(iface) -> dict:
    out = {"kind": "periodic" if iface.periodic else "open",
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
                            "lam_requested": sc.lam_requested}
    return out


def _law_summary(law) -> dict:
    return law.summary()


def _steady(curve, window) -> dict:
    drive = np.asarray(curve["drive"], dtype=float)
    sel = (drive >= window[0] - 1e-12 * abs(window[0])) & (
        drive <= window[1] + 1e-12 * abs(window[1]))
    if not sel.any():
        return {"friction_stress": None, "mean_normal_stress": None, "n_steady": 0}
    return {"friction_stress": float(np.mean(np.asarray(curve["shear_stress"])[sel])),
            "mean_normal_stress": float(np.mean(np.asarray(curve["normal_stress"])[sel])),
            "n_steady": int(sel.sum())}


def summarise(spec, iface, curve, *, status, message, planned, timings, extra=None) -> dict:
    """The ``summary.json`` content of a run (or of a sweep case)."""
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
        "material": {"shear_modulus": spec.material.shear_modulus,
                     "poisson": spec.material.poisson,
                     "thickness": spec.material.thickness},
        "contact": _law_summary(spec.law),
        "n_increments": len(curve["index"]),
        "n_increments_planned": planned,
        "last_drive": float(curve["drive"][-1]) if curve["drive"] else None,
        "n_not_converged": int(bad.size),
        "not_converged_increments": bad[:1000].tolist(),
        "failed_increment": None,
        "steady_window": list(window),
        **_steady(curve, window),
        "timings": timings,
        "versions": versions(),
    }
    if extra:
        out.update(extra)
    return out


def execute(spec, outdir: Path, *, run_bytes: bytes, checkpoint=None, progress=None,
            max_increments=None, flag=None) -> tuple[dict, int]:
    """Run (or resume) one case into an output folder.

    Parameters
    ----------
    spec : config.RunSpec
    outdir : Path
        Existing output folder (``run.toml`` already written).
    run_bytes : bytes
        The run file's bytes (for the fingerprint stored in checkpoints).
    checkpoint : io.Checkpoint, optional
        Resume from it.
    progress : Progress, optional
    max_increments : int, optional
        Stop (resumably) after this many new increments.
    flag : _StopFlag, optional
        Set by signal handlers.

    Returns
    -------
    summary : dict
    status : int
        Exit status: 0 done (or stopped on request), 3 the solver stopped the
        run, 128 + signal number when interrupted.
    """
    t_start = time.perf_counter()
    fp = config.fingerprint(run_bytes, spec.referenced_files())
    if progress is not None:
        progress.note(f"building the model ({spec.substrate.mode} mode)")
    iface = spec.interface()
    drive_values = spec.drive.values(iface.bottom.spacing)
    travel = _travel_warnings(iface, drive_values)
    for text in travel:
        if progress is not None:
            progress.note(f"warning: {text}")
    memory = spec.memory_estimate(iface)
    model = spec.model(iface)
    t_built = time.perf_counter()
    planned = len(drive_values)
    meta = {"fingerprint": fp, "physics_fingerprint": config.physics_fingerprint(spec),
            "source": spec.source,
            "base_dir": None if spec.base_dir is None else str(spec.base_dir),
            "n_top": model.n_top, "n_bottom": model.n_bottom,
            "n_increments_planned": planned, "fftpillar": versions()["fftpillar"]}
    state, curve, prior = None, None, {}
    if checkpoint is not None:
        if (checkpoint.meta.get("n_top"), checkpoint.meta.get("n_bottom")) != (
                model.n_top, model.n_bottom):
            raise CLIError(f"{outdir}: checkpoint has {checkpoint.meta.get('n_top')} + "
                           f"{checkpoint.meta.get('n_bottom')} sites but the run file "
                           f"builds {model.n_top} + {model.n_bottom}; cannot resume")
        state = checkpoint.state()
        curve = {k: list(v.tolist()) if isinstance(v, np.ndarray) else list(v)
                 for k, v in checkpoint.curve.items()}
        prior = checkpoint.meta.get("timings", {})
        if checkpoint.meta.get("relaxation_changed_at"):
            meta["relaxation_changed_at"] = list(checkpoint.meta["relaxation_changed_at"])
    if progress is not None:
        progress.start(planned, 0 if state is None else state.index + 1)
    rec = _Recorder(spec, model, outdir=outdir, curve=curve, meta=meta, progress=progress,
                    flag=flag, max_new=max_increments)
    if checkpoint is not None:
        rec.last_checkpoint = state.index

    def timings():
        return {"build_seconds": (t_built - t_start) + prior.get("build_seconds", 0.0),
                "relax_seconds": float(np.sum(rec.curve["seconds"])),
                "wall_seconds": (time.perf_counter() - t_start)
                + prior.get("wall_seconds", 0.0),
                "sessions": 1 + prior.get("sessions", 0)}
    rec.timings = timings
    status, message, code = "complete", "", 0
    done_before = 0 if state is None else state.index + 1
    try:
        if done_before < planned:
            sliding.collect(sliding.islide(model, spec.drive, spec.relaxation, state=state),
                            snapshot_every=0, callback=rec)
        n = len(rec.curve["index"])
        if n < planned:
            status, code = "stopped", 3
            if rec.failed is not None:
                why = ("a non-finite residual always stops"
                       if not math.isfinite(rec.failed.residual)
                       else "relaxation.on_fail = 'stop'")
                message = f"{failure_message(rec.failed, model.n_top)} ({why})"
            else:  # pragma: no cover - islide stops early only on a failure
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
    timings = rec.timings()
    rec.last_checkpoint = None if rec.new else rec.last_checkpoint
    if rec.new:
        rec.checkpoint()
    # fields: snapshots written so far, plus the last increment
    last_index = rec.curve["index"][-1] if rec.curve["index"] else None
    if rec.last is not None:
        inc = rec.last
        fio.write_snapshot(outdir, inc.index, inc.drive, inc.state.u, inc.state.v,
                           inc.relative_shear)
    snaps = fio.read_snapshots(outdir, upto=last_index)
    extra = {"source": spec.source, "fingerprint": fp,
             "resumed_from": None if checkpoint is None else checkpoint.index,
             "failed_increment": None if rec.failed is None else int(rec.failed.index),
             "warnings": travel, "memory_estimate_bytes": memory}
    if checkpoint is not None and checkpoint.meta.get("relaxation_changed_at"):
        extra["relaxation_changed_at"] = checkpoint.meta["relaxation_changed_at"]
    summary = summarise(spec, iface, rec.curve, status=status, message=message,
                        planned=planned, timings=timings, extra=extra)
    fio.write_curve(outdir / "curve.csv", rec.curve)
    fio.write_fields(outdir / "fields.npz", snaps, iface, seconds=rec.curve["seconds"],
                     messages=rec.curve["messages"],
                     metadata={k: summary[k] for k in ("status", "source", "fingerprint",
                                                        "geometry", "mode", "contact",
                                                        "material", "versions")})
    fio.write_json(outdir / "summary.json", summary)
    if status == "complete":
        fio.remove_snapshots(outdir)
    return summary, code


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
    for name in fio.OUTPUT_FILES + ("sweep.toml", "sweep.csv", "friction_vs_normal.png"):
        with contextlib.suppress(FileNotFoundError):
            (outdir / name).unlink()
    for pattern in ("shear_stress.png", "moire_*.png", "moire.gif"):
        for p in outdir.glob(pattern):
            p.unlink()
    for sub in (fio.SNAPSHOT_DIR, "cases"):
        if (outdir / sub).is_dir():
            shutil.rmtree(outdir / sub)


def _prepare_outdir(outdir: Path, force: bool) -> None:
    if outdir.exists() and not outdir.is_dir():
        raise CLIError(f"{outdir}: exists and is not a folder")
    if outdir.is_dir() and any(outdir.iterdir()):
        if not force:
            raise CLIError(f"{outdir}: output folder exists and is not empty; use "
                           "--force to overwrite it or --resume to continue its run")
        _clear_outdir(outdir)
    outdir.mkdir(parents=True, exist_ok=True)


def cmd_run(args) -> int:
    case = _read_case(args)
    if args.resume:
        if args.output:
            raise CLIError("--resume OUTDIR names the output folder; drop -o")
        outdir = Path(args.resume)
        if not outdir.is_dir():
            raise CLIError(f"{outdir}: no such output folder to resume")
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
            if not args.quiet:
                print(f"fftpillar run: note: [relaxation] changed; the run stopped at "
                      f"increment {stopped_at} resumes there with the new settings "
                      f"(increments up to {ck.index} keep the old ones)", file=sys.stderr)
        elif stopped_at is not None and not args.quiet:
            print(f"fftpillar run: note: the run stopped at increment {stopped_at}; "
                  f"retrying it unchanged from the equilibrium of increment {ck.index} "
                  "(change [relaxation], e.g. max_iter, to get past it)", file=sys.stderr)
        if ck.warning and not args.quiet:
            print(f"fftpillar run: warning: {ck.warning}", file=sys.stderr)
        if case is not None:
            fio.write_bytes(outdir / "run.toml", run_bytes)
    else:
        if case is None:
            raise CLIError("give a run file, --example NAME, or --resume OUTDIR")
        run_bytes, source, base = case
        spec = config.loads(run_bytes, source=source, base_dir=base)
        name = args.example if args.example else Path(args.case).stem
        outdir = Path(args.output) if args.output else _default_outdir(name)
        _prepare_outdir(outdir, args.force)
        fio.write_bytes(outdir / "run.toml", run_bytes)
        ck = None
    progress = Progress.auto(0, quiet=args.quiet)
    flag = _StopFlag()
    with _signal_handlers(flag):
        summary, code = execute(spec, outdir, run_bytes=run_bytes, checkpoint=ck,
                                progress=progress, max_increments=args.max_increments,
                                flag=flag)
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
    if not (outdir / "curve.csv").exists():
        raise CLIError(f"{outdir}: no curve.csv (not a run output folder?)")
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


def _shrink(data: dict) -> dict:
    """A copy of a run file's data small enough for the dense mode."""
    import copy
    d = copy.deepcopy(data)
    g = d["geometry"]
    if g.get("kind", "open") == "periodic":
        for k in ("max_sites", "tol", "repeat", "supercell"):
            g.pop(k, None)
        g["kind"] = "open"
        g["top_shape"], g["bottom_shape"] = [17, 17], [25, 25]
    else:
        nb = int(np.prod(g["bottom_shape"]))
        nt = int(np.prod(g["top_shape"]))
        s = math.sqrt(_VALIDATE_MAX_SITES / max(nb, nt))
        if s < 1:
            g["bottom_shape"] = [max(1, int(n * s)) for n in g["bottom_shape"]]
            g["top_shape"] = [max(1, int(n * s)) for n in g["top_shape"]]
    for table in ("material", "bottom_material"):
        if table in d:
            d[table]["thickness"] = math.inf
    return d


def validate_case(spec, *, seed: int = 0) -> dict:
    """Dense vs FFT on a shrunken open half-space version of a case.

    Returns the largest relative differences of the substrate operator on
    random forces (per layer) and of one relaxed increment (u, v, shear stress).
    """
    from .model import Model
    from .substrate import DenseSubstrate, make_substrate
    small = config.from_dict(_shrink(spec.data), source=spec.source + " (shrunk)",
                             base_dir=spec.base_dir)
    iface = small.interface()
    opts = spec.substrate_options() if spec.substrate.mode == "fft" else {}
    if spec.substrate.mode != "fft":
        kc = config.kernel_cache_dir()
        opts = {} if kc is None else {"cache_dir": str(kc)}
    rng = np.random.default_rng(seed)
    report = {"n_top": iface.top.n_sites, "n_bottom": iface.bottom.n_sites,
              "theta_deg": math.degrees(iface.theta), "lam": iface.lam}
    mats = {"top": small.material, "bottom": small.bottom_material or small.material}
    for name, layer in (("top", iface.top), ("bottom", iface.bottom)):
        dense = DenseSubstrate(layer, mats[name], radius=iface.radius)
        fft = make_substrate(layer, mats[name], radius=iface.radius, mode="fft", **opts)
        f = rng.standard_normal((layer.n_sites, 2)) * 1e-6
        ud, uf = dense.displacement(f), fft.displacement(f)
        report[f"{name}_displacement_rel"] = float(np.max(np.abs(ud - uf)) /
                                                   np.max(np.abs(ud)))
        try:
            fd, ff = dense.force(ud), fft.force(ud)
            report[f"{name}_force_rel"] = float(np.max(np.abs(fd - ff)) / np.max(np.abs(fd)))
        except (NotImplementedError, AttributeError):
            report[f"{name}_force_rel"] = None
    # One relaxed increment (the equilibrium at Y_0, from rest) in both modes, to a
    # tolerance 1e-4 of the default so that the solver tolerance does not hide the
    # operator difference: both runs stop within ftol of the same equilibrium.
    drive = sliding.Drive(travel=0.0, start=small.drive.start)
    results = {}
    for mode, o in (("dense", {}), ("fft", opts)):
        model = Model(iface, small.law, small.material, bottom_material=small.bottom_material,
                      mode=mode, substrate_options=o or None)
        ftol = (small.relaxation.ftol or model.default_ftol()) * 1e-4
        relax = dataclasses.replace(small.relaxation, ftol=ftol,
                                    max_iter=max(small.relaxation.max_iter, 1_000_000))
        results[mode] = sliding.collect(sliding.islide(model, drive, relax))
    report["increment_ftol"] = ftol
    d, f = results["dense"], results["fft"]
    ud, uf = d.final.u, f.final.u
    vd, vf = d.final.v, f.final.v
    scale = max(np.max(np.abs(ud)), np.max(np.abs(vd)), 1e-300)
    report["increment_u_rel"] = float(np.max(np.abs(ud - uf)) / scale)
    report["increment_v_rel"] = float(np.max(np.abs(vd - vf)) / scale)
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
    spec.interface()  # the full case must build
    ok, why = _fft_available()
    if not ok:
        raise CLIError(f"the FFT substrate is not available in this installation "
                       f"(fftpillar.fftsubstrate: {why}); the run file itself is valid")
    try:
        report = validate_case(spec)
    except (ImportError, NotImplementedError) as exc:
        raise CLIError(f"the FFT substrate cannot be used: {exc}") from None
    print(f"{source}: valid run file; dense vs FFT on an open half-space version with "
          f"{report['n_top']} top + {report['n_bottom']} bottom sites")
    for k, v in report.items():
        if k.endswith("_rel"):
            print(f"  {k:<30} {'n/a' if v is None else f'{v:.3e}'}")
    print(f"  increment converged            {report['increment_converged']} "
          f"(one increment relaxed to ftol = {report['increment_ftol']:.3g} N)")
    worst = max(v for k, v in report.items() if k.endswith("_rel") and v is not None)
    print(f"largest relative difference: {worst:.3e}")
    return 0 if worst < args.tol else 4


# -------------------------------------------------------------------- sweep
_SWEEP_KEYS = ("theta_deg", "lam", "h_c")


def _parse_sweep(path: Path):
    raw = path.read_bytes()
    src = str(path)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CLIError(f"{src}: invalid TOML: {' '.join(str(exc).split())}") from None
    allowed = {"description", "base", "example", "workers", "sweep", *config.TABLES}
    for k in data:
        if k not in allowed:
            raise CLIError(f"{src}: {k}: unknown key; expected one of {sorted(allowed)}")
    if ("base" in data) == ("example" in data):
        raise CLIError(f"{src}: base/example: give exactly one of base = \"CASE.toml\" "
                       "or example = \"NAME\"")
    if "example" in data:
        try:
            bpath = config.example_path(data["example"])
        except ValueError as exc:
            raise CLIError(f"{src}: {exc}") from None
    else:
        if not isinstance(data["base"], str):
            raise CLIError(f"{src}: base: expected a path string")
        bpath = Path(data["base"])
        if not bpath.is_absolute():
            bpath = path.resolve().parent / bpath
    try:
        base = tomllib.loads(bpath.read_text())
    except OSError as exc:
        raise CLIError(f"{src}: base: cannot read {bpath} ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CLIError(f"{bpath}: invalid TOML: {' '.join(str(exc).split())}") from None
    for table in config.TABLES:
        if table in data:
            if not isinstance(data[table], dict):
                raise CLIError(f"{src}: {table}: expected a table")
            base.setdefault(table, {}).update(data[table])
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise CLIError(f"{src}: sweep: expected a table [sweep]")
    grid = {}
    for k, v in sweep.items():
        if k not in _SWEEP_KEYS:
            raise CLIError(f"{src}: [sweep] {k}: unknown key; expected one of "
                           f"{list(_SWEEP_KEYS)}")
        if not isinstance(v, list) or not v or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            raise CLIError(f"{src}: [sweep] {k}: got {v!r}; expected a non-empty array "
                           "of numbers")
        grid[k] = [float(x) for x in v]
    workers = data.get("workers", 2)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise CLIError(f"{src}: workers: got {workers!r}; expected an integer >= 1")
    return raw, base, bpath.resolve().parent, grid, workers, data.get("description", "")


def _case_name(theta, lam, h_c) -> str:
    return f"theta{theta:g}_lam{lam:g}_hc{h_c:g}"


def run_sweep_case(text: str, base_dir: str | None) -> dict:
    """Run one case in memory (a sweep worker; picklable arguments and result).

    Returns ``{"curve": {...}, "summary": {...}}`` with plain Python types.
    """
    spec = config.loads(text, source="<sweep case>", base_dir=base_dir)
    t0 = time.perf_counter()
    iface = spec.interface()
    travel = _travel_warnings(iface, spec.drive.values(iface.bottom.spacing))
    model = spec.model(iface)
    t1 = time.perf_counter()
    rec = _Recorder(spec, model)
    sliding.collect(sliding.islide(model, spec.drive, spec.relaxation), callback=rec)
    t2 = time.perf_counter()
    planned = len(spec.drive.values(iface.bottom.spacing))
    n = len(rec.curve["index"])
    curve = {k: [x.item() if isinstance(x, np.generic) else x for x in v]
             for k, v in rec.curve.items()}
    summary = summarise(spec, iface, curve, status="complete" if n == planned else "stopped",
                        message="" if n == planned else curve["messages"][-1],
                        planned=planned,
                        timings={"build_seconds": t1 - t0, "relax_seconds": t2 - t1,
                                 "wall_seconds": t2 - t0, "sessions": 1},
                        extra={"warnings": travel,
                               "failed_increment": None if rec.failed is None
                               else int(rec.failed.index)})
    if rec.failed is not None:
        summary["message"] = failure_message(rec.failed, model.n_top)
    return {"curve": curve, "summary": summary}


def _map_local(texts, base_dir, workers):
    import concurrent.futures as cf
    import multiprocessing as mp
    # spawn: no fork of a process that may hold FFTW/BLAS threads
    with cf.ProcessPoolExecutor(max_workers=workers,
                                mp_context=mp.get_context("spawn")) as pool:
        futures = [pool.submit(run_sweep_case, t, base_dir) for t in texts]
        for fut in futures:
            yield fut.result()


def _map_dask(texts, base_dir, address):
    try:
        from distributed import Client
    except ImportError:
        raise CLIError("--scheduler needs dask distributed: pip install "
                       "'fftpillar[cluster]' (or 'dask[distributed]')") from None
    with Client(address, timeout="20s") as client:
        futures = client.map(run_sweep_case, texts, [base_dir] * len(texts), pure=False)
        for fut in futures:
            yield fut.result()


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


SWEEP_COLUMNS = ("case", "theta_deg", "lam", "h_c", "friction_stress",
                 "mean_normal_stress", "n_increments", "n_not_converged", "status")


def cmd_sweep(args) -> int:
    path = Path(args.sweep)
    if not path.is_file():
        raise CLIError(f"{path}: no such sweep file")
    raw, base, base_dir, grid, workers, _ = _parse_sweep(path)
    if args.workers is not None:
        workers = args.workers
    g, c = base.get("geometry", {}), base.get("contact", {})
    axes = {"theta_deg": grid.get("theta_deg", [float(g.get("theta_deg", 0.0))]),
            "lam": grid.get("lam", [float(g.get("lam", 1.0))]),
            "h_c": grid.get("h_c", [c.get("h_c", math.nan)])}
    cases, specs = [], []
    for theta, lam, h_c in itertools.product(axes["theta_deg"], axes["lam"], axes["h_c"]):
        d = _deepcopy(base)
        d.setdefault("geometry", {})["theta_deg"] = theta
        d["geometry"]["lam"] = lam
        d.setdefault("contact", {})["h_c"] = h_c
        name = _case_name(theta, lam, h_c)
        specs.append(config.from_dict(d, source=f"{path} (case {name})",
                                      base_dir=base_dir))
        cases.append((name, theta, lam, h_c, config.dumps(d)))
    outdir = Path(args.output) if args.output else _default_outdir(path.stem)
    _prepare_outdir(outdir, args.force)
    fio.write_bytes(outdir / "sweep.toml", raw)
    texts = [t for *_, t in cases]
    if not args.scheduler:
        workers = _sweep_workers_that_fit(specs, workers, args.quiet)
    if not args.quiet:
        where = f"Dask cluster {args.scheduler}" if args.scheduler else \
            f"{workers} local process(es)"
        print(f"sweep: {len(cases)} case(s) on {where} -> {outdir}", file=sys.stderr)
    results = (_map_dask(texts, str(base_dir), args.scheduler) if args.scheduler
               else _map_local(texts, str(base_dir), workers))
    rows = []
    for (name, theta, lam, h_c, text), res in zip(cases, results):
        cdir = outdir / "cases" / name
        cdir.mkdir(parents=True, exist_ok=True)
        fio.write_text(cdir / "run.toml", text)
        fio.write_curve(cdir / "curve.csv", res["curve"])
        fio.write_json(cdir / "summary.json", res["summary"])
        s = res["summary"]
        rows.append({"case": name, "theta_deg": theta, "lam": lam, "h_c": h_c,
                     "friction_stress": s["friction_stress"],
                     "mean_normal_stress": s["mean_normal_stress"],
                     "n_increments": s["n_increments"],
                     "n_not_converged": s["n_not_converged"], "status": s["status"]})
        if not args.quiet:
            fs = s["friction_stress"]
            print(f"  {name}: friction stress "
                  f"{'n/a' if fs is None else f'{fs:.6g} Pa'}, {s['status']}",
                  file=sys.stderr)
    fio.write_text(outdir / "sweep.csv", sweep_csv(rows))
    from . import plot
    png = plot.plot_sweep(outdir)
    if not args.quiet:
        print(outdir / "sweep.csv")
        print(png)
    return 0 if all(r["status"] == "complete" for r in rows) else 3


def _deepcopy(d):
    import copy
    return copy.deepcopy(d)


def sweep_csv(rows) -> str:
    """CSV text of sweep results (exact floats; empty field for n/a)."""
    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return repr(v)
        return str(v)
    lines = [",".join(SWEEP_COLUMNS)]
    lines += [",".join(fmt(r[k]) for k in SWEEP_COLUMNS) for r in rows]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fftpillar",
        description="Frictional sliding of interdigitated micropillar arrays "
                    "(layer-based model, dense or FFT substrates).",
        epilog="Start with: fftpillar examples; fftpillar run --example small")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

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
                   help="stop (resumably) after N increments of this session")
    r.set_defaults(func=cmd_run)

    pl = sub.add_parser("plot", help="PNG figures of a run's results",
                        description="Shear stress vs displacement and moire maps.")
    pl.add_argument("outdir", metavar="OUTDIR")
    pl.add_argument("--increments", metavar="LIST",
                    help="comma-separated increments for moire maps (nearest stored "
                         "snapshot; negative counts from the end; default first, "
                         "middle, last)")
    pl.add_argument("--animate", action="store_true",
                    help="also write moire.gif over all snapshots (needs pillow)")
    pl.add_argument("--dpi", type=_positive_int, default=150)
    pl.set_defaults(func=cmd_plot)

    v = sub.add_parser("validate", help="dense vs FFT on a small version of a case")
    v.add_argument("case", nargs="?", metavar="CASE.toml")
    v.add_argument("--example", metavar="NAME")
    v.add_argument("--tol", type=float, default=1e-8,
                   help="exit status 4 when a relative difference exceeds this")
    v.set_defaults(func=cmd_validate)

    s = sub.add_parser("sweep", help="run a grid over theta, lambda, h_c in parallel")
    s.add_argument("sweep", metavar="SWEEP.toml")
    s.add_argument("-o", "--output", metavar="OUTDIR")
    s.add_argument("--workers", type=_positive_int, default=None,
                   help="local worker processes (default: the file's workers, or 2)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="send the cases to this Dask distributed scheduler")
    s.add_argument("--force", action="store_true")
    s.add_argument("--quiet", "-q", action="store_true")
    s.set_defaults(func=cmd_sweep)

    e = sub.add_parser("examples", help="list the built-in examples")
    e.add_argument("--show", metavar="NAME", help="print an example's run file")
    e.set_defaults(func=cmd_examples)

    i = sub.add_parser("info", help="versions, FFTW threads, cache locations")
    i.set_defaults(func=cmd_info)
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
    try:
        return args.func(args)
    except (CLIError, ValueError) as exc:
        print(f"fftpillar {args.command}: error: {' '.join(str(exc).split())}",
              file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
