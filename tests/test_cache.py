"""Tests of fftpillar._cache: checked kernel files, locked atomic writes, wisdom.

The kernel cache must detect a truncated file, altered values and a file of
another geometry, name the file in a warning and rebuild; every write goes through
the fsync'ed atomic writer under a lock; exported FFTW wisdom installed before
planning decides the plans (and the layout) whatever the process or the wisdom
file holds, and a resumed run is planned with the wisdom its checkpoint stored.
"""

import json
import os
import warnings

import numpy as np

import pytest

from fftpillar import _atomic, _cache, cli, fftsubstrate
from fftpillar import io as fio
from fftpillar.fftsubstrate import FFTSubstrate, export_wisdom
from fftpillar.lattice import Layer
from fftpillar.material import Material

from cases import TINY

A = 20e-6  # m
R = 5e-6  # m
THIN = Material(shear_modulus=0.67e6, poisson=0.5, thickness=A)
LAYER = Layer.cell([[4, -2], [2, 4]], A)          # 20 sites, SNF grid 2 x 10


def _only_file(folder):
    files = sorted(folder.glob("kernel-*.npz"))
    assert len(files) == 1, files
    return files[0]


@pytest.fixture
def cached(tmp_path):
    """A cache folder holding the kernel of LAYER, and the kernel itself."""
    ref = FFTSubstrate(LAYER, THIN, radius=R, cache_dir=tmp_path).kernel
    return tmp_path, ref


def test_a_valid_file_is_a_hit(cached, monkeypatch):
    folder, ref = cached
    def no_build(sub):
        raise AssertionError("rebuilt although the cache holds the kernel")
    monkeypatch.setattr(fftsubstrate._Periodic, "build", staticmethod(no_build))
    assert np.array_equal(FFTSubstrate(LAYER, THIN, radius=R, cache_dir=folder).kernel,
                          ref)


