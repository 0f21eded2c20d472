"""Issue 23, "A new user's first day": the default substrate mode, BLAS threads,
load control without h_c, progress, start-up time, a runnable copied run.toml.

Each test fails on the code before the fix (the docstrings say how)."""

import io
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import fftpillar as fp
from fftpillar import cli, config, resources, substrate
from fftpillar import io as fio
from fftpillar.progress import Progress

from cases import TINY, TINY_CORE

# The small example's geometry in a run file without [substrate]: 196 + 676 sites.
LARGER = TINY_CORE.replace("[3, 3]", "[14, 14]").replace("[6, 6]", "[26, 26]")


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))


def run(*argv):
    return cli.main([str(a) for a in argv])


# --------------------------------------------------------------- 1. auto mode
def test_a_run_file_without_substrate_chooses_by_size():
    """Before: always dense (the small geometry's 872 sites took 16 s dense against
    0.9 s FFT)."""
    assert config.loads(TINY).substrate.mode == "dense"            # 45 sites
    spec = config.loads(LARGER)
    assert spec.substrate.mode == "fft"                            # 872 sites
    assert "chosen by mode = 'auto' for 872 sites" in spec.mode_note()
    # FFT options given with "auto" apply when it takes FFT, and are dropped for dense
    opts = '[substrate]\nmode = "auto"\noptions = {threads = 1}\n'
    assert config.loads(LARGER + opts).substrate.options == {"threads": 1}
    assert config.loads(TINY + opts).substrate == config.Substrate(mode="dense")
    # an explicit mode stands
    assert config.loads(LARGER + '[substrate]\nmode = "dense"\n').substrate.mode == "dense"
    assert "chosen" not in config.loads(LARGER + '[substrate]\nmode = "fft"\n').mode_note()


def test_choose_mode_at_the_documented_crossover():
    n = substrate.AUTO_FFT_SITES
    assert substrate.choose_mode(n - 1) == "dense"
    assert substrate.choose_mode(n) == "fft"
    assert substrate.choose_mode(10, periodic=True) == "fft"     # dense: open only
    with pytest.raises(ValueError, match="mode: got 'fast'"):
        substrate.resolve_mode("fast", None)


def test_the_model_and_slide_default_to_auto():
    """Before: ``Model`` and ``slide`` defaulted to dense at any size."""
    small = fp.Interface.open((3, 3), (6, 6), 20e-6, radius=5e-6, height=16e-6)
    large = fp.Interface.open((14, 14), (26, 26), 20e-6, radius=5e-6, height=16e-6)
    law = fp.BendingLaw(h_c=8e-6)
    assert fp.Model(small, law, fp.Material()).mode == "dense"
    m = fp.Model(large, law, fp.Material(), substrate_options={"threads": 1})
    assert m.mode == "fft" and m.top_substrate.mode == "fft"
    # FFT options with the dense choice are not an error under "auto"
    opts = {"threads": 1}
    assert fp.Model(small, law, fp.Material(), substrate_options=opts).mode == "dense"
    import inspect
    for fn in (fp.slide, fp.slide_at_normal_stress, fp.Model):
        assert inspect.signature(fn).parameters["mode"].default == "auto"


def test_a_cli_run_records_the_mode_auto_chose(tmp_path, capsys):
    case = tmp_path / "larger.toml"
    case.write_text(LARGER.replace("travel = 4e-6", "travel = 1e-6"))
    assert run("run", case, "-o", tmp_path / "out") == 0
    assert "building the model (fft mode, chosen by mode = 'auto' for 872 sites)" in (
        capsys.readouterr().err)
    assert fio.read_summary(tmp_path / "out")["mode"] == "fft"


def test_dense_products_run_on_one_blas_thread(monkeypatch):
    """Before: the products ran on OpenBLAS's default (every core), which spun against
    other work and tripled the dense relaxation on a busy machine."""
    seen = []
    real = resources.blas_threads

    def spy(n):
        seen.append(n)
        return real(n)
    monkeypatch.setattr(resources, "blas_threads", spy)
    layer = fp.Layer.patch((8, 8), 20e-6)                     # 64 sites
    sub = substrate.DenseSubstrate(layer, fp.Material(), radius=5e-6)
    seen.clear()
    f = np.random.default_rng(3).standard_normal((64, 2))
    u = sub.displacement(f)
    sub.force(u)
    sub.precondition(f, 1.0)
    # the three products (and the eigen-decomposition the weighting makes once)
    assert len(seen) >= 3 and set(seen) == {1}
    # and the limit changes no bit: the product equals the plain matrix product
    np.testing.assert_array_equal(u.reshape(-1), sub.matrix @ f.reshape(-1))


