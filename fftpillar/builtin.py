"""The built-in examples: run files shipped in ``fftpillar/examples/``.

``fftpillar examples`` lists them, ``fftpillar run --example NAME`` runs one.  A
leaf module (it imports no fftpillar module); :mod:`fftpillar.config` re-exports
its names.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

__all__ = ["example_names", "example_path", "example_description", "RUN_TIMES"]

#: Expected wall time of ``fftpillar run --example NAME`` (the whole command), as
#: ``fftpillar examples`` states it.  Measured with the rod law: the experiments one
#: at a time on the 2-core machine the CI runs on (README, "The experiment itself":
#: 12.6 and 8.1 min; 53.6 and 39.5 min when the two shared the cores of an earlier,
#: slower machine); the others on that earlier machine,
#: with ``fftpillar run --example NAME -q`` while the other core ran an experiment,
#: the rod tables cached (small
#: 4.4 s, 5.3 s with the table built; mm-5x5 5.1 s; paper-theta0, 5, 15: 8.9, 12.1,
#: 11.4 s; periodic 19.7 s).
RUN_TIMES = {
    "experiment": "about 13 min",
    "experiment-theta5": "about 8 min",
    "mm-5x5": "about 5 s",
    "paper-theta0": "under a minute",
    "paper-theta15": "under a minute",
    "paper-theta5": "under a minute",
    "periodic": "under a minute",
    "small": "seconds (about 5 s)",
}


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
