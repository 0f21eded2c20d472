"""Parameter sweeps: a grid of cases from one base run file, run in parallel.

The sweep file
--------------
A TOML file (``fftpillar sweep SWEEP.toml``) with these top-level keys:

``base = "CASE.toml"`` or ``example = "NAME"``
    The run file every case starts from (exactly one of the two; a relative
    ``base`` is resolved against the sweep file's folder).
``description`` (string, optional), ``workers`` (integer >= 1, default 2)
    ``workers`` local processes run cases at once (``--workers`` overrides it);
    fewer when their memory estimates do not fit together.
``[sweep]``
    The axes, each a non-empty array of numbers; the cases are their Cartesian
    product, in the order theta_deg, lam, the ``TABLE.KEY`` axes, h_c /
    normal_stress (the last varies fastest).  Axes: ``theta_deg`` (degrees, sets
    ``[geometry] theta_deg``), ``lam`` (``[geometry] lam``), ``h_c`` (m,
    ``[contact] h_c``) and ``normal_stress`` (Pa, ``[drive] normal_stress``: each
    case finds its h_c by load control, :mod:`fftpillar.loadcontrol`; not
    together with ``h_c``), and any other scalar key of a run-file table as
    ``TABLE.KEY``, e.g. ``material.shear_modulus``, ``geometry.radius``,
    ``geometry.spacing``, ``contact.mu``, ``material.thickness``, ``drive.step``
    (TOML dotted keys: ``material.shear_modulus = [0.5e6, 1e6]`` under
    ``[sweep]``).  An axis not given takes the base's value.
any run-file table (``[drive]``, ``[relaxation]``, ...)
    Keys merged into the base's table of the same name (e.g. a shorter travel
    for every case).

Example (friction against normal stress, at loads the small example's rod law
reaches: 3 to 12 kPa at theta = 5 and 15 deg; docs/cli/sweep_format.md)::

    description = "friction vs normal stress on the small example"
    example = "small"
    workers = 2
    [sweep]
    theta_deg = [5.0, 15.0]
    normal_stress = [3e3, 4.5e3, 6e3, 9e3, 12e3]
    [substrate]
    mode = "fft"

The output folder
-----------------
``sweep.toml`` (the sweep file's bytes), ``sweep.json`` (where it came from, the
case names), ``trials/`` (load control: the slides evaluated by the h_c search,
shared by the cases), ``cases/<name>/`` (``run.toml``, ``curve.csv``, ``summary.json`` of
each case: ``<name>`` is ``theta<θ>_lam<λ>_hc<h_c>``, or ``..._sn<σ>`` with a
normal-stress axis, then ``_<KEY><value>`` per ``TABLE.KEY`` axis), ``sweep.csv``
(one row per finished case, columns :data:`SWEEP_COLUMNS`, rewritten after every
case, so an interrupted sweep leaves the finished ones) and ``friction_vs_normal.png``.
``fftpillar sweep --resume DIR`` runs only the cases without a finished
``summary.json`` (those whose ``run.toml`` still matches).

Columns of ``sweep.csv``: ``case``, ``theta_deg`` (degrees), ``lam``, ``h_c``
(m; with load control the h_c used: the chosen one, or the steady-window mean in
"increment" mode), ``friction_stress`` and ``mean_normal_stress`` (Pa, means
over the steady window), ``n_increments``, ``n_not_converged``, ``status``
(``complete``, ``stopped``, ``refused`` for an unreachable load target),
``target_normal_stress`` (Pa, empty without load control) and
``load_held`` (1 / 0: the achieved mean normal stress is within 2 % of the
target; empty without load control), then one column per ``TABLE.KEY`` axis
(named so).
"""

from __future__ import annotations

import contextlib
import copy
import itertools
import math
import os
import signal
import threading
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from . import _inputs, config
from . import io as fio

