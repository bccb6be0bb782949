"""The import graph of a Python package, from its source: cycles and layer breaches.

Every module of the package is parsed with :mod:`ast` (nothing is imported or run), and every
``import`` statement counts, also those inside functions, methods and ``if TYPE_CHECKING:``
blocks: an import deferred to call time still makes the importer depend on the imported.
``importlib.import_module("pkg.x")`` with a literal name counts too.

An edge A -> B says that module A names module B in an import:

* ``import pkg.a.b`` and ``from pkg.a.b import name`` give A -> ``pkg.a.b``, or A ->
  ``pkg.a.b.name`` when ``name`` is itself a module of the package;
* relative imports are resolved against A's package first;
* the parent packages that Python initialises on the way (``pkg``, ``pkg.a``) are *not*
  edges: running ``pkg/__init__.py`` before ``pkg.a.b`` is the import system's order, not a
  dependency of A. So a package's ``__init__`` that imports its own submodules is no cycle,
  unless a submodule imports the package back by name (``import pkg``, ``from pkg import x``
  with ``x`` not a module), which it then depends on, and which is flagged.

Usage::

    python tools/import_graph.py                 # python/crashmc: cycles and breaches
    python tools/import_graph.py --edges         # also every edge, one a line
    python tools/import_graph.py PATH/TO/PKG     # another package

The exit code is 1 when a cycle or breach is found, else 0. ``tests/test_layers.py`` runs
the same checks.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Edge", "Graph", "build_graph", "cycles", "forbidden", "main"]

#: the package this script checks by default
DEFAULT_PACKAGE = Path(__file__).resolve().parents[1] / "python" / "crashmc"


@dataclass(frozen=True)
class Edge:
    """``importer`` names ``imported`` at ``path``:``line``."""

    importer: str
    imported: str
    path: Path
    line: int


@dataclass
class Graph:
    """The package's modules (dotted name -> source file) and its internal import edges."""

    root: str
    modules: dict[str, Path]
    edges: list[Edge]

    def adjacency(self) -> dict[str, set[str]]:
        adj: dict[str, set[str]] = {m: set() for m in self.modules}
        for e in self.edges:
            if e.importer != e.imported:
                adj[e.importer].add(e.imported)
        return adj


#: the suffixes of compiled extension modules and their stubs: modules, but not parsed
_EXTENSIONS = (".so", ".pyd", ".pyi")


