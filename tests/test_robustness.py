"""Robustness (issue 7): bad input, failing solvers, oversized, interrupted and
repeated runs, and a seeded fuzz over the valid parameter space.

Sections: validation at construction; the travel check; memory estimates and
refusals; non-finite and non-converged increments through the CLI (every output,
on_fail policy, resume after a stop); interrupted runs (a real SIGINT, truncated
checkpoints); determinism across runs and thread counts; fuzz.
"""

import math
import os
import signal
import subprocess
import sys
import time
import tracemalloc
import warnings

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import cli, config, contact, greens, lattice, resources, sliding
from fftpillar import io as fio
from fftpillar.fftsubstrate import FFTSubstrate
from fftpillar.lattice import Interface, Layer, TravelWarning, check_travel, travel_exit
from fftpillar.model import Model
from fftpillar.substrate import DenseSubstrate, Material

A, R, HP = 20e-6, 5e-6, 16e-6  # m
NAN, INF = math.nan, math.inf
# A synthetic quartic table (NOT the paper's fits, which are not public): two rows
# [h_c_mm, p1, p2, p3, p4] with one positive lobe on 0 < delta < ~2-3 mm.
SYNTHETIC_TABLE = np.array([[1.0, 0.0, 0.02, -0.12, 0.15],
                            [4.0, 0.0, 0.03, -0.15, 0.20]])

TINY = """\
[geometry]
kind = "open"
spacing = 20e-6
radius = 5e-6
height = 16e-6
theta_deg = 5.0
lam = 1.006
top_shape = [3, 3]
bottom_shape = [6, 6]
offset = [6e-6, 4e-6]
[material]
shear_modulus = 0.67e6
poisson = 0.5
[contact]
law = "beam"
h_c = 8e-6
[drive]
travel = 4e-6
step = 0.5e-6
[output]
snapshot_every = 2
checkpoint_every = 3
"""


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(resources.MEMORY_ENV, raising=False)


def run(*argv):
    return cli.main([str(a) for a in argv])


def _open(**kw):
    args = dict(radius=R, height=HP)
    args.update(kw)
    return Interface.open((2, 2), (4, 4), A, **args)


