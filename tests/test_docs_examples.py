"""The examples of the README and the documentation pages run as written.

Every ```` ```python ```` block of README.md and docs/**/*.md is executed, the
blocks of one file in order in one namespace, in a scratch folder where
``fftpillar run --example small -o runs/small`` has been made first (three
increments of it, to keep this test short; the pages read
that folder, as a user who followed Getting started would; the README's
``runs/case`` is a copy of it).  A page whose example
no longer runs fails here, so the examples cannot drift from the code.  (The
tutorial under docs/examples/ is executed by the docs build itself.)

The shell blocks (```` ```bash ````, ```` ```console ````) run too, interleaved
with the Python blocks of their page in page order: every ``fftpillar ...``
command (also after ``&&``, with ``> FILE`` redirection) runs in-process and must
exit 0; other commands (pip, venv, pytest, sphinx-build) are installation steps
and are skipped.  ``fftpillar run`` gets ``--max-increments 3`` (short, like the
fixture).  A console block's output lines (after a ``$`` line) must be what the
command prints.  Files a command's ``# comment`` names (``shear_stress.png``,
``dislocations.json``, ...) must exist in the folder the command wrote.  A block
preceded by ``<!-- not executed: REASON -->`` is a cheat sheet with placeholders
(``case.toml``, ``COMMAND``) and is skipped.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
from pathlib import Path

import pytest

from fftpillar import cli

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)
#: python and shell blocks, with the line before them (a "not executed" note)
ANY_BLOCK = re.compile(r"(?:^(<!--[^\n]*-->)[ \t]*\n)?^```(python|bash|console)[ \t]*\n"
                       r"(.*?)^```[ \t]*$", re.S | re.M)
SKIP_NOTE = re.compile(r"<!-- not executed: \S.*-->")
#: output files a command's comment names
NAMED_FILE = re.compile(r"\b[\w-]+\.(?:png|gif|json|csv|npz|toml|vtu|extxyz)\b")


def _all_pages():
    pages = [ROOT / "README.md"]
    docs = ROOT / "docs"
    if docs.is_dir():
        pages += sorted(p for p in docs.rglob("*.md") if "_build" not in p.parts)
    return pages


def _pages():
    return [p for p in _all_pages() if ANY_BLOCK.search(p.read_text(encoding="utf-8"))]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    path = tmp_path_factory.mktemp("docs-examples")
    old = os.getcwd()
    os.chdir(path)
    try:
        with contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            # three increments are enough for a folder to read (it is resumable)
            cli.main(["run", "--example", "small", "-o", "runs/small", "-q",
                      "--max-increments", "3"])
        assert (path / "runs" / "small" / "curve.csv").is_file()
        # the README's placeholder folder name for "your run"
        shutil.copytree(path / "runs" / "small", path / "runs" / "case")
        yield path
    finally:
        os.chdir(old)


def test_pages_with_examples_found():
    names = {p.relative_to(ROOT).as_posix() for p in _pages()}
    assert "README.md" in names and "docs/getting_started.md" in names


def _commands(block: str, kind: str):
    """[(argv, stdout file or None, comment, expected output lines or None)]."""
    out = []
    lines = block.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        i += 1
        if kind == "console":
            if not line.startswith("$ "):
                continue
            line = line[2:]
            expected = []
            while i < len(lines) and not lines[i].startswith("$ "):
                expected.append(lines[i].rstrip())
                i += 1
        else:
            expected = None
        code, _, comment = line.partition(" #")
        for part in re.split(r"&&|;", code):
            argv = shlex.split(part)
            if not argv or argv[0] != "fftpillar":
                continue                     # an installation step, not a command
            target = None
            if ">" in argv:
                k = argv.index(">")
                argv, target = argv[:k], argv[k + 1]
            out.append((argv[1:], target, comment, expected))
    return out


def _run_command(argv, target, comment, expected, where):
    if argv and argv[0] == "run" and "--resume" not in argv:
        argv = argv + ["--max-increments", "3"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()) as err:
        status = cli.main(argv)
    assert status == 0, (where, argv, status, err.getvalue())
    if target is not None:
        Path(target).write_text(buf.getvalue())
    if expected is not None:
        got = [ln.rstrip() for ln in buf.getvalue().splitlines()]
        assert got == expected, (where, argv, got)
    folders = [Path(a) for a in argv[1:] if not a.startswith("-") and Path(a).is_dir()]
    if "-o" in argv:
        folders.append(Path(argv[argv.index("-o") + 1]))
    for name in NAMED_FILE.findall(comment):
        assert any((f / name).is_file() for f in folders), (
            f"{where}: the comment of 'fftpillar {' '.join(argv)}' names {name}, "
            f"which it did not write")


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_examples_run(page, workdir):
    namespace = {"__name__": "__docs_example__"}
    counts = {"python": 0, "bash": 0, "console": 0}
    for match in ANY_BLOCK.finditer(page.read_text(encoding="utf-8")):
        note, kind, body = match.groups()
        counts[kind] += 1
        where = f"{page.name} ({kind} block {counts[kind]})"
        if note and SKIP_NOTE.fullmatch(note.strip()):
            continue
        if kind == "python":
            code = compile(body, where, "exec")
            with contextlib.redirect_stdout(io.StringIO()):
                exec(code, namespace)  # noqa: S102 - the documentation's own examples
            continue
        for argv, target, comment, expected in _commands(body, kind):
            _run_command(argv, target, comment, expected, where)


def test_command_parser():
    """The shell-block reader itself: chains, redirection, comments, console output."""
    cmds = _commands("python3 -m venv .venv && pip install -e . && fftpillar run "
                     "--example small -o r  # curve.csv\n"
                     "fftpillar examples --show small > case.toml\n", "bash")
    assert cmds == [(["run", "--example", "small", "-o", "r"], None, " curve.csv", None),
                    (["examples", "--show", "small"], "case.toml", "", None)]
    cmds = _commands("$ fftpillar info\n  a b\nc\n", "console")
    assert cmds == [(["info"], None, "", ["  a b", "c"])]


def test_numpy_scalar_repr_not_written(tmp_path):
    """The fit-law page's data are written as plain numbers (numpy 2 repr check)."""
    text = (ROOT / "docs" / "cli" / "fit_law.md").read_text(encoding="utf-8")
    body = BLOCK.search(text).group(1)
    old = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(compile(body, "fit_law.md", "exec"), {})  # noqa: S102
        data = Path("pairs.csv").read_text()
    finally:
        os.chdir(old)
    assert "np.float64" not in data and "float64" not in data


