"""Packaging: ``pip install -e ".[test]"`` brings everything the default suite imports.

A test that needs an optional package skips itself without it
(``pytest.importorskip``); with a package missing from the ``[test]`` extra the
README's test command would skip those tests silently (numpydoc was missing: ten
tests).  Here every module a test file passes to ``importorskip`` must come from a
distribution the ``[test]`` extra lists (platform modules of the standard library
excepted), and every extra a docstring or page asks the user to install exists.
"""

import re
import sys
import tomllib
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
EXTRAS = PYPROJECT["project"]["optional-dependencies"]
SKIPPED = re.compile(r"importorskip\(\s*[\"']([\w.]+)[\"']")
#: import name -> distribution name, where they differ (installed or not)
DISTRIBUTION = {"skfem": "scikit-fem"}


def _requirement_name(req: str) -> str:
    return re.split(r"[\s\[<>=!~;]", req, maxsplit=1)[0].lower().replace("_", "-")


def _distribution(module: str) -> str:
    top = module.split(".")[0]
    if top in DISTRIBUTION:
        return DISTRIBUTION[top]
    found = metadata.packages_distributions().get(top)
    return (found[0] if found else top).lower().replace("_", "-")


def test_requirement_name():
    assert _requirement_name("dask[distributed]>=2023.1") == "dask"
    assert _requirement_name("scikit-fem>=9.0") == "scikit-fem"
    assert _requirement_name("numpydoc") == "numpydoc"


def test_test_extra_covers_every_optional_import():
    listed = {_requirement_name(r) for r in EXTRAS["test"]}
    missing = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        for module in SKIPPED.findall(path.read_text(encoding="utf-8")):
            if module.split(".")[0] in sys.stdlib_module_names:
                continue                    # a platform module (fcntl), not a package
            if _distribution(module) not in listed:
                missing.append(f"{path.name}: {module} ({_distribution(module)})")
    assert not missing, f"not in the [test] extra of pyproject.toml: {missing}"


def test_extras_named_in_the_sources_exist():
    named = set()
    for path in list((ROOT / "fftpillar").rglob("*.py")) + list(ROOT.glob("*.md")) \
            + list((ROOT / "docs").rglob("*.md")):
        named.update(re.findall(r"fftpillar\[([\w,]+)\]", path.read_text(encoding="utf-8")))
        named.update(re.findall(r"\.\[([\w,]+)\]", path.read_text(encoding="utf-8")))
    extras = {e for group in named for e in group.split(",")}
    assert extras and extras <= set(EXTRAS), sorted(extras - set(EXTRAS))
