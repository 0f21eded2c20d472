"""Where fftpillar keeps its cache: FFTW wisdom and the FFT substrate kernels.

A leaf module (it imports no fftpillar module).  :mod:`fftpillar.config` re-exports
its names; runs pass :func:`kernel_cache_dir` and :func:`wisdom_path` to the FFT
substrate (:meth:`fftpillar.config.RunSpec.substrate_options`).
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CACHE_ENV", "cache_dir", "kernel_cache_dir", "wisdom_path"]

#: Environment variable naming the cache folder (FFTW wisdom, lattice kernels).
CACHE_ENV = "FFTPILLAR_CACHE"



def cache_dir() -> Path | None:
    """Cache folder: ``$FFTPILLAR_CACHE``, else the platform's user cache folder.

    Setting ``FFTPILLAR_CACHE`` to ``off``, ``none`` or ``0`` disables caching.
    Otherwise the folder follows the platform's conventions (the rule of
    platformdirs' ``user_cache_dir``, without the dependency): Linux and other
    POSIX systems ``$XDG_CACHE_HOME/fftpillar`` when ``XDG_CACHE_HOME`` is an
    absolute path, else ``~/.cache/fftpillar``; macOS ``~/Library/Caches/fftpillar``;
    Windows ``%LOCALAPPDATA%\\fftpillar\\Cache``.  The folder is not created here.
    Layout: ``kernels/`` holds the spectral kernels of the FFT substrate (its
    ``cache_dir`` option, passed by :meth:`fftpillar.config.RunSpec.model` unless
    the run file sets it); ``wisdom.json`` is the FFTW wisdom file (its
    ``wisdom_file`` option, likewise): the plans ``FFTW_MEASURE`` chose, so that
    every run on this machine uses the same plans and gives the same bits.
    """
    env = os.environ.get(CACHE_ENV)
    if env is not None and env.strip().lower() in ("off", "none", "0", ""):
        return None
    if env:
        try:
            return Path(env).expanduser()
        except RuntimeError:      # "~nosuchuser/c": no such home directory
            raise ValueError(f"{CACHE_ENV}: got {env!r}; expected a folder path (no "
                             "such user's home directory), or 'off'") from None
    return _platform_cache_dir()


def _platform_cache_dir(platform: str | None = None) -> Path:
    """fftpillar's folder in the platform's user cache (see :func:`cache_dir`)."""
    import sys
    platform = sys.platform if platform is None else platform
    if platform == "win32":
        local = os.environ.get("LOCALAPPDATA", "")
        base = Path(local) if local else Path.home() / "AppData" / "Local"
        return base / "fftpillar" / "Cache"
    if platform == "darwin":
        return Path.home() / "Library" / "Caches" / "fftpillar"
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "fftpillar"


def kernel_cache_dir() -> Path | None:
    """Folder of cached FFT substrate kernels (``cache_dir()/kernels``), or None."""
    base = cache_dir()
    return None if base is None else base / "kernels"


def wisdom_path() -> Path | None:
    """FFTW wisdom file of fft runs (``cache_dir()/wisdom.json``), or None."""
    base = cache_dir()
    return None if base is None else base / "wisdom.json"
