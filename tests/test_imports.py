"""The package's import graph has no cycle, counting imports inside functions.

Every ``import`` and ``from ... import`` of every module of fftpillar, at any depth
of the syntax tree (module level, functions, methods, ``try`` blocks), is an edge
of a directed graph between fftpillar's modules; the test fails on any cycle and
names it.  Imports of the package itself (``fftpillar/__init__.py`` importing its
public names) are edges too, except those from ``__init__`` (every submodule's
import runs the package's ``__init__`` first, so edges into it are Python's, not
the code's).
"""

import ast
from pathlib import Path

import fftpillar

PACKAGE = Path(fftpillar.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _targets(node, module: str, is_package: bool, modules: set) -> set:
    """fftpillar modules an import node refers to."""
    out = set()
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name in modules:
                out.add(alias.name)
        return out
    if node.level:
        base = module.split(".")
        if not is_package:
            base = base[:-1]
        base = base[:len(base) - (node.level - 1)]
        prefix = ".".join(base + ([node.module] if node.module else []))
    else:
        prefix = node.module or ""
    if prefix in modules:
        out.add(prefix)
    for alias in node.names:                       # "from . import greens"
        if f"{prefix}.{alias.name}" in modules:
            out.add(f"{prefix}.{alias.name}")
    return out


def import_graph() -> dict:
    paths = sorted(PACKAGE.rglob("*.py"))
    modules = {_module_name(p) for p in paths}
    graph = {}
    for path in paths:
        name = _module_name(path)
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        edges = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges |= _targets(node, name, path.name == "__init__.py", modules)
        edges.discard(name)
        edges.discard("fftpillar")                 # the package's own __init__
        graph[name] = edges
    return graph


def find_cycle(graph: dict):
    """One cycle as a list of modules (first == last), or None."""
    state = {}
    stack = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_import_graph_sees_function_level_imports():
    # the walk must see imports inside functions: substrate imports fftsubstrate
    # only inside _fft_substrate, and the registry depends on it
    graph = import_graph()
    assert "fftpillar.fftsubstrate" in graph["fftpillar.substrate"]
    assert "fftpillar.lattice" in graph["fftpillar.resources"]


def test_find_cycle_detects_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_substrate_layer_leaves():
    # the layering of the substrate layer: _validate (the scalar validators),
    # _atomic, _loops and _memory import no fftpillar module, greens only
    # _validate; resources only the lattice rule (open_padded_shape) and
    # _memory; the two operators do not import each other's modules
    graph = import_graph()
    for leaf in ("_validate", "_window", "_atomic", "_loops", "_memory"):
        assert graph[f"fftpillar.{leaf}"] == set(), (leaf, graph[f"fftpillar.{leaf}"])
    # the geometry: fftgrid (cost model, padding rule) a leaf, supercell (integer
    # algebra, search) on fftgrid, lattice (layers, interfaces) on both
    assert graph["fftpillar.fftgrid"] == set()
    assert graph["fftpillar.supercell"] <= {"fftpillar._validate", "fftpillar.fftgrid"}
    # (and _memory, a leaf: the memory check of a large open patch before it is built)
    assert graph["fftpillar.lattice"] <= {"fftpillar._validate", "fftpillar.fftgrid",
                                          "fftpillar.supercell", "fftpillar._memory"}
    assert graph["fftpillar.greens"] <= {"fftpillar._validate"}
    assert graph["fftpillar.resources"] == {"fftpillar.lattice", "fftpillar._memory"}
    assert "fftpillar.substrate" not in graph["fftpillar.fftsubstrate"]
    geometry = {"fftpillar.lattice", "fftpillar.supercell", "fftpillar.fftgrid"}
    for below in ("material", "_checks", "_atomic", "greens", "lattice", "supercell",
                  "fftgrid", "resources"):
        assert graph[f"fftpillar.{below}"] <= {"fftpillar.greens", "fftpillar.material",
                                                "fftpillar._memory",
                                                "fftpillar._validate"} | geometry, below


# ------------------------------------------------------------------ function size
SUBSTRATE_LAYER = ("substrate.py", "fftsubstrate.py", "greens.py", "_loops.py",
                   "material.py", "_checks.py", "_cache.py", "_atomic.py")


def _code_lines(src_lines, node) -> int:
    """Lines of a function that are neither blank, comments nor its docstring."""
    first = node.body[0]
    doc = set()
    if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
            and isinstance(first.value.value, str)):
        doc = set(range(first.lineno, first.end_lineno + 1))
    count = 0
    for i in range(node.lineno, node.end_lineno + 1):
        text = src_lines[i - 1].strip()
        if text and not text.startswith("#") and i not in doc:
            count += 1
    return count


def test_no_function_in_the_package_is_longer_than_80_code_lines():
    # the house rule of issue 16 (it began with the substrate layer, SUBSTRATE_LAYER)
    long = []
    for name in sorted(p.name for p in PACKAGE.glob("*.py")):
        src = (PACKAGE / name).read_text(encoding="utf-8")
        lines = src.splitlines()
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = _code_lines(lines, node)
                if n > 80:
                    long.append(f"{name}:{node.name} ({n} lines)")
    assert not long, long


