"""Results on disk: atomic writes, the curve CSV, fields, summary and checkpoints.

Every file is written atomically: the bytes go to a temporary file in the same
folder, which is flushed, fsync'ed and then renamed over the target with
:func:`os.replace` (atomic on POSIX); the folder is fsync'ed after the rename.
A reader therefore sees either the old file or the complete new one, never a
partial one.

Files of an output folder (written by ``fftpillar run``)
--------------------------------------------------------
``run.toml``
    The exact bytes of the run file used.
``curve.csv``
    One row per increment; the header names each column with its unit
    (:data:`CSV_HEADER`): ``index`` (0 is the initial equilibrium at Y_0),
    ``drive_m`` (Y), ``shear_stress_Pa``, ``substrate_shear_stress_Pa``,
    ``normal_stress_Pa``, ``n_contacts``, ``iterations``, ``residual_N`` (max
    nodal force imbalance) and ``converged`` (1/0).  :func:`read_curve` returns
    them under the names of :data:`CURVE_COLUMNS` (``drive``, ``shear_stress``,
    ...), and also reads files with the unit-less header of fftpillar 0.1.  Floats are written with ``repr`` (exact round trip), so two runs that
    compute the same numbers give byte-identical files.  Wall times are not in
    the CSV (they would differ between identical runs); they are in
    ``fields.npz`` and ``summary.json``.
``fields.npz``
    Snapshots (:func:`write_fields`): ``snapshot_index`` (S,), ``snapshot_drive``
    (S,), ``u`` (S, N, 2), ``v`` (S, M, 2), ``relative_shear`` (S, N) (m); the
    reference positions ``top_positions`` (N, 2) and ``bottom_positions``
    (M, 2) (m), ``direction`` (2,), ``radius``, ``top_spacing``,
    ``bottom_spacing`` (m), ``theta`` (rad), ``lam``, ``periodic``, ``cell``
    ((2, 2) cell vectors as columns in m, NaN if open); the per-increment
    ``seconds`` and ``messages``; and ``metadata``, a JSON string.
``summary.json``
    Realised geometry, site counts, mode, versions, timings, friction stress,
    status (:func:`write_json`), and a ``units`` block naming the unit of every
    quantity in it (:data:`SUMMARY_UNITS`).  JSON has no infinity: a half-space's
    ``thickness`` is written as the string ``"inf"``.
``checkpoint.npz``, ``checkpoint.prev.npz``
    The last two checkpoints (:func:`write_checkpoint`).
``snapshots/``
    Snapshot files of a run in progress (gathered into ``fields.npz``; removed
    when the run completes).
``.fftpillar.lock``
    The lock of the run writing into the folder (:class:`OutdirLock`): it holds
    the writer's process id while the run lasts and is removed at its end.  A lock
    file left by a killed process is not locked and is taken over.

Locking
-------
One run at a time writes into an output folder: ``fftpillar run`` (and
``sweep``) hold an exclusive lock on ``OUTDIR/.fftpillar.lock`` for the run's
lifetime (``fcntl.flock`` on POSIX, ``msvcrt.locking`` on Windows); a second
run into the same folder is refused with one line naming the holder's pid.
The lock is an advisory OS lock, so it is released by the OS when its holder
dies, whatever the signal.
"""

from __future__ import annotations

import contextlib
import io as _io
import json
import math
import os
import re
import zipfile
from pathlib import Path

import numpy as np

# The atomic writer lives in the leaf module fftpillar._atomic (the substrate
# layer's caches use it too, below this module); re-exported here.
from ._atomic import atomic_open, write_bytes, write_text

__all__ = ["CURVE_COLUMNS", "OPTIONAL_COLUMNS", "atomic_open", "write_bytes", "write_text",
           "write_json", "write_npz", "write_curve", "read_curve", "curve_text", "write_checkpoint",
           "read_checkpoint", "Checkpoint", "write_snapshot", "read_snapshots",
           "fields_snapshots", "json_kind",
           "remove_snapshots", "write_fields", "read_fields", "read_summary", "CHECKPOINT",
           "CHECKPOINT_PREV",
           "OUTPUT_FILES", "SNAPSHOT_DIR", "LOCK_FILE", "OutdirLock", "OutdirLocked",
           "CURVE_UNITS", "CSV_HEADER", "SUMMARY_UNITS", "TRIALS_DIR", "TOP_FILES",
           "clear_outputs", "clear_run_folder"]

