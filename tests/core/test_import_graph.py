"""No import circle in omr_core or server: every import counts, at module level, in a function or type-only.

The graph is read with ``ast`` from the sources (nothing is imported), an edge per ``import``/``from ... import``
of a module of the two packages, and must be acyclic (issue 9: engine ↔ metrics and session ↔ scene_feed were
circles, type-only, while the coupling was real).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("omr_core", "server")


def _modules() -> dict[str, Path]:
    """Dotted module name → source file, for every module of the packages."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _targets(node: ast.AST, here: str, is_package: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` that one import statement of module ``here`` names."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            base = here.split(".") if is_package else here.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        # ``from pkg import name``: name is a submodule if one exists, else an attribute of pkg
        names = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in known else prefix for a in node.names]
    else:
        return set()
    out = set()
    for name in names:
        while name and name not in known:  # ``import a.b.c`` of a non-module c: the nearest module
            name = name.rpartition(".")[0]
        if name:
            out.add(name)
    return out


def import_graph() -> dict[str, set[str]]:
    """Module → the modules of the packages it imports (a package's own ``__init__`` edges left out)."""
    mods = _modules()
    known = set(mods)
    graph = {}
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        is_package = path.name == "__init__.py"
        edges = set()
        for node in ast.walk(tree):
            edges |= _targets(node, name, is_package, known)
        # importing a.b runs a/__init__ first: that edge is Python's, not the module's choice
        graph[name] = {m for m in edges if m != name and not name.startswith(m + ".")}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_every_kind_of_import():
    """The reader finds relative, absolute, function-level and TYPE_CHECKING imports (so the check can fail)."""
    known = {"p", "p.a", "p.b", "p.c", "p.sub", "p.sub.d", "p.sub.e"}
    src = (
        "from typing import TYPE_CHECKING\nfrom .. import a\nfrom ..b import X\nimport p.c\n"
        "if TYPE_CHECKING:\n    from .d import Y\ndef f():\n    from p import sub\n"
    )
    edges = set()
    for node in ast.walk(ast.parse(src)):
        edges |= _targets(node, "p.sub.e", False, known)
    assert edges == {"p.a", "p.b", "p.c", "p.sub.d", "p.sub"}
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_has_the_known_edges():
    """A few edges that exist: the reader is pointed at the real sources."""
    graph = import_graph()
    assert "omr_core.engine" in graph["omr_core.runs"]
    assert "omr_core.metrics" in graph["omr_core.engine"]
    assert len(graph) > 40


@pytest.mark.parametrize("pkg", PACKAGES)
def test_no_import_circle(pkg):
    """No module of the package imports, directly or through others, a module that imports it back."""
    graph = import_graph()
    found = [c for c in cycles(graph) if c[0].startswith(pkg + ".")]
    assert found == [], f"import circles: {found}"