@pytest.mark.parametrize("damage, reason", [
    (lambda data: data[: len(data) // 2], "unreadable"),          # truncated write
    (lambda data: data[:-40], "unreadable"),                      # lost its tail
    (lambda data: b"", "unreadable"),
])
def test_a_truncated_file_is_rebuilt_with_a_warning_naming_it(cached, damage, reason):
    folder, ref = cached
    path = _only_file(folder)
    path.write_bytes(damage(path.read_bytes()))
    with pytest.warns(RuntimeWarning, match=reason) as rec:
        sub = FFTSubstrate(LAYER, THIN, radius=R, cache_dir=folder)
    assert str(path) in str(rec[0].message)
    assert np.array_equal(sub.kernel, ref)
    assert isinstance(_cache._read(path, sub._cache_key(), ref.shape), np.ndarray)


def test_altered_values_fail_the_checksum(cached):
    # the right shape, dtype and key, 3 % off: exactly the silent case of issue 15
    folder, ref = cached
    path = _only_file(folder)
    with np.load(path) as z:
        parts = {k: z[k] for k in z.files}
    parts["kernel"] = parts["kernel"] * 1.03
    np.savez(path, **parts)
    with pytest.warns(RuntimeWarning, match="checksum") as rec:
        sub = FFTSubstrate(LAYER, THIN, radius=R, cache_dir=folder)
    assert str(path) in str(rec[0].message)
    assert np.array_equal(sub.kernel, ref)


def test_a_file_of_another_geometry_is_not_used(cached):
    folder, ref = cached
    path = _only_file(folder)
    other = Material(shear_modulus=0.67e6, poisson=0.4, thickness=A)
    sub = FFTSubstrate(LAYER, other, radius=R, cache_dir=folder)
    other_path = _cache.kernel_path(folder, sub._cache_key())
    os.replace(other_path, path)                     # other's (valid) file, our name
    with pytest.warns(RuntimeWarning, match="another geometry"):
        again = FFTSubstrate(LAYER, THIN, radius=R, cache_dir=folder)
    assert np.array_equal(again.kernel, ref)
    assert not np.array_equal(sub.kernel, ref)


def test_writes_are_fsynced_atomic_and_locked(tmp_path, monkeypatch):
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(_atomic.os, "fsync", lambda fd: (synced.append(fd), real_fsync(fd)))
    kernel = np.arange(6.0).reshape(3, 1, 2)
    path = _cache.save_kernel(tmp_path, "k" * 64, kernel)
    assert len(synced) >= 2                          # the file and its folder
    assert np.array_equal(_cache.load_kernel(tmp_path, "k" * 64, (3, 1, 2)), kernel)
    synced.clear()
    _cache.save_wisdom(tmp_path / "wisdom.json")
    assert len(synced) >= 2
    assert json.loads((tmp_path / "wisdom.json").read_text())["wisdom"]
    assert not list(tmp_path.glob(".*.tmp"))         # no temporary file left
    assert path.name.startswith("kernel-")


def test_the_cache_lock_is_exclusive(tmp_path):
    fcntl = pytest.importorskip("fcntl")             # POSIX only, like the lock
    target = tmp_path / "wisdom.json"
    with _cache.locked(target):
        fd = os.open(f"{target}.lock", os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
    fd = os.open(f"{target}.lock", os.O_RDWR)      # released after the block
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    finally:
        os.close(fd)


# ------------------------------------------------------------------ wisdom
def test_exported_wisdom_decides_the_layout_over_process_and_file(tmp_path, monkeypatch):
    monkeypatch.setattr(_cache, "LAYOUT_CHOICES", {})
    layer = Layer.cell((12, 10), A)
    first = FFTSubstrate(layer, THIN, radius=R)
    stored = first.wisdom
    assert stored["wisdom"] and stored["layouts"] == {first._layout_key(): first.layout}
    other = "split" if first.layout == "direct" else "direct"
    # the process and a wisdom file now both say the other layout ...
    _cache.LAYOUT_CHOICES[first._layout_key()] = other
    wfile = tmp_path / "w.json"
    wfile.write_text(json.dumps({"wisdom": stored["wisdom"],
                                 "layouts": {first._layout_key(): other}}))
    before = wfile.read_bytes()
    assert FFTSubstrate(layer, THIN, radius=R, wisdom_file=wfile).layout == other
    # ... but the exported wisdom wins, and the file is neither read nor written
    resumed = FFTSubstrate(layer, THIN, radius=R, wisdom_file=wfile, wisdom=stored)
    assert resumed.layout == first.layout
    assert wfile.read_bytes() == before
    assert export_wisdom()["layouts"] == stored["layouts"]
    f = np.random.default_rng(0).standard_normal((layer.n_sites, 2))
    assert np.array_equal(resumed.displacement(f), first.displacement(f))


@pytest.mark.parametrize("bad", [{"layouts": {}}, {"wisdom": ["x"], "layouts": {"k": "diag"}},
                                 ["wisdom"], "wisdom"])
def test_bad_wisdom_raises(bad):
    with pytest.raises(ValueError, match="wisdom"):
        FFTSubstrate(LAYER, THIN, radius=R, wisdom=bad)


def test_a_resume_plans_with_the_wisdom_of_its_checkpoint(tmp_path, monkeypatch):
    # an fft run stores the wisdom it planned with in its checkpoints; the resume
    # installs exactly that before planning, whatever the cache's wisdom file holds
    from fftpillar import config
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    case = tmp_path / "tiny.toml"
    case.write_text(TINY + '[substrate]\nmode = "fft"\n')
    full, out = tmp_path / "full", tmp_path / "out"
    assert cli.main(["run", str(case), "-o", str(full), "-q"]) == 0
    assert cli.main(["run", str(case), "-o", str(out), "-q", "--max-increments", "4"]) == 0
    stored = fio.read_checkpoint(out).meta["fftw_wisdom"]
    assert stored["wisdom"] and set(stored) == {"wisdom", "layouts"}
    config.wisdom_path().write_text("{not json")     # the cache was replaced
    seen = []
    real = fftsubstrate.import_wisdom
    monkeypatch.setattr(fftsubstrate, "import_wisdom",
                        lambda data: (seen.append(data), real(data)))
    # the resume plans with the checkpoint's wisdom from its first build: the
    # damaged cache file is not read at all (no warning about it)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cli.main(["run", "--resume", str(out), "-q"]) == 0
    assert not [w for w in caught if "wisdom_file" in str(w.message)]
    assert seen and all(data == stored for data in seen)
    assert (out / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()
