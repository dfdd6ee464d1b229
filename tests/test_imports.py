"""The package's import graph: no cycles, and the stages import in one direction.

Every module under ``src/quadretarget`` is parsed with :mod:`ast` (nothing is imported);
every import statement counts, wherever it stands (module level, inside a function, under
``if TYPE_CHECKING``). An edge goes to the most specific module of the package the
statement names: ``import a.b`` -> ``a.b``; ``from a import b`` -> ``a.b`` where that is a
module, else ``a``; relative imports are resolved against the importing module's package.
Stage of a module: its first name below ``quadretarget`` (``quadretarget.core.state`` ->
``core``). Not seen: modules loaded by name at run time (``cli`` through
``importlib.import_module``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG_ROOT = Path(__file__).resolve().parents[1] / "src" / "quadretarget"
PKG = "quadretarget"
# shared one-file utilities (README "Layout"): any stage may import them
UTILITIES = {"errors", "fileio", "checks", "constants", "config", "spatial", "quat", "native"}


def module_names(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under ``root`` (a package)."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join([package, *parts])] = path
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """Absolute name of the module a (possibly relative) ``from ... import`` names."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    if node.level > 1:
        base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _known(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of ``name`` that is a module of the package."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Module -> the package's modules it imports (all import statements, see the docstring)."""
    modules = module_names(root, package)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        is_package = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                source = _resolve(module, is_package, node)
                # `from a import b`: b is a submodule where one exists, else a name in a
                targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source
                           for a in node.names]
            for t in targets:
                hit = _known(t, modules)
                if hit is not None and hit != module:
                    graph[module].add(hit)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (``[a, b, ..., a]``) per strongly connected component with more than one
    module (Tarjan's algorithm, iterative; components in sorted order)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        components.append(sorted(comp))
    return [_cycle_in(graph, comp) for comp in sorted(components)]


def _cycle_in(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """A shortest cycle through the component's first module (breadth-first)."""
    members, start = set(component), component[0]
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w not in previous:
                    previous[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start} in {component}")


def stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def stage_imports(graph: dict[str, set[str]], name: str) -> dict[str, set[str]]:
    """Module of stage ``name`` -> the modules of *other* stages it imports."""
    out = {}
    for module, targets in graph.items():
        if stage(module) == name:
            other = {t for t in targets if stage(t) != name}
            if other:
                out[module] = other
    return out


def _listing(edges: dict[str, set[str]]) -> str:
    return "\n".join(f"  {m} -> {', '.join(sorted(t))}" for m, t in sorted(edges.items()))


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph(PKG_ROOT, PKG)


# ------------------------------------------------------------------ the checker itself


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        p = root / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def test_graph_sees_every_kind_of_import(tmp_path):
    pkg = tmp_path / "pkg"
    _write(pkg, {
        "__init__.py": "",
        "util.py": "import os\n",
        "a/__init__.py": "from . import mod\n",  # a submodule by relative import
        "a/mod.py": "def f():\n    from ..b import thing\n    return thing\n",  # local, relative
        "a/other.py": "from pkg.a.mod import f\nimport pkg.util as u\n",
        "b/__init__.py": "thing = 1\n",
        "b/deep.py": "from .. import util\nfrom pkg.a import other\n",  # `from pkg import module`
        "c.py": "if False:\n    import pkg.b.deep\nfrom pkg import b\n",
    })
    g = import_graph(pkg, "pkg")
    assert g == {
        "pkg": set(),
        "pkg.util": set(),
        "pkg.a": {"pkg.a.mod"},
        "pkg.a.mod": {"pkg.b"},
        "pkg.a.other": {"pkg.a.mod", "pkg.util"},
        "pkg.b": set(),
        "pkg.b.deep": {"pkg.util", "pkg.a.other"},
        "pkg.c": {"pkg.b.deep", "pkg.b"},
    }
    assert cycles(g) == []


def test_cycles_are_found_and_printed_as_paths():
    g = {"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a", "p.d"}, "p.d": set(),
         "p.e": {"p.f"}, "p.f": {"p.e"}, "p.g": {"p.g"}}
    assert cycles(g) == [["p.a", "p.b", "p.c", "p.a"], ["p.e", "p.f", "p.e"]]
    assert stage_imports({"p.x.m": {"p.x.n", "p.y", "p.errors"}}, "x") == {"p.x.m": {"p.y", "p.errors"}}


def test_the_real_graph_is_read(graph):
    """The walk sees the package: function-local imports included (a guard against a
    graph so empty that every check below would pass)."""
    assert len(graph) > 50
    assert "quadretarget.core.state" in graph
    # robots.registry imports robots.kinematics inside functions only
    assert "quadretarget.robots.kinematics" in graph["quadretarget.robots.registry"]


# ------------------------------------------------------------------ the package


def test_no_import_cycles(graph):
    found = cycles(graph)
    assert not found, "import cycles (function-local imports counted):\n" + "\n".join(
        "  " + " -> ".join(c) for c in found)


def test_core_imports_only_utilities_and_robots(graph):
    """core is the data layer under every stage; it may read the robot descriptions
    (forward kinematics for measured states and the CSV format's swing feet), which
    themselves import only utilities (checked below)."""
    bad = {m: {t for t in ts if stage(t) not in UTILITIES | {"robots"}} for m, ts in
           stage_imports(graph, "core").items()}
    bad = {m: ts for m, ts in bad.items() if ts}
    assert not bad, "core imports other stages:\n" + _listing(bad)


def test_solver_imports_only_core_and_utilities(graph):
    bad = {m: {t for t in ts if stage(t) not in UTILITIES | {"core"}} for m, ts in
           stage_imports(graph, "solver").items()}
    bad = {m: ts for m, ts in bad.items() if ts}
    assert not bad, "solver imports stages other than core:\n" + _listing(bad)


def test_utilities_import_no_stage(graph):
    """A utility that imported a stage would let core or solver reach it indirectly."""
    bad = {m: {t for t in ts if stage(t) not in UTILITIES} for m, ts in graph.items()
           if stage(m) in UTILITIES}
    bad = {m: ts for m, ts in bad.items() if ts}
    assert not bad, "utilities import stages:\n" + _listing(bad)


def test_source_and_reference_do_not_import_each_other(graph):
    bad = {m: {t for t in ts if stage(t) == other} for here, other in
           (("source", "reference"), ("reference", "source"))
           for m, ts in stage_imports(graph, here).items()}
    bad = {m: ts for m, ts in bad.items() if ts}
    assert not bad, "source and reference import each other:\n" + _listing(bad)


def test_robots_import_only_utilities(graph):
    bad = {m: {t for t in ts if stage(t) not in UTILITIES} for m, ts in
           stage_imports(graph, "robots").items()}
    bad = {m: ts for m, ts in bad.items() if ts}
    assert not bad, "robots imports other stages:\n" + _listing(bad)
