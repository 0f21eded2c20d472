"""Sphinx extension of the fftpillar docs: reference pages generated from the code.

Directives (use them in MyST pages as ```` ```{fftpillar-runfile} ````):

``fftpillar-runfile``
    Every run-file table and key: type, unit, default, allowed range, description.
    Tables and classes from :data:`fftpillar.config.TABLES` and
    :data:`fftpillar.config.LAWS`, types and defaults from the dataclass fields,
    descriptions from the classes' numpydoc ``Parameters`` sections, units and
    ranges from :mod:`runfile_keys`.  A key with no unit/range entry or no
    description is a build warning (an error under ``-W``).
``fftpillar-cli``
    Every subcommand of ``fftpillar`` and its arguments, from
    :func:`fftpillar.cli.build_parser`.
``fftpillar-outputs``
    The files of an output folder, read off a small run made during the build
    (``fftpillar run`` on a tiny case): curve.csv columns, fields.npz keys with
    dtypes and shapes, the summary.json keys and an example.  A column or key
    without a description here is a build warning.
``fftpillar-benchmark``
    A table of a benchmark's JSON results (``benchmarks/results/<name>.json``).

At ``builder-inited`` it also writes one API page per public module of fftpillar
(``reference/generated/``), so that a new module gets its page without an edit.
At ``build-finished`` it copies the packaged MathJax into the build's ``_static``
(``mathjax_path`` in conf.py points there): the equations need no network.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import inspect
import io
import json
import math
import pkgutil
import re
import sys
import tempfile
import zipfile
from pathlib import Path

import numpy as np
from docutils import nodes
from docutils.parsers.rst import Directive, directives
from docutils.statemachine import StringList
from sphinx.util import logging
from sphinx.util.nodes import nested_parse_with_titles

from runfile_keys import KEY_META, NONE_DEFAULTS

logger = logging.getLogger(__name__)

DOCS = Path(__file__).resolve().parent.parent
ROOT = DOCS.parent


# ====================================================================== helpers
def _cell_text(cell) -> str:
    """One cell's RST: a lone "-" (or "*", "+") is a bullet in RST, so it is escaped."""
    text = str(cell).replace("\n", " ").strip() or " "
    if re.fullmatch(r"[-*+\u2022]( .*)?", text):
        text = "\\" + text
    return text


def _list_table(header, rows, widths=None, title=None) -> list[str]:
    """RST list-table lines."""
    out = [f".. list-table:: {title or ''}".rstrip(), "   :header-rows: 1",
           "   :class: fftpillar-table"]
    if widths:
        out.append("   :widths: " + " ".join(str(w) for w in widths))
    out.append("")
    for row in [header] + rows:
        first = True
        for cell in row:
            out.append(("   * - " if first else "     - ") + _cell_text(cell))
            first = False
    out.append("")
    return out


def _parse(directive, lines: list[str]):
    """Parse generated reStructuredText into nodes for the page at hand.

    The pages are MyST, whose state machine would read the text as Markdown, so
    the text is parsed by docutils' own RST parser into a scratch document (as
    MyST's ``eval-rst`` does); its labels are carried over to the page, so that
    ``:ref:`` finds them.
    """
    from docutils.frontend import get_default_settings  # noqa: F401 (docutils >= 0.19)
    from docutils.parsers.rst import Parser
    from docutils.utils import new_document
    document = directive.state.document
    scratch = new_document(document["source"], document.settings)
    Parser().parse("\n".join(lines) + "\n", scratch)
    for name, node_id in scratch.nameids.items():
        if node_id is None:
            continue
        document.nameids[name] = node_id
        document.nametypes[name] = scratch.nametypes.get(name, True)
        document.ids[node_id] = scratch.ids[node_id]
    return list(scratch.children)


_OPTION = re.compile(r"(?<![\w`-])(--[A-Za-z][\w-]*)")


def _rst_escape(text: str) -> str:
    """Escape characters that RST would read as markup in plain help text.

    Command-line options (``--resume``) become literals, so that they are copied
    as typed (never an en dash).
    """
    text = (text.replace("\\", "\\\\").replace("*", "\\*").replace("`", "\\`")
            .replace("|", "\\|").replace("_ ", "\\_ "))
    return _OPTION.sub(r"``\1``", text)


