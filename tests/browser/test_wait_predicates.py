"""The browser tests' waits wait: no ``wait_for_function`` predicate returns a Promise.

Playwright takes a returned Promise for a truthy value and returns at once (checked against Chromium), so a
predicate that fetches, imports or awaits must go through ``conftest.wait_async`` instead. Under the page's
CSP a predicate must also be a function, never a bare expression (that would need eval).
"""

from __future__ import annotations

import ast
from pathlib import Path

ASYNC_MARKS = ("fetch(", ".then(", "async ", "await ", "import(", "new Promise")


def _text(node: ast.AST, consts: dict[str, str]) -> str:
    """The literal text of a predicate argument (the string parts of f-strings and of names assigned in the file)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.Name):
        return consts.get(node.id, "")
    return "".join(_text(n, consts) for n in ast.iter_child_nodes(node))


def _assigned(tree: ast.AST) -> dict[str, str]:
    """The literal text of every name assigned in a module."""
    return {
        t.id: _text(n.value, {})
        for n in ast.walk(tree)
        if isinstance(n, ast.Assign)
        for t in n.targets
        if isinstance(t, ast.Name)
    }


def test_no_wait_predicate_returns_a_promise_or_is_an_expression():
    trees = {path: ast.parse(path.read_text()) for path in sorted(Path(__file__).parent.glob("*.py"))}
    everywhere = {k: v for tree in trees.values() for k, v in _assigned(tree).items()}  # imported constants
    bad = []
    for path, tree in trees.items():
        consts = {**everywhere, **_assigned(tree)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "wait_for_function" and node.args:
                text = _text(node.args[0], consts)
                if any(m in text for m in ASYNC_MARKS) or not text.lstrip().startswith(("(", "function", "async")):
                    bad.append(f"{path.name}:{node.lineno}: {text[:70]!r}")
    assert bad == [], "predicates that do not wait (use wait_async) or are not functions:\n" + "\n".join(bad)
