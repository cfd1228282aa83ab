"""Package structure: every module imports, and the package-internal import graph has no cycle.

The graph is read from the source (an AST scan of every ``import`` and
``from ... import`` in each module, including those inside functions), so a
cycle hidden behind a lazy import is found too. An edge goes to the imported
module itself: ``from owpp_dash.report import context`` points at
``owpp_dash.report.context`` when that is a module, else at the package.
Importing a submodule runs its parents' ``__init__``, but that is not counted
as an edge (a package re-exporting its submodules is not a cycle).
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("owpp_model", "owpp_dash")


def _modules() -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the packages."""
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    """The absolute name ``from <this> import ...`` refers to."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _internal(name: str) -> str | None:
    """The longest known module that ``name`` is or lies in (None if outside the packages)."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def import_graph() -> dict[str, set[str]]:
    """Module -> the package-internal modules it imports (self-edges dropped)."""
    graph: dict[str, set[str]] = {}
    for mod, path in MODULES.items():
        is_pkg = path.name == "__init__.py"
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_pkg, node)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                           for a in node.names]
            else:
                continue
            deps.update(t for t in map(_internal, targets) if t is not None and t != mod)
        graph[mod] = deps
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of nodes (first == last), or None."""
    state: dict[str, int] = {}          # 1 = on the current path, 2 = finished
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        path.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m):] + [m]
            if m not in state and (c := visit(m)):
                return c
        path.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_the_cycle_finder_finds_a_cycle_and_passes_a_dag() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_the_scan_sees_relative_and_lazy_imports() -> None:
    g = import_graph()
    assert "owpp_model.model.linear" in g["owpp_model.analysis.modal"]  # from ..model.linear import ...
    assert len(MODULES) > 20 and all(m.startswith(PACKAGES) for m in MODULES)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_every_module_imports(module: str) -> None:
    importlib.import_module(module)


def test_no_import_cycle_between_modules() -> None:
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_physics_package_imports_no_presentation() -> None:
    g = import_graph()
    bad = {m: sorted(d for d in deps if d.startswith("owpp_dash"))
           for m, deps in g.items() if m.startswith("owpp_model")}
    assert not {m: d for m, d in bad.items() if d}


def _external_roots(path: Path) -> set[str]:
    roots: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            roots.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


def test_the_physics_package_draws_nothing() -> None:
    """owpp_model imports no plotting or GUI library (presentation lives in owpp_dash)."""
    banned = {"plotly", "viser", "owpp_dash"}
    found = {m: sorted(_external_roots(p) & banned) for m, p in MODULES.items()
             if m.startswith("owpp_model")}
    assert not {m: b for m, b in found.items() if b}