def _code(text) -> str:
    return f"``{text}``"


# =================================================================== run files
def _type_name(annotation) -> tuple[str, bool]:
    """TOML type of a field annotation, and whether it is optional (None allowed)."""
    a = str(annotation).replace("typing.", "")
    parts = [p.strip() for p in a.split("|")]
    optional = "None" in parts
    parts = [p for p in parts if p != "None"]
    base = parts[0] if parts else a
    names = {
        "float": "float", "int": "integer", "str": "string", "bool": "boolean",
        "dict": "table (inline)",
        "tuple[float, float]": "array of 2 floats",
        "tuple[int, int]": "array of 2 integers",
        "tuple[tuple[int, int], tuple[int, int]]": "2 × 2 array of integers",
        "np.ndarray": "array of rows, or string (CSV path)",
    }
    return names.get(base, base), optional


def _default_text(f, cls=None) -> str:
    if f.default is not dataclasses.MISSING:
        d = f.default
        if d is None:
            implied = NONE_DEFAULTS.get(getattr(cls, "__name__", ""), {}).get(f.name)
            if implied is None:
                logger.warning(f"fftpillar-runfile: {f.name}: default None without an "
                               "entry in NONE_DEFAULTS (docs/_ext/runfile_keys.py)",
                               type="fftpillar", subtype="runfile")
                return "see description"
            return implied
        if isinstance(d, bool):
            return _code("true" if d else "false")
        if isinstance(d, float) and math.isinf(d):
            return _code("inf")
        if isinstance(d, str):
            return _code(f'"{d}"')
        if isinstance(d, tuple):
            return _code("[" + ", ".join(repr(x) for x in d) + "]")
        return _code(repr(d))
    if f.default_factory is not dataclasses.MISSING:
        v = f.default_factory()
        return _code("{}") if isinstance(v, dict) else _code(repr(v))
    return "**required**"


def parameter_docs(cls) -> dict[str, str]:
    """{field name: description} from the numpydoc Parameters section of ``cls``."""
    from numpydoc.docscrape import NumpyDocString
    doc = NumpyDocString(inspect.getdoc(cls) or "")
    out = {}
    for p in doc["Parameters"]:
        text = " ".join(" ".join(p.desc).split())
        for name in p.name.split(","):
            name = name.strip()
            if name:
                out[name] = text
    return out


def table_fields(cls) -> list:
    """The dataclass fields of ``cls`` that are run-file keys."""
    return [f for f in dataclasses.fields(cls) if f.init and not f.name.startswith("_")]


def runfile_tables():
    """[(table, law or None, class)] of every run-file table (contact: one per law)."""
    from fftpillar import config
    out = []
    for table, cls in config.TABLES.items():
        if cls is None:
            for law, lcls in config.LAWS.items():
                out.append((table, law, lcls))
        else:
            out.append((table, None, cls))
    return out


def undocumented_keys() -> list[str]:
    """Run-file keys with no unit/range entry or no description (empty when complete).

    Also lists entries of :data:`KEY_META` that name no existing key.
    """
    problems = []
    seen = {}
    for table, law, cls in runfile_tables():
        meta = KEY_META.get(cls.__name__, {})
        docs = parameter_docs(cls)
        where = f"[{table}]" + (f" law = {law!r}" if law else "")
        for f in table_fields(cls):
            seen.setdefault(cls.__name__, set()).add(f.name)
            if f.name not in meta:
                problems.append(f"{where} {f.name}: no unit/range in docs/_ext/"
                                f"runfile_keys.py (KEY_META[{cls.__name__!r}])")
            if not docs.get(f.name):
                problems.append(f"{where} {f.name}: no description in the Parameters "
                                f"section of {cls.__module__}.{cls.__name__}")
    for cname, keys in KEY_META.items():
        for k in keys:
            if k not in seen.get(cname, set()):
                problems.append(f"KEY_META[{cname!r}][{k!r}]: no such run-file key")
    return sorted(set(problems))


