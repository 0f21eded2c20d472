"""Never lose a finished result (issue 23, "Data loss"): the scripted cases of
tests/hostile/dataloss.toml (format at its top), run through the command line, plus
the cases a script cannot express (a second process during a sweep, the Python API).

Each script runs a tiny case (milliseconds per increment); the load-control ones run
its window search (about seven slides), so the file takes some seconds.
"""

import json
import os
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fftpillar import cli, config, io as fio, resources
from cases import TINY

CORPUS = Path(__file__).parent / "hostile" / "dataloss.toml"
CASES = tomllib.loads(CORPUS.read_text())["case"]
#: window-mode load control on TINY: 300 Pa is reached between h_c = 0.8 and 16 um
LC = TINY.replace("[drive]\n", "[drive]\nnormal_stress = 300.0\n")
BASES = {"tiny": TINY, "lc": LC}


def _dotted(obj, key):
    for part in key.split("."):
        obj = obj[part]
    return obj


def _step(step, tmp: Path, case_file: Path, capsys, held: list, monkeypatch) -> None:
    if "argv" in step:
        argv = [a.replace("{case}", str(case_file)).replace("{tmp}", str(tmp))
                for a in step["argv"]]
        capsys.readouterr()
        status = cli.main(argv)
        err = capsys.readouterr().err
        assert "Traceback" not in err, err
        assert status == step.get("status", 0), (argv, status, err)
        if "error" in step:
            last = err.strip().splitlines()[-1]
            assert ": error: " in last and step["error"] in last, err
            assert len(err.strip().splitlines()) == 1, err
        if "stderr" in step:
            assert step["stderr"] in err, err
    elif "truncate" in step:
        paths = sorted(tmp.glob(step["truncate"]))
        assert paths, step
        for p in paths:
            p.write_bytes(p.read_bytes()[:step["size"]])
    elif "delete" in step:
        paths = sorted(tmp.glob(step["delete"]))
        assert paths, step
        for p in paths:
            p.unlink()
    elif "copy" in step:
        a, b = step["copy"]
        shutil.copyfile(tmp / a, tmp / b)
    elif "npz_member" in step:          # replace one member of an .npz file
        for path in sorted(tmp.glob(step["npz_member"])):
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
            data[step["member"]] = np.array(step["text"])
            with open(path, "wb") as f:
                np.savez(f, **data)
    elif "compare" in step:             # two files hold the same bytes
        a, b = step["compare"]
        assert (tmp / a).read_bytes() == (tmp / b).read_bytes(), (a, b)
    elif "npz_key" in step:             # an .npz member equals a list
        with np.load(tmp / step["npz_key"], allow_pickle=False) as z:
            assert z[step["key"]].tolist() == step["value"], z[step["key"]]
    elif "write" in step:
        (tmp / step["write"]).parent.mkdir(parents=True, exist_ok=True)
        (tmp / step["write"]).write_text(step["text"])
    elif "edit" in step:
        text = case_file.read_text()
        for old, new in step["edit"]:
            assert old in text, old
            text = text.replace(old, new, 1)
        case_file.write_text(text)
    elif "env" in step:
        for k, v in step["env"].items():
            monkeypatch.setenv(k, v.replace("{tmp}", str(tmp)))
    elif "hold_lock" in step:
        held.append(fio.OutdirLock(tmp / step["hold_lock"]).acquire())
    elif "json" in step:
        data = json.loads((tmp / step["json"]).read_text())
        got = _dotted(data, step["key"])
        if "contains" in step:
            assert step["contains"] in json.dumps(got), got
        else:
            assert got == step["value"], got
    else:
        raise AssertionError(f"unknown step {step}")


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_no_finished_result_is_lost(case, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(resources.MEMORY_ENV, raising=False)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "case").mkdir()
    case_file = tmp_path / "case" / "tiny.toml"
    case_file.write_text(BASES[case.get("run", "tiny")] + case.get("append", ""))
    held = []
    try:
        for step in case["step"]:
            _step(step, tmp_path, case_file, capsys, held, monkeypatch)
    finally:
        for lock in held:
            lock.release()
    for pattern in case.get("exists", []):
        assert list(tmp_path.glob(pattern)), pattern
    for pattern in case.get("absent", []):
        assert not list(tmp_path.glob(pattern)), (pattern, list(tmp_path.glob(pattern)))


def test_the_corpus_covers_every_data_loss_item():
    ids = " ".join(c["id"] for c in CASES)
    for word in ("resume", "force", "sweep", "max-increments", "killed", "snapshot"):
        assert word in ids, word


