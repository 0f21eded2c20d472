"""The ``fftpillar`` command line: run, plot, validate, sweep, fit-law, pair-table,
examples, info.

::

    fftpillar run CASE.toml [-o OUTDIR] [--force] [--quiet] [--max-increments N]
    fftpillar run --example small [-o OUTDIR]
    fftpillar run [CASE.toml] --resume OUTDIR
    fftpillar plot OUTDIR [--increments 0,20,-1] [--animate]
    fftpillar dislocations OUTDIR [--increment -1]
    fftpillar export OUTDIR --format extxyz|vtu
    fftpillar sweep SWEEP.toml [-o OUTDIR] [--workers 2] [--scheduler ADDRESS]
    fftpillar sweep --resume OUTDIR
    fftpillar fit-law DATA.csv -o OUTDIR [--alpha 300]
    fftpillar pair-table [CASE.toml] -o OUTDIR [--h-c 4e-6,8e-6]
    fftpillar validate CASE.toml
    fftpillar examples [--show NAME]
    fftpillar info

``python -m fftpillar`` is the same program.  Errors are one line on stderr and
exit status 1 (2 for usage errors); an interrupted run exits with 128 + the
signal number after writing a checkpoint.

The commands themselves (what ``run`` checks before writing, the OUTDIR lock,
signals, stops and resumes) are :mod:`fftpillar.commands`, where each subcommand
is one ``cmd_*`` function; this module only builds the argument parser
(:func:`build_parser`, from which the documentation's CLI reference is
generated) and dispatches to them (:func:`main`).
"""

from __future__ import annotations

import argparse
import sys

# The subcommands (fftpillar.commands, and through it numpy, pyfftw, numba...) are
# imported only when one runs: ``fftpillar --version`` and ``--help`` stay fast.

__all__ = ["main", "build_parser"]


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
    r.set_defaults(func="cmd_run")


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
    pl.set_defaults(func="cmd_plot")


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
    v.set_defaults(func="cmd_validate")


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
    s.set_defaults(func="cmd_sweep")


def _add_dislocations(sub) -> None:
    """The ``dislocations`` subcommand."""
    d = sub.add_parser("dislocations", help="the interfacial dislocations of a run",
                       description="Find the dislocation lines of a run's snapshot "
                                   "(fftpillar.dislocations): writes dislocations.json "
                                   "(families, Burgers vectors, spacings, core widths, "
                                   "glide, Frank-Bilby theory) and dislocations.png.")
    d.add_argument("outdir", metavar="OUTDIR", help="output folder of a run")
    d.add_argument("--increment", type=int, default=-1,
                   help="snapshot increment (negative counts snapshots from the end)")
    d.add_argument("--dpi", type=_positive_int, default=150, help="PNG resolution")
    d.set_defaults(func="cmd_dislocations")


def _add_export(sub) -> None:
    """The ``export`` subcommand."""
    e = sub.add_parser("export", help="every snapshot for OVITO (extxyz) or ParaView (vtu)",
                       description="Write every snapshot of a run with positions, "
                                   "displacements, forces, relative shear, contact state "
                                   "and dislocation flag per pillar into OUTDIR/export/ "
                                   "(needs pip install \"fftpillar[export]\").")
    e.add_argument("outdir", metavar="OUTDIR", help="output folder of a run")
    e.add_argument("--format", dest="fmt", choices=("extxyz", "vtu"), default="extxyz",
                   help="extxyz (ase, OVITO) or vtu (meshio, ParaView)")
    e.set_defaults(func="cmd_export")