CURVE_COLUMNS = ("index", "drive", "shear_stress", "substrate_shear_stress",
                 "normal_stress", "n_contacts", "iterations", "residual", "converged")
#: Columns written after :data:`CURVE_COLUMNS` when a curve has them: ``h_c`` (m,
#: the per-increment height of contact of a load-controlled run,
#: :mod:`fftpillar.loadcontrol`); ``crossings`` and ``rejected`` (counts: the steps
#: of FIRE's release guard that crossed a change of the engaged pairs, and those it
#: rejected; :class:`fftpillar.sliding.Increment`); ``substeps`` and
#: ``relaxations`` (counts: the accepted sub-steps and all relaxations of an
#: increment of adaptive stepping, :mod:`fftpillar.stepping`).
OPTIONAL_COLUMNS = ("h_c", "crossings", "rejected", "substeps", "relaxations")
#: Unit of each curve column ("" for counts and flags).
CURVE_UNITS = {"index": "", "drive": "m", "shear_stress": "Pa",
               "substrate_shear_stress": "Pa", "normal_stress": "Pa", "n_contacts": "",
               "iterations": "", "residual": "N", "converged": "", "h_c": "m",
               "crossings": "", "rejected": "", "substeps": "", "relaxations": ""}
#: The header of ``curve.csv``: each column's name with its unit (``drive_m``).
CSV_HEADER = tuple(f"{c}_{CURVE_UNITS[c]}" if CURVE_UNITS[c] else c for c in CURVE_COLUMNS)
_ALL_COLUMNS = CURVE_COLUMNS + OPTIONAL_COLUMNS
_FROM_HEADER = {**{c: c for c in _ALL_COLUMNS},
                **{f"{c}_{CURVE_UNITS[c]}" if CURVE_UNITS[c] else c: c for c in _ALL_COLUMNS}}
#: The ``units`` block of ``summary.json``: unit of each (kind of) entry.
SUMMARY_UNITS = {
    "length": "m", "stress": "Pa", "force": "N", "time": "s", "angle": "deg",
    "memory": "bytes",
    "geometry": {"theta_deg": "deg", "lam": "1", "top_spacing": "m",
                 "bottom_spacing": "m", "radius": "m", "height": "m", "area": "m^2",
                 "direction": "1 (unit vector)",
                 "supercell.moire_period": "m", "supercell.strain": "1",
                 "supercell.fft_cost": "s (modelled)"},
    "material": {"shear_modulus": "Pa", "poisson": "1",
                 "thickness": "m (\"inf\": a half-space)"},
    "contact": {"h_c": "m", "mu": "1"},
    "friction_stress": "Pa", "mean_normal_stress": "Pa", "last_drive": "m",
    "steady_window": "m", "timings": "s", "memory_estimate_bytes": "bytes",
    "curve.csv": {h: CURVE_UNITS[c] or "1" for h, c in zip(CSV_HEADER, CURVE_COLUMNS)},
}
_INT_COLUMNS = ("index", "n_contacts", "iterations", "crossings", "rejected", "substeps",
                "relaxations")
_BOOL_COLUMNS = ("converged",)

CHECKPOINT = "checkpoint.npz"
CHECKPOINT_PREV = "checkpoint.prev.npz"
SNAPSHOT_DIR = "snapshots"
#: Files ``fftpillar run`` writes into an output folder (``--force`` removes them).
OUTPUT_FILES = ("run.toml", "curve.csv", "fields.npz", "summary.json", CHECKPOINT,
                CHECKPOINT_PREV)
