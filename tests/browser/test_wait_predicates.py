"""The browser tests' waits wait: no ``wait_for_function`` predicate returns a Promise, and no test keeps its own
clock.

Playwright takes a returned Promise for a truthy value and returns at once (checked against Chromium), so a
predicate that fetches, imports or awaits must go through ``conftest.wait_async`` instead. Under the page's
CSP a predicate must also be a function, never a bare expression (that would need eval).

A poll written with ``time.monotonic()`` deadlines bounds the wait by a number written for a quiet machine: under
load (benchmarks/browser_under_load.py) test_slider_changes_parameter_live failed on its own 10 s deadline while
the page was right. Polls go through ``conftest.until``, whose bound is at least ``WAIT_FLOOR_MS`` like every
Playwright wait, and whose pause is ``page.wait_for_timeout`` (Playwright delivers the page's events meanwhile).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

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


CLOCKS = ("monotonic", "time", "perf_counter", "sleep")


@pytest.mark.parametrize("path", sorted(p.name for p in Path(__file__).parent.glob("test_*.py")))
def test_no_test_keeps_its_own_clock(path):
    tree = ast.parse((Path(__file__).parent / path).read_text())
    clocks = [
        f"{path}:{n.lineno}: time.{n.attr}"
        for n in ast.walk(tree)
        if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "time" and n.attr in CLOCKS
    ]
    clocks += [
        f"{path}:{n.lineno}: from time import"
        for n in ast.walk(tree)
        if isinstance(n, ast.ImportFrom) and n.module == "time"
    ]
    assert clocks == [], "a poll on its own clock (use conftest.until, bounded by WAIT_FLOOR_MS):\n" + "\n".join(clocks)
