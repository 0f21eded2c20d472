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


def _sweep_process(sw, out, **popen):
    """``fftpillar sweep SW -o OUT`` of this checkout in a child process (pipes,
    text); ``popen``: further arguments of :class:`subprocess.Popen`."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [os.path.dirname(os.path.dirname(cli.__file__))]
        + os.environ.get("PYTHONPATH", "").split(os.pathsep)))
    return subprocess.Popen([sys.executable, "-m", "fftpillar", "sweep", str(sw), "-o",
                             str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, **popen)


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigint_on_a_real_sweep_is_clean(files):
    tmp, sw = files
    sw.write_text(SWEEP.replace("normal_stress = [2000.0, 4000.0]",
                                "h_c = [6e-6, 7e-6, 8e-6, 9e-6, 10e-6]")
                  .replace("travel = 2e-6", "travel = 40e-6"))
    out = tmp / "sig"
    # SIGINT at its default in the child: a test run started in the background of a
    # non-interactive shell (as CI may be) inherits SIGINT ignored, and Python then
    # keeps ignoring it
    proc = _sweep_process(sw, out, preexec_fn=_default_sigint)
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


# ------------------------------------------------- issue 23: hangs of a sweep
def _children(pid: int) -> set:
    """The pids of a process's children (Linux /proc)."""
    out = set()
    for task in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{task}/children") as f:
                out |= {int(x) for x in f.read().split()}
        except OSError:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"   # a zombie is dead
    except OSError:
        return False


def _kill_leftovers(proc, pids) -> None:
    """After a failed assertion: end the sweep and the processes it started."""
    for pid in [proc.pid, *pids]:
        if _alive(pid):
            os.kill(pid, signal.SIGKILL)
    proc.communicate(timeout=30)


def _start_long_sweep(tmp, sw):
    sw.write_text(SWEEP.replace("normal_stress = [2000.0, 4000.0]",
                                "h_c = [6e-6, 7e-6, 8e-6, 9e-6, 10e-6]")
                  .replace("travel = 2e-6", "travel = 400e-6")
                  .replace("workers = 1", "workers = 2"))
    out = tmp / "sig"
    proc = _sweep_process(sw, out, start_new_session=True)
    t0 = time.time()
    workers = set()
    while time.time() - t0 < 120 and len(workers) < 2:   # both workers started
        workers = {p for p in _children(proc.pid)
                   if "resource_tracker" not in open(f"/proc/{p}/cmdline").read()}
        time.sleep(0.1)
    assert len(workers) >= 2, "the sweep's workers did not start"
    time.sleep(1.0)                          # the workers are inside their cases
    return proc, workers


@pytest.mark.slow
def test_sigterm_of_a_sweep_is_handled_like_sigint(files):
    # On main, SIGTERM killed the parent with a traceback-free death but left the
    # workers running.  Now: exit 128 + 15, the interrupted line, no worker left.
    tmp, sw = files
    proc, workers = _start_long_sweep(tmp, sw)
    try:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 143, err
        assert "Traceback" not in err
        assert err.strip().splitlines()[-1].startswith("fftpillar sweep: interrupted: ")
        t0 = time.time()
        while time.time() - t0 < 10 and any(_alive(p) for p in workers):
            time.sleep(0.1)
        assert not any(_alive(p) for p in workers)
    finally:
        _kill_leftovers(proc, workers)


@pytest.mark.slow
def test_the_workers_die_with_a_killed_sweep(files):
    # SIGKILL of the parent: no handler runs.  On main the workers and the resource
    # tracker lived on with the parent's stdout open (communicate() never returned).
    tmp, sw = files
    proc, workers = _start_long_sweep(tmp, sw)
    tracker_and_workers = _children(proc.pid)
    try:
        proc.kill()
        proc.communicate(timeout=30)      # EOF: nobody holds stdout/stderr any more
        t0 = time.time()
        while time.time() - t0 < 10 and any(_alive(p) for p in tracker_and_workers):
            time.sleep(0.1)
        assert not any(_alive(p) for p in tracker_and_workers)
    finally:
        _kill_leftovers(proc, tracker_and_workers)


def test_a_large_sweep_reports_progress_while_it_checks_its_cases(files, monkeypatch,
                                                                  capsys):
    # On main a 100,000-case sweep printed nothing for over 3 minutes before its
    # first case.  The checks now say what they do, at most every 2 s; the clock
    # is advanced 3 s per call here so that every case prints.
    tmp, sw = files
    sw.write_text(SWEEP.replace("normal_stress = [2000.0, 4000.0]", "h_c = [8e-6, 9e-6]"))
    seen = []
    plan = sweep.load_sweep(sw, progress=lambda k, n: seen.append((k, n)))
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)] and len(plan.cases) == 4
    clock = iter(range(0, 10_000, 3))
    monkeypatch.setattr(commands.time, "perf_counter", lambda: float(next(clock)))
    monkeypatch.setattr(commands, "_map_local",
                        lambda texts, base_dir, workers, **kw: iter(()))
    run("sweep", sw, "-o", tmp / "p")
    err = capsys.readouterr().err
    assert "sweep: reading 4/4 cases" in err and "sweep: checked 4/4 cases" in err
    assert err.index("checked 4/4") < err.index("sweep: 4 case(s) on")