# ------------------------------------------------------------------ validation
# (callable, parameter named in the message, value quoted in the message)
INVALID = [
    (lambda: Material(shear_modulus=0.0), "shear_modulus", "0.0"),
    (lambda: Material(shear_modulus=-1.0), "shear_modulus", "-1.0"),
    (lambda: Material(shear_modulus=NAN), "shear_modulus", "nan"),
    (lambda: Material(poisson=0.6), "poisson", "0.6"),
    (lambda: Material(poisson=-1.0), "poisson", "-1.0"),
    (lambda: Material(thickness=0.0), "thickness", "0.0"),
    (lambda: Material(thickness=NAN), "thickness", "nan"),
    (lambda: Material(thickness=-INF), "thickness", "-inf"),
    (lambda: _open(radius=10e-6), "radius", "1e-05"),            # R = a/2
    (lambda: _open(radius=9.5e-6, lam=0.9), "radius", "9.5e-06"),  # R > a_top/2
    (lambda: _open(radius=-1e-6), "radius", "-1e-06"),
    (lambda: _open(radius=NAN), "radius", "nan"),
    (lambda: _open(height=0.0), "height", "0.0"),
    (lambda: _open(height=INF), "height", "inf"),
    (lambda: Interface.open((2, 2), (4, 4), 0.0, radius=R, height=HP), "spacing", "0"),
    (lambda: Interface.open((2, 2), (4, 4), NAN, radius=R, height=HP), "spacing", "nan"),
    (lambda: _open(theta=NAN), "theta", "nan"),
    (lambda: _open(lam=INF), "lam", "inf"),
    (lambda: _open(lam=0.0), "lam", "0"),
    (lambda: _open(offset=(NAN, 0.0)), "offset", "nan"),
    (lambda: _open(offset=(1e-6, 2e-6, 3e-6)), "offset", "3e-06"),
    (lambda: _open(direction=(INF, 1.0)), "direction", "inf"),
    (lambda: _open(direction=(0.0, 0.0)), "direction", "(0.0, 0.0)"),
    (lambda: Interface.open((0, 2), (4, 4), A, radius=R, height=HP), "shape", "(0, 2)"),
    (lambda: _open(top_mask=np.zeros((2, 2), bool)), "mask", "no site"),
    (lambda: Interface.periodic(A, radius=R, height=HP, offset=(INF, 0.0)), "offset", "inf"),
    (lambda: Interface.periodic(A, radius=NAN, height=HP), "radius", "nan"),
    (lambda: greens.cerruti([[NAN, 1e-6]], 1e6, 0.5), "r", "non-finite"),
    (lambda: greens.cerruti([[1e-6, 1e-6]], -1e6, 0.5), "shear_modulus", "-1000000"),
    (lambda: greens.cerruti([[1e-6, 1e-6]], 1e6, 0.7), "poisson", "0.7"),
    (lambda: greens.punch_self_compliance(NAN, 1e6, 0.5), "radius", "nan"),
    (lambda: greens.punch_self_compliance(R, 0.0, 0.5), "shear_modulus", "0.0"),
    (lambda: greens.punch_self_compliance(R, 1e6, -1.0), "poisson", "-1.0"),
    (lambda: DenseSubstrate(Layer.patch((2, 2), A), Material(), radius=NAN), "radius", "nan"),
    (lambda: DenseSubstrate(Layer.patch((2, 2), A), Material(), radius=12e-6), "radius",
     "1.2e-05"),
    (lambda: DenseSubstrate(None, Material(), radius=R), "layer", "NoneType"),
    (lambda: DenseSubstrate(Layer.patch((2, 2), A), "pdms", radius=R), "material", "str"),
    (lambda: contact.BeamLaw(h_c=NAN), "h_c", "nan"),
    (lambda: contact.BeamLaw(h_c=0.0), "h_c", "0.0"),
    (lambda: contact.BeamLaw(h_c=1e-6, mu=NAN), "mu", "nan"),
    (lambda: contact.BeamLaw(h_c=1e-6, lever_arm=INF), "lever_arm", "inf"),
    (lambda: contact.check_law(contact.BeamLaw(h_c=17e-6),
                               contact.Pillars(R, HP, 1e6, 0.5)), "h_c", "1.7e-05"),
    (lambda: contact.QuarticLaw(h_c=1e-5, table=SYNTHETIC_TABLE[::-1]), "table",
     "[4.0, 1.0]"),
    (lambda: contact.QuarticLaw(h_c=1e-5, table=SYNTHETIC_TABLE[[0, 0]]), "table",
     "[1.0, 1.0]"),
    (lambda: contact.QuarticLaw(h_c=1e-5, table=[[3.0, NAN, 0, -1, 2]]), "table",
     "non-finite"),
    (lambda: contact.QuarticLaw(h_c=1e-5, table=np.ones((2, 4))), "table", "(2, 4)"),
    (lambda: contact.QuarticLaw(h_c=1e-5, table=np.ones(5)), "table", "(5,)"),
    (lambda: contact.QuarticLaw(h_c=1e-5, table=[[1, 2, 3, 4, 5], [1, 2]]), "table",
     "[1, 2]"),
    (lambda: contact.QuarticLaw(h_c=1e-4, table=SYNTHETIC_TABLE), "h_c", "0.0001"),
    (lambda: contact.QuarticLaw(h_c=5e-6, table=SYNTHETIC_TABLE, alpha=NAN), "alpha",
     "nan"),
    (lambda: sliding.Drive(travel=NAN), "travel", "nan"),
    (lambda: sliding.Drive(travel=1e-6, step=INF), "step", "inf"),
    (lambda: sliding.Drive(travel=1e-6, start=-INF), "start", "-inf"),
    (lambda: sliding.Relaxation(ftol=NAN), "ftol", "nan"),
    (lambda: sliding.Relaxation(on_fail="retry"), "on_fail", "retry"),
]


@pytest.mark.parametrize("build, name, value", INVALID,
                         ids=[f"{i}-{n}" for i, (_, n, _) in enumerate(INVALID)])
def test_invalid_parameters_raise_valueerror_naming_parameter_and_value(build, name, value):
    with pytest.raises(ValueError) as info:
        build()
    msg = str(info.value)
    assert msg.startswith(f"{name}:") or f"{name}:" in msg.split(";")[0], msg
    assert value in msg, msg
    assert "expected" in msg, msg  # ... and what was expected


def test_supercell_beyond_the_size_limit_names_the_limit_and_the_best_cell():
    with pytest.raises(ValueError) as info:
        lattice.find_supercell(0.1, 1.0061234, max_sites=100, tol=1e-9)
    msg = str(info.value)
    for part in ("max_sites=100", "tol=1e-09", "best within max_sites", "strain=",
                 "increase max_sites or tol"):
        assert part in msg, msg
    with pytest.raises(ValueError, match="max_sites"):
        Interface.periodic(A, radius=R, height=HP, theta=0.1, lam=1.0061234,
                           max_sites=100, tol=1e-9)


