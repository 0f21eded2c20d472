"""The generated documentation covers the code: run-file keys and CLI options.

The run-file reference (docs/runfile.md) is generated from the configuration
dataclasses; what it cannot read off the code (unit and allowed range of each key)
lives in docs/_ext/runfile_keys.py.  These tests fail when a run-file key has no
unit/range entry or no description in its class's docstring, when an entry names a
key that no longer exists, and when a CLI option or subcommand has no help text --
so that a new key or option cannot land undocumented.  (The docs build itself,
``sphinx-build -W``, runs in .ci/run.)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import pytest

from fftpillar import __version__, cli, config

DOCS_EXT = Path(__file__).resolve().parent.parent / "docs" / "_ext"


@pytest.fixture(scope="module")
def key_meta():
    sys.path.insert(0, str(DOCS_EXT))
    try:
        import runfile_keys
        yield runfile_keys.KEY_META
    finally:
        sys.path.remove(str(DOCS_EXT))


def _classes():
    out = []
    for table, cls in config.TABLES.items():
        out += [(table, c) for c in config.LAWS.values()] if cls is None else [(table, cls)]
    return out


def _keys(cls):
    return [f.name for f in dataclasses.fields(cls) if f.init and not f.name.startswith("_")]


def _described(cls):
    pytest.importorskip("numpydoc")  # the docs' own docstring parser ([docs] extra)
    from numpydoc.docscrape import NumpyDocString
    import inspect
    names = set()
    for p in NumpyDocString(inspect.getdoc(cls) or "")["Parameters"]:
        if " ".join(p.desc).strip():
            names.update(n.strip() for n in p.name.split(","))
    return names


@pytest.mark.parametrize("table, cls", _classes(), ids=lambda x: getattr(x, "__name__", x))
def test_every_runfile_key_has_unit_and_range(table, cls, key_meta):
    meta = key_meta.get(cls.__name__, {})
    missing = [k for k in _keys(cls) if k not in meta]
    assert not missing, (f"[{table}] keys {missing} of {cls.__name__} have no (unit, range) "
                         "in docs/_ext/runfile_keys.py")
    for k in _keys(cls):
        unit, rng = meta[k]
        assert unit and rng, f"[{table}] {k}: empty unit or range"


@pytest.mark.parametrize("table, cls", _classes(), ids=lambda x: getattr(x, "__name__", x))
def test_every_runfile_key_has_a_description(table, cls):
    missing = [k for k in _keys(cls) if k not in _described(cls)]
    assert not missing, (f"[{table}] keys {missing} have no description in the Parameters "
                         f"section of {cls.__module__}.{cls.__name__}")


def test_no_stale_key_entries(key_meta):
    known = {}
    for _, cls in _classes():
        known.setdefault(cls.__name__, set()).update(_keys(cls))
    stale = [f"{c}.{k}" for c, keys in key_meta.items() for k in keys
             if k not in known.get(c, set())]
    assert not stale, f"docs/_ext/runfile_keys.py documents keys that do not exist: {stale}"


def _subparsers(parser):
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            return a
    raise AssertionError("no subcommands")


def test_every_cli_option_has_help_and_every_command_a_description():
    parser = cli.build_parser()
    sub = _subparsers(parser)
    helps = {a.dest: a.help for a in sub._choices_actions}
    bad = []
    for name, sp in sub.choices.items():
        if not helps.get(name):
            bad.append(f"{name}: no one-line help")
        if not sp.description:
            bad.append(f"{name}: no description")
        for a in sp._actions:
            if not isinstance(a, argparse._HelpAction) and not a.help:
                bad.append(f"{name} {a.option_strings or a.dest}: no help")
    assert not bad, bad


def test_help_shows_defaults():
    # An option with a fixed default shows it in --help (ArgumentDefaultsHelpFormatter).
    text = cli.build_parser()._subparsers._group_actions[0].choices["plot"].format_help()
    assert "(default: 150)" in " ".join(text.split())


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"fftpillar {__version__}"


def test_bare_command_prints_help(capsys):
    assert cli.main([]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: fftpillar") and "COMMAND" in out and "run" in out
