"""A run's place on disk: the one object that owns an output folder.

:class:`RunSession` is to an output folder what an open ``h5py.File`` is to its
file: a context manager that checks the folder before anything is written,
creates and locks it (:class:`fftpillar.io.OutdirLock`), installs the signal
handlers and the stop flag, reports progress and notes, replaces the old results
of a ``force`` run only once the new run is built and about to write, and on a
failure undoes only what it wrote.  :func:`run` (the Python API) and
``fftpillar run`` / ``fftpillar sweep`` (:mod:`fftpillar.commands`, which only
parses and prints) both go through it, with the same resume policy
(:func:`run_in`).

What a session protects (issue 23, "Data loss"):

- the old results of a ``force`` run stay until the new run is checked, its model
  built and its substrates planned (:meth:`RunSession.begin`);
- ``force`` deletes only the files fftpillar writes (:func:`clear_outputs`),
  also inside its subfolders; a user's files stay;
- a sweep holds the folder's lock for its whole life, like a run;
- a resume whose checkpoint holds the last increment finishes the run
  (``curve.csv``, ``fields.npz``, ``summary.json`` from the checkpoint and the
  snapshots) when those files are missing or damaged;
- a damaged trial of a load-control search is named and rebuilt from its
  checkpoint, never removed with its siblings.

Units: SI (m, N, Pa).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import signal
import threading
from dataclasses import dataclass
from pathlib import Path

from . import _inputs, config, evaluate, runner
from . import io as fio
from .substrate import AUTO

__all__ = ["RunFile", "RunSession", "StopFlag", "signal_handlers", "clear_outputs",
           "run", "run_in", "sweep_to_resume", "TRIALS_DIR"]

TRIALS_DIR = fio.TRIALS_DIR
clear_outputs = fio.clear_outputs


# ------------------------------------------------------------- stop flag, signals
class StopFlag:
    """Set from a signal handler (``signum``); checked between increments."""

    def __init__(self):
        self.signum = None


@contextlib.contextmanager
def signal_handlers(flag: StopFlag):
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


def _entries(outdir: Path) -> list:
    """What a folder holds besides a run's lock file."""
    return [p for p in outdir.iterdir() if p.name != fio.LOCK_FILE]


# -------------------------------------------------------------------- session
@dataclass(frozen=True)
class RunFile:
    """A run file's bytes and where they came from.

    Attributes
    ----------
    data : bytes
        As given, except that a quartic table named as a CSV file is written inline
        (:func:`fftpillar.config.inline_tables`): these are the bytes stored as
        ``OUTDIR/run.toml`` and fingerprinted.
    source : str
        For messages (a path, or ``example 'small' (...)``).
    base_dir : Path or str or None
        Folder its relative paths are resolved against.
    """

    data: bytes
    source: str
    base_dir: object = None

    def __post_init__(self):
        # one canonical form, the one stored as OUTDIR/run.toml and fingerprinted:
        # quartic CSV tables inline (config.inline_tables), so a copy runs anywhere
        if isinstance(self.data, bytes):
            object.__setattr__(self, "raw", self.data)
            object.__setattr__(self, "data", config.inline_tables(
                self.data, source=self.source, base_dir=self.base_dir))

    def legacy_fingerprint(self) -> str | None:
        """The fingerprint fftpillar gave this run file before its CSV tables were
        written inline (its bytes as given and the files they name), or None when
        inlining changed nothing: a run started then still resumes."""
        raw = getattr(self, "raw", self.data)
        if raw == self.data:
            return None
        try:
            files = config.loads(raw, source=self.source,
                                 base_dir=self.base_dir).referenced_files()
        except ValueError:
            return None
        return config.fingerprint(raw, files)

    @classmethod
    def read(cls, path) -> "RunFile":
        """The run file at ``path`` (one-line ``OSError`` message when unreadable)."""
        path = Path(path)
        try:
            # regular files only: a FIFO or a device would block the read
            return cls(_inputs.read_bytes(path), str(path), path.resolve().parent)
        except OSError as exc:
            raise runner.RunError(f"{path}: cannot read run file ({exc.strerror})") from None

    def spec(self):
        """The parsed :class:`fftpillar.config.RunSpec`."""
        return config.loads(self.data, source=self.source, base_dir=self.base_dir)