def test_a_run_into_a_sweep_folder_during_the_sweep_is_refused(tmp_path, monkeypatch,
                                                               capsys):
    # the sweep holds OUTDIR's lock while its cases run: a `run --force` into it from
    # another process (here: called from inside the mapper, on another descriptor)
    # is refused, and the sweep's cases and sweep.csv stay
    from fftpillar import commands
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "sw.toml").write_text('base = "tiny.toml"\nworkers = 1\n'
                                      '[sweep]\nh_c = [7e-6, 8e-6]\n')
    sw = tmp_path / "sw"
    seen = {}
    real = commands._map_local

    def mapper(texts, base_dir, workers, **options):
        for k, item in enumerate(real(texts, base_dir, 1, **options)):
            if k == 1:
                seen["status"] = cli.main(["run", str(tmp_path / "tiny.toml"), "-o",
                                           str(sw), "-q", "--force"])
                seen["err"] = capsys.readouterr().err
            yield item

    monkeypatch.setattr(commands, "_map_local", mapper)
    assert cli.main(["sweep", str(tmp_path / "sw.toml"), "-o", str(sw), "-q"]) == 0
    assert seen["status"] == 1 and "another fftpillar run" in seen["err"], seen
    assert len(list((sw / "cases").glob("*/summary.json"))) == 2
    assert (sw / "sweep.csv").read_text().count("\n") == 3


def test_the_python_api_keeps_the_old_results_on_a_failed_force(tmp_path, monkeypatch):
    # the same session object as the command line: a forced rerun that fails while
    # building the model leaves the previous complete run as it was
    from fftpillar import session as runner
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    out = tmp_path / "out"
    spec = config.loads(TINY, source="tiny", base_dir=tmp_path)
    summary, code = runner.run(spec, out)
    assert code == 0 and summary["status"] == "complete"
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    bad = config.loads(TINY.replace("[output]", '[substrate]\nmode = "fft"\n'
                                    'options = {eta = 1.0}\n[output]'),
                       source="bad", base_dir=tmp_path)
    with pytest.raises(ValueError, match="eta"):
        runner.run(bad, out, force=True)
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before
    with pytest.raises(ValueError, match="not empty"):
        runner.run(spec, out)


def test_a_budget_that_ends_at_the_last_increment_completes_the_run(tmp_path,
                                                                    monkeypatch):
    # issue 23, data loss 4: --max-increments N with N the total used to leave
    # "incomplete" for good; now the run is complete at once
    from fftpillar import session
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    spec = config.loads(TINY, source="tiny", base_dir=tmp_path)
    summary, code = session.run(spec, tmp_path / "out", max_increments=9)  # all 9
    assert code == 0 and summary["status"] == "complete"
    assert sorted(os.listdir(tmp_path / "out")) == sorted(
        ["run.toml", "curve.csv", "fields.npz", "summary.json", fio.CHECKPOINT,
         fio.CHECKPOINT_PREV])


def test_a_resume_with_one_increment_left_computes_it(tmp_path, monkeypatch):
    # kills the mutant "completed(): checkpoint.index + 2 >= planned" (issue 22): a
    # resume with one increment left must compute it, not take the run as done
    from fftpillar import runner, session
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    out = tmp_path / "out"
    spec = config.loads(TINY, source="tiny", base_dir=tmp_path)
    summary, _ = session.run(spec, out, max_increments=8)        # 8 of 9
    assert summary["status"] == "incomplete" and summary["n_increments"] == 8
    plan = runner.prepare(spec)
    ck = fio.read_checkpoint(out)
    assert ck.index == 7 and not runner.completed(ck, plan)
    summary, code = session.run(None, out, resume=True)
    assert code == 0 and summary["status"] == "complete"
    assert summary["n_increments"] == 9 and fio.read_checkpoint(out).index == 8
    # the resumed curve equals an uninterrupted run's, byte for byte
    session.run(spec, tmp_path / "ref")
    assert (out / "curve.csv").read_bytes() == (tmp_path / "ref" / "curve.csv").read_bytes()


def test_the_python_sweep_api_holds_the_lock_too(tmp_path, monkeypatch):
    # sweep.run_sweep without a session takes OUTDIR's lock itself: while another
    # process holds it, the sweep is refused before writing anything
    from fftpillar import sweep
    monkeypatch.setenv(config.CACHE_ENV, str(tmp_path / "cache"))
    (tmp_path / "tiny.toml").write_text(TINY)
    (tmp_path / "sw.toml").write_text('base = "tiny.toml"\n[sweep]\nh_c = [8e-6]\n')
    plan = sweep.load_sweep(tmp_path / "sw.toml")
    out = tmp_path / "sw"
    out.mkdir()

    def mapper(texts, base_dir):
        raise AssertionError("no case may start")

    with fio.OutdirLock(out):
        with pytest.raises(fio.OutdirLocked, match="another fftpillar run"):
            sweep.run_sweep(plan, out, mapper=mapper)
    assert sorted(os.listdir(out)) == []
