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
from fftpillar import (cli, commands, config, contact, greens, lattice, resources,
                       sliding, sweep)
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

from cases import TINY
from intercept import Intercepted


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
    (lambda: sliding.Drive(travel=3.0, step=1e-9), "travel, step", "3e+09 increments"),
    (lambda: sliding.Drive(travel=3e3).values(A), "travel, step", "1.5e+10 increments"),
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


@pytest.mark.filterwarnings("ignore::fftpillar.lattice.AngleWarning")  # angles drawn in radians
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
    # the travel warning once (the step of a also draws the coarse-step advice)
    travel = [w for w in s["warnings"] if w.startswith("travel:")]
    assert len(travel) == 1 and "at increment 3" in travel[0]
    assert any("above a/5" in w for w in s["warnings"])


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


def test_concurrent_runs_fit_the_largest_together():
    cr = resources.concurrent_runs
    assert cr([5, 1, 3], 2, None) == 2                  # checks off
    assert cr([5, 1, 3], 2, 8) == 2                     # 5 + 3 fit
    assert cr([5, 1, 3], 2, 7) == 1                     # 5 + 3 do not; 5 alone does
    assert cr([5, 1, 3], 3, 9) == 3
    assert cr([5, 1, 3], 2, 4) == 0                     # the largest alone does not
    assert cr([], 2, 1) == 2


SWEEP2 = """\
base = "tiny.toml"
workers = 2
[sweep]
h_c = [6e-6, 8e-6]
[drive]
travel = 1e-6
"""


