"""Reading the user's input files without hanging on them (a leaf module).

A run file, a quartic table CSV, a sweep file or fit-law data named by the user
may be something that is not a regular file: a FIFO (reading blocks until a
writer appears, i.e. for ever), a character device such as ``/dev/zero`` (never
ends) or a socket.  :func:`read_bytes` and :func:`read_text` open the path
without blocking (``O_NONBLOCK``), check with ``fstat`` on the open descriptor
(no race between the check and the read) that it is a regular file, and only
then read it.  Anything else raises ``OSError`` whose ``strerror`` says what
the path is, so that callers' existing one-line messages (``cannot read run
file (...)``) stay one line: ``(not a regular file: a FIFO)``.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["read_bytes", "read_text"]

_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def read_bytes(path) -> bytes:
    """The bytes of the regular file ``path``.

    Raises
    ------
    OSError
        As ``open`` does (missing file, permissions, a symlink loop), with
        ``errno.EISDIR`` for a folder, and ``errno.EINVAL`` with ``strerror``
        "not a regular file: a FIFO" (a device, a socket) for anything else.
    """
    path = Path(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), str(path))
        if not stat.S_ISREG(mode):
            kind = next((name for test, name in _KINDS if test(mode)), "special file")
            raise OSError(errno.EINVAL, f"not a regular file: {kind}", str(path))
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=True) as f:
            fd = None
            return f.read()
    finally:
        if fd is not None:
            os.close(fd)


def read_text(path, encoding: str = "utf-8") -> str:
    """The text of the regular file ``path`` (see :func:`read_bytes`)."""
    return read_bytes(path).decode(encoding)