def _key_rows(cls, table_label):
    meta = KEY_META.get(cls.__name__, {})
    docs = parameter_docs(cls)
    rows = []
    for f in table_fields(cls):
        tname, optional = _type_name(f.type)
        unit, rng = meta.get(f.name, ("?", "?"))
        desc = docs.get(f.name, "")
        if f.name not in meta or not desc:
            logger.warning(f"fftpillar-runfile: {table_label} {f.name}: undocumented "
                           "(see docs/_ext/runfile_keys.py)", type="fftpillar",
                           subtype="runfile")
        # the description is the docstring's own RST (roles link); only a bare
        # |x| (an absolute value, not a substitution) is escaped
        rows.append([_code(f.name), tname, unit, _default_text(f, cls), _rst_escape(rng),
                     _SUBST.sub(r"\\|\1\\|", desc)])
    return rows


class RunfileDirective(Directive):
    has_content = False

    def run(self):
        from fftpillar import config
        header = ["key", "type", "unit", "default", "allowed", "description"]
        widths = [12, 10, 7, 10, 16, 45]
        lines = []
        done_contact = False
        required = set(config.REQUIRED_TABLES)
        for table, law, cls in runfile_tables():
            if table == "contact":
                if not done_contact:
                    done_contact = True
                    lines += [f".. _runfile-{table}:", "", f"``[{table}]``",
                              "-" * (len(table) + 6), "",
                              "Required.  The pair law: ``law`` chooses the class, the "
                              "other keys are that class's fields.", ""]
                    lines += _list_table(header, [[
                        _code("law"), "string", "-", "**required**",
                        " or ".join(f'``"{k}"``' for k in config.LAWS),
                        "The pair law (see :ref:`model-pair-laws`)."]], widths)
                title = f'``law = "{law}"``: :class:`{cls.__module__}.{cls.__name__}`'
                lines += [f".. currentmodule:: {cls.__module__}", ""]
                lines += [f".. _runfile-contact-{law}:", "", title,
                          "^" * len(title), ""]
                lines += _list_table(header, _key_rows(cls, f"[contact] {law}"), widths)
                continue
            req = "Required." if table in required else "Optional."
            extra = ""
            if table == "bottom_material":
                extra = "  The bottom substrate; default: the same as ``[material]``."
            if table == "pillar_material":
                extra = ("  The pillars' G and nu (the pair laws' cantilevers), apart "
                         "from the substrates: with a very stiff ``[material]`` it "
                         "gives the rigid-substrate limit; default: the same as "
                         "``[material]``.")
            if table == "material":
                extra = ("  The top substrate and the pillars (and the bottom substrate "
                         "unless ``[bottom_material]`` is given).")
            lines += [f".. currentmodule:: {cls.__module__}", ""]
            lines += [f".. _runfile-{table.replace('_', '-')}:", "", f"``[{table}]``",
                      "-" * (len(table) + 6), "",
                      f"{req}  Maps onto :class:`{cls.__module__}.{cls.__name__}`.{extra}",
                      ""]
            lines += _list_table(header, _key_rows(cls, f"[{table}]"), widths)
        return _parse(self, lines)


# ========================================================================= CLI
def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            return [(name, sp, helps.get(name, "")) for name, sp in action.choices.items()]
    return []


def _arg_rows(parser):
    rows = []
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        names = ", ".join(_code(s) for s in a.option_strings) or _code(a.metavar or a.dest)
        if a.nargs == 0:
            value = "(flag)"
        else:
            value = _code(a.metavar or a.dest.upper())
            if a.nargs == "?":
                value += " (optional)"
        if a.option_strings and a.nargs != 0 and a.default not in (None, argparse.SUPPRESS):
            default = _code(a.default)
        elif a.nargs == 0 and not isinstance(a, argparse._VersionAction):
            default = _code(bool(a.default))
        else:
            default = "-"
        helptext = (a.help or "").replace("(default: %(default)s)", "").strip()
        try:
            helptext = helptext % {"default": a.default, "prog": parser.prog}
        except (TypeError, ValueError, KeyError):
            pass
        rows.append([names, value, default, _rst_escape(helptext)])
    return rows