# -------------------------------------------------------------- 5. load control
LOAD = TINY.replace("h_c = 8e-6\n", "").replace("[drive]\n",
                                               "[drive]\nnormal_stress = 300.0\n")


def test_load_control_needs_no_h_c():
    """Before: ``[contact] h_c: missing required key`` although the target replaces it."""
    spec = config.loads(LOAD)
    lo, hi = fp.loadcontrol.h_c_bounds(spec.law, fp.Pillars(5e-6, 16e-6, 0.67e6, 0.5))
    assert spec.law.h_c == pytest.approx(0.5 * (lo + hi))      # starts mid-range
    with pytest.raises(ValueError, match=r"\[contact\] h_c: missing required key"):
        config.loads(TINY.replace("h_c = 8e-6\n", ""))        # a fixed-h_c run needs it


def test_window_timings_cover_every_slide(tmp_path, capsys):
    """Before: summary.json timings and the final line were the chosen slide's."""
    case = tmp_path / "lc.toml"
    case.write_text(LOAD)
    out = tmp_path / "out"
    assert run("run", case, "-o", out) == 0
    text = capsys.readouterr().out
    s = fio.read_summary(out)
    trials = sorted((out / "load_control").glob("hc_*/summary.json"))
    assert len(trials) == s["timings"]["slides"] == len(s["load_control"]["trials"]) > 1
    relax = sum(json.loads(p.read_text())["timings"]["relax_seconds"] for p in trials)
    # the sum of the trials' own records, added in another order: rounding only
    assert s["timings"]["relax_seconds"] == pytest.approx(relax, rel=1e-12)
    assert s["timings"]["wall_seconds"] >= s["timings"]["relax_seconds"]
    assert s["timings"]["chosen_slide"]["relax_seconds"] < relax
    assert f"load control (window, {len(trials)} slides in " in text


def test_load_control_result_has_the_curves():
    """Before: ``LoadControlResult`` had no ``normal_stress``."""
    spec = config.loads(LOAD)
    res = fp.slide_at_normal_stress(spec.interface(), spec.law, spec.material, spec.drive,
                                    relaxation=spec.relaxation)
    assert res.normal_stress is res.result.normal_stress
    assert res.shear_stress is res.result.shear_stress and res.drive is res.result.drive
    window = fp.loadcontrol.mean_over(res.drive, res.normal_stress, res.window)
    assert window == res.achieved


# ------------------------------------------------------------------- 8. progress
class _Inc:
    def __init__(self, index):
        self.index, self.converged, self.iterations = index, True, 5
        self.drive = self.shear_stress = self.residual = 0.0
        self.message = ""


def test_the_first_eta_leaves_out_the_first_increment(monkeypatch):
    """Before: the rate counted from the start, so a long first increment (relaxing
    from rest, compiling) inflated the estimate (195 s shown for a 26 s run)."""
    clock = iter([0.0, 100.0, 101.0, 102.0])    # start; increment 0 takes 100 s
    monkeypatch.setattr("fftpillar.progress.time.perf_counter", lambda: next(clock))
    out = io.StringIO()
    p = Progress(11, mode="lines", stream=out)
    p(_Inc(0))
    assert math.isnan(p.eta(100.0)) and "eta ?" in out.getvalue()
    p(_Inc(1))
    p(_Inc(2))
    # increments 1 and 2 took 1 s each: 8 left -> 8 s (the old rate gave 408 s)
    assert p.eta(102.0) == pytest.approx(8.0)
    assert out.getvalue().splitlines()[-1].endswith("eta 8.0 s")


