"""Memory available to a run, and the refusal of a run that would not fit.

A leaf module (it imports no other fftpillar module), so that every layer may check
its memory before allocating: the lattice search, the substrates and the run
engine (through :mod:`fftpillar.resources`, which re-exports all of it).
"""

from __future__ import annotations

import math
import os
import re

__all__ = ["MEMORY_ENV", "MemoryLimitError", "available_memory", "check_memory",
           "format_bytes"]

#: Environment variable that sets the memory available to fftpillar (or "off").
MEMORY_ENV = "FFTPILLAR_MEMORY"

_UNITS = {"": 1, "B": 1, "K": 1024, "M": 1024**2, "G": 1024**3, "T": 1024**4}


class MemoryLimitError(MemoryError, ValueError):
    """A run (or operator) needs more memory than the machine has available.

    A :class:`MemoryError` raised *before* allocating; also a :class:`ValueError`
    (the requested size is the problem), so run-file error handling reports it as
    one line.
    """


def format_bytes(n: float) -> str:
    """Human-readable size in powers of 1024 (``"1.5 GiB"``)."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} TiB"  # pragma: no cover


def _parse_size(text: str) -> int | None:
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([KMGTkmgt]?)(?:i?[bB])?\s*",
                     text)
    if m is None:
        return None
    size = float(m.group(1)) * _UNITS[m.group(2).upper()]
    if not math.isfinite(size):          # e.g. 1e400: not a size
        return None
    return int(size)


def available_memory(*, meminfo: str | None = None) -> int | None:
    """Memory available to a run, bytes; None when unknown or checks are disabled.

    ``$FFTPILLAR_MEMORY`` if set (``"off"``, ``"none"`` or ``""`` disable the
    checks), else the memory the system can give without swapping,
    ``psutil.virtual_memory().available`` (on Linux ``MemAvailable`` of
    /proc/meminfo; also macOS and Windows); ``meminfo``: read ``MemAvailable`` from
    that file instead (and from /proc/meminfo when psutil is not installed).

    Raises
    ------
    ValueError
        If ``$FFTPILLAR_MEMORY`` is set but not a size.
    """
    env = os.environ.get(MEMORY_ENV)
    if env is not None:
        if env.strip().lower() in ("off", "none", ""):
            return None
        size = _parse_size(env)
        if size is None:
            raise ValueError(f"{MEMORY_ENV}: got {env!r}; expected a finite size in bytes "
                             "with an optional K, M, G or T suffix (e.g. '8G'), or 'off'")
        return size
    if meminfo is None:
        try:
            import psutil
        except ImportError:  # pragma: no cover - psutil is a dependency
            meminfo = "/proc/meminfo"
        else:
            return int(psutil.virtual_memory().available)
    try:
        with open(meminfo) as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    parts = line.split()
                    return int(parts[1]) * _UNITS.get(parts[2][:1].upper(), 1) \
                        if len(parts) > 2 else int(parts[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_memory(need: float, *, what: str, suggestion: str) -> None:
    """Refuse before allocating when ``need`` bytes exceed the available memory.

    Parameters
    ----------
    need : float
        Estimated peak memory, bytes.
    what : str
        What needs it (for the message), e.g. ``"dense substrate of 9000 sites"``.
    suggestion : str
        What to do instead, e.g. ``"use mode='fft'"``.

    Raises
    ------
    MemoryLimitError
        With the estimate, the available memory and the suggestion.
    """
    avail = available_memory()
    if avail is None or need <= avail:
        return
    source = f"${MEMORY_ENV}" if os.environ.get(MEMORY_ENV) else "MemAvailable"
    raise MemoryLimitError(
        f"memory: {what} needs about {format_bytes(need)} but only "
        f"{format_bytes(avail)} is available ({source}); {suggestion} "
        f"(set {MEMORY_ENV}=off to skip this check)")