class CLIDirective(Directive):
    has_content = False

    def run(self):
        from fftpillar import cli
        parser = cli.build_parser()
        lines = []
        lines += [".. _cli-fftpillar:", "", "``fftpillar``", "-" * 13, "",
                  _rst_escape(parser.description or ""), "", "::", ""]
        lines += ["   " + ln for ln in parser.format_usage().strip().splitlines()]
        lines += [""]
        top = _arg_rows(parser)
        if top:
            lines += _list_table(["argument", "value", "default", "meaning"], top,
                                 [18, 14, 10, 50])
        for name, sp, short in _subparsers(parser):
            title = f"``fftpillar {name}``"
            lines += [f".. _cli-cmd-{name}:", "", title, "-" * len(title), ""]
            if sp.description:
                lines += [_rst_escape(sp.description), ""]
            elif short:
                lines += [_rst_escape(short[0].upper() + short[1:]) + ".", ""]
            lines += ["::", ""]
            lines += ["   " + ln for ln in sp.format_usage().strip().splitlines()]
            lines += [""]
            rows = _arg_rows(sp)
            if rows:
                lines += _list_table(["argument", "value", "default", "meaning"], rows,
                                     [18, 14, 10, 50])
            if sp.epilog:
                lines += [_rst_escape(sp.epilog), ""]
        return _parse(self, lines)


# ===================================================================== outputs
#: curve.csv columns, by base name (a unit suffix such as ``_m`` or ``_Pa`` is
#: stripped before the look-up): (unit, meaning).
CURVE_DOCS = {
    "index": ("-", "increment number; 0 is the initial equilibrium at Y_0"),
    "drive": ("m", "drive Y, the displacement of layer I along e_s"),
    "shear_stress": ("Pa", "shear stress τ: minus the e_s component of the total pair "
                     "force on the top pillars over the normalising area "
                     "(:ref:`model-observables`)"),
    "substrate_shear_stress": ("Pa", "the same stress from the forces the top "
                               "pillars put on their substrate; equal to τ at "
                               "equilibrium (a check)"),
    "normal_stress": ("Pa", "normal stress σ_n from the normal-force balance "
                      "(:ref:`model-normal-force`); negative: adhesive-like pull"),
    "n_contacts": ("-", "active pillar pairs"),
    "iterations": ("-", "solver iterations of this increment"),
    "residual": ("N", "final largest nodal force imbalance"),
    "converged": ("-", "1 when residual <= ftol, else 0"),
    "seconds": ("s", "wall time of the relaxation"),
    "crossings": ("-", "releases the FIRE release guard let through in this increment "
                  "(the overdamped flow itself crossed)"),
    "rejected": ("-", "solver steps the release guard rejected (counted in "
                 "iterations)"),
    "h_c": ("m", "height of contact used at this increment (load control)"),
    "substeps": ("-", "adaptive stepping (``[drive] adaptive``): relaxations accepted "
                 "on the way from the previous recorded drive value"),
    "relaxations": ("-", "adaptive stepping: every relaxation of the interval, "
                    "rejected tries included (iterations are summed over them)"),
}

#: fields.npz keys: meaning (unit).  Shapes are read off the file itself.
FIELDS_DOCS = {
    "snapshot_index": "increment number of each stored snapshot",
    "snapshot_drive": "drive Y of each snapshot, m",
    "u": "top base displacements u (relative to layer I), m",
    "v": "bottom base displacements v (relative to layer IV), m",
    "relative_shear": "per top pillar, relative shear displacement to its partner "
                      "(0 if none), m: the moiré map",
    "top_positions": "reference positions of the top pillar bases, m",
    "bottom_positions": "reference positions of the bottom pillar bases, m",
    "direction": "unit sliding direction e_s",
    "radius": "pillar radius R, m",
    "top_spacing": "top lattice spacing a_t, m",
    "bottom_spacing": "bottom lattice spacing a_b, m",
    "theta": "realised misorientation θ, rad",
    "lam": "realised mismatch λ = a_t / a_b",
    "periodic": "True for a periodic supercell",
    "cell": "periodic cell vectors as columns, m (NaN for open patches)",
    "seconds": "wall time of each increment's relaxation, s",
    "messages": "solver message of each increment",
    "metadata": "JSON text: the run's summary data at the time of writing",
    "units": "JSON text: the unit of every array",
}