__all__ = ["SWEEP_KEYS", "SWEEP_COLUMNS", "SweepCase", "SweepPlan", "parse_sweep",
           "load_sweep", "run_case", "map_local", "map_dask", "run_sweep", "sweep_csv",
           "case_name", "SweepError", "Terminated", "sigterm_interrupts"]

#: The named axes a ``[sweep]`` table may have; any other scalar key of a run file
#: is an axis as ``TABLE.KEY`` (:func:`_parse_grid`).
SWEEP_KEYS = ("theta_deg", "lam", "h_c", "normal_stress")
#: Run-file keys with a named axis (``TABLE.KEY`` of them is refused for the name).
_NAMED = {("geometry", "theta_deg"): "theta_deg", ("geometry", "lam"): "lam",
          ("contact", "h_c"): "h_c", ("drive", "normal_stress"): "normal_stress"}
#: Columns of ``sweep.csv``.
SWEEP_COLUMNS = ("case", "theta_deg", "lam", "h_c", "friction_stress",
                 "mean_normal_stress", "n_increments", "n_not_converged", "status",
                 "target_normal_stress", "load_held")
#: File recording where a sweep folder's sweep file came from (for ``--resume``).
STATE_FILE = "sweep.json"


class SweepError(ValueError):
    """A bad sweep file or folder (one line)."""


@dataclass(frozen=True)
class SweepCase:
    """One case of a sweep: its name, axis values and run file (TOML text)."""

    name: str
    theta_deg: float
    lam: float
    h_c: float
    normal_stress: float | None
    text: str
    #: ``((axis, value), ...)`` of the ``TABLE.KEY`` axes (e.g.
    #: ``("material.shear_modulus", 5e5)``), in the sweep file's order.
    extra: tuple = ()


@dataclass(frozen=True)
class SweepPlan:
    """A parsed sweep file.

    Attributes
    ----------
    raw : bytes
        The sweep file's bytes.
    source : str
        Where it came from (messages).
    folder : Path
        Folder its relative ``base`` was resolved against.
    base_dir : Path
        Folder of the base run file (relative paths inside the cases).
    workers : int
    description : str
    cases : tuple of SweepCase
    specs : tuple of config.RunSpec
        The validated cases (same order).
    """

    raw: bytes
    source: str
    folder: Path
    base_dir: Path
    workers: int
    description: str
    cases: tuple
    specs: tuple


def case_name(theta, lam, h_c, normal_stress=None) -> str:
    """``theta<θ>_lam<λ>_hc<h_c>``, or ``theta<θ>_lam<λ>_sn<σ>`` under load control."""
    if normal_stress is not None:
        return f"theta{theta:g}_lam{lam:g}_sn{normal_stress:g}"
    return f"theta{theta:g}_lam{lam:g}_hc{h_c:g}"


def load_sweep(path, *, progress=None) -> SweepPlan:
    """Read and validate a sweep file (see the module docstring; ``progress`` as
    in :func:`parse_sweep`)."""
    path = Path(path)
    try:
        raw = _inputs.read_bytes(path)
    except OSError as exc:
        raise SweepError(f"{path}: cannot read sweep file ({exc.strerror})") from None
    return parse_sweep(raw, source=str(path), folder=path.resolve().parent,
                       progress=progress)


def _numbers(v, src: str, k: str) -> list:
    if not isinstance(v, list) or not v or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        raise SweepError(f"{src}: [sweep] {k}: got {v!r}; expected a non-empty array "
                         "of numbers")
    return list(v)