def test_slide_offers_a_progress_bar(capsys):
    iface = fp.Interface.open((3, 3), (6, 6), 20e-6, radius=5e-6, height=16e-6,
                              offset=(6e-6, 4e-6))
    args = (iface, fp.BeamLaw(h_c=8e-6), fp.Material(), fp.Drive(travel=1e-6, step=0.5e-6))
    quiet = fp.slide(*args)
    assert capsys.readouterr().err == ""                     # off by default
    seen = []
    shown = fp.slide(*args, progress=True, callback=seen.append)
    err = capsys.readouterr().err
    assert "sliding" in err and "3/3" in err and len(seen) == 3
    np.testing.assert_array_equal(shown.shear_stress, quiet.shear_stress)
    with pytest.raises(ValueError, match="progress: got 'yes'"):
        fp.slide(*args, progress="yes")


def test_load_control_offers_a_progress_bar_per_slide(capsys):
    """The bar restarts for every slide of the window search."""
    spec = config.loads(LOAD)
    res = fp.slide_at_normal_stress(spec.interface(), spec.law, spec.material, spec.drive,
                                    relaxation=spec.relaxation, progress=True)
    err = capsys.readouterr().err
    n = len(res.drive)
    assert err.count(f"{n}/{n}") >= len(res.trials) > 1


# ----------------------------------------------------------------- 10. start-up
def test_version_loads_no_numerical_library():
    """Before: ``fftpillar --version`` imported numpy, scipy, pyfftw and numba
    (3.4 s median on the busy 2-core machine; 0.08 s after)."""
    code = ("import sys\nfrom fftpillar import cli\ntry:\n    cli.main(['--version'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'scipy', 'pyfftw', 'numba') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.split("\n")[0] == "fftpillar " + fp.__version__
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_the_package_namespace_is_complete_when_loaded_lazily():
    for name in fp.__all__:
        assert getattr(fp, name) is not None
    assert callable(fp.dislocations) and fp.config is config
    with pytest.raises(AttributeError):
        fp.no_such_name


# ----------------------------------------------------------- 7. copied run.toml
QUARTIC_ROWS = [[1.2, 0.01, -0.07, 0.07, 0.15], [3.6, 0.03, -0.21, 0.21, 0.45]]


def test_a_copied_run_toml_runs_with_its_quartic_table_inline(tmp_path, capsys):
    """Before: OUTDIR/run.toml kept ``table = "t.csv"``; a copy elsewhere failed
    with "cannot read .../t.csv"."""
    cases = tmp_path / "cases"
    cases.mkdir()
    (cases / "t.csv").write_text("h_c_mm,p1,p2,p3,p4\n" + "\n".join(
        ",".join(map(repr, r)) for r in QUARTIC_ROWS) + "\n")
    case = cases / "q.toml"
    case.write_text(TINY.replace('law = "beam"\nh_c = 8e-6\n',
                                 'law = "quartic"\nh_c = 8e-6\ntable = "t.csv"\n'))
    out = tmp_path / "out"
    assert run("run", case, "-o", out, "-q", "--max-increments", "4") == 0
    stored = (out / "run.toml").read_text()
    assert "t.csv" in stored.splitlines()[0] and 'table = "' not in stored
    assert config.loads(stored).law.table.tolist() == QUARTIC_ROWS
    # resumable with the original file and with the stored one alike
    assert run("run", case, "--resume", out, "-q") == 0
    # the copy, in a folder without the CSV, runs to the same bytes
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "run.toml").write_text(stored)
    assert run("run", other / "run.toml", "-o", tmp_path / "copy", "-q") == 0
    assert ((tmp_path / "copy" / "curve.csv").read_bytes()
            == (out / "curve.csv").read_bytes())
    # inlining is idempotent: the copy's run.toml is the same file
    assert (tmp_path / "copy" / "run.toml").read_text().splitlines()[1:] == (
        stored.splitlines()[1:])
    # a run file without CSV tables is stored byte for byte
    plain = tmp_path / "plain.toml"
    plain.write_text("# my comment\n" + TINY)
    assert run("run", plain, "-o", tmp_path / "plain", "-q") == 0
    assert (tmp_path / "plain" / "run.toml").read_bytes() == plain.read_bytes()