# ------------------------------------------------------------- private names
def _private_uses_in(name: str, src: str, modules: set, is_package=False) -> list:
    """``module:line name`` of every use of another fftpillar module's private name
    in the source ``src`` of module ``name`` (see :func:`private_uses`)."""
    found = []

    def private(n):
        return n.startswith("_") and not (n.startswith("__") and n.endswith("__"))

    tree = ast.parse(src)
    bound = {}                        # local name -> fftpillar module
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            targets = _targets(node, name, is_package, modules)
            for alias in node.names:
                local = alias.asname or alias.name
                full = [t for t in targets if t.endswith("." + alias.name)]
                if full:
                    bound[local] = full[0]
                elif targets and private(alias.name):
                    found.append(f"{name}:{node.lineno} {alias.name}")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in modules and alias.asname:
                    bound[alias.asname] = alias.name
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in bound and private(node.attr)
                and bound[node.value.id] != name):
            found.append(f"{name}:{node.lineno} {node.value.id}.{node.attr}")
    return found


def private_uses() -> list:
    """Every use of another fftpillar module's private name in the package.

    Counted: ``from fftpillar.X import _name`` (or ``from .X import _name``) and
    ``X._name`` where ``X`` is a name bound to an fftpillar module by an import
    (``from . import sliding``, ``import fftpillar.io as fio``).  Modules whose own
    name is private (``_atomic``, ``_window``) are modules, not private names:
    importing them is allowed.  Dunder names (``__version__``) are not private.
    """
    paths = sorted(PACKAGE.rglob("*.py"))
    modules = {_module_name(p) for p in paths}
    found = []
    for path in paths:
        found += _private_uses_in(_module_name(path), path.read_text(encoding="utf-8"),
                                  modules, path.name == "__init__.py")
    return found


def test_private_use_scan_finds_both_kinds_of_use():
    # the scan itself, on a made-up module: a private import and a private
    # attribute of an imported module are found; a private module and a dunder not
    modules = {"fftpillar.a", "fftpillar.runner", "fftpillar.sliding", "fftpillar._window"}
    src = ("from .runner import _Stop, execute\nfrom . import sliding, _window\n"
           "from . import __version__\nx = sliding._CURVES\ny = sliding.islide\n"
           "z = _window.in_window\n")
    got = _private_uses_in("fftpillar.a", src, modules)
    assert got == ["fftpillar.a:1 _Stop", "fftpillar.a:4 sliding._CURVES"], got


def test_the_run_layer_imports_no_private_name():
    # issue 22: no module imports another module's private name (the run layer:
    # runner, session, evaluate, loadcontrol, commands, sweep, config, io)
    layer = ("runner", "session", "evaluate", "loadcontrol", "commands", "sweep",
             "config", "io", "cli")
    bad = [u for u in private_uses() if u.split(":")[0].split(".")[-1] in layer]
    assert not bad, bad


def test_no_module_uses_another_modules_private_name():
    # issue 22, done-when: the whole package, not only the run layer
    assert not private_uses(), private_uses()


def test_version_is_a_leaf_and_no_module_imports_the_package():
    # issue 22: the circle through `from . import __version__` in runner; the
    # version lives in the leaf fftpillar._version
    graph = import_graph()
    assert graph["fftpillar._version"] == set()
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "__init__.py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1 and not node.module:
                assert all(a.name != "__version__" for a in node.names), path.name
            if isinstance(node, ast.ImportFrom) and node.module == "fftpillar":
                assert all(a.name != "__version__" for a in node.names), path.name


# ------------------------------------------------------ parameters of the run layer
RUN_LAYER = ("runner.py", "session.py", "evaluate.py", "commands.py", "sweep.py")
#: Public functions that mirror fftpillar.slide's keywords (the Python API).
API_MIRRORS = {"slide_at_normal_stress"}


def test_no_function_of_the_run_layer_takes_more_than_seven_parameters():
    # issue 22: "no function with more than about six parameters; pass the session"
    # (self counts; seven allows a method's self plus six)
    wide = []
    for name in RUN_LAYER:
        tree = ast.parse((PACKAGE / name).read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                    node.name not in API_MIRRORS:
                a = node.args
                n = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                if n > 7:
                    wide.append(f"{name}:{node.name} ({n})")
    assert not wide, wide


def test_the_split_out_modules_are_leaves():
    # issue 22 items 6 and 7: the version, the cache paths, the built-in examples
    # and the evaluator interface import no fftpillar module
    graph = import_graph()
    for leaf in ("_version", "paths", "builtin", "trials"):
        assert graph[f"fftpillar.{leaf}"] == set(), (leaf, graph[f"fftpillar.{leaf}"])
    # commands holds no output-folder or resume logic: its code names no lock, no
    # removal and no checkpoint (the session's; the docstrings may)
    tree = ast.parse((PACKAGE / "commands.py").read_text(encoding="utf-8"))
    names = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    names |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    for word in ("OutdirLock", "rmtree", "clear_outputs", "read_checkpoint", "unlink",
                 "rmdir", "fingerprint", "completed"):
        assert word not in names, word
