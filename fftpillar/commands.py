"""The commands of the ``fftpillar`` command line: what each subcommand does.

:mod:`fftpillar.cli` builds the argument parser and calls one ``cmd_*`` function
of this module with the parsed arguments; each returns the exit status.  This
module, :mod:`fftpillar.plot` and :mod:`fftpillar.progress` are the only places
that talk to the user: library code reports progress through the ``callback`` of
:func:`fftpillar.sliding.collect`, which :class:`~fftpillar.progress.Progress`
turns into a tqdm bar on a terminal, plain lines otherwise, or nothing with
``--quiet`` (``fftpillar.slide(..., progress=True)`` asks for the bar).  A
:class:`CLIError` (or any :class:`fftpillar.runner.RunError`, ``ValueError`` or
``OSError``) becomes one line on stderr with exit status 1 in
:func:`fftpillar.cli.main`.

The output folder, its lock, ``--force`` and the resume policy are
:class:`fftpillar.session.RunSession`'s (:func:`fftpillar.session.run_in`, the
same for the Python API); the run engine (recording, checkpoints,
``summary.json``) is :mod:`fftpillar.runner`, load control
:mod:`fftpillar.evaluate`; the operator check of ``validate`` is
:func:`fftpillar.validate.validate_case`.  This module only parses and prints.

Robustness of ``fftpillar run``
-------------------------------
- Before anything is written: the whole run file is validated (one-line errors
  naming the key), the run's memory is estimated from the sizes alone and
  refused when the machine cannot hold it (before any lattice array is built;
  :mod:`fftpillar.resources`), the geometry and the drive are built, and a top
  patch that would leave the bottom patch during the slide gives a warning naming
  the increment (:func:`fftpillar.lattice.check_travel`; also in ``summary.json``
  ``warnings``).  Then OUTDIR is made and locked and the model is built; a run
  refused up to there leaves nothing on disk (a folder made for it is removed),
  and with ``--force`` the old results are replaced only now (only the files
  fftpillar wrote are removed, also in its subfolders; a user's files stay).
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
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from . import _inputs, config
from . import io as fio
from . import runner
from . import sweep as sweep_mod
from .progress import Progress
from .runner import RunError, versions
from .session import RunFile, RunSession, run_in, sweep_to_resume
from .validate import validate_case

__all__ = ["CLIError", "Progress", "curve_table", "cmd_run", "cmd_plot", "cmd_validate",
           "cmd_sweep", "cmd_fit_law", "cmd_pair_table", "cmd_examples", "cmd_info"]


class CLIError(RunError):
    """A user-facing error: printed as one line, exit status 1."""


# ---------------------------------------------------------------- subcommands
def _read_case(args):
    """The :class:`fftpillar.session.RunFile` named by CASE or --example (or None)."""
    if getattr(args, "example", None):
        if args.case:
            raise CLIError("give either a run file or --example, not both")
        try:
            path = config.example_path(args.example)
        except ValueError as exc:
            raise CLIError(str(exc)) from None
        return RunFile(path.read_bytes(), f"example {args.example!r} ({path})",
                       path.parent)
    if not args.case:
        return None
    return RunFile.read(args.case)


def _default_outdir(name: str) -> Path:
    return Path("runs") / name


def _reporter(args, command="run"):
    """``report(kind, text)`` of a session: notes unless --quiet, warnings always
    (they concern the data: an older checkpoint, a damaged snapshot)."""
    def report(kind, text):
        if kind == "warning":
            print(f"fftpillar {command}: warning: {text}", file=sys.stderr, flush=True)
        elif not args.quiet:
            print(f"fftpillar {command}: note: {text}", file=sys.stderr, flush=True)
    return report


def cmd_run(args) -> int:
    """``fftpillar run``: run, or resume, a case into OUTDIR; the exit status
    (0 complete or stopped by --max-increments, 3 stopped on a failed increment,
    128 + N on signal N).  The run itself, its folder and the resume policy are
    :func:`fftpillar.session.run_in`'s."""
    case = _read_case(args)
    if args.resume:
        if args.output:
            raise CLIError("--resume OUTDIR names the output folder; drop -o")
        outdir = Path(args.resume)
    else:
        if case is None:
            raise CLIError("give a run file, --example NAME, or --resume OUTDIR")
        name = args.example if args.example else Path(args.case).stem
        outdir = Path(args.output) if args.output else _default_outdir(name)
    session = RunSession(outdir, force=args.force, resume=bool(args.resume),
                         progress=Progress.auto(0, quiet=args.quiet),
                         max_increments=args.max_increments, report=_reporter(args))
    summary, code = run_in(session, case)
    if args.resume and summary.get("status") == "complete" and not session.began:
        return code                      # complete: nothing resumed, nothing written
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
            slides = summary["timings"].get("slides")
            print(f"load control ({lc['mode']}"
                  + (f", {slides} slides in {summary['timings']['wall_seconds']:.1f} s"
                     if slides else "")
                  + f"): h_c = {lc['h_c_final']:.6g} m"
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
    """``fftpillar plot``: the figures of a run or a sweep folder; 0."""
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


def cmd_dislocations(args) -> int:
    """``fftpillar dislocations``: dislocations.json and dislocations.png; 0."""
    from . import plot
    from .dislocations import dislocations, write_dislocations
    result = dislocations(args.outdir, args.increment)     # once, for both files
    print(write_dislocations(args.outdir, increment=args.increment, result=result))
    print(plot.plot_dislocations(args.outdir, result, dpi=args.dpi))
    return 0


def cmd_export(args) -> int:
    """``fftpillar export``: the snapshots for OVITO or ParaView; 0."""
    from .export import export_run
    for path in export_run(args.outdir, args.fmt):
        print(path)
    return 0


def cmd_fit_law(args) -> int:
    """``fftpillar fit-law``: fit the quartic pair law to single-pair data; 0."""
    import warnings

    from . import fit, plot
    data_path = Path(args.data)
    data = fit.read_pair_data(data_path)
    if not (math.isfinite(args.alpha) and args.alpha > 0):
        raise CLIError(f"--alpha: got {args.alpha!r}; expected a positive scale factor")
    report, notes = {"source": str(data_path)}, []
    normal = data.get("normal_force_N")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", fit.FitWarning)
        try:
            law = fit.fit_quartic(data["h_c_mm"], data["delta_mm"], data["force_N"],
                                  normal_N=normal)
        except ValueError as exc:
            column = "normal_force_N" if "normal_N" in str(exc) else "force_N"
            raise CLIError(f"{data_path}: column {column}: {exc}") from None
    notes += [f"force_N: {w.message}" for w in caught]
    report["force"] = law.to_dict()
    report["force"]["column"] = "force_N"
    if law.normal is not None:
        report["normal_force"] = law.normal.to_dict()
        report["normal_force"]["column"] = "normal_force_N"
    report["points"] = {name: (None if v is None else v.tolist()) for name, v in data.items()}
    outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise CLIError(f"{outdir}: exists and is not a folder")
    outdir.mkdir(parents=True, exist_ok=True)
    fio.write_text(outdir / "law.toml", fit.law_toml(law, alpha=args.alpha,
                                                     source=data_path.name))
    written = ["law.toml", "law.csv"]
    for name, what, table in (("law.csv", "quartic table", law.table),
                              ("normal.csv", "normal-force table", law.normal_table)):
        if table is None:
            continue
        fio.write_text(outdir / name,
                       f"# {what} fitted by fftpillar fit-law from " + data_path.name
                       + "\nh_c_mm," + ("p1,p2,p3,p4" if name == "law.csv" else
                                        "q1,q2,q3,q4") + "\n"
                       + "".join(",".join(repr(float(x)) for x in row) + "\n"
                                 for row in table))
    if law.normal_table is not None:
        written.append("normal.csv")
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
        for name in (*written, "fit.json"):
            print(outdir / name)
        print(png)
    return 0


#: Heights of contact of ``fftpillar pair-table`` without a run file, m (the
#: paper's 4-16 um at the micro scale).
PAIR_TABLE_H_C = (4e-6, 8e-6, 12e-6, 16e-6)


def cmd_pair_table(args) -> int:
    """``fftpillar pair-table``: the rod law's single-pair tables, written and
    plotted; 0."""
    from . import plot, tablelaw
    from .material import Material
    if args.case is not None:
        spec = config.load(args.case)
        g, material = spec.geometry, spec.material
        pillars = _pillars_of(g.radius, g.height, material)
        h_cs = [spec.law.h_c]
    else:
        material = Material()
        pillars = _pillars_of(5e-6, 16e-6, material)
        h_cs = list(PAIR_TABLE_H_C)
    if args.h_c is not None:
        try:
            h_cs = [float(x) for x in args.h_c.split(",") if x.strip()]
        except ValueError:
            raise CLIError(f"--h-c: got {args.h_c!r}; expected comma-separated heights "
                           "of contact in m") from None
    laws = [tablelaw.RodLaw(h_c=h, mu=args.mu, n_offsets=args.n_offsets,
                            n_fractions=args.n_fractions, thickness=material.thickness,
                            cache_dir=_str_or_none(config.kernel_cache_dir()))
            for h in h_cs]
    outdir = Path(args.output)
    if outdir.exists() and not outdir.is_dir():
        raise CLIError(f"{outdir}: exists and is not a folder")
    outdir.mkdir(parents=True, exist_ok=True)
    entries = []
    for law in laws:
        table = law.table(pillars)
        name = f"pairtable-hc{law.h_c * 1e6:.6g}um.npz"
        tablelaw.write_pair_table(outdir / name, table)
        entries.append({"file": name, **tablelaw.table_summary(table)})
    fio.write_json(outdir / "pairtable.json",
                   {"pillars": {"radius": pillars.radius, "height": pillars.height,
                                "shear_modulus": pillars.shear_modulus,
                                "poisson": pillars.poisson},
                    "material": {"shear_modulus": material.shear_modulus,
                                 "poisson": material.poisson,
                                 "thickness": material.thickness},
                    "units": {"h_c": "m", "offsets": "m", "release": "m",
                              "force": "N", "normal": "N", "max_slope": "N/m"},
                    "tables": entries})
    png = plot.plot_pair_tables(outdir)
    if not args.quiet:
        print(f"{'h_c_um':>8} {'max_release_um':>15} {'max_P_uN':>10} {'N_min_uN':>10} "
              f"{'N_max_uN':>10}")
        for e in entries:
            print(f"{e['h_c'] * 1e6:8.4g} {max(e['release']) * 1e6:15.5g} "
                  f"{e['max_force'] * 1e6:10.5g} {e['normal_range'][0] * 1e6:10.5g} "
                  f"{e['normal_range'][1] * 1e6:10.5g}")
        for e in entries:
            print(outdir / e["file"])
        print(outdir / "pairtable.json")
        print(png)
    return 0


def _pillars_of(radius, height, material):
    """Pillars of radius and height (m) and of the substrate's G and nu."""
    from .pillars import Pillars
    return Pillars(radius=radius, height=height, shear_modulus=material.shear_modulus,
                   poisson=material.poisson)


def _str_or_none(path):
    return None if path is None else str(path)


def cmd_examples(args) -> int:
    """``fftpillar examples``: list the built-in examples, or print one; 0."""
    if args.show:
        try:
            sys.stdout.write(config.example_path(args.show).read_text())
        except ValueError as exc:
            raise CLIError(str(exc)) from None
        return 0
    from .builtin import RUN_TIMES
    names = config.example_names()
    width = max(map(len, names))
    for name in names:
        print(f"{name:<{width}}  {_example_size(name)}; "
              f"{RUN_TIMES.get(name, 'run time not measured')}")
        print(f"{'':<{width}}  {config.example_description(name)}")
    print("\nrun times: the whole command on a 2-core machine; "
          "see fftpillar.builtin.RUN_TIMES")
    print(f"run one with: fftpillar run --example NAME [-o OUTDIR]; "
          f"copy one with: fftpillar examples --show NAME > case.toml")
    return 0


def _example_size(name: str) -> str:
    """``"196 + 676 pillars, 21 increments, dense"``: an example's size, from its
    run file alone (nothing is built)."""
    spec = config.load(config.example_path(name))
    (nt, _), (nb, _) = spec.sizes()
    n = len(spec.drive.values(spec.geometry.spacing))
    return f"{nt:,} + {nb:,} pillars, {n:,} increments, {spec.substrate.mode}"


def _fft_available() -> tuple[bool, str]:
    try:
        import fftpillar.fftsubstrate  # noqa: F401
    except Exception as exc:  # ImportError, or a half-written module
        return False, f"{type(exc).__name__}: {exc}"
    return True, ""


def cmd_info(args) -> int:
    """``fftpillar info``: versions, FFTW threads, memory and cache locations; 0."""
    v = versions()
    print("versions:")
    for k, val in v.items():
        print(f"  {k:<12} {val if val is not None else '(not installed)'}")
    ok, why = _fft_available()
    from .substrate import AUTO_FFT_SITES, SUBSTRATE_MODES
    print(f"substrate modes: {', '.join(sorted(SUBSTRATE_MODES))}, auto (the default: "
          f"dense below {AUTO_FFT_SITES} sites, fft otherwise)"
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


def cmd_validate(args) -> int:
    """``fftpillar validate``: the case's operator against a dense reference
    (:func:`fftpillar.validate.validate_case`); 0 on PASS, 4 on FAIL."""
    case = _read_case(args)
    if case is None:
        raise CLIError("give a run file or --example NAME")
    source = case.source
    spec = case.spec()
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
# The sweep itself lives in fftpillar.sweep (file format in its docstring).  The two
# mappers are module attributes so that tests can replace the local one.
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


def _checking(quiet: bool, what: str):
    """A ``progress(k, total)`` for the checks before a sweep starts: a line
    ``sweep: <what> k/total cases`` on stderr at most every 2 s (and the last),
    so that a 100,000-case sweep is not silent for minutes (a first line after 2 s,
    a last one at the end if any was shown); None when quiet."""
    if quiet:
        return None
    state = {"last": time.perf_counter(), "shown": False}

    def progress(k, total):
        now = time.perf_counter()
        if now - state["last"] >= 2.0 or (k == total and state["shown"]):
            state["last"], state["shown"] = now, True
            print(f"sweep: {what} {k:,}/{total:,} cases", file=sys.stderr, flush=True)
    return progress


def cmd_sweep(args) -> int:
    """``fftpillar sweep``: run, or resume, a sweep into OUTDIR; 0 when every
    case completed, 3 otherwise, 130 on Ctrl-C and 143 on SIGTERM (the finished
    cases are kept)."""
    if args.resume:
        if args.sweep or args.output:
            raise CLIError("--resume DIR names the sweep folder; give no SWEEP.toml or -o")
        outdir = Path(args.resume)
        plan = sweep_to_resume(outdir, progress=_checking(args.quiet, "reading"))
    else:
        if not args.sweep:
            raise CLIError("give a sweep file, or --resume DIR")
        path = Path(args.sweep)
        if not path.is_file():
            raise CLIError(f"{path}: no such sweep file")
        plan = sweep_mod.load_sweep(path, progress=_checking(args.quiet, "reading"))
        outdir = Path(args.output) if args.output else _default_outdir(path.stem)
    # the sweep holds OUTDIR's lock while it lasts, as a run does (fftpillar.session)
    session = RunSession(outdir, force=args.force, resume=bool(args.resume),
                         report=_reporter(args, "sweep"))
    session.check()
    workers = plan.workers if args.workers is None else args.workers
    # load control: the slides of the h_c searches are shared by the cases
    options = ({"trial_cache": str((outdir / "trials").resolve())}
               if any(s.drive.normal_stress is not None for s in plan.specs) else {})
    if not args.scheduler:
        workers = _sweep_workers_that_fit(plan.specs, workers, args.quiet)
    checked = _checking(args.quiet, "checked")
    for k, spec in enumerate(plan.specs, 1):  # every case is checked before anything is written
        runner.prepare(spec)
        if checked is not None:
            checked(k, len(plan.specs))
    with session:
        session.begin()                  # --force: the old files go only now
        return _run_sweep(args, plan, outdir, workers, options)


def _run_sweep(args, plan, outdir, workers, options) -> int:
    """The cases of a checked sweep into its locked folder (:func:`cmd_sweep`)."""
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
        with sweep_mod.sigterm_interrupts():
            rows, skipped = sweep_mod.run_sweep(plan, outdir, mapper=mapper,
                                                resume=bool(args.resume),
                                                on_case=on_case, locked=True)
    except KeyboardInterrupt as exc:
        import csv
        with open(outdir / "sweep.csv", newline="") as f:
            n = len(list(csv.DictReader(f)))
        print(f"fftpillar sweep: interrupted: {n}/{total} cases done (in "
              f"{outdir / 'sweep.csv'}); resume with: fftpillar sweep --resume {outdir}",
              file=sys.stderr)
        return 128 + int(getattr(exc, "signum", 2))
    if args.resume and not args.quiet and skipped:
        print(f"sweep: {skipped} case(s) were already done", file=sys.stderr)
    from . import plot
    png = plot.plot_sweep(outdir)
    if not args.quiet:
        print(outdir / "sweep.csv")
        print(png)
    return 0 if all(r["status"] == "complete" for r in rows) else 3