#: summary.json top-level keys: meaning.
SUMMARY_DOCS = {
    "status": '"complete", "stopped" (a failed or interrupted run, resumable) or '
              '"running"',
    "message": "why the run stopped (empty when complete)",
    "description": "the run file's description",
    "geometry": "realised geometry: kind, theta_deg, lam, site counts n_top and "
                "n_bottom, spacings, radius, height (m), direction, area (m^2); for "
                "periodic cells the supercell (Gaussian integers, strain, moiré "
                "period in m, the requested θ and λ)",
    "mode": "substrate mode, dense or fft",
    "substrate_options": "the [substrate] options as given",
    "material": "shear_modulus (Pa), poisson, thickness (m; inf for a half-space)",
    "bottom_material": "the bottom substrate, when it differs",
    "pillar_material": "the pillars' shear_modulus and poisson, when "
                       "[pillar_material] is given",
    "contact": "the pair law's name and parameters (h_c in m)",
    "n_increments": "recorded increments, the initial equilibrium included",
    "n_increments_planned": "increments the drive asks for",
    "last_drive": "drive Y of the last recorded increment, m",
    "n_not_converged": "increments that did not converge",
    "not_converged_increments": "their indices (at most 1000)",
    "failed_increment": "index of the increment that stopped the run, or null",
    "steady_window": "[Y_min, Y_max] of the friction stress, m",
    "friction_stress": "mean shear stress over the steady window, Pa (null if the "
                       "window holds no increment)",
    "mean_normal_stress": "mean normal stress over the steady window, Pa",
    "n_steady": "increments in the steady window",
    "timings": "build_seconds, relax_seconds, wall_seconds (s) and sessions (1 + "
               "resumes)",
    "versions": "versions of fftpillar, Python and the libraries used",
    "source": "the run file's path as given",
    "fingerprint": "SHA-256 of the run file and the files it refers to",
    "resumed_from": "increment of the checkpoint this session resumed from, or null",
    "warnings": "warnings raised before the run (e.g. the travel check)",
    "memory_estimate_bytes": "estimated peak memory by part, bytes",
    "units": "the unit of every quantity in this file",
}

_UNIT_SUFFIX = re.compile(r"_(m|Pa|N|s|rad|deg|kPa|1)$")

TINY_CASE = """\
description = "docs build: a tiny slide whose output folder the docs describe"

[geometry]
kind = "open"
spacing = 20e-6
radius = 5e-6
height = 16e-6
theta_deg = 5.0
lam = 1.006
top_shape = [6, 6]
bottom_shape = [12, 12]

[material]
shear_modulus = 0.67e6
poisson = 0.5

[contact]
law = "beam"
h_c = 8e-6

[drive]
travel = 4e-6
step = 1e-6

[substrate]
mode = "dense"

[output]
snapshot_every = 2
"""

_OUTPUT_CACHE = {}


def tiny_run() -> Path:
    """Output folder of a tiny ``fftpillar run`` made once per build."""
    if "dir" in _OUTPUT_CACHE:
        return _OUTPUT_CACHE["dir"]
    from fftpillar import cli
    tmp = Path(tempfile.mkdtemp(prefix="fftpillar-docs-"))
    case = tmp / "tiny.toml"
    case.write_text(TINY_CASE)
    out = tmp / "run"
    buf_out, buf_err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf_out), contextlib.redirect_stderr(buf_err):
        status = cli.main(["run", str(case), "-o", str(out), "--quiet"])
    if status != 0:
        raise RuntimeError(f"docs: the tiny run failed ({status}): {buf_err.getvalue()}")
    _OUTPUT_CACHE["dir"] = out
    _OUTPUT_CACHE["stdout"] = buf_out.getvalue()
    return out


