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
#: ``fftpillar examples`` states it.  Measured on the 2-core development machine:
#: the experiments idle (docs/robustness.md: 49.0 and 34.8 min); the others with
#: ``fftpillar run --example NAME -q`` under a load of 9 to 10 from other jobs
#: (small 25 s, 9 s of it the run itself; mm-5x5 11 s; paper-theta0, 5, 15: 39,
#: 47, 50 s; periodic 78 s), so an idle machine takes about a third of that.
RUN_TIMES = {
    "experiment": "about 49 min",
    "experiment-theta5": "about 35 min",
    "mm-5x5": "about 10 s",
    "paper-theta0": "under a minute",
    "paper-theta15": "under a minute",
    "paper-theta5": "under a minute",
    "periodic": "1 to 2 min",
    "small": "seconds (2 s idle, 25 s on a busy machine)",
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