def build_parser() -> argparse.ArgumentParser:
    from ._version import __version__
    p = argparse.ArgumentParser(
        prog="fftpillar", formatter_class=_HelpFormatter,
        description="Frictional sliding of interdigitated micropillar arrays "
                    "(layer-based model, dense or FFT substrates).",
        epilog="Start with: fftpillar examples; fftpillar run --example small. "
               "'fftpillar COMMAND --help' shows the options of one command.")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                   help="print the version and exit")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    for add in (_add_run, _add_plot, _add_validate, _add_sweep, _add_dislocations,
                _add_export):
        add(sub)

    fl = sub.add_parser(
        "fit-law", help="fit the quartic pair law to single-pair shear data",
        description="Least-squares quartic through the origin, P = p1 d^4 + p2 d^3 + "
                    "p3 d^2 + p4 d (N, d in mm), per height of contact, from a CSV with "
                    "the header columns h_c_mm, delta_mm, force_N (extra columns ignored; "
                    "an optional column normal_force_N, the measured normal force, is "
                    "fitted with the same quartic form, N may be negative).  Writes "
                    "OUTDIR/law.toml (a [contact] table for a run file, with "
                    "normal_table when N was given: QuarticLaw then uses the measured "
                    "N), law.csv (the table, for table = \"law.csv\"), normal.csv (for "
                    "normal_table = \"normal.csv\"), fit.json and fit.png.")
    fl.add_argument("data", metavar="DATA.csv",
                    help="single-pair shear data (header h_c_mm, delta_mm, force_N)")
    fl.add_argument("-o", "--output", metavar="OUTDIR", required=True,
                    help="output folder (created; existing law files are overwritten)")
    fl.add_argument("--alpha", type=float, default=300.0,
                    help="fit scale / simulation scale written into law.toml "
                         "(default: %(default)s, the paper's)")
    fl.add_argument("--quiet", "-q", action="store_true",
                    help="print nothing (default: the fitted table and the files)")
    fl.set_defaults(func="cmd_fit_law")
    _add_pair_table(sub)

    e = sub.add_parser("examples", help="list the built-in examples",
                       description="List the built-in example cases, or print one's "
                                   "run file to copy it.")
    e.add_argument("--show", metavar="NAME", help="print an example's run file")
    e.set_defaults(func="cmd_examples")

    i = sub.add_parser("info", help="versions, FFTW threads, cache locations",
                       description="Print the versions of fftpillar and its libraries, "
                                   "the FFTW threads, the memory limit and the cache "
                                   "locations.")
    i.set_defaults(func="cmd_info")
    for sp in sub.choices.values():
        sp.formatter_class = _HelpFormatter
    return p


def _add_pair_table(sub) -> None:
    """The ``pair-table`` subcommand."""
    pt = sub.add_parser(
        "pair-table", help="the rod law's single-pair tables, written and plotted",
        description="Solve one pillar pair (fftpillar.pairmech: large-deflection rods, "
                    "base rotation, Coulomb contact) on the table grid for each h_c, "
                    "from the run file's pillars and material (or the paper's micro "
                    "scale: R = 5 um, h_p = 16 um, PDMS G = 0.67 MPa, nu = 0.5, "
                    "h_c = 4, 8, 12, 16 um).  Writes OUTDIR/pairtable-hc<h_c>um.npz "
                    "(for [contact] law = \"table\"), pairtable.json and pairtable.png "
                    "(P and N against delta_y per h_c).  Tables are cached with the "
                    "kernels ($FFTPILLAR_CACHE).")
    pt.add_argument("case", nargs="?", metavar="CASE.toml",
                    help="run file whose geometry, material and h_c to use")
    pt.add_argument("-o", "--output", metavar="OUTDIR", required=True,
                    help="output folder (created; existing table files are overwritten)")
    pt.add_argument("--h-c", dest="h_c", metavar="LIST",
                    help="comma-separated heights of contact, m (default: the run "
                         "file's h_c, or 4e-6,8e-6,12e-6,16e-6)")
    pt.add_argument("--mu", type=float, default=0.4,
                    help="Coulomb coefficient of the pillar contact")
    pt.add_argument("--n-offsets", type=_positive_int, default=None,
                    help="offsets |dx| of the grid (default: the solver's)")
    pt.add_argument("--n-fractions", type=_positive_int, default=None,
                    help="engagement fractions of the grid (default: the solver's)")
    pt.add_argument("--quiet", "-q", action="store_true",
                    help="print nothing (default: a summary and the files)")
    pt.set_defaults(func="cmd_pair_table")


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
    from . import commands
    from .runner import RunError
    try:
        return getattr(commands, args.func)(args)
    except (RunError, ValueError) as exc:
        return _error(args, str(exc))
    except OSError as exc:          # read-only or full disk, a folder that vanished...
        where = f"{exc.filename}: " if exc.filename else ""
        return _error(args, f"{where}{exc.strerror or exc}")
    except MemoryError:
        return _error(args, "out of memory (the estimate before the run was too low; "
                            f"set {resources_env()} to the memory this machine can give)")
    except ArithmeticError as exc:  # overflow, underflow to 0, from absurd magnitudes
        return _error(args, f"numbers out of range ({type(exc).__name__}: {exc}); "
                            "check the magnitudes and units of the inputs (SI: m, Pa)")
    except RecursionError:
        return _error(args, "input nested too deeply")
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
