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
import itertools
import math
import os
import shutil
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from . import config
from . import io as fio
from . import sliding
from . import runner
from .runner import (RunError, _signal_handlers, _StopFlag, execute, run_sweep_case,
                     versions)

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
    for name in fio.OUTPUT_FILES + ("sweep.toml", "sweep.csv", "friction_vs_normal.png"):
        with contextlib.suppress(FileNotFoundError):
            (outdir / name).unlink()
    for pattern in ("shear_stress.png", "moire_*.png", "moire.gif"):
        for p in outdir.glob(pattern):
            p.unlink()
    for sub in (fio.SNAPSHOT_DIR, "cases"):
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
    with _signal_handlers(flag):
        return execute(spec, outdir, run_bytes=run_bytes, checkpoint=ck,
                       progress=progress, max_increments=args.max_increments,
                       flag=flag, plan=plan, warnings=warnings)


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