def test_a_run_started_before_tables_were_inlined_still_resumes(tmp_path, monkeypatch,
                                                                capsys):
    """A checkpoint fingerprinted the old way (the bytes with the CSV path, and the
    CSV) is accepted for the same run file: nothing is recomputed or refused."""
    cases = tmp_path / "cases"
    cases.mkdir()
    (cases / "t.csv").write_text("\n".join(",".join(map(repr, r)) for r in QUARTIC_ROWS))
    case = cases / "q.toml"
    case.write_text(TINY.replace('law = "beam"\nh_c = 8e-6\n',
                                 'law = "quartic"\nh_c = 8e-6\ntable = "t.csv"\n'))
    assert run("run", case, "-o", tmp_path / "full", "-q") == 0
    with monkeypatch.context() as m:            # the old code: no inlining
        m.setattr(config, "inline_tables", lambda data, **kw: data)
        assert run("run", case, "-o", tmp_path / "old", "-q", "--max-increments", "4") == 0
    assert 'table = "t.csv"' in (tmp_path / "old" / "run.toml").read_text()
    assert run("run", case, "--resume", tmp_path / "old", "-q") == 0
    assert ((tmp_path / "old" / "curve.csv").read_bytes()
            == (tmp_path / "full" / "curve.csv").read_bytes())


def test_examples_state_size_and_run_time(capsys):
    """Before: only the names and descriptions (the experiments take 40-55 min)."""
    assert run("examples") == 0
    text = capsys.readouterr().out
    for name in config.example_names():
        line = next(ln for ln in text.splitlines() if ln.startswith(name + " "))
        assert " pillars, " in line and " increments, " in line
        assert "not measured" not in line
    assert "71,862 + 40,000 pillars, 751 increments, fft; about 13 min" in text


# ------------------------------------------------------------------- 6. sweeps
def _sweep_file(tmp_path, body):
    (tmp_path / "tiny.toml").write_text(TINY)
    path = tmp_path / "sweep.toml"
    path.write_text('base = "tiny.toml"\nworkers = 1\n[drive]\ntravel = 1e-6\n' + body)
    return path


def test_any_scalar_key_of_the_run_file_is_a_sweep_axis(tmp_path):
    """Before: ``[sweep] material: unknown key; expected one of ['theta_deg', 'lam',
    'h_c', 'normal_stress']``."""
    from fftpillar import sweep
    path = _sweep_file(tmp_path, "[sweep]\nh_c = [6e-6, 8e-6]\n"
                                 "material.shear_modulus = [0.5e6, 1e6]\n"
                                 "geometry.radius = [4e-6]\ngeometry.spacing = [20e-6]\n"
                                 "contact.mu = [0.2, 0.4]\nmaterial.thickness = [1e-3]\n"
                                 "drive.step = [0.25e-6]\n")
    plan = sweep.load_sweep(path)
    assert len(plan.cases) == 2 * 2 * 2
    first = plan.cases[0]
    # axes in the order TOML gives them (by table: both material keys first)
    assert first.name == ("theta5_lam1.006_hc6e-06_shear_modulus500000_thickness0.001_"
                          "radius4e-06_spacing2e-05_mu0.2_step2.5e-07")
    spec = plan.specs[-1]           # the last case: every axis at its last value
    assert (spec.material.shear_modulus, spec.geometry.radius, spec.law.mu,
            spec.material.thickness, spec.drive.step, spec.law.h_c) == (
        1e6, 4e-6, 0.4, 1e-3, 0.25e-6, 8e-6)
    # h_c still varies fastest, the TABLE.KEY axes before it
    assert [c.h_c for c in plan.cases[:2]] == [6e-6, 8e-6]
    assert dict(plan.cases[2].extra)["contact.mu"] == 0.4


def test_sweep_axes_are_checked_by_the_run_file(tmp_path):
    from fftpillar import sweep
    for body, match in (
            ("[sweep]\nmaterial.colour = [1.0]\n", r"\[material\] colour"),
            ("[sweep]\ngeometry.theta_deg = [1.0]\n", "write it as theta_deg"),
            ("[sweep]\nmaterial.shear_modulus = []\n", "non-empty array of numbers"),
            ("[sweep]\nmaterial.shear_modulus = [-1.0]\n", "shear_modulus"),
            ("[sweep]\ncolour = [1.0]\n", "TABLE.KEY")):
        with pytest.raises(sweep.SweepError, match=match):
            sweep.load_sweep(_sweep_file(tmp_path, body))