_CHECKPOINT_FORMAT = 1
#: Lock file of the run writing into an output folder (:class:`OutdirLock`).
LOCK_FILE = ".fftpillar.lock"


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return _jsonable(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None  # JSON has no inf/nan
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path, obj) -> None:
    """Write a JSON document atomically (non-finite floats become null)."""
    write_text(path, json.dumps(_jsonable(obj), indent=2, sort_keys=False) + "\n")


def write_npz(path, **arrays) -> None:
    """Write an uncompressed ``.npz`` atomically (``allow_pickle``-free content)."""
    buf = _io.BytesIO()
    np.savez(buf, **arrays)
    write_bytes(path, buf.getvalue())


def json_kind(value) -> str:
    """The JSON name of a parsed value's type ("array", "null", ...), for messages."""
    kinds = {dict: "object", list: "array", str: "string", bool: "boolean",
             int: "number", float: "number", type(None): "null"}
    return kinds.get(type(value), type(value).__name__)


def read_summary(outdir) -> dict:
    """The ``summary.json`` of an output folder."""
    return json.loads((Path(outdir) / "summary.json").read_text())


# ----------------------------------------------------------------------- curve
def _fmt(name, x) -> str:
    if name in _BOOL_COLUMNS:
        return "1" if bool(x) else "0"
    if name in _INT_COLUMNS:
        return str(int(x))
    return repr(float(x))


def curve_text(curve: dict) -> str:
    """CSV text of a curve (dict of equal-length sequences keyed by :data:`CURVE_COLUMNS`)."""
    n = len(curve["index"])
    names = CURVE_COLUMNS + tuple(c for c in OPTIONAL_COLUMNS
                                  if c in curve and len(curve[c]) == n)
    cols = [curve[name] for name in names]
    lines = [",".join(f"{c}_{CURVE_UNITS[c]}" if CURVE_UNITS[c] else c for c in names)]
    for k in range(n):
        lines.append(",".join(_fmt(name, col[k]) for name, col in zip(names, cols)))
    return "\n".join(lines) + "\n"


def write_curve(path, curve: dict) -> None:
    """Write ``curve.csv`` atomically (see :func:`curve_text`)."""
    write_text(path, curve_text(curve))


def read_curve(path) -> dict:
    """Read a ``curve.csv`` into a dict of arrays (ints, floats, bools).

    The keys are :data:`CURVE_COLUMNS` (``drive``, in m, ...), whether the file's
    header carries the units (:data:`CSV_HEADER`, ``drive_m``) or not (files of
    fftpillar 0.1); other columns keep their header name.
    """
    path = Path(path)
    lines = path.read_text().splitlines()
    if not lines:
        raise ValueError(f"{path}: empty curve file")
    header = [_FROM_HEADER.get(h, h) for h in lines[0].split(",")]
    missing = [name for name in CURVE_COLUMNS if name not in header]
    if missing:
        raise ValueError(f"{path}: no column {', '.join(missing)} in its header (a "
                         "truncated file, or not a curve of fftpillar)")
    rows = [line.split(",") for line in lines[1:] if line]
    for k, r in enumerate(rows, 2):
        if len(r) != len(header):
            raise ValueError(f"{path}: line {k} has {len(r)} values for "
                             f"{len(header)} columns (a truncated file?)")
    out = {}
    for c, name in enumerate(header):
        vals = [r[c] for r in rows]
        try:
            if name in _BOOL_COLUMNS:
                out[name] = np.array([v == "1" for v in vals], dtype=bool)
            elif name in _INT_COLUMNS:
                out[name] = np.array([int(v) for v in vals], dtype=np.int64)
            else:
                out[name] = np.array([float(v) for v in vals], dtype=float)
        except ValueError as exc:
            raise ValueError(f"{path}: column {name}: {exc}") from None
    return out


