"""The hostile-input corpus (tests/hostile/cases.toml): every bad input fails with one
line naming the problem, and leaves nothing on disk.

The cases are data; this file only runs them (the format is described at the top of
the corpus).  Almost all of them fail in validation, before any model is built, so
the whole corpus runs in a few seconds.
"""

import os
import re
import tomllib
from pathlib import Path

import pytest

import fftpillar as fp
from fftpillar import cli, config, lattice, resources
from cases import TINY

CORPUS = Path(__file__).parent / "hostile" / "cases.toml"
CASES = tomllib.loads(CORPUS.read_text())["case"]


def _files(root: Path) -> list:
    return sorted(str(p.relative_to(root)) + ("/" if p.is_dir() else "")
                  for p in root.rglob("*"))


def _table_span(text: str, table: str):
    start = text.index(f"[{table}]\n")
    nxt = text.find("\n[", start + 1)
    return start, len(text) if nxt < 0 else nxt + 1


def run_file_text(case: dict):
    """The run file of a ``kind = "toml"`` case (str, or bytes for "@latin1")."""
    text = case.get("text")
    if text == "@latin1":
        return TINY.replace("tiny test case", "t\u00efny test case").encode("latin-1")
    if text is not None and text.startswith("@prepend:"):
        return text[len("@prepend:"):] + TINY
    if text is not None:
        return text
    text = TINY
    edit = case.get("edit", [])
    if isinstance(edit, str) and edit.startswith("@drop:"):
        a, b = _table_span(text, edit[len("@drop:"):])
        text = text[:a] + text[b:]
    elif isinstance(edit, str) and edit.startswith("@addkey:"):
        _, table, line = edit.split(":", 2)
        head = f"[{table}]\n"
        if head not in text:
            text += head
        text = text.replace(head, head + line + "\n", 1)
    else:
        for old, new in edit:
            assert old in text, (case["id"], old)
            text = text.replace(old, new, 1)
    return text + case.get("append", "")


def _setup(tmp: Path, entries) -> None:
    for entry in entries:
        if entry.startswith("fifo:"):          # a named pipe: reading it would block
            os.mkfifo(tmp / entry[len("fifo:"):])
        elif entry.startswith("symlink:"):     # "symlink:NAME->TARGET"
            name, target = entry[len("symlink:"):].split("->")
            (tmp / name).symlink_to(target)
        elif "=" in entry:
            name, content = entry.split("=", 1)
            (tmp / name).write_text(content)
        elif "." in Path(entry).name or Path(entry).name == "file":
            (tmp / entry).parent.mkdir(parents=True, exist_ok=True)
            (tmp / entry).write_bytes(b"")
        else:
            (tmp / entry).mkdir(parents=True, exist_ok=True)


def _api_value(v, tmp):
    objects = {
        "@None": lambda: None,
        "@iface": lambda: fp.Interface.open((2, 2), (4, 4), 20e-6, radius=5e-6,
                                            height=16e-6),
        "@law": lambda: fp.BeamLaw(h_c=8e-6),
        "@material": lambda: fp.Material(0.67e6, 0.5),
        "@drive": lambda: fp.Drive(travel=1e-6, step=0.5e-6),
    }
    if isinstance(v, str) and v in objects:
        return objects[v]()
    if isinstance(v, list):
        return [_api_value(x, tmp) for x in v]
    if isinstance(v, dict):
        return {k: _api_value(x, tmp) for k, x in v.items()}
    return v


API = {"Interface.open": fp.Interface.open, "Interface.periodic": fp.Interface.periodic,
       "Material": fp.Material, "Model": fp.Model, "slide": fp.slide, "Drive": fp.Drive,
       "Relaxation": fp.Relaxation, "BeamLaw": fp.BeamLaw, "Layer.patch": fp.Layer.patch,
       "config.from_dict": config.from_dict, "config.loads": config.loads,
       "QuarticLaw": fp.QuarticLaw, "fit_quartic": fp.fit_quartic,
       "lattice.rotation": lattice.rotation}


def run_case(case: dict, tmp: Path, monkeypatch, capsys) -> dict:
    """Run one case in the empty folder ``tmp``; returns what happened."""
    monkeypatch.setenv(config.CACHE_ENV, str(tmp / "cache"))
    monkeypatch.delenv(resources.MEMORY_ENV, raising=False)
    for k, v in case.get("env", {}).items():
        monkeypatch.setenv(k, v)
    monkeypatch.chdir(tmp)
    kind = case["kind"]
    if kind == "api":
        args = _api_value(case.get("args", []), tmp)
        kwargs = _api_value(case.get("kwargs", {}), tmp)
        before = _files(tmp)
        try:
            API[case["call"]](*args, **kwargs)
        except ValueError as exc:
            message, status = str(exc), 1
        else:
            message, status = "(no error)", 0
        return {"status": status, "lines": message.splitlines() or [""],
                "message": message, "written": sorted(set(_files(tmp)) - set(before))}
    folder = tmp / "case"
    folder.mkdir()
    if kind == "toml":
        text = run_file_text(case)
        path = folder / "case.toml"
        (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
        for name, content in case.get("files", {}).items():
            (folder / name).write_text(content)
        command = case.get("command", "run")
        argv = [command, str(path)] + (["-o", str(tmp / "out"), "-q"]
                                       if command == "run" else [])
    else:
        (folder / "tiny.toml").write_text(TINY + case.get("append", ""))
        _setup(tmp, case.get("setup", []))
        argv = [a.replace("{case}", str(folder / "tiny.toml")).replace("{tmp}", str(tmp))
                for a in case["argv"]]
    before = _files(tmp)
    capsys.readouterr()
    try:
        status = cli.main(argv)
    except SystemExit as exc:           # argparse usage errors
        status = exc.code
    cap = capsys.readouterr()
    return {"status": status, "lines": cap.err.strip().splitlines() or [""],
            "message": cap.err.strip(), "stdout": cap.out,
            "written": sorted(set(_files(tmp)) - set(before))}


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_hostile_input(case, tmp_path, monkeypatch, capsys):
    got = run_case(case, tmp_path, monkeypatch, capsys)
    assert "Traceback" not in got["message"]
    expected = case.get("status", 1)
    assert got["status"] == expected, got["message"]
    if case["kind"] == "api":
        assert len(got["lines"]) == 1 and re.search(case["error"], got["message"]), \
            got["message"]
    else:
        line = got["lines"][-1]
        assert line.startswith("fftpillar") and ": error: " in line, got["message"]
        assert case["error"] in line, got["message"]
        if expected != 2:              # usage errors print the usage lines first
            assert len(got["lines"]) == 1, got["message"]
        assert got["stdout"] == ""
    assert got["written"] == [], got["written"]


def test_the_corpus_is_large_and_covers_every_kind():
    kinds = {k: sum(c["kind"] == k for c in CASES) for k in ("toml", "cli", "api")}
    assert len(CASES) >= 150 and all(n >= 20 for n in kinds.values()), kinds
    assert len({c["id"] for c in CASES}) == len(CASES)