def _parse_grid(sweep, src: str) -> dict:
    """The ``[sweep]`` table as ``{axis: [number, ...]}`` (validated).

    The named axes (:data:`SWEEP_KEYS`) as floats, and any scalar key of a run-file
    table as ``"TABLE.KEY"`` (written ``TABLE.KEY = [...]`` under ``[sweep]``,
    which TOML reads as a sub-table), values as given (integers stay integers);
    whether the key exists and takes numbers is checked by each case's run file.
    """
    if not isinstance(sweep, dict):
        raise SweepError(f"{src}: sweep: expected a table [sweep]")
    grid = {}
    for k, v in sweep.items():
        if isinstance(v, dict) and k in config.TABLES:
            for key, values in v.items():
                axis = f"{k}.{key}"
                if (k, key) in _NAMED:
                    raise SweepError(f"{src}: [sweep] {axis}: write it as "
                                     f"{_NAMED[(k, key)]} = [...]")
                if isinstance(values, dict):
                    raise SweepError(f"{src}: [sweep] {axis}: got a table; expected an "
                                     "array of numbers (scalar keys only)")
                grid[axis] = _numbers(values, src, axis)
            continue
        if k not in SWEEP_KEYS:
            raise SweepError(f"{src}: [sweep] {k}: unknown key; expected one of "
                             f"{list(SWEEP_KEYS)} or TABLE.KEY of a run-file table "
                             f"(e.g. material.shear_modulus, geometry.spacing)")
        grid[k] = [float(x) for x in _numbers(v, src, k)]
    if "h_c" in grid and "normal_stress" in grid:
        raise SweepError(f"{src}: [sweep] h_c, normal_stress: give one of them (with "
                         "normal_stress, each case finds its h_c by load control)")
    return grid


def _extra_names(axes) -> dict:
    """Case-name part of each ``TABLE.KEY`` axis: the key, or ``TABLE-KEY`` where
    two tables share the key (``material.thickness``, ``bottom_material.thickness``)."""
    keys = [a.split(".", 1)[1] for a in axes]
    return {a: (k if keys.count(k) == 1 else a.replace(".", "-"))
            for a, k in zip(axes, keys)}


def _cases(base: dict, grid: dict, src: str, base_dir: Path, progress) -> tuple:
    """``(cases, specs)``: the grid's cases from the base run file ``base`` (a
    dict), each validated (:func:`fftpillar.config.from_dict`; SweepError)."""
    g, c, d = base.get("geometry", {}), base.get("contact", {}), base.get("drive", {})
    extra = [a for a in grid if a not in SWEEP_KEYS]
    parts = _extra_names(extra)
    load = "normal_stress" in grid or d.get("normal_stress") is not None
    axes = {"theta_deg": grid.get("theta_deg", [float(g.get("theta_deg", 0.0))]),
            "lam": grid.get("lam", [float(g.get("lam", 1.0))]),
            **{a: grid[a] for a in extra},
            "h_c": grid.get("h_c", [c.get("h_c", None if load else math.nan)]),
            "normal_stress": grid.get("normal_stress", [d.get("normal_stress")])}
    cases, specs = [], []
    total = math.prod(len(v) for v in axes.values())
    for values in itertools.product(*axes.values()):
        theta, lam, *others, h_c, sn = values
        dd = copy.deepcopy(base)
        dd.setdefault("geometry", {})["theta_deg"] = theta
        dd["geometry"]["lam"] = lam
        for axis, value in zip(extra, others):
            table, key = axis.split(".", 1)
            dd.setdefault(table, {})[key] = value
        if h_c is not None:                      # load control needs no h_c
            dd.setdefault("contact", {})["h_c"] = h_c
        if sn is not None:
            dd.setdefault("drive", {})["normal_stress"] = sn
        name = case_name(theta, lam, math.nan if h_c is None else h_c, sn) + "".join(
            f"_{parts[a]}{v:g}" for a, v in zip(extra, others))
        try:
            spec = config.from_dict(dd, source=f"{src} (case {name})", base_dir=base_dir)
        except ValueError as exc:
            raise SweepError(str(exc)) from None
        specs.append(spec)
        cases.append(SweepCase(name, theta, lam, spec.law.h_c if h_c is None else h_c, sn,
                               config.dumps(dd), tuple(zip(extra, others))))
        if progress is not None:
            progress(len(cases), total)
    return cases, specs