# ------------------------------------------------------------------ checkpoints
class Checkpoint:
    """A checkpoint read back from disk.

    Attributes
    ----------
    index : int
        Increment of the stored equilibrium.
    u, v, f_top, f_bottom : ndarray
        The equilibrium (see :class:`fftpillar.sliding.State`).
    curve : dict
        The curve up to and including ``index`` (keys :data:`CURVE_COLUMNS`),
        plus ``seconds`` (float array) and ``messages`` (list of str).
    meta : dict
        Whatever was stored with it (``fingerprint``, site counts, ...).
    path : Path
        The file it came from.
    warning : str or None
        Set when the newest checkpoint was unreadable and the previous one was used.
    """

    def __init__(self, index, u, v, f_top, f_bottom, curve, meta, path, warning=None):
        self.index, self.u, self.v = index, u, v
        self.f_top, self.f_bottom = f_top, f_bottom
        self.curve, self.meta, self.path, self.warning = curve, meta, path, warning

    def state(self):
        """The :class:`fftpillar.sliding.State` to resume from."""
        from .sliding import State
        return State(self.index, self.u, self.v, self.f_top, self.f_bottom)


def write_checkpoint(outdir, state, curve: dict, *, meta: dict) -> Path:
    """Write a checkpoint atomically, keeping the previous one.

    The new checkpoint is written to a temporary file and fsync'ed; then the
    current ``checkpoint.npz`` becomes ``checkpoint.prev.npz`` and the new file
    becomes ``checkpoint.npz`` (two renames; a crash between them leaves the
    previous checkpoint, which :func:`read_checkpoint` falls back to).

    Parameters
    ----------
    outdir : Path
        Output folder.
    state : fftpillar.sliding.State
        The last equilibrium.
    curve : dict
        The curve so far (keys :data:`CURVE_COLUMNS`, ``seconds``, ``messages``),
        rows up to ``state.index``.
    meta : dict
        JSON-able metadata (must include ``fingerprint``).
    """
    outdir = Path(outdir)
    arrays = {
        "format": np.array(_CHECKPOINT_FORMAT),
        "index": np.array(int(state.index)),
        "u": np.asarray(state.u), "v": np.asarray(state.v),
        "f_top": np.asarray(state.f_top), "f_bottom": np.asarray(state.f_bottom),
        "meta": np.array(json.dumps(_jsonable(meta))),
        "messages": np.array(list(curve.get("messages", [])), dtype=str),
        "seconds": np.asarray(curve.get("seconds", []), dtype=float),
    }
    for name in CURVE_COLUMNS:
        arrays["curve_" + name] = np.asarray(curve[name])
    for name in OPTIONAL_COLUMNS:
        if name in curve and len(curve[name]) == len(curve["index"]):
            arrays["curve_" + name] = np.asarray(curve[name], dtype=float)
    buf = _io.BytesIO()
    np.savez(buf, **arrays)
    target = outdir / CHECKPOINT
    with atomic_open(target, "wb", previous=outdir / CHECKPOINT_PREV) as f:
        f.write(buf.getvalue())
    return target


def _load_checkpoint(path: Path) -> Checkpoint:
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}  # reading every member checks its CRC
    if int(data["format"]) != _CHECKPOINT_FORMAT:
        raise ValueError(f"unknown checkpoint format {int(data['format'])}")
    curve = {name: data["curve_" + name] for name in CURVE_COLUMNS}
    for name in OPTIONAL_COLUMNS:
        if "curve_" + name in data:
            curve[name] = data["curve_" + name]
    curve["seconds"] = data["seconds"]
    curve["messages"] = [str(m) for m in data["messages"]]
    index = int(data["index"])
    n = len(curve["index"])
    if n and int(curve["index"][-1]) != index:
        raise ValueError("curve and state disagree")
    meta = json.loads(str(data["meta"]))
    if not isinstance(meta, dict):
        raise ValueError(f"meta: got a JSON {json_kind(meta)}; expected an object")
    return Checkpoint(index, data["u"], data["v"], data["f_top"], data["f_bottom"],
                      curve, meta, path)