def test_local_sweep_runs_no_more_cases_at_once_than_fit(tmp_path, capsys, monkeypatch):
    # Each worker checks only its own case; the sweep must not start two cases whose
    # estimates together exceed the available memory (issue 7's overcommit gap).
    (tmp_path / "tiny.toml").write_text(TINY)
    sw = tmp_path / "sweep.toml"
    sw.write_text(SWEEP2)
    one = config.load(tmp_path / "tiny.toml").memory_estimate()["total"]
    seen = {}

    def fake_map(texts, base_dir, workers):
        seen["workers"] = workers
        return (sweep.run_case(t, base_dir) for t in texts)
    monkeypatch.setattr(commands, "_map_local", fake_map)
    monkeypatch.setenv(resources.MEMORY_ENV, str(int(1.5 * one)))
    assert run("sweep", sw, "-o", tmp_path / "a") == 0
    assert seen["workers"] == 1
    assert "running 1 at a time" in capsys.readouterr().err
    monkeypatch.setenv(resources.MEMORY_ENV, str(3 * one))
    assert run("sweep", sw, "-o", tmp_path / "b", "-q") == 0
    assert seen["workers"] == 2
    monkeypatch.setenv(resources.MEMORY_ENV, str(one // 2))
    assert run("sweep", sw, "-o", tmp_path / "c", "-q") == 1
    assert "memory: the largest sweep case needs" in capsys.readouterr().err


# ----------------------------------------------------- failing increments (CLI)
STOP = TINY + '[relaxation]\non_fail = "stop"\n'


def _inject(monkeypatch, at, *, kind):
    """Make the relaxation of the ``at``-th solver call of a session fail.

    ``kind="nan"``: the residual of node N_top + 3 (bottom pillar 3) turns NaN
    from iteration 5 on; ``kind="slow"``: the solver gets ``max_iter=2``;
    ``kind="range"``: the (finite) result is flagged out of the pair search's range,
    as :func:`fftpillar.relax` does when a pillar leaves it (tests/test_sliding.py).
    """
    real = sliding.SOLVERS["fire"]
    calls = {"n": 0}

    def solver(force_fn, x0, **kw):
        calls["n"] += 1
        if calls["n"] - 1 != at:
            return real(force_fn, x0, **kw)
        if kind == "slow":
            kw["max_iter"] = 2
            return real(force_fn, x0, **kw)
        if kind == "range":
            res = real(force_fn, x0, **kw)
            return type(res)(res.x, res.force, res.residual, res.iterations, False,
                             "state out of range at iteration 7: pair search: ...",
                             out_of_range=True)
        seen = {"n": 0}

        def bad(x):
            F = force_fn(x)
            seen["n"] += 1
            if seen["n"] > 5:
                F = F.copy()
                F[9 + 3] = np.nan
            return F
        return real(bad, x0, **kw)
    monkeypatch.setitem(sliding.SOLVERS, "fire", Intercepted(real, solver))


@pytest.fixture
def stop_case(tmp_path):
    p = tmp_path / "stop.toml"
    p.write_text(STOP)
    return p


def test_non_finite_residual_stops_and_every_output_names_increment_iteration_node(
        stop_case, tmp_path, capsys, monkeypatch):
    p = tmp_path / "continue.toml"
    p.write_text(TINY)           # on_fail = "continue": a non-finite residual stops anyway
    _inject(monkeypatch, 4, kind="nan")
    out = tmp_path / "out"
    assert run("run", p, "-o", out) == 3
    cap = capsys.readouterr()
    what = "increment 4 (Y=2e-06 m): non-finite residual at iteration 5, node 12 = " \
           "bottom pillar 3"
    assert what in cap.out and "a non-finite residual always stops" in cap.out
    assert "warning: increment 4 (Y=2e-06 m) did not converge: non-finite residual at " \
           "iteration 5, node 12" in cap.err
    s = fio.read_summary(out)
    assert s["status"] == "stopped" and s["failed_increment"] == 4
    assert what in s["message"] and s["not_converged_increments"] == [4]
    c = fio.read_curve(out / "curve.csv")
    assert c["index"].tolist() == [0, 1, 2, 3, 4]
    assert math.isnan(c["residual"][4]) and not c["converged"][4]
    assert np.isfinite(c["residual"][:4]).all() and c["converged"][:4].all()
    assert "node 12" in fio.read_fields(out)["messages"][4]
    ck = fio.read_checkpoint(out)                     # the failed state is not saved
    assert ck.index == 3 and ck.curve["index"].tolist() == [0, 1, 2, 3]
    assert ck.meta["stopped_at"] == 4 and np.isfinite(ck.u).all()


def test_out_of_range_stop_is_recorded_and_never_checkpointed(tmp_path, capsys,
                                                              monkeypatch):
    # Issue 16: islide stops on an out-of-range state (whatever on_fail says); the
    # CLI used to miss it (failed_increment None, the state checkpointed at 4 as if
    # it were an equilibrium, a resume going on at 5).
    p, full, out = tmp_path / "continue.toml", tmp_path / "full", tmp_path / "out"
    p.write_text(TINY)           # on_fail = "continue"
    assert run("run", p, "-o", full, "-q") == 0
    _inject(monkeypatch, 4, kind="range")
    assert run("run", p, "-o", out) == 3
    cap = capsys.readouterr()
    assert "increment 4 (Y=2e-06 m): state out of range at iteration 7" in cap.out
    assert "left the pair search's range" in cap.out
    s = fio.read_summary(out)
    assert s["status"] == "stopped" and s["failed_increment"] == 4
    assert "state out of range" in s["message"]
    assert fio.read_curve(out / "curve.csv")["index"].tolist() == [0, 1, 2, 3, 4]
    ck = fio.read_checkpoint(out)                     # the failed state is not saved
    assert ck.index == 3 and ck.meta["stopped_at"] == 4
    assert ck.curve["index"].tolist() == [0, 1, 2, 3]
    monkeypatch.setitem(sliding.SOLVERS, "fire", sliding.SOLVERS["fire"].__wrapped__)
    assert run("run", "--resume", out, "-q") == 0     # retries increment 4
    assert (out / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()


def test_on_fail_continue_marks_the_increment_everywhere_and_goes_on(
        tmp_path, capsys, monkeypatch):
    p = tmp_path / "continue.toml"
    p.write_text(TINY)
    _inject(monkeypatch, 4, kind="slow")
    out = tmp_path / "out"
    assert run("run", p, "-o", out) == 0
    cap = capsys.readouterr()
    assert "warning: increment 4 (Y=2e-06 m) did not converge: not converged after 2 " \
           "iterations" in cap.err
    assert "1 not converged" in cap.out
    c = fio.read_curve(out / "curve.csv")
    assert c["index"].tolist() == list(range(9))
    assert c["converged"].tolist() == [True] * 4 + [False] + [True] * 4
    assert c["iterations"][4] == 2 and np.isfinite(c["residual"]).all()
    s = fio.read_summary(out)
    assert s["status"] == "complete" and s["n_not_converged"] == 1
    assert s["not_converged_increments"] == [4] and s["failed_increment"] is None


@pytest.mark.parametrize("at", [0, 4])
def test_resume_after_on_fail_stop_restarts_at_the_failed_increment(
        stop_case, tmp_path, capsys, monkeypatch, at):
    full, out = tmp_path / "full", tmp_path / "out"
    assert run("run", stop_case, "-o", full, "-q") == 0
    _inject(monkeypatch, at, kind="slow")
    assert run("run", stop_case, "-o", out) == 3
    cap = capsys.readouterr()
    assert f"restarts at increment {at}" in cap.out
    s = fio.read_summary(out)
    assert s["status"] == "stopped" and s["failed_increment"] == at
    assert f"increment {at} (Y=" in s["message"] and "on_fail = 'stop'" in s["message"]
    assert fio.read_curve(out / "curve.csv")["index"].tolist() == list(range(at + 1))
    ck = fio.read_checkpoint(out)
    assert ck.index == at - 1 and ck.meta["stopped_at"] == at  # -1: the rest state
    monkeypatch.setitem(sliding.SOLVERS, "fire", sliding.SOLVERS["fire"].__wrapped__)
    # unchanged: the failed increment is retried from the last equilibrium; here the
    # failure was injected, so the retry converges and the run equals the full one
    assert run("run", "--resume", out) == 0
    assert f"stopped at increment {at}; retrying it unchanged" in capsys.readouterr().err
    assert (out / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()
    assert fio.read_summary(out)["status"] == "complete"


def test_stopped_run_resumes_with_changed_relaxation_only(stop_case, tmp_path, capsys,
                                                          monkeypatch):
    out = tmp_path / "out"
    _inject(monkeypatch, 4, kind="slow")
    assert run("run", stop_case, "-o", out, "-q") == 3
    monkeypatch.setitem(sliding.SOLVERS, "fire", sliding.SOLVERS["fire"].__wrapped__)
    physics = tmp_path / "physics.toml"
    physics.write_text(STOP.replace("h_c = 8e-6", "h_c = 7e-6"))
    assert run("run", physics, "--resume", out, "-q") == 1
    assert "refusing to resume" in capsys.readouterr().err
    relax = tmp_path / "relax.toml"
    relax.write_text(STOP + "max_iter = 50000\n")
    assert run("run", relax, "--resume", out) == 0
    assert "[relaxation] changed" in capsys.readouterr().err
    s = fio.read_summary(out)
    assert s["status"] == "complete" and s["relaxation_changed_at"] == [4]
    assert (out / "run.toml").read_text() == relax.read_text()
    # a run that did not stop on a failure may not change [relaxation]
    done = tmp_path / "done"
    assert run("run", stop_case, "-o", done, "-q", "--max-increments", "3") == 0
    assert run("run", relax, "--resume", done, "-q") == 1
    assert "only [relaxation] may change" in capsys.readouterr().err


# ------------------------------------------------------------- interrupted runs
def test_real_sigint_finishes_the_increment_and_leaves_a_resumable_checkpoint(tmp_path):
    """A real process, one SIGINT: exit 130, a checkpoint at the last recorded
    increment, and a resume that continues exactly like an uninterrupted run."""
    p = tmp_path / "long.toml"
    p.write_text(TINY.replace("travel = 4e-6", "travel = 200e-6").replace(
        "checkpoint_every = 3", "checkpoint_every = 50"))
    out = tmp_path / "out"
    env = dict(os.environ, **{config.CACHE_ENV: str(tmp_path / "cache")})
    proc = subprocess.Popen([sys.executable, "-m", "fftpillar", "run", str(p), "-o",
                             str(out)], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, env=env)
    try:
        deadline = time.monotonic() + 60
        for line in proc.stderr:                       # lines mode: every 20 increments
            if line.startswith("increment 20/") or time.monotonic() > deadline:
                break
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 128 + signal.SIGINT, stdout
    assert "resume with: fftpillar run --resume" in stdout
    s = fio.read_summary(out)
    assert s["status"] == "incomplete" and "SIGINT" in s["message"]
    c = fio.read_curve(out / "curve.csv")
    k = int(c["index"][-1])
    assert 20 <= k < 400 and c["index"].tolist() == list(range(k + 1))
    assert fio.read_checkpoint(out).index == k        # the last increment is saved
    ref = tmp_path / "ref"
    assert run("run", p, "-o", ref, "-q", "--max-increments", k + 3) == 0
    assert run("run", "--resume", out, "-q", "--max-increments", 2) == 0
    assert (out / "curve.csv").read_bytes() == (ref / "curve.csv").read_bytes()


def test_truncated_checkpoint_falls_back_to_the_previous_one(tmp_path, capsys):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    full, out = tmp_path / "full", tmp_path / "out"
    assert run("run", p, "-o", full, "-q") == 0
    assert run("run", p, "-o", out, "-q", "--max-increments", "8") == 0
    assert fio.read_checkpoint(out).index == 7
    prev = fio._load_checkpoint(out / fio.CHECKPOINT_PREV).index
    assert prev == 6                                  # checkpoint_every = 3
    data = (out / fio.CHECKPOINT).read_bytes()
    (out / fio.CHECKPOINT).write_bytes(data[: len(data) // 2])  # cut mid-write
    capsys.readouterr()
    assert run("run", "--resume", out) == 0
    err = capsys.readouterr().err
    assert "warning: checkpoint.npz:" in err and "resumed from checkpoint.prev.npz" in err
    assert fio.read_summary(out)["resumed_from"] == prev
    assert (out / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()


# ------------------------------------------------------------------ determinism
# 144 top over 324 bottom pillars: big enough that threaded LAPACK and FFTW's
# measured plans would change the last bits (they did, before the fixes), small
# enough for a few runs per test.
DET = TINY.replace("top_shape = [3, 3]", "top_shape = [12, 12]").replace(
    "bottom_shape = [6, 6]", "bottom_shape = [18, 18]").replace(
    "offset = [6e-6, 4e-6]\n", "").replace("travel = 4e-6", "travel = 1.5e-6")
DET_PERIODIC = DET.replace('kind = "open"', 'kind = "periodic"').replace(
    "top_shape = [12, 12]\nbottom_shape = [18, 18]\n", "max_sites = 3000\ntol = 1e-3\n"
).replace("poisson = 0.5\n", "poisson = 0.5\nthickness = 1e-3\n")


def _with_threads(text, mode, threads, planner=None):
    if mode == "dense":
        return text
    extra = "" if planner is None else f', planner_effort = "{planner}"'
    return text + f'[substrate]\nmode = "fft"\noptions = {{threads = {threads}{extra}}}\n'


def _agree_to_solver_tolerance(a, b):
    """Curves of one run file whose FFTW plans differ (threads 1 vs 2 under
    FFTW_MEASURE): the transforms differ by rounding (~1e-16 relative), and each run
    stops within ftol of its own equilibrium, so stresses agree to the solver's
    tolerance; 1e-6 of the largest stress is that bound with a margin of ~100 over
    the ~1e-8 seen when rounding changes the last iteration (measured: 1e-15)."""
    ca, cb = fio.read_curve(a), fio.read_curve(b)
    for key in ("shear_stress", "normal_stress"):
        scale = np.abs(ca[key]).max()
        np.testing.assert_allclose(cb[key], ca[key], rtol=0, atol=1e-6 * scale)
    np.testing.assert_array_equal(cb["n_contacts"], ca["n_contacts"])


@pytest.mark.parametrize("mode", ["dense", "fft"])
def test_same_run_file_gives_bit_identical_csv_across_runs(tmp_path, mode):
    """Runs 1 and 2 with BLAS (and FFTW) on one thread, run 3 on two threads.  FFTW's
    in-memory wisdom is forgotten before each run, as in a new process: under the
    default FFTW_MEASURE the plans come back from the cache's wisdom file, so runs 1
    and 2 are byte-identical; dense runs are byte-identical on two threads as well,
    FFT runs on two threads (other plans) agree to the solver tolerance."""
    import pyfftw
    outs = []
    for k, threads in enumerate((1, 1, 2)):
        p = tmp_path / f"det{k}.toml"
        p.write_text(_with_threads(DET, mode, threads))
        pyfftw.forget_wisdom()
        with resources.blas_threads(threads):
            assert run("run", p, "-o", tmp_path / f"out{k}", "-q") == 0
        outs.append((tmp_path / f"out{k}" / "curve.csv").read_bytes())
    c = fio.read_curve(tmp_path / "out0" / "curve.csv")
    assert c["converged"].all() and (c["n_contacts"] > 0).all()
    assert outs[0] == outs[1]
    if mode == "dense":
        assert outs[2] == outs[0]
    else:
        assert config.wisdom_path().exists()
        _agree_to_solver_tolerance(tmp_path / "out0" / "curve.csv",
                                   tmp_path / "out2" / "curve.csv")


def test_fftw_estimate_is_bit_identical_across_thread_counts(tmp_path):
    """FFTW_ESTIMATE plans depend on the grid alone: threads 1 and 2 give the same
    bytes, with the wisdom forgotten before each run."""
    import pyfftw
    outs = []
    for threads in (1, 2):
        p = tmp_path / f"est{threads}.toml"
        p.write_text(_with_threads(DET, "fft", threads, planner="FFTW_ESTIMATE"))
        pyfftw.forget_wisdom()
        with resources.blas_threads(threads):
            assert run("run", p, "-o", tmp_path / f"est{threads}", "-q") == 0
        outs.append((tmp_path / f"est{threads}" / "curve.csv").read_bytes())
    assert outs[0] == outs[1]


@pytest.mark.slow
def test_bit_identical_in_separate_processes_with_blas_and_fftw_threads(tmp_path):
    """Separate processes sharing one cache folder (FFTW wisdom), OPENBLAS_NUM_THREADS
    and FFTW threads 1 and 2, twice each; dense, open FFT and periodic FFT.  Same
    thread count: byte-identical.  Other thread count: byte-identical for dense, to
    the solver tolerance for FFT (FFTW_MEASURE plans per thread count)."""
    cache = tmp_path / "cache"
    for name, text, mode in (("dense", DET, "dense"), ("fft", DET, "fft"),
                             ("periodic", DET_PERIODIC, "fft")):
        outs = {}
        for threads in (1, 2):
            p = tmp_path / f"{name}{threads}.toml"
            p.write_text(_with_threads(text, mode, threads))
            for rep in range(2):
                out = tmp_path / f"{name}{threads}{rep}"
                env = dict(os.environ, OPENBLAS_NUM_THREADS=str(threads),
                           **{config.CACHE_ENV: str(cache)})
                subprocess.run([sys.executable, "-m", "fftpillar", "run", str(p), "-o",
                                str(out), "-q"], check=True, env=env, timeout=300)
                outs.setdefault(threads, set()).add((out / "curve.csv").read_bytes())
        assert len(outs[1]) == 1 and len(outs[2]) == 1, name
        if mode == "dense":
            assert outs[1] == outs[2], name
        else:
            _agree_to_solver_tolerance(tmp_path / f"{name}10" / "curve.csv",
                                       tmp_path / f"{name}20" / "curve.csv")


def test_fftw_measure_is_the_default_and_runs_share_its_wisdom(tmp_path):
    """Issue 3: FFTW_MEASURE by default; fft runs keep the chosen plans in the cache's
    wisdom file (what makes them reproducible, above)."""
    sub = FFTSubstrate(Layer.patch((4, 4), A), Material(), radius=R)
    assert sub.planner_effort == "FFTW_MEASURE"
    spec = config.loads(_with_threads(DET, "fft", 1), source="x.toml")
    opts = spec.substrate_options()
    assert opts["wisdom_file"] == str(config.wisdom_path())
    assert opts["cache_dir"] == str(config.kernel_cache_dir())


# ------------------------------------------------------------------------ fuzz
def _synthetic_table(rng, h_c_mm, slope):
    """A random synthetic (NOT the paper's) quartic table around h_c_mm: 1-3 rows,
    strictly increasing h_c, each row with a positive first lobe near the origin
    and an initial slope p4 within a factor 2 of ``slope`` (N/mm)."""
    k = int(rng.integers(1, 4))
    if k == 1:
        hs = np.array([h_c_mm])
    else:
        hs = np.sort(h_c_mm * np.exp(rng.uniform(-0.5, 0.5, k)))
        hs[int(rng.integers(k))] = h_c_mm       # keep h_c inside the range
        hs = np.unique(hs)
    p4 = slope * np.exp(rng.uniform(-0.7, 0.7, hs.size))  # N/mm, initial slope
    p3 = -p4 * rng.uniform(0.1, 2.0, hs.size)            # N/mm^2
    p2 = rng.uniform(-0.1, 0.1, hs.size)
    p1 = rng.uniform(-0.02, 0.02, hs.size)
    return np.column_stack([hs, p1, p2, p3, p4])


def _random_case(rng, n_increments=3, slow=False):
    """A random valid case: (interface, law, material, mode, drive)."""
    a = A * float(np.exp(rng.uniform(-0.5, 0.5)))
    periodic = rng.random() < 0.25
    direction = tuple(rng.standard_normal(2) + 1e-3)
    if periodic:
        while True:                                 # small explicit commensurate cells
            wt = tuple(int(x) for x in rng.integers(0, 4, 2))
            wb = tuple(int(x) for x in rng.integers(0, 4, 2))
            if wt != (0, 0) and wb != (0, 0):
                lam = math.hypot(*wb) / math.hypot(*wt)
                if 0.8 <= lam <= 1.25:
                    break
        repeat = int(rng.integers(1, 4))
    else:
        lam = float(rng.uniform(0.9, 1.1))
    radius = float(rng.uniform(0.05, 0.49)) * a * min(1.0, lam)
    height = float(rng.uniform(0.5, 3.0)) * 4 * radius
    offset = tuple(rng.uniform(-a, a, 2))
    if periodic:
        iface = Interface.periodic(a, radius=radius, height=height, supercell=(wb, wt),
                                   repeat=repeat, offset=offset, direction=direction)
    else:
        top = tuple(int(x) for x in rng.integers(1, 5, 2))
        bottom = tuple(int(t + rng.integers(0, 5)) for t in top)
        iface = Interface.open(top, bottom, a, radius=radius, height=height,
                               theta=float(rng.uniform(-math.pi, math.pi)), lam=lam,
                               offset=offset, direction=direction)
    h_c = float(rng.uniform(0.02, 1.0)) * height
    material = Material(shear_modulus=float(np.exp(rng.uniform(math.log(1e5), math.log(1e8)))),
                        poisson=float(rng.uniform(-0.95, 0.5)), thickness=INF)
    if rng.random() < 0.5:
        law = contact.BeamLaw(h_c=h_c, mu=float(rng.uniform(0, 1)),
                              friction=bool(rng.random() < 0.7))
    else:
        # pair stiffness p4 1e3 / alpha between 1e-2 and 3 punch stiffnesses k_sii (the
        # paper's regime is ~0.2; far stiffer pairs on soft substrates make FIRE
        # wander off, which is slow, not wrong: see the report of issue 7)
        alpha = float(np.exp(rng.uniform(0, math.log(1000))))
        k_sii = 1.0 / greens.punch_self_compliance(radius, material.shear_modulus,
                                                   material.poisson)
        slope = k_sii * float(np.exp(rng.uniform(math.log(1e-2), math.log(3)))) \
            * alpha / 1e3
        table = _synthetic_table(rng, 1e3 * alpha * h_c, slope)
        mu = float(rng.uniform(0, 1))
        cutoff = str(rng.choice(["overlap_gt_radius", "never"]))
        transverse = str(rng.choice(["ratio", "zero"]))
        with warnings.catch_warnings():  # "ratio" warns of its missing equilibrium
            warnings.simplefilter("ignore", UserWarning)
            law = contact.QuarticLaw(h_c=h_c, table=table, alpha=alpha, mu=mu,
                                     cutoff_rule=cutoff, transverse=transverse,
                                     allow_no_equilibrium=transverse == "ratio")
    if periodic or rng.random() < 0.5:
        material = Material(shear_modulus=material.shear_modulus, poisson=material.poisson,
                            thickness=float(a * np.exp(rng.uniform(0, math.log(100)))))
    fft = periodic or rng.random() < 0.3
    if not fft and not slow:
        # the dense matrix on a finite layer evaluates the Hankel integrals pair by
        # pair (~0.1 s per small case): only in the slow fuzz
        material = Material(shear_modulus=material.shear_modulus, poisson=material.poisson)
    step = float(rng.uniform(0.01, 0.2)) * a
    drive = sliding.Drive(travel=(n_increments - 1) * step, step=step,
                          start=float(rng.uniform(-a, a)))
    return iface, law, material, ("fft" if fft else "dense"), drive


def _corrupt(rng, iface_kwargs_builders):
    """One invalid input and the ValueError it must raise."""
    bad = [NAN, INF, -INF, -1.0, 0.0]
    choice = int(rng.integers(8))
    v = bad[int(rng.integers(len(bad)))]
    if choice == 0:
        return lambda: Material(shear_modulus=v)
    if choice == 1:
        return lambda: Material(poisson=float(rng.choice([NAN, 0.51, -1.0, 2.0])))
    if choice == 2:
        return lambda: _open(radius=v if v != 0.0 else 10e-6)
    if choice == 3:
        return lambda: _open(offset=(v, 0.0) if not math.isfinite(v) else (0.0, NAN))
    if choice == 4:
        return lambda: contact.BeamLaw(h_c=v)
    if choice == 5:
        t = SYNTHETIC_TABLE.copy()
        t[int(rng.integers(2)), int(rng.integers(5))] = NAN if v == 0.0 else v * INF
        return lambda: contact.QuarticLaw(h_c=5e-6, table=t)
    if choice == 6:
        return lambda: sliding.Drive(travel=v if v != 0.0 else NAN)
    return lambda: greens.cerruti([[1e-6, v]], 1e6, 0.5) if not math.isfinite(v) else \
        greens.punch_self_compliance(v, 1e6, 0.5)


def _fuzz(n_cases, seed, *, n_increments=3, max_iter=300, slow=True):
    rng = np.random.default_rng(seed)
    counts = {"dense": 0, "fft": 0, "periodic": 0, "quartic": 0, "not_converged": 0,
              "invalid": 0, "out_of_range": 0}
    relaxation = sliding.Relaxation(max_iter=max_iter)
    for case in range(n_cases):
        if rng.random() < 0.2:
            with pytest.raises(ValueError):
                _corrupt(rng, None)()
            counts["invalid"] += 1
            continue
        iface, law, material, mode, drive = _random_case(rng, n_increments, slow)
        opts = {"threads": 1} if mode == "fft" else None
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warnings.simplefilter("ignore", TravelWarning)
            check_travel(iface, drive.values(iface.bottom.spacing))
            model = Model(iface, law, material, mode=mode, substrate_options=opts)
            incs = list(sliding.islide(model, drive, relaxation))
        # a slide ends early only when a pillar wandered beyond the pair search's
        # range (the solver then stops and says so; the fuzz's stiff quartic cases
        # on soft substrates can do that); it ends at the last state it accepted
        if len(incs) < n_increments:
            assert "state out of range" in incs[-1].message, (case, incs[-1].message)
            counts["out_of_range"] += 1
        for inc in incs:
            values = [inc.drive, inc.shear_stress, inc.substrate_shear_stress,
                      inc.normal_stress]
            arrays = [inc.state.u, inc.state.v, inc.state.f_top, inc.state.f_bottom,
                      inc.relative_shear]
            assert all(math.isfinite(x) for x in values), (case, inc)
            # the residual is unknown (inf) only when the very first state was refused
            assert math.isfinite(inc.residual) or \
                "state out of range at iteration 0" in inc.message, (case, inc)
            assert all(np.isfinite(x).all() for x in arrays), (case, inc.index)
            counts["not_converged"] += not inc.converged
        counts[mode] += 1
        counts["periodic"] += iface.is_periodic
        counts["quartic"] += isinstance(law, contact.QuarticLaw)
    return counts


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::fftpillar.lattice.AngleWarning")  # angles drawn in radians
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fuzz_more_seeds(seed):
    """More cases, 3 increments of up to 100 iterations, dense mode on finite layers
    too.  (With 300 iterations some quartic cases take ~30 s: FIRE with the pair
    mass weighting wanders off to base displacements of 100+ spacings, where the
    pair search slows down; the outputs stay finite.  Reported in issue 7.)"""
    _fuzz(300, seed=seed, max_iter=100)


def test_check_travel_with_a_larger_top_patch_watches_the_bottom():
    # A 12x20 top sample over a 6x6 bottom sample sliding along +y: the bottom stays
    # under the top while the top's trailing edge has not passed it.  Top rows are at
    # y = a/2 + a (m2 - 9); bottom footprint y in [-2.5 a, 3.5 a]; the top footprint's
    # lower edge, at (-9.5 + 0.5) a + Y, reaches the bottom's lowest row (-2 a) at Y = 7 a,
    # so the first bottom pillar leaves just after that.
    a = 20e-6
    iface = Interface.open((12, 20), (6, 6), a, radius=5e-6, height=16e-6)
    ys = np.arange(0, 12) * a
    with pytest.warns(TravelWarning, match="bottom pillar"):
        k, j = check_travel(iface, ys)
    assert k == 8 and iface.bottom.positions[j, 1] == pytest.approx(-2 * a)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_travel(iface, ys[:8]) is None


# ------------------------------------------------- issue 15: second pass (items)
def _files(root):
    """Every file below ``root`` (relative paths), for "nothing else was written"."""
    root = os.fspath(root)
    return sorted(os.path.relpath(os.path.join(d, f), root)
                  for d, _, fs in os.walk(root) for f in fs)


def _bytes(folder):
    return {name: (folder / name).read_bytes() for name in _files(folder)}


@pytest.fixture
def tiny(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def test_resume_of_a_completed_run_writes_nothing(tiny, tmp_path, capsys):
    # item 1: a resume of a completed run used to empty fields.npz (snapshots
    # [0 2 4 6 8] -> []) and rewrite summary.json.
    out = tmp_path / "out"
    assert run("run", tiny, "-o", out, "-q") == 0
    before = _bytes(out)
    assert fio.read_fields(out)["snapshot_index"].tolist() == [0, 2, 4, 6, 8]
    capsys.readouterr()
    assert run("run", "--resume", out) == 0
    assert "is complete (9 increments); nothing to resume" in capsys.readouterr().err
    assert _bytes(out) == before
    assert run("run", tiny, "--resume", out, "-q") == 0
    assert _bytes(out) == before


def test_every_file_a_run_writes_is_in_outdir_or_the_cache(tmp_path, monkeypatch):
    # item 2: an fft run from another working directory; the run file's folder and
    # the working directory gain nothing but OUTDIR.
    work, case_dir, cache = tmp_path / "work", tmp_path / "cases", tmp_path / "cache"
    work.mkdir(), case_dir.mkdir()
    p = case_dir / "fft.toml"
    p.write_text(TINY + '[substrate]\nmode = "fft"\n')
    monkeypatch.chdir(work)
    assert run("run", p, "-o", "out", "-q") == 0
    assert _files(case_dir) == ["fft.toml"]
    assert {f.split(os.sep)[0] for f in _files(work)} == {"out"}
    assert set(_files(work / "out")) == {"run.toml", "curve.csv", "fields.npz",
                                         "summary.json", fio.CHECKPOINT,
                                         fio.CHECKPOINT_PREV}
    assert any(f.startswith("kernels") for f in _files(cache))
    assert sorted(os.listdir(tmp_path)) == ["cache", "cases", "work"]


@pytest.mark.parametrize("key", ["wisdom_file", "cache_dir"])
def test_a_run_file_may_not_name_a_file_to_write(tmp_path, capsys, key):
    # item 2: a wisdom_file in a run file replaced its target with FFTW JSON
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    p = tmp_path / "evil.toml"
    p.write_text(TINY + f'[substrate]\nmode = "fft"\noptions = {{{key} = "{victim}"}}\n')
    assert run("run", p, "-o", tmp_path / "out") == 1
    err = capsys.readouterr().err
    assert f"options: {key}: a run file may not name files fftpillar writes" in err
    assert victim.read_text() == "precious\n" and not (tmp_path / "out").exists()


def test_quartic_table_paths_stay_in_the_run_files_folder(tmp_path, capsys, monkeypatch):
    # item 2: a table path is resolved against the run file's folder (not the
    # working directory) and may not leave it; an error gives no line of the file
    secret = tmp_path / "secret.csv"
    secret.write_text("password = hunter2\n")
    cases = tmp_path / "cases"
    cases.mkdir()
    quartic = TINY.replace('law = "beam"\nh_c = 8e-6\n',
                           'law = "quartic"\nh_c = 8e-6\ntable = "{}"\n')
    (cases / "t.csv").write_text("h_c_mm,p1,p2,p3,p4\n"
                                 + "\n".join(",".join(map(repr, r)) for r in
                                             SYNTHETIC_TABLE.tolist()) + "\n")
    monkeypatch.chdir(tmp_path)                       # a t.csv here would be wrong
    for where in ("../secret.csv", str(secret), "sub/../../secret.csv"):
        p = cases / "q.toml"
        p.write_text(quartic.format(where))
        assert run("validate", p) == 1
        err = capsys.readouterr().err
        assert "path outside the run file's folder" in err and "hunter2" not in err
    os.symlink(secret, cases / "link.csv")
    p.write_text(quartic.format("link.csv"))
    assert run("validate", p) == 1
    assert "outside the run file's folder" in capsys.readouterr().err
    (cases / "bad.csv").write_text("1,2,3,4,5\nhunter2,x\n")
    p.write_text(quartic.format("bad.csv"))
    with pytest.raises(ValueError, match="bad.csv line 2: expected 5") as exc:
        config.load(p)
    assert "hunter2" not in str(exc.value)
    p.write_text(quartic.format("t.csv"))
    assert isinstance(config.load(p).law, contact.QuarticLaw)


def test_a_second_run_into_a_locked_outdir_is_refused(tiny, tmp_path, capsys):
    # item 3: two runs into one folder both reported success
    out = tmp_path / "out"
    assert run("run", tiny, "-o", out, "-q", "--max-increments", 3) == 0
    before = _bytes(out)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from fftpillar import io; "
         f"l = io.OutdirLock({str(out)!r}).acquire(); print('locked', flush=True); "
         "sys.stdin.read()"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        assert holder.stdout.readline().strip() == "locked"
        for argv in (("run", tiny, "-o", out, "--force", "-q"), ("run", "--resume", out)):
            assert run(*argv) == 1
            err = capsys.readouterr().err.strip()
            assert f"another fftpillar run (pid {holder.pid}) is writing" in err
            assert len(err.splitlines()) == 1
        assert _bytes(out) == {**before, fio.LOCK_FILE: f"{holder.pid}\n".encode()}
    finally:
        holder.stdin.close()
        holder.wait(timeout=60)
    # a lock file left by a dead process is not locked: taken over
    (out / fio.LOCK_FILE).write_text("999999999\n")
    assert run("run", "--resume", out, "-q") == 0
    assert fio.read_summary(out)["status"] == "complete"
    assert not (out / fio.LOCK_FILE).exists()


def test_the_lock_is_held_for_the_runs_lifetime(tiny, tmp_path, monkeypatch):
    out = tmp_path / "out"
    seen = []
    original = commands.Progress.__call__

    def call(self, inc):
        original(self, inc)
        with pytest.raises(fio.OutdirLocked, match=f"pid {os.getpid()}"):
            fio.OutdirLock(out).acquire()
        seen.append(inc.index)
    monkeypatch.setattr(commands.Progress, "__call__", call)
    assert run("run", tiny, "-o", out, "-q") == 0
    assert seen == list(range(9))
    with fio.OutdirLock(out):                         # released at the end
        pass


def _bad(text, old, new):
    assert old in text
    return text.replace(old, new)


# Rejected after OUTDIR and run.toml existed (30 of 104 in the hostile test):
# geometry, memory and FFT-option errors.  (run file, expected message)
LATE_ERRORS = [
    (_bad(TINY, "lam = 1.006", "lam = 0.4"), "[geometry] radius: got 5e-06 m with a top"),
    (_bad(TINY, 'kind = "open"', 'kind = "periodic"').replace(
        "top_shape = [3, 3]\nbottom_shape = [6, 6]\n", "max_sites = 3\n"),
     "[geometry] max_sites"),
    (_bad(TINY, "top_shape = [3, 3]", "top_shape = [3000, 3000]"), "memory: this run"),
    (TINY + '[substrate]\nmode = "fft"\noptions = {eta = 1.0}\n',
     "eta: applies to periodic cells only"),
    (TINY + '[substrate]\nmode = "fft"\noptions = {planner_effort = "FAST"}\n',
     "planner_effort: got 'FAST'"),
    (TINY + '[substrate]\nmode = "fft"\noptions = {bogus = 1}\n',
     "options: got 'bogus'; expected FFT substrate options"),
    (_bad(TINY, "step = 0.5e-6", "step = 1e-14"), "[drive] travel, step"),
]


@pytest.mark.parametrize("text, message", LATE_ERRORS)
def test_a_rejected_run_leaves_nothing_and_the_corrected_rerun_goes(
        tmp_path, capsys, monkeypatch, text, message):
    # items 6, 7: validate everything before OUTDIR exists
    monkeypatch.setenv(resources.MEMORY_ENV, "1G")
    p, out = tmp_path / "case.toml", tmp_path / "runs" / "out"
    p.write_text(text)
    assert run("run", p, "-o", out, "-q") == 1
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()
    p.write_text(TINY)
    assert run("run", p, "-o", out, "-q") == 0


def test_memory_is_refused_from_the_sizes_before_any_lattice_is_built(
        tmp_path, capsys, monkeypatch):
    # item 7: a 6000^2 FFT patch used 2.35 GB and 9.6 s before it was refused;
    # 2**62 sites gave numpy's "array is too big"
    monkeypatch.setattr(lattice.Layer, "patch", classmethod(
        lambda *a, **k: pytest.fail("a lattice was built before the memory check")))
    monkeypatch.setenv(resources.MEMORY_ENV, "2G")
    p = tmp_path / "big.toml"
    for shape in ("[6000, 6000]", "[20000, 20000]", "[100000, 100000]", "[4611686018427387904, 2]"):
        p.write_text(TINY.replace("top_shape = [3, 3]", f"top_shape = {shape}")
                     + '[substrate]\nmode = "fft"\n')
        # a refusal, not a build (was 9.6 s): the patched Layer.patch fails the test
        # if any lattice is built (no wall-clock assertion, issue 22)
        assert run("run", p, "-o", tmp_path / "out", "-q") == 1
        err = capsys.readouterr().err.strip()
        assert "memory: this run (fft mode" in err and len(err.splitlines()) == 1
        assert not (tmp_path / "out").exists()


def test_huge_lattices_with_the_memory_check_off_give_one_line(tmp_path, capsys,
                                                                monkeypatch):
    monkeypatch.setenv(resources.MEMORY_ENV, "off")
    p = tmp_path / "big.toml"
    p.write_text(TINY.replace("top_shape = [3, 3]", "top_shape = [4611686018427387904, 2]"))
    assert run("run", p, "-o", tmp_path / "out", "-q") == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("fftpillar run: error: ") and "[geometry]" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", config.example_names())
def test_sizes_from_the_geometry_table_match_the_built_lattices(name):
    # the memory check before building relies on these being the built sizes
    spec = config.load(config.example_path(name))
    iface = spec.interface()
    assert spec.sizes() == tuple((layer.n_sites, tuple(layer.grid_shape))
                                 for layer in (iface.top, iface.bottom))
    for mode in ("dense", "fft"):
        est = resources.estimate_shapes(*spec.sizes(), periodic=iface.is_periodic, mode=mode)
        assert est == resources.estimate_run(iface, mode=mode)


def test_sizes_of_explicit_and_repeated_supercells():
    base = config.load(config.example_path("periodic")).data
    for cell, repeat in (([[3, 1], [3, 1]], None), ([[3, 1], [3, 1]], 2),
                         ([[4, 2], [4, 2]], 3), ([[5, 0], [5, 0]], None)):
        d = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
        g = d["geometry"]
        for k in ("max_sites", "tol", "theta_deg", "lam", "repeat"):
            g.pop(k, None)
        g["supercell"] = cell
        if repeat:
            g["repeat"] = repeat
        spec = config.from_dict(d)
        iface = spec.interface()
        assert spec.sizes() == tuple((layer.n_sites, tuple(layer.grid_shape))
                                     for layer in (iface.top, iface.bottom))


def test_max_increments_does_not_hide_a_non_finite_stop(tmp_path, capsys, monkeypatch):
    # item 8: the run reported "incomplete" with exit 0
    p = tmp_path / "continue.toml"
    p.write_text(TINY)
    _inject(monkeypatch, 2, kind="nan")
    out = tmp_path / "out"
    assert run("run", p, "-o", out, "--max-increments", 3) == 3
    assert "a non-finite residual always stops" in capsys.readouterr().out
    s = fio.read_summary(out)
    assert s["status"] == "stopped" and s["failed_increment"] == 2


def test_a_failure_at_the_last_increment_is_a_stop_not_a_completion(tmp_path,
                                                                    monkeypatch):
    p = tmp_path / "stop.toml"
    p.write_text(STOP)
    _inject(monkeypatch, 8, kind="slow")
    out = tmp_path / "out"
    assert run("run", p, "-o", out, "-q") == 3
    s = fio.read_summary(out)
    assert s["status"] == "stopped" and s["failed_increment"] == 8
    assert fio.read_checkpoint(out).index == 7


def test_outdir_errors_are_one_line(tiny, tmp_path, capsys):
    # item 9: an OUTDIR under a file, -o /proc/x
    f = tmp_path / "file"
    f.write_text("x")
    for out, message in ((f / "out", "is not a folder"), (f, "exists and is not a folder"),
                         ("/proc/x", "cannot create the output folder")):
        assert run("run", tiny, "-o", out) == 1
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("errno_name", ["EROFS", "ENOSPC"])
@pytest.mark.parametrize("where", ["run.toml", "checkpoint", "fields"])
def test_read_only_or_full_disk_is_one_line_and_keeps_the_data(
        tiny, tmp_path, capsys, monkeypatch, errno_name, where):
    # item 9: a read-only filesystem and a full disk gave tracebacks
    import errno
    code = getattr(errno, errno_name)
    out = tmp_path / "out"
    real = {"run.toml": fio.write_bytes, "checkpoint": fio.write_checkpoint,
            "fields": fio.write_fields}[where]
    calls = {"n": 0}

    def failing(path, *a, **k):
        calls["n"] += 1
        if where != "checkpoint" or calls["n"] == 2:      # the second checkpoint
            raise OSError(code, os.strerror(code), str(path))
        return real(path, *a, **k)
    monkeypatch.setattr(fio, {"run.toml": "write_bytes", "checkpoint": "write_checkpoint",
                              "fields": "write_fields"}[where], failing)
    assert run("run", tiny, "-o", out, "-q") == 1
    err = capsys.readouterr().err.strip()
    assert os.strerror(code) in err and len(err.splitlines()) == 1
    if where == "run.toml":
        assert not out.exists()                       # nothing left behind
    else:
        ck = fio.read_checkpoint(out)                 # what was saved is readable
        assert ck.index >= 0 and not ck.warning


def test_memory_env_overflow_is_one_line(tiny, tmp_path, capsys, monkeypatch):
    # item 9: FFTPILLAR_MEMORY=1e400 raised OverflowError
    for value in ("1e400", "inf", "nan", "12Q"):
        monkeypatch.setenv(resources.MEMORY_ENV, value)
        assert run("run", tiny, "-o", tmp_path / "out") == 1
        err = capsys.readouterr().err.strip()
        assert f"{resources.MEMORY_ENV}: got {value!r}; expected a finite size" in err
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("build, name", [
    (lambda: Interface.open((2, 2), (4, 4), "20e-6", radius=R, height=HP), "spacing"),
    (lambda: Interface.open((2, 2), (4, 4), A, radius=None, height=HP), "radius"),
    (lambda: Interface.open((2, 2), (4, 4), A, radius="5e-6", height=HP), "radius"),
    (lambda: Interface.open((2, 2), (4, 4), A, radius=R, height=None), "height"),
    (lambda: Interface.open((2, 2), (4, 4), A, radius=R, height=HP, theta="5"), "theta"),
    (lambda: Interface.open((2, 2), (4, 4), A, radius=True, height=HP), "radius"),
    (lambda: Model(_open(), contact.BeamLaw(h_c=8e-6), "rubber"), "material"),
    (lambda: Model(_open(), contact.BeamLaw(h_c=8e-6), Material(1e6, 0.5),
                   bottom_material={"shear_modulus": 1e6}), "bottom_material"),
    (lambda: fp.slide(_open(), contact.BeamLaw(h_c=8e-6), Material(1e6, 0.5),
                      fp.Drive(travel=1e-6), relaxation={"max_iter": 3}), "relaxation"),
    (lambda: fp.slide(_open(), contact.BeamLaw(h_c=8e-6), Material(1e6, 0.5),
                      {"travel": 1e-6}), "drive"),
    (lambda: Material(True, 0.5), "shear_modulus"),
    (lambda: Material("1e6", 0.5), "shear_modulus"),
    (lambda: Material(1e6, 0.5, thickness="1e-3"), "thickness"),
])
def test_api_type_errors_are_valueerrors_naming_the_parameter(build, name):
    # item 9: TypeError or AttributeError before
    with pytest.raises(ValueError, match=rf"^{name}: got"):
        build()


def test_numpy_scalars_are_accepted_as_numbers():
    # item 10: numpy float32 and int64 were rejected for Material
    m = Material(np.float32(0.67e6), np.int64(0), thickness=np.float64(1e-3))
    assert m == Material(float(np.float32(0.67e6)), 0.0, thickness=1e-3)
    assert type(m.shear_modulus) is float and type(m.poisson) is float
    ok = config.from_dict(config.loads(TINY).data | {"material": {
        "shear_modulus": 0.67e6, "poisson": 0.5}})
    assert ok.material.shear_modulus == 0.67e6


def test_geometry_errors_are_labelled_geometry(tmp_path):
    # item 10: radius and height errors were labelled [contact]
    for old, new, key in (("radius = 5e-6", "radius = -5e-6", "radius"),
                          ("radius = 5e-6", "radius = 0.0", "radius"),
                          ("height = 16e-6", "height = 0.0", "height"),
                          ("radius = 5e-6", "radius = 12e-6", "radius"),
                          ("spacing = 20e-6", "spacing = inf", "spacing")):
        with pytest.raises(ValueError, match=rf"\[geometry\] {key}: got"):
            config.loads(TINY.replace(old, new))


def test_a_byte_order_mark_is_ignored():
    # item 10: "Invalid statement (line 1, column 1)"
    bom = "\ufeff" + TINY
    assert config.loads(bom.encode("utf-8")).geometry == config.loads(TINY).geometry
    assert config.loads(bom).geometry == config.loads(TINY).geometry


def test_solver_options_are_checked_before_the_run(tmp_path, capsys):
    # item 10: n_delay = -5 was accepted
    for opts, message in (("{n_delay = -5}", "n_delay: got -5; expected an integer >= 0"),
                          ("{n_delay = 2.5}", "n_delay: got 2.5"),
                          ("{dt0_factor = -1.0}", "dt0_factor: got -1.0"),
                          ("{alpha0 = true}", "alpha0: got True; expected a number")):
        p = tmp_path / "s.toml"
        p.write_text(TINY + f"[relaxation]\nsolver = \"fire\"\noptions = {opts}\n")
        assert run("run", p, "-o", tmp_path / "out") == 1
        err = capsys.readouterr().err
        assert "[relaxation] options: " in err and message in err, err
        assert not (tmp_path / "out").exists()
    p.write_text(TINY + "[relaxation]\nsolver = \"fire\"\noptions = {n_delay = 0}\n")
    assert config.load(p).relaxation.options == {"n_delay": 0}


def test_angles_that_look_like_the_wrong_unit_warn(tmp_path, capsys):
    # item 10: theta in radians beyond pi/4 (API); theta_deg small or beyond +-90
    with pytest.warns(lattice.AngleWarning, match="got 5.0 rad = 286.479 degrees"):
        Interface.open((2, 2), (4, 4), A, radius=R, height=HP, theta=5.0)
    with pytest.warns(lattice.AngleWarning):
        Interface.periodic(A, radius=R, height=HP, theta=1.0, max_sites=5000, tol=1e-2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Interface.open((2, 2), (4, 4), A, radius=R, height=HP, theta=math.radians(5))
        config.loads(TINY.replace("theta_deg = 5.0", "theta_deg = 60.0")).interface()
    assert config.loads(TINY).warnings() == []
    spec = config.loads(TINY.replace("theta_deg = 5.0", "theta_deg = 0.0873"))
    assert "if it was meant in radians that is 5.00192 degrees" in spec.warnings()[0]
    assert "beyond +-90" in config.loads(
        TINY.replace("theta_deg = 5.0", "theta_deg = 286.5")).warnings()[0]
    p = tmp_path / "rad.toml"
    p.write_text(TINY.replace("theta_deg = 5.0", "theta_deg = 0.0873"))
    assert run("run", p, "-o", tmp_path / "out") == 0
    assert "warning: [geometry] theta_deg = 0.0873 is in degrees" in capsys.readouterr().err
    assert "theta_deg = 0.0873" in fio.read_summary(tmp_path / "out")["warnings"][0]


def test_interrupted_and_resumed_fields_match_an_uninterrupted_run(tiny, tmp_path):
    # item 11: after SIGINT + resume fields.npz had an extra snapshot (the
    # increment the run was interrupted at); --max-increments stops the same way
    full, out = tmp_path / "full", tmp_path / "out"
    assert run("run", tiny, "-o", full, "-q") == 0
    assert run("run", tiny, "-o", out, "-q", "--max-increments", 4) == 0
    assert fio.read_fields(out)["snapshot_index"].tolist() == [0, 2, 3]
    assert run("run", "--resume", out, "-q") == 0
    a, b = fio.read_fields(full), fio.read_fields(out)
    assert b["snapshot_index"].tolist() == a["snapshot_index"].tolist() == [0, 2, 4, 6, 8]
    for key in ("snapshot_drive", "u", "v", "relative_shear"):
        np.testing.assert_array_equal(b[key], a[key])
    assert (out / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()


def test_checkpoint_fallback_warning_shows_with_quiet_and_is_recorded(tiny, tmp_path,
                                                                     capsys):
    # item 11: hidden by -q and missing from summary.json
    out = tmp_path / "out"
    assert run("run", tiny, "-o", out, "-q", "--max-increments", "8") == 0
    data = (out / fio.CHECKPOINT).read_bytes()
    (out / fio.CHECKPOINT).write_bytes(data[: len(data) // 2])
    capsys.readouterr()
    assert run("run", "--resume", out, "-q") == 0
    err = capsys.readouterr().err.strip()
    assert err.startswith("fftpillar run: warning: checkpoint.npz:")
    assert "resumed from checkpoint.prev.npz" in err and len(err.splitlines()) == 1
    w = fio.read_summary(out)["warnings"]
    assert any(x.startswith("checkpoint: checkpoint.npz:") for x in w)


def test_two_real_runs_into_one_folder_one_is_refused_and_the_other_keeps_all(tmp_path):
    # item 3 as found: two runs with different run files into one folder both
    # reported success, and the survivor's fields.npz kept 9 of its 31 snapshots
    long_case = tmp_path / "long.toml"
    # long enough that the first run is still writing when the second starts (the
    # default solver relaxes this case in a few ms per increment)
    long_case.write_text(TINY.replace("travel = 4e-6", "travel = 240e-6").replace(
        "snapshot_every = 2", "snapshot_every = 1"))
    other = tmp_path / "other.toml"
    other.write_text(TINY.replace("h_c = 8e-6", "h_c = 7e-6"))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    a = subprocess.Popen([sys.executable, "-m", "fftpillar", "run", str(long_case), "-o",
                          str(out), "-q"], env=env, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        while not (out / "run.toml").exists() and time.monotonic() - t0 < 60:
            time.sleep(0.01)
        a_running = a.poll() is None
        b = subprocess.run([sys.executable, "-m", "fftpillar", "run", str(other), "-o",
                            str(out), "--force", "-q"], env=env, capture_output=True,
                           text=True, timeout=120)
    finally:
        assert a.wait(timeout=300) == 0, a.stderr.read()
    assert a_running, "the first run ended before the second started"
    assert b.returncode == 1, b.stderr
    assert f"another fftpillar run (pid {a.pid}) is writing" in b.stderr
    assert len(b.stderr.strip().splitlines()) == 1
    assert (out / "run.toml").read_text() == long_case.read_text()
    assert fio.read_fields(out)["snapshot_index"].tolist() == list(range(481))