def parse_sweep(raw: bytes, *, source: str, folder, progress=None) -> SweepPlan:
    """Validate sweep-file bytes; a relative ``base`` is resolved against ``folder``.

    ``progress``, if given, is called as ``progress(k, total)`` after each of the
    ``total`` cases is validated (a 100,000-case sweep takes minutes to check).
    """
    src, folder = source, Path(folder)
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SweepError(f"{src}: invalid TOML: {' '.join(str(exc).split())}") from None
    allowed = {"description", "base", "example", "workers", "sweep", *config.TABLES}
    for k in data:
        if k not in allowed:
            raise SweepError(f"{src}: {k}: unknown key; expected one of {sorted(allowed)}")
    if ("base" in data) == ("example" in data):
        raise SweepError(f"{src}: base/example: give exactly one of base = \"CASE.toml\" "
                         "or example = \"NAME\"")
    if "example" in data:
        try:
            bpath = config.example_path(data["example"])
        except ValueError as exc:
            raise SweepError(f"{src}: {exc}") from None
    else:
        if not isinstance(data["base"], str):
            raise SweepError(f"{src}: base: expected a path string")
        bpath = Path(data["base"])
        if not bpath.is_absolute():
            bpath = folder / bpath
    try:
        base = tomllib.loads(bpath.read_text())
    except OSError as exc:
        raise SweepError(f"{src}: base: cannot read {bpath} ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{bpath}: invalid TOML: {' '.join(str(exc).split())}") from None
    for table in config.TABLES:
        if table in data:
            if not isinstance(data[table], dict):
                raise SweepError(f"{src}: {table}: expected a table")
            if table == "contact" and data[table].get("law", base.get(table, {}).get(
                    "law")) != base.get(table, {}).get("law"):
                # another law: its keys replace the base's (they need not fit it)
                keep = {k: v for k, v in base[table].items() if k == "h_c"}
                base[table] = keep
            base.setdefault(table, {}).update(data[table])
    grid = _parse_grid(data.get("sweep", {}), src)
    workers = data.get("workers", 2)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"{src}: workers: got {workers!r}; expected an integer >= 1")
    cases, specs = _cases(base, grid, src, bpath.resolve().parent, progress)
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise SweepError(f"{src}: [sweep] axis values that print alike give the same case "
                         "name twice; use distinct values")
    return SweepPlan(raw=raw, source=src, folder=folder, base_dir=bpath.resolve().parent,
                     workers=workers, description=data.get("description", ""),
                     cases=tuple(cases), specs=tuple(specs))


# ------------------------------------------------------------------ workers
class Terminated(KeyboardInterrupt):
    """SIGTERM during a sweep: handled as Ctrl-C (finished cases kept), exit 143."""

    signum = signal.SIGTERM


@contextlib.contextmanager
def sigterm_interrupts():
    """Inside the block, SIGTERM raises :class:`Terminated` (a KeyboardInterrupt).

    So ``kill PID`` of ``fftpillar sweep`` ends it as Ctrl-C does: the queued
    cases are cancelled, the workers are terminated, ``sweep.csv`` keeps the
    finished cases.  Only in the main thread (elsewhere a no-op).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated()
    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _die_with_parent(parent: int) -> None:
    """Worker initializer: end this process when the sweep process ``parent`` dies.

    Also after a SIGKILL of the parent, which no handler sees: Linux delivers
    SIGKILL to the worker (``prctl(PR_SET_PDEATHSIG)``); elsewhere, and as a
    second guard, a daemon thread polls the parent's pid every 0.5 s.  With no
    worker left, multiprocessing's resource tracker sees its pipe close and exits
    too.  Workers ignore SIGINT: the parent decides (Ctrl-C reaches the whole
    process group; the parent cancels and terminates them).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)      # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:                           # died before the prctl
        os._exit(1)

    def watch():
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)
    threading.Thread(target=watch, name="fftpillar-parent-watch", daemon=True).start()


