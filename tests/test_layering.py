"""The package's layers: the compute modules import each other without circles, and nothing in
``vqe`` or ``pipelines`` imports the benchmarks or the tests' fixtures.

Imports are read from the sources (every ``import`` statement, those inside functions too: a
lazy import that closes a circle still ties the two modules together), as
``vqe.kernels.cache`` reads them for the compiled-code cache key.
"""

from __future__ import annotations

import re
from pathlib import Path

from vqe.kernels import cache

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = cache.PACKAGE_ROOT
# the compute layers: kernels, value stores, worlds, nearest-site search, adaptive methods
COMPUTE = ("kernels", "stores", "worlds", "nn", "adapt")


def import_graph(root: Path = PACKAGE) -> dict[Path, set[Path]]:
    return {f: cache._imports(root, f) - {f} for f in sorted(root.rglob("*.py"))}


def circles(graph: dict[Path, set[Path]]) -> list[set[Path]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[Path, int] = {}
    low: dict[Path, int] = {}
    stack: list[Path] = []
    out: list[set[Path]] = []

    def visit(v: Path) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(component)

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_compute_layers_import_without_circles():
    found = [sorted(p.relative_to(PACKAGE).as_posix() for p in c)
             for c in circles(import_graph())]
    compute = [c for c in found if any(m.split("/")[0] in COMPUTE for m in c)]
    assert not compute, compute


def test_value_stores_do_not_import_the_methods_built_on_them():
    graph = import_graph()
    for path, deps in graph.items():
        layer = path.relative_to(PACKAGE).parts[0]
        if layer in ("kernels", "stores"):
            above = {d.relative_to(PACKAGE).as_posix() for d in deps
                     if d.relative_to(PACKAGE).parts[0] in ("nn", "adapt")}
            assert not above, (path.relative_to(PACKAGE).as_posix(), above)


def test_a_circle_is_found(tmp_path):
    """The finder itself: a lazy import back (as GridIndex's was) makes a circle."""
    pkg = tmp_path / "vqe"
    (pkg / "stores").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "stores" / "__init__.py").write_text("")
    (pkg / "stores" / "build.py").write_text("from vqe.stores.index import grid\n")
    (pkg / "stores" / "index.py").write_text(
        "def grid():\n    from vqe.stores.build import sites_store\n")
    (pkg / "stores" / "other.py").write_text("import vqe.stores.index\n")
    assert circles(import_graph(pkg)) == [{pkg / "stores" / "build.py",
                                           pkg / "stores" / "index.py"}]


def test_the_installed_code_imports_no_benchmarks_nor_test_fixtures():
    pattern = re.compile(r"^\s*(?:from|import)\s+(benchmarks|synthetic|cache_probe|tests)\b",
                         re.MULTILINE)
    offenders = [p.relative_to(ROOT).as_posix()
                 for package in ("vqe", "pipelines", "hydra_plugins")
                 for p in (ROOT / package).rglob("*.py") if pattern.search(p.read_text())]
    assert not offenders