def read_checkpoint(outdir) -> Checkpoint:
    """Read the newest readable checkpoint of an output folder.

    Tries ``checkpoint.npz``, then ``checkpoint.prev.npz`` (a truncated or
    corrupt file fails the zip CRC check or the consistency checks).

    Raises
    ------
    ValueError
        When no readable checkpoint exists.
    """
    outdir = Path(outdir)
    problems = []
    for name in (CHECKPOINT, CHECKPOINT_PREV):
        path = outdir / name
        if not path.exists():
            continue
        try:
            ck = _load_checkpoint(path)
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            problems.append(f"{name}: {' '.join(str(exc).split()) or type(exc).__name__}")
            continue
        if problems:
            ck.warning = "; ".join(problems) + f"; resumed from {name}"
        return ck
    detail = f" ({'; '.join(problems)})" if problems else ""
    raise ValueError(f"{outdir}: no readable checkpoint{detail}")


# -------------------------------------------------------------------- snapshots
def write_snapshot(outdir, index: int, drive: float, u, v, relative_shear, *,
                   run_id: str | None = None) -> Path:
    """Store the fields of one increment in ``outdir/snapshots/`` (atomically).

    ``run_id`` (the run's id, kept in its checkpoints) is stored with it, so that
    :func:`read_snapshots` recognises a snapshot of another run.
    """
    folder = Path(outdir) / SNAPSHOT_DIR
    folder.mkdir(exist_ok=True)
    path = folder / f"{int(index):08d}.npz"
    extra = {} if run_id is None else {"run_id": np.array(str(run_id))}
    write_npz(path, index=np.array(int(index)), drive=np.array(float(drive)),
              u=np.asarray(u), v=np.asarray(v),
              relative_shear=np.asarray(relative_shear), **extra)
    return path


def read_snapshots(outdir, *, upto: int | None = None, run_id: str | None = None,
                   problems: list | None = None) -> dict:
    """Snapshots stored in ``outdir/snapshots/``: ``{index: {drive, u, v, relative_shear}}``.

    Files with an index above ``upto`` (increments after the resumed checkpoint)
    are skipped; so are unreadable files and, with ``run_id``, files written by
    another run (a file without an id, of fftpillar 0.1, is taken).  Each file
    skipped for damage or another run is appended to ``problems`` (when given) as
    ``(index, reason)``.
    """
    folder = Path(outdir) / SNAPSHOT_DIR
    out = {}
    if not folder.is_dir():
        return out
    for path in sorted(folder.glob("*.npz")):
        try:
            index = int(path.stem)
        except ValueError:
            continue
        if upto is not None and index > upto:
            continue
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in ("drive", "u", "v", "relative_shear")}
                stored = str(z["run_id"]) if "run_id" in z.files else None
                if int(z["index"]) != index:
                    raise ValueError(f"holds increment {int(z['index'])}")
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            if problems is not None:
                why = " ".join(str(exc).split()) or type(exc).__name__
                problems.append((index, f"damaged ({why})"))
            continue
        if run_id is not None and stored is not None and stored != run_id:
            if problems is not None:
                problems.append((index, "written by another run; not used"))
            continue
        out[index] = data
    return out


def fields_snapshots(outdir, fingerprint) -> dict:
    """The snapshots an existing ``fields.npz`` holds, as :func:`read_snapshots` gives.

    Only from a readable file of the run with this ``fingerprint`` (its
    ``metadata``); otherwise ``{}``.  A finished run has removed its snapshot files:
    a resume that rewrites its results (a damaged ``curve.csv`` or
    ``summary.json``) takes the snapshots from here instead of losing them.
    """
    try:
        fields = read_fields(Path(outdir) / "fields.npz")
        if fields["metadata"].get("fingerprint") != fingerprint:
            return {}
        return {int(index): {"drive": float(fields["snapshot_drive"][k]),
                             "u": fields["u"][k], "v": fields["v"][k],
                             "relative_shear": fields["relative_shear"][k]}
                for k, index in enumerate(fields["snapshot_index"].tolist())}
    except (OSError, ValueError, KeyError, IndexError, EOFError, zipfile.BadZipFile):
        return {}


def remove_snapshots(outdir) -> None:
    """Delete the snapshot folder of a finished run."""
    folder = Path(outdir) / SNAPSHOT_DIR
    if folder.is_dir():
        for p in folder.glob("*.npz"):
            p.unlink()
        with contextlib.suppress(OSError):
            folder.rmdir()


