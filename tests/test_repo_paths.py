"""No tracked file names a developer's machine or a path that leads out of the repository.

A user who clones the repository (or installs the package) has none of the
developers' folders and none of the files beside the repository, so every path a
tracked file mentions must be relative to the repository.  Scanned: every file
``git ls-files`` lists that decodes as UTF-8 text (figures and archives are
skipped).  Flagged: absolute paths of a developer machine (the work, root and
home folders at the file system's root) and pointers out of the repository (the
spec folder beside it, or its spec file by name; the project's model document is
docs/model/, cited by its labels).  The patterns are in FORBIDDEN below.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# Built from pieces so that this file does not flag itself.
_SLASH = "/"
FORBIDDEN = {
    "absolute path of a developer machine": re.compile(
        "(?<![\\w.~-])" + _SLASH + "(?:work|root)" + _SLASH
        + "|(?<![\\w.~-])" + _SLASH + "home" + _SLASH + "[A-Za-z0-9_.-]+"),
    "path out of the repository": re.compile(r"\.\." + _SLASH + "shared"),
    "pointer to the developers' spec file": re.compile(r"\bMODEL" + r"\.md\b"),
}


def scan_text(text: str) -> list[tuple[int, str, str]]:
    """(line number, kind, line) of every forbidden path in ``text``."""
    hits = []
    for n, line in enumerate(text.splitlines(), 1):
        for kind, pattern in FORBIDDEN.items():
            if pattern.search(line):
                hits.append((n, kind, line.strip()))
    return hits


def tracked_files() -> list[Path]:
    git = shutil.which("git")
    if git is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout (the scan runs on the repository's tracked files)")
    out = subprocess.run([git, "ls-files", "-z"], cwd=ROOT, check=True,
                         capture_output=True).stdout
    return [ROOT / p for p in out.decode().split("\0") if p]


@pytest.mark.parametrize("line, kind", [
    ("data = " + repr(_SLASH + "work" + _SLASH + "runs" + _SLASH + "x"),
     "absolute path of a developer machine"),
    ("source " + _SLASH + "root" + _SLASH + ".venv/bin/activate",
     "absolute path of a developer machine"),
    ("cd " + _SLASH + "home" + _SLASH + "alice" + _SLASH + "fftpillar",
     "absolute path of a developer machine"),
    ("see ../" + "shared/notes", "path out of the repository"),
    ("the equations are in MODEL" + ".md", "pointer to the developers' spec file"),
])
def test_scanner_flags(line, kind):
    # The scanner itself must catch each form (else the repository test could not fail).
    assert [h[1] for h in scan_text(line)] == [kind]


@pytest.mark.parametrize("line", [
    "fftpillar run --example experiment -o validation/runs/experiment",
    "cache: ~/.cache/fftpillar (Path.home() / '.cache')",
    "relative: docs/model/substrate.md, ../index.md, runs/small/",
    # a URL whose path starts like a machine path (split so that no tracked line
    # names one, as the other cases above do)
    "a network path like https://example.org/" + "work/ is not a machine path",
])
def test_scanner_passes(line):
    assert scan_text(line) == []


def test_no_machine_or_outside_paths_in_tracked_files():
    bad = []
    for path in tracked_files():
        try:
            text = path.read_bytes().decode("utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary (figures, archives) or unreadable
        for n, kind, line in scan_text(text):
            bad.append(f"{path.relative_to(ROOT)}:{n}: {kind}: {line[:120]}")
    assert not bad, "forbidden paths in tracked files:\n" + "\n".join(bad)