def test_run_file_with_a_nan_is_refused_before_any_work(tmp_path, capsys):
    p = tmp_path / "nan.toml"
    p.write_text(TINY.replace("offset = [6e-6, 4e-6]", "offset = [nan, 4e-6]"))
    assert run("run", p, "-o", tmp_path / "out", "-q") == 1
    err = capsys.readouterr().err.strip()
    assert "[geometry] offset" in err and "nan" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out" / "curve.csv").exists()


# ------------------------------------------------------------------ travel check
def test_check_travel_warns_with_the_first_increment_and_pillar():
    iface = Interface.open((3, 3), (6, 6), A, radius=R, height=HP,
                           theta=math.radians(5), lam=1.006, offset=(6e-6, 4e-6))
    ys = sliding.Drive(travel=100e-6, step=0.5e-6).values(A)
    with pytest.warns(TravelWarning, match=r"top pillar 8 .* at increment 89 "
                                           r"\(drive Y = 4\.45e-05 m"):
        assert check_travel(iface, ys) == (89, 8)
    # independently: at increment 88 every top pillar's nearest bottom lattice
    # point is a site, at 89 pillar 8's is not
    for k, inside in ((88, True), (89, False)):
        x = iface.top.positions + ys[k] * iface.direction
        m = np.rint(iface.bottom.to_lattice(x)).astype(int)
        assert (iface.bottom.site_index(m) >= 0).all() == inside
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_travel(iface, ys[:89]) is None          # a shorter slide is fine


def test_check_travel_at_the_start_and_periodic():
    off = Interface.open((3, 3), (3, 3), A, radius=R, height=HP, offset=(3 * A, 0.0))
    with pytest.warns(TravelWarning, match="already at the start, increment 0"):
        assert check_travel(off, [0.0, 1e-6])[0] == 0
    per = Interface.periodic(A, radius=R, height=HP, repeat=2)
    assert travel_exit(per, np.linspace(0, 1e-3, 5)) is None


def test_travel_exit_box_and_masked_paths_agree(monkeypatch):
    """The analytic interval path (rectangular bottom) equals the per-drive search."""
    rng = np.random.default_rng(7)
    cases = []
    for _ in range(40):
        theta = rng.uniform(-math.pi, math.pi)
        lam = rng.uniform(0.9, 1.1)
        iface = Interface.open(tuple(rng.integers(1, 5, 2)), tuple(rng.integers(3, 8, 2)),
                               A, radius=R, height=HP, theta=theta, lam=lam,
                               offset=tuple(rng.uniform(-2 * A, 2 * A, 2)),
                               direction=tuple(rng.standard_normal(2)))
        ys = sliding.Drive(travel=rng.uniform(0, 200e-6), step=1e-6,
                           start=rng.uniform(-50e-6, 50e-6)).values(A)
        cases.append((iface, ys, travel_exit(iface, ys)))
    monkeypatch.setattr(lattice, "_footprint_box", lambda bottom: None)
    for iface, ys, fast in cases:
        assert travel_exit(iface, ys) == fast
    assert any(c[2] is None for c in cases) and any(c[2] is not None for c in cases)


def test_open_examples_do_not_warn():
    for name in config.example_names():
        spec = config.load(config.example_path(name))
        if spec.geometry.kind != "open":
            continue
        iface = spec.interface()
        assert travel_exit(iface, spec.drive.values(iface.bottom.spacing)) is None, name


def test_cli_warns_about_travel_and_records_it(tmp_path, capsys):
    p = tmp_path / "far.toml"
    p.write_text(TINY.replace("travel = 4e-6", "travel = 60e-6").replace(
        "step = 0.5e-6", "step = 20e-6"))
    assert run("run", p, "-o", tmp_path / "out") == 0
    err = capsys.readouterr().err
    assert "warning: travel: top pillar 2 " in err and "at increment 3" in err
    s = fio.read_summary(tmp_path / "out")
    assert len(s["warnings"]) == 1 and "at increment 3" in s["warnings"][0]


