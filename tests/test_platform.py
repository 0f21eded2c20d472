"""Portability: the cache folder follows the platform's rule; memory comes from psutil.

The two small platform seams of the substrate layer: :func:`fftpillar.config.cache_dir`
(``$FFTPILLAR_CACHE``, else XDG on Linux, the Caches folder on macOS, LOCALAPPDATA
on Windows: the rule platformdirs documents) and
:func:`fftpillar.resources.available_memory` (``$FFTPILLAR_MEMORY``, else psutil).
"""

import sys
from collections import namedtuple
from pathlib import Path

import pytest

from fftpillar import config, paths, resources


@pytest.fixture
def no_override(monkeypatch):
    monkeypatch.delenv(config.CACHE_ENV, raising=False)
    monkeypatch.delenv(resources.MEMORY_ENV, raising=False)


def test_linux_cache_follows_xdg(no_override, monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert paths._platform_cache_dir("linux") == tmp_path / "xdg" / "fftpillar"
    if sys.platform.startswith("linux"):
        assert config.cache_dir() == tmp_path / "xdg" / "fftpillar"
        assert config.wisdom_path() == tmp_path / "xdg" / "fftpillar" / "wisdom.json"
    # the XDG spec: a relative value is invalid and ignored
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/dir")
    assert paths._platform_cache_dir("linux") == Path.home() / ".cache" / "fftpillar"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert paths._platform_cache_dir("linux") == Path.home() / ".cache" / "fftpillar"


def test_macos_and_windows_cache_folders(no_override, monkeypatch, tmp_path):
    assert paths._platform_cache_dir("darwin") == (Path.home() / "Library" / "Caches"
                                                    / "fftpillar")
    monkeypatch.setenv("LOCALAPPDATA", str(tmp_path / "local"))
    assert paths._platform_cache_dir("win32") == tmp_path / "local" / "fftpillar" / "Cache"


def test_the_env_override_wins(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "mine"))
    assert config.cache_dir() == tmp_path / "mine"


def test_available_memory_comes_from_psutil(no_override, monkeypatch):
    import psutil                           # a declared dependency: no skip
    vm = namedtuple("vm", "available total")
    monkeypatch.setattr(psutil, "virtual_memory", lambda: vm(123456789, 2 * 123456789))
    assert resources.available_memory() == 123456789
    monkeypatch.setenv(resources.MEMORY_ENV, "2G")          # the override is kept
    assert resources.available_memory() == 2 * 1024**3
    monkeypatch.setenv(resources.MEMORY_ENV, "off")
    assert resources.available_memory() is None


def test_psutil_is_installed():
    # a hard dependency (pyproject): the memory check must not be silently off
    import psutil
    assert psutil.virtual_memory().available > 0