def write_fields(path, snapshots: dict, interface, *, seconds=(), messages=(),
                 metadata: dict | None = None) -> None:
    """Write ``fields.npz`` atomically.

    Parameters
    ----------
    path : Path
        Target file.
    snapshots : dict
        ``{index: {"drive", "u", "v", "relative_shear"}}``.
    interface : fftpillar.lattice.Interface
        Geometry (reference positions, spacings, cell).
    seconds, messages : sequence
        Per-increment wall time (s) and solver messages.
    metadata : dict, optional
        JSON-able run metadata (stored as the JSON string ``metadata``).
    """
    idx = sorted(snapshots)
    n_t, n_b = interface.top.n_sites, interface.bottom.n_sites

    def stack(key, shape):
        if not idx:
            return np.zeros((0,) + shape)
        return np.stack([np.asarray(snapshots[k][key], dtype=float) for k in idx])

    cell = interface.bottom.cell_vectors
    write_npz(
        path,
        snapshot_index=np.array(idx, dtype=np.int64),
        snapshot_drive=np.array([float(snapshots[k]["drive"]) for k in idx]),
        u=stack("u", (n_t, 2)), v=stack("v", (n_b, 2)),
        relative_shear=stack("relative_shear", (n_t,)),
        top_positions=interface.top.positions, bottom_positions=interface.bottom.positions,
        direction=np.asarray(interface.direction, dtype=float),
        radius=np.array(float(interface.radius)),
        top_spacing=np.array(float(interface.top.spacing)),
        bottom_spacing=np.array(float(interface.bottom.spacing)),
        theta=np.array(float(interface.theta)), lam=np.array(float(interface.lam)),
        periodic=np.array(bool(interface.is_periodic)),
        cell=np.full((2, 2), np.nan) if cell is None else np.asarray(cell, dtype=float),
        seconds=np.asarray(seconds, dtype=float),
        messages=np.array(list(messages), dtype=str),
        metadata=np.array(json.dumps(_jsonable(metadata or {}))),
    )


def read_fields(path) -> dict:
    """Read ``fields.npz`` into a dict of arrays (``metadata`` parsed from JSON)."""
    path = Path(path)
    if path.is_dir():
        path = path / "fields.npz"
    with np.load(path, allow_pickle=False) as z:
        out = {k: z[k] for k in z.files}
    out["metadata"] = json.loads(str(out["metadata"]))
    if not isinstance(out["metadata"], dict):
        raise ValueError(f"{path}: metadata is a JSON {json_kind(out['metadata'])}; "
                         "expected an object")
    return out


#: Sub-folder of a window-mode load-control run holding one run folder per
#: evaluated h_c (``hc_<h_c>``) and ``control.json`` (:mod:`fftpillar.evaluate`).
TRIALS_DIR = "load_control"

# ------------------------------------------------------------- what we write
#: Files fftpillar writes at the top of an output folder (run or sweep).
TOP_FILES = OUTPUT_FILES + ("sweep.toml", "sweep.csv", "sweep.json",
                            "friction_vs_normal.png", "shear_stress.png", "moire.gif")
_TOP_PATTERNS = (re.compile(r"moire_.*\.png"),)
_SNAPSHOT = re.compile(r"\d{8}\.npz")
_RUN_FILES = re.compile("|".join(re.escape(n) for n in OUTPUT_FILES))


def _remove_files(folder: Path, pattern) -> None:
    for p in folder.iterdir():
        if p.is_file() and not p.is_symlink() and pattern.fullmatch(p.name):
            p.unlink()


def _rmdir_if_empty(folder: Path) -> None:
    with contextlib.suppress(OSError):
        folder.rmdir()


def clear_run_folder(folder: Path) -> None:
    """Remove a run folder's own files (:data:`OUTPUT_FILES`) and snapshots; the
    snapshot folder goes when that leaves it empty, other files stay."""
    _remove_files(folder, _RUN_FILES)
    snaps = folder / SNAPSHOT_DIR
    if snaps.is_dir() and not snaps.is_symlink():
        _remove_files(snaps, _SNAPSHOT)
        _rmdir_if_empty(snaps)


