"""Test-session set-up: a private cache folder.

Runs in FFT mode cache their kernels and FFTW wisdom in ``$FFTPILLAR_CACHE`` (default
``~/.cache/fftpillar``); the tests use a temporary folder instead, shared by the
subprocesses they start (which inherit the environment), so that the suite never
writes to the user's home and starts from an empty cache.
"""

import os

import pytest

from fftpillar import config


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    old = os.environ.get(config.CACHE_ENV)
    os.environ[config.CACHE_ENV] = str(tmp_path_factory.mktemp("fftpillar-cache"))
    yield
    if old is None:
        os.environ.pop(config.CACHE_ENV, None)
    else:
        os.environ[config.CACHE_ENV] = old