class RunSession:
    """One run's (or sweep's) hold on its output folder.

    Parameters
    ----------
    outdir : str or Path
        The output folder (made, with missing parents, when absent).
    force : bool, optional
        A folder that is not empty may be used: the files fftpillar wrote there are
        replaced (:func:`clear_outputs`) by :meth:`begin`, not before.
    resume : bool, optional
        The folder holds a run to continue (it must exist).
    progress : object, optional
        Progress reporter: ``note(text)``, ``start(total, initial)``, called with
        each increment, ``close()`` (:class:`fftpillar.progress.Progress`).
    max_increments : int, optional
        Stop (resumably) after this many new increments.
    report : callable, optional
        ``report(kind, text)`` with kind ``"note"`` or ``"warning"``: messages for
        the user (the command line prints them; warnings also go into
        ``summary.json``).

    Attributes
    ----------
    flag : StopFlag
        Set by the signal handlers while the session is open.
    warnings : list of str
        Warnings of this session (copied into ``summary.json``).

    ``with session:`` checks (:meth:`check`), creates and locks the folder; on
    exit it releases the lock, and after a failure that recorded nothing it
    removes what it wrote (``run.toml``, snapshots) and the folders it made.  A
    run also installs the signal handlers (:meth:`handle_signals`).
    """

    def __init__(self, outdir, *, force: bool = False, resume: bool = False,
                 progress=None, max_increments: int | None = None, report=None):
        self.outdir = Path(outdir)
        self.force, self.resume = bool(force), bool(resume)
        self.progress, self.max_increments = progress, max_increments
        self._report = report
        self.flag = StopFlag()
        self.warnings = []
        self._lock = None
        self._created = []
        self.began = False
        self.parent = None

    # ---------------------------------------------------------------- folder
    def check(self) -> None:
        """Refuse an output folder that cannot be used, before anything is written."""
        outdir = self.outdir
        if self.resume:
            if not outdir.is_dir():
                raise runner.RunError(f"{outdir}: no such output folder to resume")
            return
        if outdir.exists() and not outdir.is_dir():
            raise runner.RunError(f"{outdir}: exists and is not a folder")
        for parent in outdir.absolute().parents:
            if parent.exists():
                if not parent.is_dir():
                    raise runner.RunError(f"{outdir}: cannot create the output folder "
                                          f"({parent} is not a folder)")
                break
        try:
            busy = outdir.is_dir() and _entries(outdir)
        except OSError as exc:
            raise runner.RunError(f"{outdir}: cannot read the output folder "
                                  f"({exc.strerror})") from None
        if busy and not self.force:
            raise runner.RunError(
                f"{outdir}: output folder exists and is not empty; use --force to "
                "overwrite it or --resume to continue its run")

    def __enter__(self) -> "RunSession":
        self.check()
        outdir = self.outdir
        self._created = [d for d in (outdir, *outdir.parents) if not d.exists()]
        try:
            outdir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise runner.RunError(f"{outdir}: cannot create the output folder "
                                  f"({exc.strerror or exc})") from None
        try:
            self._lock = fio.OutdirLock(outdir).acquire()
        except OSError as exc:
            self._remove_created()
            if isinstance(exc, fio.OutdirLocked):
                raise
            raise runner.RunError(f"{outdir}: cannot write into the output folder "
                                  f"({exc.strerror or exc})") from None
        try:
            self.check()       # again under the lock: another run may have written
        except BaseException:
            self._lock.release()
            self._remove_created()
            raise
        return self

    def handle_signals(self):
        """Context manager: SIGINT/SIGTERM set :attr:`flag` (the run stops after the
        current increment, checkpointed; :func:`signal_handlers`)."""
        return signal_handlers(self.flag)

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is not None:
                self._undo()
        finally:
            if self._lock is not None:
                self._lock.release()
                self._lock = None
            self._remove_created()

    def _remove_created(self) -> None:
        for d in self._created:       # innermost first; stops at the first not empty
            try:
                d.rmdir()
            except OSError:
                break
        self._created = []

    def _undo(self) -> None:
        """After a run that failed before recording anything: remove what it wrote."""
        if not self.began or self.resume:
            return
        if any((self.outdir / n).exists() for n in ("curve.csv", fio.CHECKPOINT)):
            return
        with contextlib.suppress(OSError):
            (self.outdir / "run.toml").unlink()
        with contextlib.suppress(OSError):
            fio.clear_run_folder(self.outdir)

    def begin(self, run_bytes: bytes | None = None) -> None:
        """The new run is built and about to write: replace the old results now.

        With ``force`` the files fftpillar wrote are removed (:func:`clear_outputs`);
        then ``run_bytes`` (when given) becomes ``run.toml``.
        """
        if self.force and not self.resume and not self.began:
            clear_outputs(self.outdir)
        self.began = True
        if run_bytes is not None:
            fio.write_bytes(self.outdir / "run.toml", run_bytes)

    def sub(self, folder) -> "RunSession":
        """A session for a run folder inside this one (a load-control trial): the
        same progress, stop flag, increment budget and reports, under this lock."""
        child = RunSession(folder, progress=self.progress,
                           max_increments=self.max_increments, report=self._report)
        child.flag, child.began, child.parent = self.flag, True, self
        return child

    # -------------------------------------------------------------- messages
    def note(self, text: str) -> None:
        """A message for the user (nothing without ``report``)."""
        if self._report is not None:
            self._report("note", text)

    def warn(self, text: str, *, record: str | None = None) -> None:
        """A warning: reported as ``text``, and kept for ``summary.json`` as
        ``record`` (default ``text``)."""
        record = text if record is None else record
        top = self
        while top.parent is not None:
            top = top.parent
        top.warnings.append(record)
        if self is not top:
            self.warnings.append(record)
        if self._report is not None:
            self._report("warning", text)