def run_case(text: str, base_dir: str | None, trial_cache: str | None = None) -> dict:
    """Run one case in memory (a sweep worker; picklable arguments and result).

    Cases with ``[drive] normal_stress`` go through load control
    (:func:`fftpillar.evaluate.run_case_in_memory`, sharing the slides it
    evaluates through ``trial_cache``), the others through
    :func:`fftpillar.runner.run_in_memory`.  Returns ``{"curve", "summary"}``.
    """
    from . import evaluate, runner
    spec = config.loads(text, source="<sweep case>", base_dir=base_dir)
    if spec.drive.normal_stress is None:
        return runner.run_in_memory(runner.prepare(spec))
    return evaluate.run_case_in_memory(spec, base_dir, trial_cache=trial_cache)


def map_local(texts, base_dir, workers, *, trial_cache=None):
    """``(index, result)`` of :func:`run_case` for each text, as the cases finish,
    from ``workers`` local processes.

    When the consumer stops early (an exception such as KeyboardInterrupt), the
    queued cases are cancelled and the worker processes are terminated.
    """
    import concurrent.futures as cf
    import multiprocessing as mp
    # spawn: no fork of a process that may hold FFTW/BLAS threads
    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                  initializer=_die_with_parent, initargs=(os.getpid(),))
    finished = False
    try:
        futures = {pool.submit(run_case, t, base_dir, trial_cache): k
                   for k, t in enumerate(texts)}
        for fut in cf.as_completed(futures):
            yield futures[fut], fut.result()
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:
            procs = list(getattr(pool, "_processes", {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:          # the processes this pool started
                p.terminate()
            for p in procs:
                p.join(timeout=5)


def map_dask(texts, base_dir, address, *, trial_cache=None):
    """``(index, result)`` of :func:`run_case` for each text, as the cases finish,
    from a Dask distributed scheduler."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SweepError("--scheduler needs dask distributed: pip install "
                         "'fftpillar[cluster]' (or 'dask[distributed]')") from None
    with Client(address, timeout="20s") as client:
        futures = client.map(run_case, texts, [base_dir] * len(texts),
                             [trial_cache] * len(texts), pure=False)
        index = {f.key: k for k, f in enumerate(futures)}
        for fut in as_completed(futures):
            yield index[fut.key], fut.result()


# -------------------------------------------------------------------- running
def _row(case: SweepCase, summary: dict) -> dict:
    lc = summary.get("load_control")
    h_c = case.h_c
    if lc is not None:   # the h_c used (none for a refused target)
        h_c = summary.get("contact", {}).get("h_c_mean")
    return {"case": case.name, "theta_deg": case.theta_deg, "lam": case.lam, "h_c": h_c,
            **dict(case.extra),
            "friction_stress": summary.get("friction_stress"),
            "mean_normal_stress": summary.get("mean_normal_stress"),
            "n_increments": summary.get("n_increments", 0),
            "n_not_converged": summary.get("n_not_converged", 0),
            "status": summary.get("status", ""),
            "target_normal_stress": case.normal_stress,
            "load_held": None if lc is None else int(bool(lc.get("held")))}


def sweep_csv(rows) -> str:
    """CSV text of sweep results (exact floats; empty field for n/a or a missing key):
    the columns :data:`SWEEP_COLUMNS`, then one per ``TABLE.KEY`` axis."""
    def fmt(v):
        if v is None:
            return ""
        if isinstance(v, float):
            return repr(v)
        return str(v)
    columns = list(SWEEP_COLUMNS)
    for r in rows:
        columns += [k for k in r if k not in columns]
    lines = [",".join(columns)]
    lines += [",".join(fmt(r.get(k)) for k in columns) for r in rows]
    return "\n".join(lines) + "\n"


def _finished(cdir: Path, case: SweepCase):
    """The summary of a case folder finished by an earlier session, or None."""
    try:
        if (cdir / "run.toml").read_text() != case.text:
            return None
        summary = fio.read_summary(cdir)
    except (OSError, ValueError):
        return None
    return summary if summary.get("status") in ("complete", "stopped", "refused") else None


def run_sweep(plan: SweepPlan, outdir, *, mapper, resume: bool = False, on_case=None,
              locked: bool = False):
    """Run the cases of ``plan`` into ``outdir`` (sweep.csv rewritten after each case).

    The sweep holds ``outdir``'s lock (:class:`fftpillar.io.OutdirLock`) while it
    runs, as a run does: a run, resume or sweep into the folder meanwhile is
    refused.  ``locked``: the caller holds it already (``fftpillar sweep`` holds it
    through its :class:`fftpillar.session.RunSession`).

    Parameters
    ----------
    plan : SweepPlan
    outdir : Path
        Existing output folder.
    mapper : callable
        ``mapper(texts, base_dir) -> iterator`` of ``(index, result)`` pairs in any
        order (:func:`map_local`, :func:`map_dask` with their options bound), or of
        results in the order of ``texts``.
    resume : bool
        Skip cases whose folder holds a finished summary for the same run file.
    on_case : callable, optional
        Called after every finished case with a dict ``done``, ``total``,
        ``case`` (SweepCase), ``summary``, ``elapsed`` (s, this session) and
        ``eta`` (s, NaN before the first case of this session).

    Returns
    -------
    rows : list of dict
        One per finished case, in case order (what ``sweep.csv`` holds).
    skipped : int
        Cases taken from an earlier session.

    Raises
    ------
    KeyboardInterrupt
        Propagated after ``sweep.csv`` holds every case finished so far.
    """
    outdir = Path(outdir)
    if not locked:
        with fio.OutdirLock(outdir):
            return run_sweep(plan, outdir, mapper=mapper, resume=resume,
                             on_case=on_case, locked=True)
    fio.write_bytes(outdir / "sweep.toml", plan.raw)
    fio.write_json(outdir / STATE_FILE, {"source": plan.source, "folder": str(plan.folder),
                                          "cases": [c.name for c in plan.cases]})
    done = {}
    if resume:
        for case in plan.cases:
            s = _finished(outdir / "cases" / case.name, case)
            if s is not None:
                done[case.name] = _row(case, s)
    skipped = len(done)
    todo = [c for c in plan.cases if c.name not in done]

    def rows():
        return [done[c.name] for c in plan.cases if c.name in done]
    fio.write_text(outdir / "sweep.csv", sweep_csv(rows()))
    t0 = time.perf_counter()
    results = mapper([c.text for c in todo], str(plan.base_dir))
    for k, item in enumerate(results, 1):
        if isinstance(item, tuple):
            case, res = todo[item[0]], item[1]
        else:
            case, res = todo[k - 1], item
        cdir = outdir / "cases" / case.name
        cdir.mkdir(parents=True, exist_ok=True)
        fio.write_curve(cdir / "curve.csv", res["curve"])
        fio.write_json(cdir / "summary.json", res["summary"])
        fio.write_text(cdir / "run.toml", case.text)  # last: marks the case finished
        done[case.name] = _row(case, res["summary"])
        fio.write_text(outdir / "sweep.csv", sweep_csv(rows()))
        if on_case is not None:
            elapsed = time.perf_counter() - t0
            on_case({"done": len(done), "total": len(plan.cases), "case": case,
                     "summary": res["summary"], "elapsed": elapsed,
                     "eta": elapsed / k * (len(todo) - k)})
    return rows(), skipped


def read_state(outdir) -> dict:
    """``sweep.json`` of a sweep folder (raises SweepError when it is not one)."""
    import json
    outdir = Path(outdir)
    try:
        state = json.loads((outdir / STATE_FILE).read_text())
    except (OSError, ValueError):
        raise SweepError(f"{outdir}: no {STATE_FILE} (not a sweep folder, or made by an "
                         "older fftpillar); nothing to resume") from None
    if not isinstance(state, dict):
        raise SweepError(f"{outdir / STATE_FILE}: damaged (a JSON "
                         f"{type(state).__name__}, not an object); nothing to resume")
    return state