def clear_outputs(outdir) -> None:
    """Remove what fftpillar wrote into a folder (``force``); other files stay.

    Only files with the names fftpillar gives them are removed: the run's files
    (:data:`fftpillar.io.OUTPUT_FILES`), a sweep's files and figures, the
    snapshots ``snapshots/<8 digits>.npz``, a sweep's ``cases/<case>/`` files and
    ``trials/<sha256>.json``, a load-control search's ``load_control/control.json``
    and its ``hc_*/`` run folders.  A sub-folder is removed when that leaves it
    empty; a user's files (and the folders holding them) stay.
    """
    outdir = Path(outdir)
    for p in outdir.iterdir():
        if p.is_file() and (p.name in TOP_FILES
                            or any(r.fullmatch(p.name) for r in _TOP_PATTERNS)):
            p.unlink()
    clear_run_folder(outdir)
    cases = outdir / "cases"
    if cases.is_dir() and not cases.is_symlink():
        for cdir in cases.iterdir():
            if cdir.is_dir() and not cdir.is_symlink():
                _remove_files(cdir, re.compile(r"run\.toml|curve\.csv|summary\.json"))
                _rmdir_if_empty(cdir)
        _rmdir_if_empty(cases)
    trials = outdir / "trials"
    if trials.is_dir() and not trials.is_symlink():
        _remove_files(trials, re.compile(r"[0-9a-f]{64}\.json"))
        _rmdir_if_empty(trials)
    lc = outdir / TRIALS_DIR
    if lc.is_dir() and not lc.is_symlink():
        _remove_files(lc, re.compile(r"control\.json"))
        for tdir in lc.glob("hc_*"):
            if tdir.is_dir() and not tdir.is_symlink():
                clear_run_folder(tdir)
                _rmdir_if_empty(tdir)
        _rmdir_if_empty(lc)


# ------------------------------------------------------------------------ lock
class OutdirLocked(ValueError):
    """Another process holds the lock of an output folder."""


def _try_lock(fd) -> bool:
    """Exclusive non-blocking lock of an open file; False when another holds it."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        import msvcrt
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


class OutdirLock:
    """An exclusive lock on an output folder, held while a run writes into it.

    ``with OutdirLock(outdir):`` takes the lock (the folder must exist) and
    releases it on exit; the lock file :data:`LOCK_FILE` holds the process id.

    Parameters
    ----------
    outdir : str or Path
        The output folder.

    Raises
    ------
    OutdirLocked
        (a ``ValueError``) when another process holds the lock; the message names
        the folder and the holder's pid.
    """

    def __init__(self, outdir):
        self.outdir = Path(outdir)
        self.path = self.outdir / LOCK_FILE
        self._fd = None

    def acquire(self) -> "OutdirLock":
        """Take the lock (see the class); returns ``self``."""
        for _ in range(100):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            if not _try_lock(fd):
                holder = ""
                with contextlib.suppress(OSError, AttributeError):  # no pread: Windows
                    holder = os.pread(fd, 64, 0).decode(errors="replace").strip()
                os.close(fd)
                who = f" (pid {holder})" if holder else ""
                raise OutdirLocked(f"{self.outdir}: another fftpillar run{who} is "
                                   "writing into this folder; wait for it to end or "
                                   "use another -o OUTDIR")
            # the previous holder may have removed the file between our open and
            # lock: then we hold a lock on a deleted file; retry on the new one
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.lseek(fd, 0, os.SEEK_SET)
                os.write(fd, f"{os.getpid()}\n".encode())
                self._fd = fd
                return self
            os.close(fd)
        raise OutdirLocked(f"{self.outdir}: could not take the lock {self.path}")  # pragma: no cover

    def release(self) -> None:
        """Remove the lock file and release the lock."""
        if self._fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        os.close(self._fd)
        self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()