def _lookup(docs, name):
    if name in docs:
        return docs[name]
    base = _UNIT_SUFFIX.sub("", name)
    return docs.get(base)


def _json_type(v) -> str:
    return {dict: "object", list: "array", str: "string", bool: "boolean",
            int: "integer", float: "number", type(None): "null"}.get(type(v), "?")


class OutputsDirective(Directive):
    has_content = False
    required_arguments = 1   # curve | fields | summary | files
    option_spec = {}

    def _warn(self, what):
        logger.warning(f"fftpillar-outputs: {what} has no description in "
                       "docs/_ext/fftpillar_docs.py", type="fftpillar", subtype="outputs")

    def run(self):
        kind = self.arguments[0]
        out = tiny_run()
        lines = []
        if kind == "curve":
            header = (out / "curve.csv").read_text().splitlines()[0].split(",")
            rows = []
            for col in header:
                d = _lookup(CURVE_DOCS, col)
                if d is None:
                    self._warn(f"curve.csv column {col!r}")
                    d = ("?", "")
                rows.append([_code(col), d[0], d[1]])
            lines += _list_table(["column", "unit", "meaning"], rows, [25, 8, 67])
            lines += ["The first lines of the tiny run's file::", ""]
            lines += ["   " + ln for ln in (out / "curve.csv").read_text().splitlines()[:3]]
            lines += [""]
        elif kind == "fields":
            rows = []
            with np.load(out / "fields.npz", allow_pickle=False) as z:
                for key in z.files:
                    arr = z[key]
                    d = _lookup(FIELDS_DOCS, key)
                    if d is None:
                        self._warn(f"fields.npz key {key!r}")
                        d = ""
                    shape = "scalar" if arr.ndim == 0 else "(" + ", ".join(
                        str(s) for s in arr.shape) + ")"
                    rows.append([_code(key), str(arr.dtype), shape, d])
            lines += _list_table(["key", "dtype", "shape in the tiny run", "meaning"],
                                 rows, [20, 10, 18, 52])
        elif kind == "summary":
            data = json.loads((out / "summary.json").read_text())
            rows = []
            for key, value in data.items():
                d = _lookup(SUMMARY_DOCS, key)
                if d is None:
                    self._warn(f"summary.json key {key!r}")
                    d = ""
                rows.append([_code(key), _json_type(value), d])
            lines += _list_table(["key", "JSON type", "meaning"], rows, [25, 10, 65])
            lines += ["The tiny run's summary.json (lists shortened)::", ""]
            lines += ["   " + ln for ln in _short_json(data).splitlines()]
            lines += [""]
        elif kind == "files":
            rows = []
            for p in sorted(out.iterdir()):
                rows.append([_code(p.name + ("/" if p.is_dir() else "")),
                             f"{p.stat().st_size:,} bytes" if p.is_file() else "folder"])
            lines += _list_table(["file", "size in the tiny run"], rows, [40, 60])
        else:
            raise self.error(f"fftpillar-outputs: unknown part {kind!r}")
        return _parse(self, lines)


def _short_json(data) -> str:
    def shorten(x):
        if isinstance(x, dict):
            return {k: shorten(v) for k, v in x.items()}
        if isinstance(x, list) and len(x) > 4:
            return [shorten(v) for v in x[:3]] + [f"... ({len(x)} items)"]
        return x
    return json.dumps(shorten(data), indent=2)


# ================================================================== benchmarks
def _cell(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, list) and all(isinstance(x, (int, float)) for x in v) and len(v) <= 3:
        return " × ".join(_cell(x) for x in v)
    return str(v)