def test_a_sweep_over_the_modulus_runs_and_records_its_axis(tmp_path, capsys):
    """The TABLE.KEY axis gets its own sweep.csv column; a stiffer substrate changes
    the friction stress (so the axis reached the cases)."""
    import csv
    path = _sweep_file(tmp_path, "[sweep]\nmaterial.shear_modulus = [0.5e6, 2e6]\n")
    out = tmp_path / "out"
    assert run("sweep", path, "-o", out, "--workers", "1", "-q") == 0
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["material.shear_modulus"]) for r in rows] == [0.5e6, 2e6]
    assert rows[0]["friction_stress"] != rows[1]["friction_stress"]
    for r in rows:
        case = config.load(out / "cases" / r["case"] / "run.toml")
        assert case.material.shear_modulus == float(r["material.shear_modulus"])


def test_a_normal_stress_sweep_needs_no_h_c_in_its_base(tmp_path):
    from fftpillar import sweep
    (tmp_path / "tiny.toml").write_text(TINY.replace("h_c = 8e-6\n", ""))
    path = tmp_path / "sweep.toml"
    path.write_text('base = "tiny.toml"\n[sweep]\nnormal_stress = [300.0, 400.0]\n')
    plan = sweep.load_sweep(path)
    assert [c.name for c in plan.cases] == ["theta5_lam1.006_sn300",
                                            "theta5_lam1.006_sn400"]
    assert "h_c" not in config.loads(plan.cases[0].text).data["contact"]


def test_the_cli_reference_lists_every_exit_status():
    """Exit status 3 (a stopped run, a sweep with a case not completed) and the others
    the commands return are in docs/cli.md."""
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text()
    for status in (0, 1, 2, 3, 4, 130, 143):
        assert f"\n| {status} | " in text


def test_friction_vs_normal_labels_do_not_overlap(tmp_path, monkeypatch):
    """Before: every label sat 3 points up-right of its point, so two lines at the
    same load with close friction stresses printed their h_c over each other."""
    from fftpillar import plot, sweep
    rows = []
    for theta, shift in ((5.0, 0.0), (15.0, -400.0), (30.0, 300.0)):
        for k, sn in enumerate((1e3, 2e3, 3e3)):
            rows.append({"case": f"t{theta}_{k}", "theta_deg": theta, "lam": 1.006,
                         "h_c": 8e-6 + 1e-6 * k, "friction_stress": 12e3 + 4e3 * k + shift,
                         "mean_normal_stress": sn, "status": "complete"})
    (tmp_path / "sweep.csv").write_text(sweep.sweep_csv(rows))
    figs = []
    real = plot._save
    monkeypatch.setattr(plot, "_save", lambda fig, path, dpi: (figs.append(fig),
                                                               real(fig, path, dpi)))
    plot.plot_sweep(tmp_path)
    fig = figs[0]
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    boxes = [t.get_window_extent(renderer) for t in ax.texts if "µm" in t.get_text()]
    assert len(boxes) == len(rows)
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            assert not a.overlaps(b)


# --------------------------------------------------------------- bit-identity
def test_planning_holds_the_wisdom_files_lock(tmp_path, monkeypatch):
    """Before: the wisdom file was read, then the plans timed, then the file locked
    only to store them; two first runs on a fresh cache timed their own candidates
    and differed by 4e-16.  Now a second process cannot read the file while one
    plans (it waits, then takes these plans)."""
    import fcntl
    import os
    from fftpillar import fftsubstrate
    wisdom = tmp_path / "wisdom.json"
    seen = []
    real = fftsubstrate.FFTSubstrate._plan

    def plan(self, *args, **kwargs):
        fd = os.open(f"{wisdom}.lock", os.O_RDWR | os.O_CREAT)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            seen.append("free")
        except BlockingIOError:
            seen.append("held")
        finally:
            os.close(fd)
        return real(self, *args, **kwargs)
    monkeypatch.setattr(fftsubstrate.FFTSubstrate, "_plan", plan)
    fftsubstrate.FFTSubstrate(fp.Layer.patch((4, 4), 20e-6), fp.Material(), radius=5e-6,
                              wisdom_file=str(wisdom))
    assert seen == ["held"]
    assert json.loads(wisdom.read_text())["wisdom"]      # stored before the release


FFT_TINY = TINY + '[substrate]\nmode = "fft"\n'


