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


# ------------------------------------------------ the generated tables themselves
@pytest.fixture(scope="module")
def docs_ext():
    """docs/_ext/fftpillar_docs.py (needs Sphinx, which numpydoc brings)."""
    sys.path.insert(0, str(DOCS_EXT))
    try:
        import fftpillar_docs
        yield fftpillar_docs
    finally:
        sys.path.remove(str(DOCS_EXT))


def _doctree(rst: str):
    from docutils.core import publish_doctree
    return publish_doctree(rst, settings_overrides={"report_level": 4})


def test_dash_cell_is_text_not_a_bullet(docs_ext):
    from docutils import nodes
    lines = docs_ext._list_table(["key", "unit"], [["``a``", "-"], ["``b``", "- x"]])
    tree = _doctree("\n".join(lines))
    table = tree.next_node(nodes.table)
    assert table is not None
    assert not list(table.findall(nodes.bullet_list))       # a bullet before the fix
    cells = [e.astext() for e in table.findall(nodes.entry)]
    assert cells == ["key", "unit", "a", "-", "b", "- x"]


def test_options_stay_two_hyphens(docs_ext):
    # help text: an option becomes a literal (no smart dash inside a literal) ...
    assert docs_ext._rst_escape("continue with --resume, or --force") == \
        "continue with ``--resume``, or ``--force``"
    assert docs_ext._rst_escape("non-negative, a/5 -m slow") == "non-negative, a/5 -m slow"
    # ... and the site converts no "--" into an en dash anywhere
    import runpy
    conf = runpy.run_path(str(DOCS_EXT.parent / "conf.py"))
    assert "D" not in conf.get("smartquotes_action", "qDe")


def test_each_key_has_its_own_description(docs_ext):
    shared = []
    for table, law, cls in docs_ext.runfile_tables():
        seen = {}
        docs = docs_ext.parameter_docs(cls)
        for f in docs_ext.table_fields(cls):
            seen.setdefault(docs.get(f.name), []).append(f.name)
        shared += [f"[{table}] {law or ''} {keys}" for keys in seen.values()
                   if len(keys) > 1]
    assert not shared, f"keys sharing one description: {shared}"


def test_keys_defaulting_to_none_show_their_default(docs_ext):
    from fftpillar import lattice, supercell
    from runfile_keys import NONE_DEFAULTS
    missing = []
    for table, law, cls in docs_ext.runfile_tables():
        for f in docs_ext.table_fields(cls):
            if f.default is None:
                text = docs_ext._default_text(f, cls)
                if f.name not in NONE_DEFAULTS.get(cls.__name__, {}) or "not set" in text:
                    missing.append(f"[{table}] {f.name}")
    assert not missing, missing
    g = NONE_DEFAULTS["Geometry"]
    assert (g["theta_deg"], g["lam"], g["repeat"]) == ("``0``", "``1``", "``1``")
    # the numbers shown are the code's: the supercell search's own defaults ...
    import inspect
    sig = inspect.signature(supercell.find_supercell).parameters
    assert g["max_sites"] == f"``{sig['max_sites'].default}``"
    assert g["tol"] == f"``{sig['tol'].default!r}``"
    assert sig["repeat"].default == 1
    # ... and a geometry without theta_deg and lam is the one at 0 and 1
    base = dict(kind="open", top_shape=(3, 3), bottom_shape=(4, 4))
    a = config.Geometry(**base).build()
    b = config.Geometry(**base, theta_deg=0.0, lam=1.0).build()
    assert isinstance(a, lattice.Interface)
    assert (a.theta, a.lam) == (b.theta, b.lam) == (0.0, 1.0)
    assert (a.top.positions == b.top.positions).all()


def test_reference_tables_fit_the_page(docs_ext):
    import runpy
    conf = runpy.run_path(str(DOCS_EXT.parent / "conf.py"))
    css = [DOCS_EXT.parent / d / f for d in conf["html_static_path"]
           for f in conf.get("html_css_files", [])]
    text = " ".join(p.read_text() for p in css if p.is_file())
    rule = text[text.index("table.fftpillar-table {"):]
    assert "table-layout: fixed" in rule.split("}")[0] and "width: 100%" in rule
    assert "overflow-wrap: anywhere" in text
    assert "fftpillar-table" in "\n".join(docs_ext._list_table(["a"], [["b"]]))


def test_mathjax_is_served_from_the_build(docs_ext, tmp_path):
    import runpy
    conf = runpy.run_path(str(DOCS_EXT.parent / "conf.py"))
    assert conf["mathjax_path"] == docs_ext.MATHJAX_PATH
    assert "://" not in conf["mathjax_path"] and not conf["mathjax_path"].startswith("/")
    # the copy, from a stand-in of MathJax's es5 folder (the real one is the docs
    # extra's; the docs build copies it and fails without it)
    src = tmp_path / "es5"
    for part in docs_ext.MATHJAX_PARTS:
        path = src / part
        if part.endswith(".js"):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text("// " + part)
        else:
            (path / "x").mkdir(parents=True)
            (path / "x" / "f.woff").write_bytes(b"font")
    loader = docs_ext.copy_mathjax(src, tmp_path / "_static")
    assert loader == tmp_path / "_static" / "mathjax" / "tex-chtml.js"
    assert loader.read_text() == "// tex-chtml.js"
    assert (tmp_path / "_static" / "mathjax" / "output" / "chtml" / "x" / "f.woff").is_file()
    (src / "ui" / "x" / "f.woff").unlink()
    (src / "ui" / "x").rmdir()
    (src / "ui").rmdir()
    with pytest.raises(RuntimeError, match="no ui"):
        docs_ext.copy_mathjax(src, tmp_path / "other")


def test_no_duplicate_api_objects(docs_ext):
    """A class or function is documented on one API page only (its home module's)."""
    import importlib
    import inspect
    mods = [m for m in docs_ext.public_modules() if m != "fftpillar"]
    pages = {}
    for mod in mods:
        module = importlib.import_module(mod)
        skip = set(docs_ext.foreign_members(mod, docs_ext.public_modules()))
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name, None)
            if name not in skip and (inspect.isclass(obj) or inspect.isfunction(obj)):
                pages.setdefault(id(obj), (name, []))[1].append(mod)
    twice = {name: where for name, where in pages.values() if len(where) > 1}
    assert not twice, f"documented on two API pages (duplicate descriptions): {twice}"
    assert "Pillars" in docs_ext.foreign_members("fftpillar.contact", docs_ext.public_modules())
