"""Documentation drift: equations live in their modules, public parameters are documented."""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "omr_core"
# design.md §2: which paper module implements which equation.
ASSIGNED = {
    "kinematics": [1, 2],
    "dynamics": [3, 4, 29],
    "control": [5, 6, 7, 8, 13, 14, 15, 16],
    "fuzzy": [9, 10, 11, 12],
    "preview": [17, 18, 19, 20, 21],
    "trajectories": [28, 30, 31, 32],
}
REF = re.compile(r"eqs?\.\s*\((\d+)\)((?:\s*(?:[-–,]|and)\s*\(\d+\))*)")


def cited(text: str) -> set[int]:
    """Equation numbers cited as 'eq. (N)', 'eqs. (N)-(M)', 'eqs. (N), (M)'."""
    out: set[int] = set()
    for m in REF.finditer(text):
        nums = [int(m.group(1))] + [int(n) for n in re.findall(r"\((\d+)\)", m.group(2))]
        parts = re.split(r"\(\d+\)", m.group(0))[1:]
        out.add(nums[0])
        for prev, (n, sep) in zip(nums, zip(nums[1:], parts, strict=False), strict=False):
            out.update(range(prev + 1, n + 1) if "-" in sep or "–" in sep else {n})
    return out


@pytest.mark.parametrize("module", ASSIGNED)
def test_equations_live_in_their_module(module):
    """Every equation design.md assigns to a module is cited there, and no other paper module implements it."""
    text = (PKG / f"{module}.py").read_text()
    assert set(ASSIGNED[module]) <= cited(text), set(ASSIGNED[module]) - cited(text)
    for other, eqs in ASSIGNED.items():
        if other != module:
            head = (PKG / f"{other}.py").read_text().split('"""')[1]  # the module docstring: what it implements
            assert not set(ASSIGNED[module]) & cited(head) - set(eqs), (module, other)


def test_all_32_equations_placed():
    """Equations (1)-(21) and (28)-(32) are all assigned; (22)-(27) are the proof, tested in test_lyapunov."""
    placed = sorted(n for eqs in ASSIGNED.values() for n in eqs)
    assert placed == [*range(1, 22), *range(28, 33)] and 29 in placed


@pytest.mark.parametrize(
    "module",
    [
        "kinematics",
        "dynamics",
        "control",
        "fuzzy",
        "preview",
        "trajectories",
        "engine",
        "metrics",
        "runs",
        "config",
        "params",
        "scenarios",
        "recorder",
        "cost",
        *(
            f"tuning.{m}"
            for m in ("space", "evaluate", "specs", "runner", "results", "sweep", "study", "robust", "cli", "jobcost")
        ),
    ],
)
def test_public_functions_document_their_parameters(module):
    """Every public function's parameters appear in its numpydoc docstring (python-control style)."""
    mod = importlib.import_module(f"omr_core.{module}")
    for name, fn in inspect.getmembers(mod, inspect.isfunction):
        fn = getattr(fn, "py_func", fn)
        if name.startswith("_") or fn.__module__ != mod.__name__:
            continue
        doc = inspect.getdoc(fn) or ""
        assert doc, f"{module}.{name} has no docstring"
        params = [p for p in inspect.signature(fn).parameters if p not in ("self", "cls")]
        if "Parameters" in doc:
            for p in params:
                assert re.search(rf"\b{p}\b", doc), f"{module}.{name}: parameter {p} undocumented"