# --------------------------------------------------------------------- running
def run(case, outdir, *, force: bool = False, resume: bool = False,
        max_increments: int | None = None, progress=None) -> tuple[dict, int]:
    """Run (or resume) a case into an output folder, as ``fftpillar run`` does.

    Parameters
    ----------
    case : RunSpec, RunFile, str, Path or None
        The run: a parsed :class:`fftpillar.config.RunSpec`, a :class:`RunFile`, or
        a run file's path.  None with ``resume``: the folder's own ``run.toml``.
    outdir : str or Path
    force, resume, max_increments, progress
        As for :class:`RunSession`.

    Returns
    -------
    summary : dict
        ``summary.json``.
    status : int
        0 complete (or stopped on request), 3 the solver stopped the run, 128 + N
        on signal N.

    Raises
    ------
    ValueError
        Every refusal, one line (:class:`fftpillar.runner.RunError` for the output
        folder).
    """
    session = RunSession(outdir, force=force, resume=resume, progress=progress,
                         max_increments=max_increments)
    return run_in(session, case)


def _as_run_file(case):
    if case is None or isinstance(case, RunFile):
        return case
    if isinstance(case, (str, Path)):
        return RunFile.read(case)
    if isinstance(case, config.RunSpec):
        return RunFile(config.dumps(case.data).encode(), case.source, case.base_dir)
    raise ValueError(f"case: got {type(case).__name__}; expected a RunSpec, RunFile, "
                     "path or None")


def run_in(session: RunSession, case) -> tuple[dict, int]:
    """Run or resume ``case`` in ``session`` (see :func:`run`); the one way in.

    A new run is checked in full (:func:`fftpillar.runner.prepare`) before the
    folder is touched; its model is built before :meth:`RunSession.begin` replaces
    old results.  A resume reads the folder's checkpoint (or a window-mode
    search's ``control.json``) under the lock and refuses a changed run file.
    """
    rf = _as_run_file(case)
    session.check()
    if session.resume:
        with session, session.handle_signals():
            if (session.outdir / TRIALS_DIR / "control.json").is_file():
                spec, rf = _resume_window(session, rf)
                plan = runner.prepare(spec, run_bytes=rf.data)
                session.begin(rf.data if case is not None else None)
                return evaluate.execute(session, plan)
            spec, rf, ck = _resume_checkpoint(session, rf)
            plan = runner.prepare(spec, run_bytes=rf.data)
            if runner.completed(ck, plan) and runner.results_intact(session.outdir):
                session.note(f"the run in {session.outdir} is complete ({plan.planned} "
                             "increments); nothing to resume, nothing written")
                return fio.read_summary(session.outdir), 0
            if not runner.completed(ck, plan):
                plan.wisdom = ck.meta.get("fftw_wisdom")   # the interrupted run's plans
                plan.build()
            session.begin(rf.data if case is not None else None)
            return evaluate.execute(session, plan, checkpoint=ck)
    if rf is None:
        raise runner.RunError("give a run file, --example NAME, or --resume OUTDIR")
    spec = rf.spec()
    plan = runner.prepare(spec, run_bytes=rf.data)
    with session, session.handle_signals():
        if session.progress is not None:
            session.progress.note(f"building the model ({spec.mode_note()})")
        plan.build()
        session.begin(rf.data)
        return evaluate.execute(session, plan)


def _stored_run_file(session, rf, base):
    if rf is not None:
        return rf
    stored = session.outdir / "run.toml"
    try:
        return RunFile(stored.read_bytes(), str(stored), base)
    except OSError:
        raise runner.RunError(f"{stored}: missing; give the run file: fftpillar run "
                              f"CASE.toml --resume {session.outdir}") from None


def _refuse_changed(source, outdir, fp, stored_fp, only=""):
    raise runner.RunError(
        f"{source}: differs from the run file {outdir} was started with (sha256 "
        f"{fp[:12]} != {str(stored_fp)[:12]}, run file or its quartic table changed)"
        f"{only}; refusing to resume -- start a new run with -o NEWDIR, or overwrite "
        "with --force")