def _module_names(pkg_dir: Path) -> dict[str, Path]:
    """Dotted name -> file of every module under ``pkg_dir``: its ``.py`` files, and its
    compiled extensions (``_core.abi3.so``, or only the ``_core.pyi`` stub in a source tree)."""
    root = pkg_dir.name
    out: dict[str, Path] = {}
    for path in sorted(pkg_dir.rglob("*")):
        if path.suffix not in (".py", *_EXTENSIONS) or not path.is_file():
            continue
        rel = path.relative_to(pkg_dir)
        parts = [root, *rel.parent.parts, rel.name.split(".")[0]]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        name = ".".join(parts)
        if path.suffix == ".py" or name not in out:
            out[name] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of dotted ``name`` that is a module of the package."""
    parts = name.split(".")
    while parts:
        cand = ".".join(parts)
        if cand in modules:
            return cand
        parts.pop()
    return None


def _imports(tree: ast.AST, module: str, is_package: bool, root: str) -> Iterable[tuple[str, int]]:
    """(dotted name, line) of each module named by an import in ``tree``; ``from X import a``
    gives ``X.a`` (resolved to ``X`` later when ``a`` is not a module)."""
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                if node.level > 1:
                    base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts)
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            for alias in node.names:
                if alias.name == "*":
                    yield target, node.lineno
                else:
                    yield f"{target}.{alias.name}", node.lineno
        elif (
            isinstance(node, ast.Call)
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
            and node.args[0].value.split(".")[0] == root
        ):
            func = node.func
            fname = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if fname in ("import_module", "__import__"):
                yield node.args[0].value, node.lineno


def build_graph(pkg_dir: Path | str) -> Graph:
    """Parse every module under ``pkg_dir`` (a package folder) and collect its internal imports."""
    pkg_dir = Path(pkg_dir)
    modules = _module_names(pkg_dir)
    root = pkg_dir.name
    edges: list[Edge] = []
    seen: set[tuple[str, str, int]] = set()
    for module, path in modules.items():
        if path.suffix != ".py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for name, line in _imports(tree, module, path.name == "__init__.py", root):
            if name.split(".")[0] != root:
                continue
            target = _resolve(name, modules)
            if target is not None and (module, target, line) not in seen:
                seen.add((module, target, line))
                edges.append(Edge(module, target, path, line))
    return Graph(root, modules, edges)


def cycles(graph: Graph) -> list[list[str]]:
    """The import cycles: each strongly connected component of more than one module (or a
    module importing itself), as its sorted module names."""
    adj = graph.adjacency()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0

    def strongconnect(v: str) -> None:  # Tarjan's algorithm
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(adj[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(adj) + 100))
    try:
        for v in sorted(adj):
            if v not in index:
                strongconnect(v)
    finally:
        sys.setrecursionlimit(limit)
    return sorted(out)


def _inside(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def forbidden(graph: Graph, rules: Iterable[tuple[str, Iterable[str]]]) -> list[Edge]:
    """The edges that import a guarded module from outside its allowed importers: each rule
    is (guarded module or package, modules or packages allowed to import it); a guarded
    package may always import itself."""
    out = []
    for guarded, allowed in rules:
        allowed = tuple(allowed)
        for e in graph.edges:
            if not _inside(e.imported, guarded) or _inside(e.importer, guarded):
                continue
            if any(_inside(e.importer, a) for a in allowed):
                continue
            out.append(e)
    return out


#: crashmc's layer rules (docs/contributing.md), each (module, who may import it): the command
#: line is imported by nothing but itself and ``__main__``; the pure-Python reference (for
#: tests and benches) by nothing in the package; the figures by the command line (and their
#: deprecated alias); the case files' modules and the workflow by the command line, the NHTSA
#: case export and each other; the reconstruction front by the command line and the case
#: files' evidence; the drivers by the two engines' fronts.
_CASE_SIDE = (
    "crashmc.cli",
    "crashmc.nhtsa",
    "crashmc.workflow",
    "crashmc.case",
    "crashmc.case_base",
    "crashmc.case_checks",
    "crashmc.case_evidence",
)
CRASHMC_RULES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("crashmc.cli", ("crashmc.__main__",)),
    ("crashmc.reference", ()),
    ("crashmc.figures", ("crashmc.cli", "crashmc.plots")),
    ("crashmc.workflow", ("crashmc.cli",)),
    ("crashmc.case", _CASE_SIDE),
    ("crashmc.case_base", _CASE_SIDE),
    ("crashmc.case_checks", _CASE_SIDE),
    ("crashmc.case_evidence", _CASE_SIDE),
    ("crashmc.infer", ("crashmc.cli", "crashmc.case_evidence")),
    ("crashmc._drivers", ("crashmc.mc", "crashmc.infer")),
)


def _where(e: Edge, base: Path) -> str:
    try:
        rel = e.path.relative_to(base)
    except ValueError:
        rel = e.path
    return f"{rel}:{e.line}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("package", nargs="?", default=str(DEFAULT_PACKAGE), help="the package folder (default python/crashmc)")
    ap.add_argument("--edges", action="store_true", help="also print every edge")
    args = ap.parse_args(argv)
    pkg = Path(args.package).resolve()
    graph = build_graph(pkg)
    base = pkg.parent
    if args.edges:
        for e in sorted(graph.edges, key=lambda e: (e.importer, e.imported, e.line)):
            print(f"{e.importer} -> {e.imported}  ({_where(e, base)})")
    bad = 0
    for comp in cycles(graph):
        bad += 1
        members = set(comp)
        print(f"cycle: {' <-> '.join(comp)}")
        for e in graph.edges:
            if e.importer in members and e.imported in members and e.importer != e.imported:
                print(f"  {e.importer} -> {e.imported}  ({_where(e, base)})")
    rules = CRASHMC_RULES if graph.root == "crashmc" else ()
    for e in forbidden(graph, rules):
        bad += 1
        print(f"forbidden: {e.importer} -> {e.imported}  ({_where(e, base)})")
    print(f"{len(graph.modules)} modules, {len(graph.edges)} imports, {bad} problem(s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
