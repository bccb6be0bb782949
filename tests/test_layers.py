"""The package's imports point down: no cycles, no library module imports the command line,
nothing in the product imports the test reference.

The graph is ``tools/import_graph.py``'s, built from the source with :mod:`ast`: every import
counts, also one inside a function or a ``TYPE_CHECKING`` block (a deferred import is still a
dependency). The rule for packages: an edge goes to the module an import names
(``from crashmc.mc.plan import x`` -> ``crashmc.mc.plan``; ``from crashmc.mc import plan`` ->
``crashmc.mc.plan``; ``from crashmc import units`` -> ``crashmc.units``), never to the parent
packages Python initialises on the way. So ``crashmc/__init__.py`` importing its submodules is
no cycle by itself; it is one when a submodule imports a name of the package back
(``import crashmc``, ``from crashmc.mc import Normal``), which then runs on a half-initialised
package. Any strongly connected set of two or more modules is a cycle and fails.

Layer rules (``import_graph.CRASHMC_RULES``, all checked by the script's run below):
``crashmc.cli`` is imported only by itself and ``crashmc.__main__``; ``crashmc.reference`` (the
pure-Python reference of docs/model.md) by no module of the package (tests and benches import
it); the figures only by the command line; the case files' modules and the workflow only by
the command line, the NHTSA case export and each other; the reconstruction front only by the
command line and the case files' evidence; the drivers only by the two engines' fronts.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import import_graph as ig  # tools/, put on sys.path by conftest.py

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "crashmc"


def _graph():
    return ig.build_graph(PACKAGE)


def _show(edges) -> str:
    return "\n".join(f"{e.importer} -> {e.imported} ({e.path}:{e.line})" for e in edges)


def test_the_graph_sees_the_package():
    g = _graph()
    assert {"crashmc", "crashmc._core", "crashmc.case", "crashmc.cli.nhtsa", "crashmc.mc.distributions"} <= set(g.modules)
    pairs = {(e.importer, e.imported) for e in g.edges}
    # a module-level import, an import inside a function, a relative-free `from pkg import mod`
    assert ("crashmc.case", "crashmc.case_base") in pairs
    assert ("crashmc.case_evidence", "crashmc.infer.evidence") in pairs  # inside observable_names()
    assert ("crashmc", "crashmc.units") in pairs


def test_no_import_cycles():
    g = _graph()
    found = ig.cycles(g)
    detail = "\n".join(
        " <-> ".join(c) + "\n" + _show(e for e in g.edges if e.importer in c and e.imported in c and e.importer != e.imported)
        for c in found
    )
    assert found == [], detail


def test_the_library_never_imports_the_command_line():
    bad = ig.forbidden(_graph(), [("crashmc.cli", ["crashmc.__main__"])])
    assert bad == [], _show(bad)


def test_the_product_never_imports_the_test_reference():
    bad = ig.forbidden(_graph(), [("crashmc.reference", [])])
    assert bad == [], _show(bad)


def test_the_script_reports_no_problem(capsys):
    assert ig.main([str(PACKAGE)]) == 0
    assert "0 problem(s)" in capsys.readouterr().out


# ---- the checker itself, on a synthetic package --------------------------------------------


def _package(root: Path, files: dict[str, str]) -> Path:
    pkg = root / "pkg"
    for name, text in files.items():
        path = pkg / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return pkg


def test_checker_finds_a_cycle_through_an_import_inside_a_function(tmp_path):
    pkg = _package(
        tmp_path,
        {
            "__init__.py": "from pkg import low\n",
            "low.py": "def f():\n    from pkg.high import g\n    return g\n",
            "high.py": "from pkg.low import f\n\ndef g():\n    return f\n",
            "leaf.py": "import math\n",
        },
    )
    g = ig.build_graph(pkg)
    assert ig.cycles(g) == [["pkg.high", "pkg.low"]]
    assert ig.main([str(pkg)]) == 1


def test_checker_finds_relative_and_longer_cycles(tmp_path):
    pkg = _package(
        tmp_path,
        {
            "__init__.py": "",
            "a.py": "from . import b\n",
            "b.py": "from .sub import c\n",
            "sub/__init__.py": "",
            "sub/c.py": "from ..a import x\n",
        },
    )
    assert ig.cycles(ig.build_graph(pkg)) == [["pkg.a", "pkg.b", "pkg.sub.c"]]


def test_a_package_importing_its_submodules_is_no_cycle_unless_one_imports_it_back(tmp_path):
    files = {"__init__.py": "from pkg.core import run\n", "core.py": "import math\n\ndef run():\n    return math.pi\n"}
    assert ig.cycles(ig.build_graph(_package(tmp_path / "ok", files))) == []
    back = dict(files, **{"core.py": "def run():\n    from pkg import VERSION\n    return VERSION\n"})
    assert ig.cycles(ig.build_graph(_package(tmp_path / "back", back))) == [["pkg", "pkg.core"]]


def test_checker_finds_forbidden_imports(tmp_path):
    pkg = _package(
        tmp_path,
        {
            "__init__.py": "",
            "__main__.py": "from pkg.cli import main\n",
            "cli/__init__.py": "from pkg.cli.report import emit\n\ndef main():\n    pass\n",
            "cli/report.py": "from pkg import lib\n\ndef emit():\n    pass\n",
            "lib.py": "import importlib\n\ndef f():\n    return importlib.import_module('pkg.cli.report')\n",
        },
    )
    g = ig.build_graph(pkg)
    bad = ig.forbidden(g, [("pkg.cli", ["pkg.__main__"])])
    assert [(e.importer, e.imported) for e in bad] == [("pkg.lib", "pkg.cli.report")]
    assert ig.cycles(g) == [["pkg.cli.report", "pkg.lib"]]
