"""fftpillar.sweep: the normal-stress axis, progress, Ctrl-C, --resume, plot of a sweep folder."""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from fftpillar import cli, commands, config, sweep
from fftpillar import io as fio

from cases import TINY

# The tiny case with the default bending law; its mean normal stress rises with h_c
# from 0 to ~10 kPa (tests/test_loadcontrol.py), so 2 and 4 kPa are reachable.
BASE = TINY.replace('law = "beam"', 'law = "bending"')

SWEEP = """\
description = "tiny load-controlled sweep"
base = "tiny.toml"
workers = 1
[sweep]
theta_deg = [0.0, 5.0]
normal_stress = [2000.0, 4000.0]
[drive]
travel = 2e-6
"""


@pytest.fixture
def files(tmp_path):
    (tmp_path / "tiny.toml").write_text(BASE)
    sw = tmp_path / "sweep.toml"
    sw.write_text(SWEEP)
    return tmp_path, sw


@pytest.fixture
def in_process(monkeypatch):
    """Run the cases in this process (no worker start-up); record what was asked."""
    asked = []

    def fake(texts, base_dir, workers, trial_cache=None):
        asked.append(len(texts))
        return (sweep.run_case(t, base_dir, trial_cache) for t in texts)
    monkeypatch.setattr(commands, "_map_local", fake)
    return asked


def run(*argv):
    return cli.main([str(a) for a in argv])


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_normal_stress_axis_progress_and_plot(files, in_process, capsys):
    tmp, sw = files
    out = tmp / "sw"
    assert run("sweep", sw, "-o", out) == 0
    err = capsys.readouterr().err
    # progress: cases done out of the total, with an ETA
    assert "[1/4] theta0_lam1.006_sn2000:" in err and "[4/4]" in err and "eta" in err
    rows = read_rows(out / "sweep.csv")
    assert [r["case"] for r in rows] == ["theta0_lam1.006_sn2000", "theta0_lam1.006_sn4000",
                                         "theta5_lam1.006_sn2000", "theta5_lam1.006_sn4000"]
    for r in rows:
        target = float(r["target_normal_stress"])
        assert r["status"] == "complete" and r["load_held"] == "1"
        assert abs(float(r["mean_normal_stress"]) - target) <= 0.02 * target
        assert 0 < float(r["h_c"]) <= 16e-6
    # the slides of the h_c searches are shared: each (theta, h_c) once in trials/
    evals, total = set(), 0
    for r in rows:
        lc = fio.read_summary(out / "cases" / r["case"])["load_control"]
        total += len(lc["trials"])
        evals |= {(r["theta_deg"], t["h_c"]) for t in lc["trials"]}
    assert len(list((out / "trials").iterdir())) == len(evals) <= total - 4
    # the h_c found rises with the target at fixed theta (sigma_n rises with h_c)
    assert float(rows[1]["h_c"]) > float(rows[0]["h_c"])
    spec = config.load(out / "cases" / "theta5_lam1.006_sn4000" / "run.toml")
    assert spec.drive.normal_stress == 4000.0 and spec.geometry.theta_deg == 5.0
    # plot on the sweep folder
    (out / "friction_vs_normal.png").unlink()
    assert run("plot", out) == 0
    assert (out / "friction_vs_normal.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_ctrl_c_leaves_partial_csv_and_resume_runs_only_the_missing(files, in_process,
                                                                     monkeypatch, capsys):
    tmp, sw = files
    sw.write_text(SWEEP.replace("normal_stress = [2000.0, 4000.0]", "h_c = [8e-6, 9e-6]"))
    assert run("sweep", sw, "-o", tmp / "full", "-q", "--workers", "1") == 0
    asked = []

    def interrupted(texts, base_dir, workers):
        asked.append(len(texts))
        yield sweep.run_case(texts[0], base_dir)
        raise KeyboardInterrupt
    monkeypatch.setattr(commands, "_map_local", interrupted)
    part = tmp / "part"
    assert run("sweep", sw, "-o", part, "-q") == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "interrupted: 1/4 cases done" in err
    assert f"resume with: fftpillar sweep --resume {part}" in err
    assert len(read_rows(part / "sweep.csv")) == 1

    def recorded(texts, base_dir, workers):
        asked.append(len(texts))
        return (sweep.run_case(t, base_dir) for t in texts)
    monkeypatch.setattr(commands, "_map_local", recorded)
    assert run("sweep", "--resume", part, "-q") == 0
    assert asked == [4, 3]                 # only the three missing cases ran
    assert (part / "sweep.csv").read_bytes() == (tmp / "full" / "sweep.csv").read_bytes()
    for name in os.listdir(tmp / "full" / "cases"):
        assert (part / "cases" / name / "curve.csv").read_bytes() == (
            tmp / "full" / "cases" / name / "curve.csv").read_bytes()
    # a finished sweep resumes to nothing
    assert run("sweep", "--resume", part, "-q") == 0
    assert asked[-1] == 0


def test_sigint_on_a_real_sweep_is_clean(files):
    tmp, sw = files
    sw.write_text(SWEEP.replace("normal_stress = [2000.0, 4000.0]",
                                "h_c = [6e-6, 7e-6, 8e-6, 9e-6, 10e-6]")
                  .replace("travel = 2e-6", "travel = 40e-6"))
    out = tmp / "sig"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(os.path.dirname(cli.__file__))]
        + os.environ.get("PYTHONPATH", "").split(os.pathsep)))
    proc = subprocess.Popen([sys.executable, "-m", "fftpillar", "sweep", str(sw), "-o",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    t0 = time.time()
    while time.time() - t0 < 60:       # wait until the first case is finished
        if (out / "sweep.csv").exists() and len(read_rows(out / "sweep.csv")) >= 1:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("fftpillar sweep: interrupted: ")
    n = len(read_rows(out / "sweep.csv"))
    assert 1 <= n < 10


def test_sweep_file_errors(files, capsys):
    tmp, sw = files
    sw.write_text(SWEEP.replace("[sweep]", "[sweep]\nh_c = [8e-6]"))
    assert run("sweep", sw, "-o", tmp / "a") == 1
    err = capsys.readouterr().err
    assert "[sweep] h_c, normal_stress: give one of them" in err and err.count("\n") == 1
    assert run("sweep", "--resume", tmp) == 1
    assert "not a sweep folder" in capsys.readouterr().err


def test_refused_target_is_a_row_not_a_crash(files, in_process):
    tmp, sw = files
    sw.write_text(SWEEP.replace("normal_stress = [2000.0, 4000.0]",
                                "normal_stress = [2000.0, 1e6]")
                  .replace("theta_deg = [0.0, 5.0]", "theta_deg = [5.0]"))
    assert run("sweep", sw, "-o", tmp / "r", "-q") == 3
    rows = read_rows(tmp / "r" / "sweep.csv")
    assert [r["status"] for r in rows] == ["complete", "refused"]
    assert rows[1]["friction_stress"] == "" and rows[1]["load_held"] == "0"
