"""The command line on tiny cases: run, resume, refusals, sweep, validate, info."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from fftpillar import cli, commands, config
from fftpillar import io as fio

# A tiny open case with contacts at every increment: 9 increments, checkpoints every 3.
from cases import TINY


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))


@pytest.fixture
def case(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


def run(*argv):
    return cli.main([str(a) for a in argv])


class _Killed(BaseException):
    """Stands in for SIGKILL: nothing in fftpillar catches it."""


def kill_at(monkeypatch, index):
    original = commands.Progress.__call__

    def call(self, inc):
        original(self, inc)
        if inc.index == index:
            raise _Killed
    monkeypatch.setattr(commands.Progress, "__call__", call)


def test_python_m_help():
    out = subprocess.run([sys.executable, "-m", "fftpillar", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0
    for cmd in ("run", "plot", "validate", "sweep", "examples", "info"):
        assert cmd in out.stdout


def test_run_writes_all_outputs(case, tmp_path, capsys):
    out = tmp_path / "out"
    assert run("run", case, "-o", out, "--quiet") == 0
    assert capsys.readouterr().err == ""  # --quiet: nothing
    for name in ("curve.csv", "fields.npz", "summary.json", "run.toml", "checkpoint.npz"):
        assert (out / name).exists(), name
    assert not (out / fio.SNAPSHOT_DIR).exists()  # gathered into fields.npz
    assert (out / "run.toml").read_bytes() == case.read_bytes()
    c = fio.read_curve(out / "curve.csv")
    assert c["index"].tolist() == list(range(9))
    assert c["converged"].all() and (c["n_contacts"] > 0).all()
    s = fio.read_summary(out)
    assert s["status"] == "complete" and s["n_not_converged"] == 0
    assert s["geometry"]["n_top"] == 9 and s["geometry"]["n_bottom"] == 36
    assert s["geometry"]["theta_deg"] == pytest.approx(5.0)
    assert s["geometry"]["lam"] == 1.006 and s["mode"] == "dense"
    for k in ("fftpillar", "numpy", "scipy", "pyfftw"):
        assert s["versions"][k]
    assert s["steady_window"] == [2e-6, 4e-6]
    sel = (c["drive"] >= 2e-6 - 1e-18)
    assert s["friction_stress"] == pytest.approx(c["shear_stress"][sel].mean(), rel=1e-12)
    f = fio.read_fields(out)
    assert f["snapshot_index"].tolist() == [0, 2, 4, 6, 8]
    assert f["u"].shape == (5, 9, 2) and f["relative_shear"].shape == (5, 9)
    assert len(f["seconds"]) == 9 and f["metadata"]["status"] == "complete"


def test_progress_lines_when_not_a_terminal(case, tmp_path, capsys):
    assert run("run", case, "-o", tmp_path / "out") == 0
    err = capsys.readouterr().err
    assert "increment 8/8" in err and "tau=" in err and "iterations=" in err


def test_existing_output_is_not_overwritten_without_force(case, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert run("run", case, "-o", out, "-q") == 1
    err = capsys.readouterr().err.strip()
    assert "--force" in err and len(err.splitlines()) == 1
    assert sorted(os.listdir(out)) == ["keep.txt"]
    assert run("run", case, "-o", out, "-q", "--force") == 0
    assert (out / "keep.txt").read_text() == "mine"  # --force removes only our files
    assert (out / "curve.csv").exists()


def test_killed_run_resumes_to_the_same_curve(case, tmp_path, monkeypatch):
    full, part = tmp_path / "full", tmp_path / "part"
    assert run("run", case, "-o", full, "-q") == 0
    kill_at(monkeypatch, 5)  # last checkpoint before the kill: increment 3
    with pytest.raises(_Killed):
        run("run", case, "-o", part, "-q")
    monkeypatch.undo()
    assert fio.read_checkpoint(part).index == 3
    assert fio.read_curve(part / "curve.csv")["index"].tolist() == [0, 1, 2, 3]
    assert run("run", "--resume", part, "-q") == 0
    assert (part / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()
    a, b = fio.read_fields(full), fio.read_fields(part)
    for key in ("snapshot_index", "u", "v", "relative_shear"):
        np.testing.assert_array_equal(a[key], b[key])
    s = fio.read_summary(part)
    assert s["status"] == "complete" and s["resumed_from"] == 3
    assert s["timings"]["sessions"] == 2


def test_max_increments_stops_resumably(case, tmp_path, capsys):
    full, part = tmp_path / "full", tmp_path / "part"
    assert run("run", case, "-o", full, "-q") == 0
    assert run("run", case, "-o", part, "--max-increments", "4") == 0
    out = capsys.readouterr().out
    assert "incomplete" in out and f"--resume {part}" in out
    assert fio.read_summary(part)["status"] == "incomplete"
    assert fio.read_checkpoint(part).index == 3
    assert run("run", "--resume", part, "-q", "--max-increments", "2") == 0
    assert fio.read_checkpoint(part).index == 5
    assert run("run", case, "--resume", part, "-q") == 0
    assert (part / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()
    # resuming a finished run is a no-op that keeps the results
    assert run("run", "--resume", part, "-q") == 0
    assert (part / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()


def test_sigterm_checkpoints_the_current_increment(case, tmp_path, monkeypatch):
    full, part = tmp_path / "full", tmp_path / "part"
    assert run("run", case, "-o", full, "-q") == 0
    original = commands.Progress.__call__

    def call(self, inc):
        original(self, inc)
        if inc.index == 4:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # let the handler run
    monkeypatch.setattr(commands.Progress, "__call__", call)
    assert run("run", case, "-o", part, "-q") == 128 + signal.SIGTERM
    monkeypatch.undo()
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # handlers restored
    assert fio.read_checkpoint(part).index == 4
    assert "SIGTERM" in fio.read_summary(part)["message"]
    assert run("run", "--resume", part, "-q") == 0
    assert (part / "curve.csv").read_bytes() == (full / "curve.csv").read_bytes()


def test_resume_with_a_changed_run_file_is_refused(case, tmp_path, capsys):
    out = tmp_path / "out"
    assert run("run", case, "-o", out, "-q", "--max-increments", "2") == 0
    changed = tmp_path / "changed.toml"
    changed.write_text(TINY.replace("h_c = 8e-6", "h_c = 7e-6"))
    capsys.readouterr()
    assert run("run", changed, "--resume", out, "-q") == 1
    err = capsys.readouterr().err.strip()
    assert "differs" in err and "refusing to resume" in err and len(err.splitlines()) == 1
    # editing the stored copy is caught too
    (out / "run.toml").write_text(TINY + "\n# edited\n")
    assert run("run", "--resume", out, "-q") == 1
    assert "differs" in capsys.readouterr().err
    # the original file still resumes
    assert run("run", case, "--resume", out, "-q") == 0


def test_resume_needs_a_checkpoint(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert run("run", "--resume", tmp_path / "empty") == 1
    assert "no readable checkpoint" in capsys.readouterr().err


@pytest.mark.parametrize("edit, key", [
    (("[drive]", "[drive]\nspeed = 3"), "speed"),
    (("travel = 4e-6", 'travel = "far"'), "travel"),
    (("poisson = 0.5", "poisson = 0.9"), "poisson"),
])
def test_malformed_run_file_is_a_one_line_cli_error(tmp_path, capsys, edit, key):
    p = tmp_path / "bad.toml"
    p.write_text(TINY.replace(*edit))
    assert run("run", p, "-o", tmp_path / "out") == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and key in err and str(p) in err
    assert err.startswith("fftpillar run: error:")
    assert not (tmp_path / "out").exists()  # nothing written before validation


def test_examples_list_and_show(capsys):
    assert run("examples") == 0
    out = capsys.readouterr().out
    for name in config.example_names():
        assert name in out
    assert run("examples", "--show", "small") == 0
    assert capsys.readouterr().out == config.example_path("small").read_text()
    assert run("examples", "--show", "nope") == 1


def test_run_example_mm(tmp_path, capsys):
    """The one-pillar mm-scale example, shortened through a sweep-free copy."""
    data = config.load(config.example_path("mm-5x5")).data
    data["drive"]["travel"] = 10 * data["drive"]["step"]
    p = tmp_path / "mm.toml"
    p.write_text(config.dumps(data))
    assert run("run", p, "-o", tmp_path / "mm", "-q") == 0
    c = fio.read_curve(tmp_path / "mm" / "curve.csv")
    assert c["converged"].all() and len(c["index"]) == 11


def test_info(capsys):
    assert run("info") == 0
    out = capsys.readouterr().out
    assert "numpy" in out and "FFTW threads" in out and "cache" in out


SWEEP = """\
description = "tiny sweep"
base = "tiny.toml"
workers = 2
[sweep]
theta_deg = [0.0, 5.0]
h_c = [6e-6, 8e-6]
[drive]
travel = 1e-6
"""


def test_sweep_local(case, tmp_path, capsys):
    sw = tmp_path / "sweep.toml"
    sw.write_text(SWEEP)
    out = tmp_path / "sw"
    assert run("sweep", sw, "-o", out, "-q") == 0
    lines = (out / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("case,theta_deg,lam,h_c,friction_stress")
    assert len(lines) == 5
    assert (out / "friction_vs_normal.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "sweep.toml").read_bytes() == sw.read_bytes()
    cases = sorted(p.name for p in (out / "cases").iterdir())
    assert len(cases) == 4
    # each case's run.toml is a valid run file with the swept values
    spec = config.load(out / "cases" / "theta5_lam1.006_hc6e-06" / "run.toml")
    assert spec.geometry.theta_deg == 5.0 and spec.law.h_c == 6e-6
    assert spec.drive.travel == 1e-6
    # a single case run with `fftpillar run` gives the same curve
    assert run("run", out / "cases" / "theta5_lam1.006_hc6e-06" / "run.toml", "-o",
               tmp_path / "single", "-q") == 0
    assert (tmp_path / "single" / "curve.csv").read_bytes() == (
        out / "cases" / "theta5_lam1.006_hc6e-06" / "curve.csv").read_bytes()


def test_sweep_rejects_unknown_keys(case, tmp_path, capsys):
    sw = tmp_path / "sweep.toml"
    sw.write_text(SWEEP.replace("h_c = [", "hc = ["))
    assert run("sweep", sw, "-o", tmp_path / "sw") == 1
    assert "[sweep] hc: unknown key" in capsys.readouterr().err


def test_sweep_on_dask_matches_local(case, tmp_path):
    import distributed          # a declared test dependency (pyproject's test extra): no skip
    sw = tmp_path / "sweep.toml"
    sw.write_text(SWEEP.replace("h_c = [6e-6, 8e-6]", "h_c = [8e-6]"))
    assert run("sweep", sw, "-o", tmp_path / "local", "-q", "--workers", "1") == 0
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=2,
                                  dashboard_address=None) as cluster:
        assert run("sweep", sw, "-o", tmp_path / "dask", "-q", "--scheduler",
                   cluster.scheduler_address) == 0
    assert (tmp_path / "dask" / "sweep.csv").read_bytes() == (
        tmp_path / "local" / "sweep.csv").read_bytes()
    for name in os.listdir(tmp_path / "local" / "cases"):
        assert (tmp_path / "dask" / "cases" / name / "curve.csv").read_bytes() == (
            tmp_path / "local" / "cases" / name / "curve.csv").read_bytes()


def test_fft_mode_matches_dense_on_the_tiny_case(case, tmp_path):
    fft = tmp_path / "fft.toml"
    fft.write_text(TINY + '[substrate]\nmode = "fft"\noptions = {threads = 1}\n')
    assert run("run", case, "-o", tmp_path / "d", "-q") == 0
    assert run("run", fft, "-o", tmp_path / "f", "-q") == 0
    d, f = fio.read_curve(tmp_path / "d" / "curve.csv"), fio.read_curve(tmp_path / "f" /
                                                                          "curve.csv")
    # both relax to ftol = 1e-6 k_sii R of the same equilibrium: stresses agree to
    # ~1e-6 relative (validate checks the operators themselves to ~1e-15)
    np.testing.assert_allclose(f["shear_stress"], d["shear_stress"], rtol=1e-5)
    assert fio.read_summary(tmp_path / "f")["mode"] == "fft"


def test_periodic_case_runs_and_plots(tmp_path):
    p = tmp_path / "per.toml"
    p.write_text('[geometry]\nkind = "periodic"\ntheta_deg = 5.0\nlam = 1.0\ntol = 1e-3\n'
                 '[material]\nthickness = 1e-3\n[contact]\nlaw = "beam"\nh_c = 8e-6\n'
                 '[drive]\ntravel = 1e-6\nstep = 0.5e-6\n[substrate]\nmode = "fft"\n')
    out = tmp_path / "per"
    assert run("run", p, "-o", out, "-q") == 0
    s = fio.read_summary(out)
    g = s["geometry"]
    assert g["kind"] == "periodic" and g["n_top"] == g["n_bottom"] == 265
    assert g["supercell"]["strain"] <= 1e-3 and abs(g["theta_deg"] - 5.0) < 0.05
    assert s["n_not_converged"] == 0
    assert cli.main(["plot", str(out), "--dpi", "40"]) == 0


def test_progress_bar_mode_writes_a_tqdm_bar():
    import io as _io

    class Inc:
        index, drive, shear_stress, iterations, residual, converged = 0, 0.0, 1.0, 5, 0., True
    buf = _io.StringIO()
    p = commands.Progress(3, mode="bar", stream=buf)
    for k in range(3):
        Inc.index = k
        p(Inc)
    p.close()
    text = buf.getvalue()
    assert "3/3" in text and "it=5" in text and "tau=" in text
    quiet = _io.StringIO()
    q = commands.Progress.auto(3, quiet=True, stream=quiet)
    q(Inc)
    q.note("x")
    assert quiet.getvalue() == ""


def test_curve_table_samples_first_and_last_increments():
    from fftpillar.commands import curve_table
    n = 21
    curve = {"drive": np.linspace(0, 10e-6, n), "shear_stress": np.arange(n) * 1.5,
             "normal_stress": -np.arange(n) * 0.5, "n_contacts": np.full(n, 3),
             "iterations": np.arange(n), "converged": np.arange(n) != 7}
    lines = curve_table(curve, rows=5).splitlines()
    assert lines[0].split() == ["drive_um", "shear_stress_Pa", "normal_stress_Pa",
                                "contacts", "iterations", "converged"]
    assert len(lines) == 6
    assert lines[1].split()[:2] == ["0.000", "0"] and lines[-1].split()[:2] == ["10.000", "30"]
    assert curve_table({k: v[:0] for k, v in curve.items()}) == "(no increments recorded)"


def test_cli_module_only_parses_and_dispatches():
    # issue 16: cli.py builds the parser and dispatches; every subcommand's
    # implementation is a cmd_* function of fftpillar.commands
    import ast
    parser = cli.build_parser()
    sub = parser._subparsers._group_actions[0].choices
    assert set(sub) == {"run", "plot", "validate", "sweep", "fit-law", "pair-table",
                        "examples", "info", "dislocations", "export"}
    for name, sp in sub.items():
        # the name of the cmd_* function: commands is imported when one runs (issue
        # 23: --version and --help without numpy)
        func = getattr(commands, sp.get_default("func"))
        assert func.__module__ == "fftpillar.commands", name
        assert func is getattr(commands, "cmd_" + name.replace("-", "_")), name
    tree = ast.parse(open(cli.__file__, encoding="utf-8").read())
    defined = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.ClassDef))}
    assert defined == {"_HelpFormatter", "_add_run", "_add_plot", "_add_validate",
                       "_add_sweep", "_add_pair_table", "_add_dislocations", "_add_export",
                       "build_parser", "_positive_int", "main", "_error", "resources_env"}