# ------------------------------------------------------------------ memory
def test_available_memory_reads_meminfo_and_the_override(tmp_path, monkeypatch):
    info = tmp_path / "meminfo"
    info.write_text("MemTotal:       32000000 kB\nMemAvailable:    1000000 kB\n")
    assert resources.available_memory(meminfo=str(info)) == 1000000 * 1024
    assert resources.available_memory(meminfo=str(tmp_path / "none")) is None
    monkeypatch.setenv(resources.MEMORY_ENV, "1.5G")
    assert resources.available_memory() == int(1.5 * 1024**3)
    monkeypatch.setenv(resources.MEMORY_ENV, "off")
    assert resources.available_memory() is None
    monkeypatch.setenv(resources.MEMORY_ENV, "lots")
    with pytest.raises(ValueError, match=resources.MEMORY_ENV):
        resources.available_memory()


def test_dense_refuses_before_allocating(monkeypatch):
    layer = Layer.patch((40, 40), A)                  # 1600 sites: 2 x 82 MB
    need = resources.dense_substrate_bytes(layer.n_sites)
    monkeypatch.setenv(resources.MEMORY_ENV, str(need - 1))

    def no_alloc(*a, **k):
        raise AssertionError("allocated before the memory check")
    monkeypatch.setattr(fp.substrate, "dense_compliance_matrix", no_alloc)
    with pytest.raises(resources.MemoryLimitError) as info:
        DenseSubstrate(layer, Material(), radius=R)
    msg = str(info.value)
    assert "1600 sites" in msg and resources.format_bytes(need) in msg
    assert "mode='fft'" in msg and resources.MEMORY_ENV in msg
    assert isinstance(info.value, MemoryError) and isinstance(info.value, ValueError)


def test_fft_refuses_before_allocating(monkeypatch):
    layer = Layer.patch((64, 64), A)
    need = resources.fft_substrate_bytes((128, 128))
    monkeypatch.setenv(resources.MEMORY_ENV, str(need - 1))
    monkeypatch.setattr(fp.fftsubstrate.pyfftw, "empty_aligned",
                        lambda *a, **k: pytest.fail("allocated before the memory check"))
    with pytest.raises(resources.MemoryLimitError, match="128 x 128 grid.*smaller patch"):
        FFTSubstrate(layer, Material(), radius=R)


def test_dense_eigen_decomposition_is_checked_when_made(monkeypatch):
    sub = DenseSubstrate(Layer.patch((3, 3), A), Material(), radius=R)
    monkeypatch.setenv(resources.MEMORY_ENV, "1K")
    with pytest.raises(resources.MemoryLimitError, match="precondition = 'none'"):
        sub.precondition(np.zeros((9, 2)), 1.0)


@pytest.mark.parametrize("mode", ["dense", "fft"])
def test_estimates_bound_the_measured_peak(mode):
    """tracemalloc sees numpy and pyFFTW buffers: the estimate is an upper bound,
    and not a wild one (within 4x for the dense matrix, whose size dominates)."""
    layer = Layer.patch((24, 24), A)
    tracemalloc.start()
    try:
        if mode == "dense":
            sub = DenseSubstrate(layer, Material(), radius=R)
            sub.precondition(np.zeros((layer.n_sites, 2)), 1.0)
            need = (resources.dense_substrate_bytes(layer.n_sites)
                    + resources.dense_eigen_bytes(layer.n_sites))
        else:
            sub = FFTSubstrate(layer, Material(), radius=R)
            sub.precondition(np.zeros((layer.n_sites, 2)), 1.0)
            need = resources.fft_substrate_bytes(sub.fft_shape)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= need
    if mode == "dense":
        assert need <= 4 * peak


def test_run_memory_is_checked_before_building(tmp_path, capsys, monkeypatch):
    p = tmp_path / "big.toml"
    p.write_text(TINY)
    spec = config.load(p)
    total = spec.memory_estimate()["total"]
    monkeypatch.setenv(resources.MEMORY_ENV, str(total - 1))
    original = fp.model.make_substrate
    monkeypatch.setattr(fp.model, "make_substrate",
                        lambda *a, **k: pytest.fail("built before the memory check"))
    assert run("run", p, "-o", tmp_path / "out", "-q") == 1
    err = capsys.readouterr().err.strip()
    assert "memory: this run (dense mode, 9 + 36 sites)" in err and "mode = 'fft'" in err
    assert len(err.splitlines()) == 1
    monkeypatch.setenv(resources.MEMORY_ENV, str(total))
    monkeypatch.setattr(fp.model, "make_substrate", original)
    assert run("run", p, "-o", tmp_path / "out2", "-q") == 0
    s = fio.read_summary(tmp_path / "out2")
    assert s["memory_estimate_bytes"]["total"] == total