def _resume_window(session, rf):
    """(spec, run file) of the resume of a window-mode load-controlled run: its
    ``control.json`` holds the run file's fingerprint and folder."""
    path = session.outdir / TRIALS_DIR / "control.json"
    try:
        control = json.loads(path.read_text())
        if not isinstance(control, dict):
            raise ValueError(f"got JSON {type(control).__name__}; expected an object")
    except (OSError, ValueError) as exc:
        raise runner.RunError(f"{path}: damaged ({' '.join(str(exc).split())}); cannot "
                              "resume (nothing was removed; start the run again with "
                              "--force)") from None
    rf = _stored_run_file(session, rf, control.get("base_dir"))
    spec = rf.spec()
    fp = config.fingerprint(rf.data, spec.referenced_files())
    if fp != control.get("fingerprint"):
        _refuse_changed(rf.source, session.outdir, fp, control.get("fingerprint"))
    return spec, rf


def _checkpoint_mode(spec, ck):
    """``spec`` with the substrate mode its checkpoint ran in, when the run file
    leaves the mode to ``"auto"``: a resume continues in the mode it started in
    (the checkpoint's ``mode``; one written before ``"auto"`` was the default has
    FFTW wisdom for an FFT run and none for a dense one)."""
    table = spec.data.get("substrate", {})
    if isinstance(table, dict) and table.get("mode", AUTO) != AUTO:
        return spec
    mode = ck.meta.get("mode") or ("fft" if "fftw_wisdom" in ck.meta else "dense")
    if mode == spec.substrate.mode or mode not in ("dense", "fft"):
        return spec
    options = dict(table.get("options", {})) if mode == "fft" and isinstance(
        table, dict) else {}
    return dataclasses.replace(spec, substrate=config.Substrate(mode=mode, options=options))


def _resume_checkpoint(session, rf):
    """(spec, run file, checkpoint) of ``--resume`` (the lock held)."""
    outdir = session.outdir
    try:
        ck = fio.read_checkpoint(outdir)
    except ValueError as exc:
        raise runner.RunError(f"{exc}; nothing to resume (start the run again with "
                              "--force)") from None
    rf = _stored_run_file(session, rf, ck.meta.get("base_dir"))
    spec = _checkpoint_mode(rf.spec(), ck)
    fp = config.fingerprint(rf.data, spec.referenced_files())
    stopped_at = ck.meta.get("stopped_at")
    if fp != ck.meta.get("fingerprint") and rf.legacy_fingerprint() == ck.meta.get(
            "fingerprint"):
        ck.meta["fingerprint"] = fp          # started before tables were inlined
    if fp != ck.meta.get("fingerprint"):
        same_physics = (ck.meta.get("physics_fingerprint") is not None and
                        config.physics_fingerprint(spec)
                        == ck.meta.get("physics_fingerprint"))
        if not (stopped_at is not None and same_physics):
            only = (" (only [relaxation] may change, and only when resuming a run "
                    "that stopped on a failed increment)" if same_physics else "")
            _refuse_changed(rf.source, outdir, fp, ck.meta.get("fingerprint"), only)
        ck.meta["relaxation_changed_at"] = (
            list(ck.meta.get("relaxation_changed_at", [])) + [int(stopped_at)])
        session.note(f"[relaxation] changed; the run stopped at increment {stopped_at} "
                     f"resumes there with the new settings (increments up to "
                     f"{ck.index} keep the old ones)")
    elif stopped_at is not None:
        session.note(f"the run stopped at increment {stopped_at}; retrying it unchanged "
                     f"from the equilibrium of increment {ck.index} (change "
                     "[relaxation], e.g. max_iter, to get past it)")
    if ck.warning:
        session.warn(ck.warning, record=f"checkpoint: {ck.warning}")
    return spec, rf, ck


def sweep_to_resume(outdir, *, progress=None):
    """The :class:`fftpillar.sweep.SweepPlan` of ``fftpillar sweep --resume OUTDIR``:
    the folder's ``sweep.toml``, with relative paths resolved as when it started
    (``sweep.json``).  One-line errors for a folder that is not a sweep's;
    ``progress(k, total)``, if given, is called while the cases are checked
    (:func:`fftpillar.sweep.parse_sweep`)."""
    from . import sweep
    outdir = Path(outdir)
    if not outdir.is_dir():
        raise runner.RunError(f"{outdir}: no such sweep folder to resume")
    state = sweep.read_state(outdir)
    if not isinstance(state, dict):
        raise runner.RunError(f"{outdir / sweep.STATE_FILE}: damaged (got JSON "
                              f"{type(state).__name__}; expected an object); cannot resume")
    try:
        raw = (outdir / "sweep.toml").read_bytes()
    except OSError:
        raise runner.RunError(f"{outdir / 'sweep.toml'}: missing; cannot resume") from None
    return sweep.parse_sweep(raw, source=str(outdir / "sweep.toml"),
                             folder=state.get("folder", outdir), progress=progress)