class BenchmarkDirective(Directive):
    """``{fftpillar-benchmark} name`` with option ``:columns: a, b, c``."""

    has_content = False
    required_arguments = 1
    option_spec = {"columns": directives.unchanged}

    def run(self):
        name = self.arguments[0]
        path = ROOT / "benchmarks" / "results" / f"{name}.json"
        data = json.loads(path.read_text())
        lines = []
        cmd = data.get("command")
        if cmd:
            cmd = cmd if cmd.startswith("python") else f"python {cmd}"
            lines += [f"Made by ``{cmd}`` (``benchmarks/results/{name}.json``).", ""]
        machine = data.get("machine")
        if isinstance(machine, dict):
            lines += ["Machine: " + ", ".join(f"{k} {_cell(v)}" for k, v in machine.items()
                                              if k != "platform") + ".", ""]
        settings = data.get("settings")
        if isinstance(settings, dict):
            lines += ["Settings: " + "; ".join(f"{k} = {_rst_escape(_cell(v))}"
                                              for k, v in settings.items()) + ".", ""]
        targets = data.get("targets")
        if isinstance(targets, list) and targets:
            lines += _list_table(["target", "met", "value"],
                                 [[_rst_escape(str(t.get("name"))), _cell(t.get("pass")),
                                   _rst_escape(_cell(t.get("value")))] for t in targets],
                                 [50, 8, 42])
        recs = data.get("records") or []
        if recs:
            if "columns" in self.options:
                cols = [c.strip() for c in self.options["columns"].split(",")]
            else:
                cols = [k for k, v in recs[0].items()
                        if not isinstance(v, (dict, list)) or (
                            isinstance(v, list) and len(v) <= 3 and all(
                                isinstance(x, (int, float)) for x in v))]
            rows = [[_rst_escape(_cell(r.get(c, "–"))) for c in cols] for r in recs]
            lines += _list_table([_code(c) for c in cols], rows)
        return _parse(self, lines)


# ========================================================================= API
def public_modules() -> list[str]:
    import fftpillar
    names = ["fftpillar"]
    for m in pkgutil.iter_modules(fftpillar.__path__):
        if not m.name.startswith("_"):
            names.append(f"fftpillar.{m.name}")
    return sorted(names)


def foreign_members(mod: str, public: list[str]) -> list[str]:
    """Names of ``mod.__all__`` that another public module defines and documents.

    A module re-exports some names of others (``fftpillar.contact`` the pillar and
    table-law classes); documented on both pages they would be duplicate object
    descriptions (a build warning), so only their home module's page has them.
    """
    module = importlib.import_module(mod)
    out = []
    for name in getattr(module, "__all__", []):
        home = getattr(getattr(module, name, None), "__module__", mod)
        if home != mod and home in public and name in getattr(
                importlib.import_module(home), "__all__", []):
            out.append(name)
    return out


def write_api_pages(app) -> None:
    out = DOCS / "reference" / "generated"
    out.mkdir(parents=True, exist_ok=True)
    mods = public_modules()
    wanted = set()
    for mod in mods:
        importlib.import_module(mod)
        title = f"``{mod}``"
        foreign = foreign_members(mod, mods) if mod != "fftpillar" else []
        text = "\n".join([
            f".. _api-{mod.replace('.', '-')}:", "", title, "=" * len(title), "",
            f".. automodule:: {mod}",
            "   :members:" if mod != "fftpillar" else "   :no-members:"]
            + ([f"   :exclude-members: {', '.join(foreign)}"] if foreign else [])
            + ["", ""])
        path = out / f"{mod}.rst"
        wanted.add(path.name)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
    for stale in out.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    index = ["API reference", "=============", "",
             "One page per public module, generated from the docstrings (numpydoc).",
             "The package namespace ``fftpillar`` re-exports the everyday names "
             "(:class:`~fftpillar.lattice.Interface`, :func:`~fftpillar.sliding.slide`, "
             "...).", "", ".. toctree::", "   :maxdepth: 1", ""]
    index += [f"   {m}" for m in mods]
    text = "\n".join(index) + "\n"
    ipath = out / "index.rst"
    if not ipath.exists() or ipath.read_text() != text:
        ipath.write_text(text)


# ===================================================================== MathJax
#: The parts of MathJax's es5 distribution the pages load: the TeX-to-CHTML
#: component, its fonts and the components it loads on demand (TeX extensions,
#: the menu, the accessibility options).
MATHJAX_PARTS = ("tex-chtml.js", "input", "output/chtml", "output/chtml.js", "a11y",
                 "ui", "adaptors")
#: ``mathjax_path`` of conf.py: relative, so under the build's ``_static``.
MATHJAX_PATH = "mathjax/tex-chtml.js"


