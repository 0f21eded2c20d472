"""The built-in examples: run files shipped in ``fftpillar/examples/``.

``fftpillar examples`` lists them, ``fftpillar run --example NAME`` runs one.  A
leaf module (it imports no fftpillar module); :mod:`fftpillar.config` re-exports
its names.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

__all__ = ["example_names", "example_path", "example_description"]


def _examples_dir():
    return resources.files("fftpillar") / "examples"


def example_names() -> list[str]:
    """Names of the built-in examples (file stems in ``fftpillar/examples``)."""
    return sorted(p.name[:-5] for p in _examples_dir().iterdir()
                  if p.name.endswith(".toml"))


def example_path(name: str) -> Path:
    """Path of a built-in example's run file."""
    names = example_names()
    if name not in names:
        raise ValueError(f"example: got {name!r}; expected one of {names}")
    return Path(str(_examples_dir() / f"{name}.toml"))


def example_description(name: str) -> str:
    """The ``description`` of a built-in example (first line)."""
    data = tomllib.loads(example_path(name).read_text())
    return data.get("description", "").strip().splitlines()[0] if data.get(
        "description") else ""
