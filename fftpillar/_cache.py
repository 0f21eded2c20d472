"""FFTW wisdom and the on-disk kernel cache of the FFT substrate (private).

Wisdom
------
FFTW remembers the plans it measured (its *wisdom*); :func:`load_wisdom` imports a
JSON wisdom file before planning and :func:`save_wisdom` merges this process's
wisdom back into it, so that every process sharing the file uses the same plans
(and gives the same bits).  The file also holds the transform layout each grid
took (:data:`LAYOUT_CHOICES`, chosen by timing like FFTW's own plans).
:func:`export_wisdom` returns the wisdom of this process as a JSON-able dict, and
:func:`import_wisdom` installs such a dict *in place of* the process's wisdom
(FFTW's and the layouts), so that a run resumed from a checkpoint that stored it
plans exactly as the interrupted run did, whatever the cache holds.

Kernel cache
------------
One ``.npz`` file per spectral kernel, ``kernel-<key>.npz``, ``key`` the SHA-256
of every parameter the kernel depends on.  Each file carries the key and a
SHA-256 checksum over the key and the kernel's bytes; :func:`load_kernel`
verifies both, the shape and the dtype, and a file that fails (truncated,
altered, or another geometry's) is reported with a ``RuntimeWarning`` naming it
and rebuilt.  The same machinery (:func:`load_arrays`, :func:`save_arrays`)
stores any record of float64 arrays under ``<prefix>-<key>.npz``: the tabulated pair
laws cache their single-pair tables with it (``pairtable-<key>.npz``).

Writes
------
Every file goes through the project's one atomic writer
(:func:`fftpillar._atomic.atomic_open`: temporary file, fsync, ``os.replace``,
fsync of the folder), under an exclusive ``fcntl`` lock on a ``.lock`` file next
to it, so that concurrent processes neither interleave their read-merge-write of
the wisdom nor race on one kernel.  Where ``fcntl`` does not exist (Windows) the
writes are still atomic, but not locked.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pyfftw

from ._atomic import atomic_open

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["LAYOUTS", "LAYOUT_CHOICES", "load_wisdom", "save_wisdom", "export_wisdom",
           "import_wisdom", "kernel_path", "load_kernel", "save_kernel", "array_path",
           "load_arrays", "save_arrays", "read_arrays", "write_arrays", "checksum",
           "locked", "planning", "check_wisdom"]

#: Transform layouts of an FFT substrate (see :data:`fftpillar.fftsubstrate.LAYOUTS`).
LAYOUTS = ("direct", "split")
#: Layout choices made in (or imported into) this process, keyed by grid, threads
#: and planner effort; merged with the ``"layouts"`` of wisdom files.
LAYOUT_CHOICES: dict = {}


@contextlib.contextmanager
def locked(path):
    """Hold an exclusive lock on ``<path>.lock`` (created if needed) in the block."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if fcntl is None:  # pragma: no cover - not POSIX
        yield
        return
    fd = os.open(f"{path}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)                          # closing releases the lock


# ------------------------------------------------------------------ wisdom
def check_wisdom(data) -> tuple:
    """(FFTW wisdom as bytes, layouts) of an exported dict; ValueError otherwise."""
    if not isinstance(data, dict) or not isinstance(data.get("wisdom"), (list, tuple)):
        raise ValueError("expected a dict with a 'wisdom' list")
    layouts = data.get("layouts", {})
    if not (isinstance(layouts, dict)
            and all(isinstance(k, str) and v in LAYOUTS for k, v in layouts.items())):
        raise ValueError("bad 'layouts' entry")
    return tuple(s.encode("ascii") for s in data["wisdom"]), dict(layouts)


def load_wisdom(path) -> None:
    """Merge a JSON wisdom file into this process's wisdom, if it exists.

    The layouts already chosen in this process stand.  An unreadable file is
    ignored with a ``RuntimeWarning`` naming it (it is replaced at the next save).
    """
    if path is None or not os.path.exists(path):
        return
    try:
        with open(path, encoding="ascii") as fh:
            wisdom, layouts = check_wisdom(json.load(fh))
        pyfftw.import_wisdom(wisdom)
        for k, v in layouts.items():
            LAYOUT_CHOICES.setdefault(k, v)       # this process's choices stand
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        warnings.warn(f"wisdom_file: ignoring unreadable FFTW wisdom {path}: {exc}",
                      RuntimeWarning, stacklevel=3)


def export_wisdom() -> dict:
    """This process's FFTW wisdom and layout choices, JSON-able.

    Returns
    -------
    dict
        ``{"wisdom": [str, str, str], "layouts": {grid key: layout}}``: the input
        of :func:`import_wisdom` and the content of a wisdom file.
    """
    return {"wisdom": [w.decode("ascii") for w in pyfftw.export_wisdom()],
            "layouts": dict(sorted(LAYOUT_CHOICES.items()))}


def import_wisdom(data) -> None:
    """Replace this process's FFTW wisdom and layout choices by ``data``.

    ``data`` as returned by :func:`export_wisdom`.  FFTW forgets its wisdom first,
    so that every plan of a problem ``data`` holds is the one it holds; plans made
    before stay as they are.

    Raises
    ------
    ValueError
        If ``data`` is not exported wisdom.
    """
    try:
        wisdom, layouts = check_wisdom(data)
    except (ValueError, TypeError, AttributeError, UnicodeError) as exc:
        raise ValueError(f"wisdom: got {type(data).__name__}; expected the dict of "
                         f"export_wisdom() ({exc})") from None
    pyfftw.forget_wisdom()
    pyfftw.import_wisdom(wisdom)
    LAYOUT_CHOICES.clear()
    LAYOUT_CHOICES.update(layouts)


def save_wisdom(path) -> None:
    """Merge this process's wisdom into the file ``path`` (atomic, locked, fsync'ed)."""
    if path is None:
        return
    with locked(path):
        _merge_and_write(path)


def _merge_and_write(path) -> None:
    """:func:`save_wisdom` without taking the lock (the caller holds it)."""
    # merge what another process may have written since we imported (parallel
    # sweep workers share one file), then replace the file atomically
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        load_wisdom(path)
    text = json.dumps(export_wisdom())
    with atomic_open(path, "w") as fh:
        fh.write(text)


@contextlib.contextmanager
def planning(path):
    """Plan inside the block with the wisdom of the file ``path``, holding its lock.

    The file is read once the lock is held, and this process's wisdom merged into
    it before the lock is released.  So processes that share a wisdom file plan
    one at a time, each with the plans the earlier ones stored: two first runs
    started together on a fresh cache get the same plans, and with them the same
    bits (issue 23: before, both timed their own candidates and differed by
    4e-16).  ``path`` None: no file, no lock.
    """
    if path is None:
        yield
        return
    with locked(path):
        load_wisdom(path)
        yield
        _merge_and_write(path)


def kernel_path(cache_dir, key: str) -> Path:
    """The cache file of the kernel with hash ``key``."""
    return array_path(cache_dir, "kernel", key)


def load_kernel(cache_dir, key: str, shape: tuple):
    """The cached kernel of ``key``, or None (absent, or failed its checks).

    A file that exists but fails its checks is reported with a ``RuntimeWarning``
    that names it; the caller rebuilds the kernel and :func:`save_kernel`
    replaces the file.
    """
    got = load_arrays(cache_dir, "kernel", key, {"kernel": tuple(shape)},
                      what="the kernel", stacklevel=4)
    return None if got is None else got["kernel"]


def save_kernel(cache_dir, key: str, kernel: np.ndarray) -> Path:
    """Write ``kernel`` with its key and checksum (atomic, locked, fsync'ed)."""
    return save_arrays(cache_dir, "kernel", key, {"kernel": kernel})


# ------------------------------------------------------- arrays (any record)
def array_path(cache_dir, prefix: str, key: str) -> Path:
    """The cache file ``<prefix>-<key>.npz`` in ``cache_dir``."""
    return Path(os.fspath(cache_dir)) / f"{prefix}-{key}.npz"


def checksum(key: str, *arrays) -> str:
    """SHA-256 (hex) over the key and the float64 bytes of each array, in order."""
    h = hashlib.sha256(key.encode("ascii"))
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def _read(path: Path, key: str, shape: tuple):
    """The kernel of a cache file, or the reason it cannot be used (a str)."""
    got = read_arrays(path, key, {"kernel": tuple(shape)})
    return got if isinstance(got, str) else got["kernel"]


def read_arrays(path, key: str, shapes: dict):
    """The arrays of a checksummed file (dict name -> array), or why they cannot be
    used (a str).

    ``shapes`` maps each array name to its expected shape, or to None (any shape);
    every array must be float64 (store flags as 0.0 / 1.0).
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: z[name] for name in shapes}
            stored_key, stored_sum = str(z["key"]), str(z["checksum"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        return f"unreadable ({type(exc).__name__}: {exc})"
    if stored_key != key:
        return "written for another geometry (key mismatch)"
    for name, shape in shapes.items():
        a = arrays[name]
        if (shape is not None and a.shape != tuple(shape)) or a.dtype != np.float64:
            want = "float64" if shape is None else f"{tuple(shape)} float64"
            return f"{name}: shape {a.shape} {a.dtype}, expected {want}"
    if checksum(key, *arrays.values()) != stored_sum:
        return "checksum mismatch (altered values)"
    return arrays


def load_arrays(cache_dir, prefix: str, key: str, shapes: dict, *,
                what: str = "the record", stacklevel: int = 3):
    """The cached arrays of ``<prefix>-<key>.npz``, or None (absent, or failed).

    Parameters
    ----------
    cache_dir : str or Path
    prefix, key : str
        File name parts; ``key`` is the SHA-256 (hex) of what the arrays depend on.
    shapes : dict
        Array name -> expected shape (None: any); every array is float64.
    what : str
        Named in the warning (``"the kernel"``, ``"the pair table"``).

    A file that exists but fails its checks (unreadable, another key, a shape or
    dtype, the checksum) is reported with a ``RuntimeWarning`` that names it; the
    caller rebuilds and :func:`save_arrays` replaces it.
    """
    path = array_path(cache_dir, prefix, key)
    if not path.exists():
        return None
    got = read_arrays(path, key, dict(shapes))
    if isinstance(got, str):
        warnings.warn(f"cache_dir: rebuilding {what} of cache file {path}: {got}",
                      RuntimeWarning, stacklevel=stacklevel)
        return None
    return got


def save_arrays(cache_dir, prefix: str, key: str, arrays: dict) -> Path:
    """Write float64 ``arrays`` with the key and a checksum over both (atomic, locked,
    fsync'ed); a valid file another process wrote meanwhile is kept."""
    path = array_path(cache_dir, prefix, key)
    shapes = {name: np.shape(a) for name, a in arrays.items()}
    with locked(Path(path.parent) / f".{prefix}s"):
        if isinstance(read_arrays(path, key, shapes), dict):
            return path                          # another process has written it
        write_arrays(path, key, arrays)
    return path


def write_arrays(path, key: str, arrays: dict) -> Path:
    """Write float64 ``arrays``, ``key`` and a checksum over both to the ``.npz`` file
    ``path`` (atomic and fsync'ed, not locked); :func:`read_arrays` reads it back."""
    arrays = {name: np.array(a, dtype=np.float64, order="C") for name, a in arrays.items()}
    buf = io.BytesIO()
    np.savez(buf, **arrays, key=np.array(key),
             checksum=np.array(checksum(key, *arrays.values())))
    with atomic_open(path, "wb") as fh:
        fh.write(buf.getvalue())
    return Path(path)