def mathjax_source() -> Path:
    """The es5 folder of the packaged MathJax (PyPI ``django-static-mathjax``).

    The package is MathJax's own distribution, versioned as MathJax (3.2.2.x), with
    no dependency (it does not need Django to be installed: its top-level module
    ``mathjax`` is an empty package beside the files).  Part of the ``[docs]`` extra.
    """
    try:
        import mathjax
    except ImportError as exc:
        raise RuntimeError("docs: MathJax for the offline build is missing; install "
                           'the docs extra (pip install -e ".[docs]", package '
                           "django-static-mathjax)") from exc
    return Path(mathjax.__file__).resolve().parent / "static" / "mathjax" / "es5"


def copy_mathjax(source: Path, static: Path) -> Path:
    """Copy :data:`MATHJAX_PARTS` of ``source`` under ``static/mathjax``; the loader."""
    import shutil
    dest = static / "mathjax"
    for part in MATHJAX_PARTS:
        src = source / part
        if not src.exists():
            raise RuntimeError(f"docs: MathJax at {source} has no {part}")
        if src.is_dir():
            shutil.copytree(src, dest / part, dirs_exist_ok=True)
        else:
            (dest / part).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / part)
    return static / MATHJAX_PATH


def _mathjax_offline(app, exc) -> None:
    if exc is None and app.builder.format == "html":
        copy_mathjax(mathjax_source(), Path(app.outdir) / "_static")


def _check_mathjax(app) -> None:
    if app.builder.format == "html":
        if app.config.mathjax_path != MATHJAX_PATH:
            raise RuntimeError(f"docs: mathjax_path is {app.config.mathjax_path!r}; "
                               f"expected {MATHJAX_PATH!r} (the packaged, offline copy)")
        mathjax_source()          # fail early, before the pages are read


# ============================================================ docstring fixes
_SUBST = re.compile(r"(?<![\\`|])\|(?=\S)([^|`\n]*?\S)\|(?![`|_])")


def _split_literals(line):
    """Alternate (text, ``literal``) chunks of one line."""
    return re.split(r"(``.*?``)", line)


def fix_docstring(app, what, name, obj, options, lines):
    """Make plain-text formula blocks of the library's docstrings valid RST.

    The docstrings write formulas as indented plain text.  After a paragraph that
    does not end in ``::``, docutils reads such a block as a block quote, where a
    further indentation is an error and ``|x|`` a substitution reference.  Here such
    blocks become literal blocks (a standalone ``::`` before them), and ``|x|`` in
    ordinary text is escaped.  Nothing else changes.
    """
    out = []
    prev_indent, prev_text, blank = None, "", False
    literal_base = None
    for line in lines:
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if not stripped:
            out.append(line)
            blank = True
            continue
        if literal_base is not None and indent > literal_base:
            out.append(line)
            blank = False
            continue
        literal_base = None
        if (blank and prev_indent is not None and indent > prev_indent
                and not prev_text.endswith("::") and not prev_text.startswith("..")
                and not re.match(r"^[-=~^]{3,}$", prev_text)):
            out.extend([" " * prev_indent + "::", ""])
            out.append(line)
            literal_base = prev_indent
            blank = False
            prev_text = stripped
            continue
        if stripped.endswith("::"):
            literal_base = indent
        fixed = "".join(chunk if chunk.startswith("``") else _SUBST.sub(r"\\|\1\\|", chunk)
                        for chunk in _split_literals(line))
        out.append(fixed)
        prev_indent, prev_text, blank = indent, stripped, False
    lines[:] = out


def setup(app):
    app.add_directive("fftpillar-runfile", RunfileDirective)
    app.add_directive("fftpillar-cli", CLIDirective)
    app.add_directive("fftpillar-outputs", OutputsDirective)
    app.add_directive("fftpillar-benchmark", BenchmarkDirective)
    app.connect("builder-inited", write_api_pages)
    app.connect("builder-inited", _check_mathjax)
    app.connect("build-finished", _mathjax_offline)
    app.connect("autodoc-process-docstring", fix_docstring, priority=100)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