TUTORIALS = sorted((ROOT / "docs" / "examples").glob("tutorial_*.py"))


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.name)
def test_tutorial_cells_print_no_stray_value(path):
    """A gallery cell that ends in an expression shows its value in the page
    (``<matplotlib.legend.Legend object at ...>``): every cell ends in a statement
    (or a ``print``)."""
    import ast
    source = path.read_text(encoding="utf-8")
    cells = re.split(r"^# %%.*$", source, flags=re.M)
    bad = []
    for n, cell in enumerate(cells):
        body = ast.parse(cell).body
        last = body[-1] if body else None
        if isinstance(last, ast.Expr) and not isinstance(last.value, ast.Constant):
            call = last.value
            name = getattr(getattr(call, "func", None), "id", None)
            if name != "print":
                bad.append(f"cell {n}: {ast.unparse(last)[:60]}")
    assert not bad, bad


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.name)
def test_downloaded_tutorial_saves_its_figures(path, tmp_path, monkeypatch):
    """Run as a script (outside the docs build), a tutorial saves every figure it
    makes.  The slides are replaced by their stored shape: the script's last cell
    alone runs, on the figures the earlier cells made (here: two blank figures)."""
    import ast
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source)
    names = [t.slice.value for node in ast.walk(tree) if isinstance(node, ast.Assign)
             for t in node.targets if isinstance(t, ast.Subscript)
             and getattr(t.value, "id", None) == "figures"]
    first = [node for node in ast.walk(tree) if isinstance(node, ast.Assign)
             and any(getattr(t, "id", None) == "figures" for t in node.targets)]
    assert first and names, "the tutorial keeps no figures dict"
    last_cell = re.split(r"^# %%.*$", source, flags=re.M)[-1]
    assert "savefig" in last_cell and 'sys.modules' in last_cell
    from matplotlib.figure import Figure
    keys = list(first[0].value.keys) + [ast.Constant(n) for n in names]
    figures = {k.value: Figure() for k in keys}
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(__import__("sys").modules, "sphinx_gallery", raising=False)
    namespace = {"figures": figures}
    exec("import sys\nfrom pathlib import Path\n" + last_cell, namespace)  # noqa: S102
    saved = sorted(p.name for p in tmp_path.rglob("*.png"))
    assert saved == sorted(f"{k}.png" for k in figures), saved


def test_readme_and_getting_started_agree_on_the_suite_time():
    """issue 23: the README said "about a minute", getting started "a few minutes"."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    started = (ROOT / "docs" / "getting_started.md").read_text(encoding="utf-8")
    said = []
    for text in (readme, started):
        m = re.search(r"suite[^.\n]*?(a few minutes|about a minute|\d+ (?:s|min))"
                      r"[^.\n]*?(\d+ s)", " ".join(text.split()))
        assert m, "no suite time stated"
        said.append(m.groups())
    assert said[0] == said[1], said