@pytest.mark.slow
def test_two_first_runs_on_a_fresh_cache_are_bit_identical(tmp_path):
    """Two processes started together, sharing an empty cache folder, in FFT mode
    (FFTW_MEASURE): the same bytes (one plans, the other takes its plans).  On this
    872-site case the code before differed in 3 of 3 trials (up to 3.9e-16 of the
    largest shear stress)."""
    case = tmp_path / "fft.toml"
    case.write_text(LARGER.replace("travel = 4e-6", "travel = 2e-6")
                    + '[substrate]\nmode = "fft"\n')
    env = dict(__import__("os").environ, **{config.CACHE_ENV: str(tmp_path / "cache")})
    procs = [subprocess.Popen([sys.executable, "-m", "fftpillar", "run", str(case), "-o",
                               str(tmp_path / f"out{k}"), "-q"], env=env)
             for k in range(2)]
    assert [p.wait(timeout=600) for p in procs] == [0, 0]
    a, b = ((tmp_path / f"out{k}" / "curve.csv").read_bytes() for k in range(2))
    assert a == b


@pytest.mark.slow
def test_a_resume_after_the_cache_is_deleted_is_bit_identical(tmp_path):
    """A separate process resumes with the plans its checkpoint stored, whatever the
    (here: deleted) cache holds."""
    import shutil
    case = tmp_path / "fft.toml"
    case.write_text(FFT_TINY)
    env = dict(__import__("os").environ, **{config.CACHE_ENV: str(tmp_path / "cache")})

    def cli_run(*argv):
        subprocess.run([sys.executable, "-m", "fftpillar", "run", *map(str, argv), "-q"],
                       env=env, check=True, timeout=600)
    cli_run(case, "-o", tmp_path / "full")
    cli_run(case, "-o", tmp_path / "part", "--max-increments", "4")
    shutil.rmtree(tmp_path / "cache")
    cli_run("--resume", tmp_path / "part")
    assert ((tmp_path / "part" / "curve.csv").read_bytes()
            == (tmp_path / "full" / "curve.csv").read_bytes())


@pytest.mark.parametrize("legacy", [False, True])
def test_a_resume_continues_in_the_mode_it_started_in(tmp_path, monkeypatch, legacy):
    """A run file without [substrate] started dense (here: a higher crossover; before
    "auto", dense was the default at every size) resumes dense, although "auto" now
    takes FFT for its 872 sites: the checkpoint's ``mode`` decides (one written before
    this change: no FFTW wisdom in it means dense)."""
    from fftpillar import runner
    case = tmp_path / "larger.toml"
    case.write_text(LARGER + "[output]\ncheckpoint_every = 2\n")
    with monkeypatch.context() as m:
        m.setattr(substrate, "AUTO_FFT_SITES", 10**9)
        assert run("run", case, "-o", tmp_path / "full", "-q") == 0
        if legacy:
            real = runner._checkpoint_meta
            m.setattr(runner, "_checkpoint_meta", lambda plan, ck: {
                k: v for k, v in real(plan, ck).items() if k != "mode"})
        assert run("run", case, "-o", tmp_path / "part", "-q", "--max-increments", "3") == 0
    assert ("mode" in fio.read_checkpoint(tmp_path / "part").meta) is not legacy
    assert config.loads(LARGER).substrate.mode == "fft"
    assert run("run", case, "--resume", tmp_path / "part", "-q") == 0
    assert fio.read_summary(tmp_path / "part")["mode"] == "dense"
    assert ((tmp_path / "part" / "curve.csv").read_bytes()
            == (tmp_path / "full" / "curve.csv").read_bytes())


def test_islide_names_a_state_of_the_wrong_type():
    # issue 23: islide(state="x") raised a TypeError ("'str' object has no attribute
    # 'index'"); it is a ValueError naming the parameter and what was expected
    iface = fp.Interface.open((3, 3), (6, 6), 20e-6, radius=5e-6, height=16e-6)
    model = fp.Model(iface, fp.BeamLaw(h_c=8e-6), fp.Material(), mode="dense")
    gen = fp.islide(model, fp.Drive(travel=1e-6, step=0.5e-6), fp.Relaxation(), state="x")
    with pytest.raises(ValueError, match="state: got str; expected a State"):
        next(gen)
