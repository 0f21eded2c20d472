"""The Python examples of the README and the documentation pages run as written.

Every ```` ```python ```` block of README.md and docs/**/*.md is executed, the
blocks of one file in order in one namespace, in a scratch folder where
``fftpillar run --example small -o runs/small`` has been made first (three
increments of it, to keep this test short; the pages read
that folder, as a user who followed Getting started would; the README's
``runs/case`` is a copy of it).  A page whose example
no longer runs fails here, so the examples cannot drift from the code.  (The
tutorial under docs/examples/ is executed by the docs build itself.)
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shutil
from pathlib import Path

import pytest

from fftpillar import cli

ROOT = Path(__file__).resolve().parent.parent
BLOCK = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def _pages():
    pages = [ROOT / "README.md"]
    docs = ROOT / "docs"
    if docs.is_dir():
        pages += sorted(p for p in docs.rglob("*.md") if "_build" not in p.parts)
    return [p for p in pages if BLOCK.search(p.read_text(encoding="utf-8"))]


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


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_python_examples_run(page, workdir):
    namespace = {"__name__": "__docs_example__"}
    for n, match in enumerate(BLOCK.finditer(page.read_text(encoding="utf-8")), 1):
        code = compile(match.group(1), f"{page.name} (python block {n})", "exec")
        with contextlib.redirect_stdout(io.StringIO()):
            exec(code, namespace)  # noqa: S102 - the documentation's own examples
