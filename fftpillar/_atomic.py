"""Atomic, fsync'ed file writes: the project's one writer (a leaf module).

The bytes go to a temporary file in the target's folder (ordinary permissions,
not mkstemp's 0600), which is flushed, fsync'ed and renamed over the target with
:func:`os.replace` (atomic on POSIX); the folder is fsync'ed after the rename.  A
reader sees either the old file or the complete new one.  Re-exported by
:mod:`fftpillar.io`; imported by the substrate layer's caches (FFTW wisdom,
kernels), which sit below :mod:`fftpillar.io` in the import order.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_open", "write_bytes", "write_text"]


# ---------------------------------------------------------------- atomic writes
def _umask() -> int:
    old = os.umask(0o022)
    os.umask(old)
    return old


_FILE_MODE = 0o666 & ~_umask()  # what open() would give; mkstemp makes 0600


def _mkstemp(path: Path):
    """A temporary file next to ``path`` with ordinary permissions: (fd, name)."""
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    with contextlib.suppress(OSError):
        os.chmod(tmp, _FILE_MODE)
    return fd, tmp


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_open(path, mode: str = "wb", *, previous=None):
    """Open a temporary file next to ``path``; on success it replaces ``path``.

    The temporary file is flushed and fsync'ed before :func:`os.replace`; on an
    exception it is removed and ``path`` is left untouched.

    Parameters
    ----------
    path : str or Path
        Target file.
    mode : {"wb", "w"}
        Binary or text (UTF-8, ``\\n`` line ends).
    previous : str or Path, optional
        Where the file being replaced is kept (renamed, once the new one is
        complete and fsync'ed, just before the new one takes its place).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp = _mkstemp(path)
    try:
        if mode == "wb":
            f = os.fdopen(fd, "wb")
        elif mode == "w":
            f = os.fdopen(fd, "w", encoding="utf-8", newline="\n")
        else:
            os.close(fd)
            raise ValueError(f"mode: got {mode!r}; expected 'wb' or 'w'")
        with f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        if previous is not None and path.exists():
            os.replace(path, previous)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_dir(folder)


def write_bytes(path, data: bytes) -> None:
    """Write bytes atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data)


def write_text(path, text: str) -> None:
    """Write UTF-8 text atomically."""
    with atomic_open(path, "w") as f:
        f.write(text)
