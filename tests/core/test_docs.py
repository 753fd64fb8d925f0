"""Documentation drift: equations live in their modules, public parameters are documented."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import pytest

import omr_core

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


def public_functions(module: str) -> list[tuple[str, object]]:
    """The module's public functions, the compiled ones (numba dispatchers) as their Python source."""
    mod = importlib.import_module(module)
    out = []
    for name, obj in vars(mod).items():
        fn = getattr(obj, "py_func", obj)  # a numba dispatcher is no function: its py_func is
        if not name.startswith("_") and inspect.isfunction(fn) and fn.__module__ == mod.__name__:
            out.append((name, fn))
    return out


MODULES = sorted(m.name for m in pkgutil.walk_packages(omr_core.__path__, "omr_core."))
COMPILED = [
    f"{m}.{name}"
    for m in MODULES
    for name, obj in vars(importlib.import_module(m)).items()
    if getattr(getattr(obj, "py_func", None), "__module__", None) == m
]


def test_compiled_functions_are_checked():
    """The numba functions are among those checked (inspect.isfunction is False for a dispatcher)."""
    checked = {f"{m}.{name}" for m in MODULES for name, _ in public_functions(m)}
    public = {c for c in COMPILED if not c.rsplit(".", 1)[1].startswith("_")}
    assert len(public) >= 27 and public <= checked, public - checked


@pytest.mark.parametrize("module", MODULES)
def test_public_functions_document_their_parameters(module):
    """Every public function's parameters appear in its numpydoc docstring (python-control style)."""
    for name, fn in public_functions(module):
        doc = inspect.getdoc(fn) or ""
        assert doc, f"{module}.{name} has no docstring"
        params = [p for p in inspect.signature(fn).parameters if p not in ("self", "cls")]
        if "Parameters" in doc:
            for p in params:
                assert re.search(rf"\b{p}\b", doc), f"{module}.{name}: parameter {p} undocumented"


# --- the signatures the contract documents quote ---------------------------------------------------------

CONTRACT_DOCS = ["docs/internals.md", "docs/architecture.md", "docs/design.md", "README.md"]
CALL = re.compile(r"(?<![\w.])((?:[A-Za-z_]\w*\.)*)([a-z_]\w*)\(([^()`]*)\)")
ARG = re.compile(r"\*{0,2}([A-Za-z_]\w*)\s*(?::[^=]*)?(?:=\s*[\w.\-]+)?")  # name, name: type, name=default


def _functions() -> dict[str, list[tuple[str, inspect.Signature]]]:
    out: dict[str, list[tuple[str, inspect.Signature]]] = {}
    for m in MODULES:
        for name, fn in public_functions(m):
            out.setdefault(name, []).append((m, inspect.signature(fn)))
    return out


def quoted_signatures(text: str) -> list[tuple[int, str, list[str], inspect.Signature]]:
    """Every ``name(a, b, ...)`` in ``text`` that names one public omr_core function, with its argument names.

    An argument written ``<rule arrays>`` stands for one or more parameters; a call with a literal argument
    (``save(result, "x.json")``) or an ellipsis is an example, not a signature, and is left out.
    """
    funcs, out = _functions(), []
    for m in CALL.finditer(text):
        qual, name, args = m.group(1).rstrip("."), m.group(2), m.group(3)
        cands = [(mod, sig) for mod, sig in funcs.get(name, []) if not qual or mod.endswith(qual)]
        if len(cands) != 1 or "..." in args or "…" in args:
            continue
        parts = [a.strip() for a in args.split(",") if a.strip()]
        if not all(a.startswith("<") or ARG.fullmatch(a) for a in parts):
            continue
        names = [a if a.startswith("<") else ARG.fullmatch(a).group(1) for a in parts]
        out.append((text[: m.start()].count("\n") + 1, m.group(0), names, cands[0][1]))
    return out


def agrees(names: list[str], sig: inspect.Signature) -> bool:
    """Whether the quoted names are the signature's parameters in order (``<...>``: one or more of them),
    leaving out only trailing parameters that have defaults."""
    params = list(sig.parameters.values())

    def match(i: int, j: int) -> bool:
        if i == len(names):
            return all(p.default is not p.empty or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD) for p in params[j:])
        if names[i].startswith("<"):
            return any(match(i + 1, k) for k in range(j + 1, len(params) + 1))
        if j < len(params) and params[j].kind == params[j].VAR_POSITIONAL:  # *margin: the names it stands for
            return match(i + 1, j) or match(i, j + 1) or names[i] == params[j].name and match(i + 1, j + 1)
        return j < len(params) and params[j].name == names[i] and match(i + 1, j + 1)

    return match(0, 0)


@pytest.mark.parametrize("doc", CONTRACT_DOCS)
def test_quoted_signatures_are_the_codes(doc):
    """A signature the docs quote names the function's parameters, in order (docs/internals.md is the contract)."""
    found = quoted_signatures((PKG.parent / doc).read_text())
    wrong = [
        f"{doc}:{line}: {call!r} but the code has {sig}" for line, call, names, sig in found if not agrees(names, sig)
    ]
    assert not wrong, "\n".join(wrong)


def test_quoted_signatures_are_found():
    """The check reads what it should: apply_change and the kernel's advance_lane are among the quotes."""
    quotes = quoted_signatures((PKG.parent / CONTRACT_DOCS[0]).read_text())
    names = {call.split("(")[0].rsplit(".", 1)[-1] for _, call, _, _ in quotes}
    assert {"apply_change", "advance_lane", "reference", "sofnn_output"} <= names, names
    sig = inspect.signature(lambda config, scope, lane, path, value, strict=False: None)
    assert agrees(["config", "scope", "lane", "path", "value"], sig)
    assert not agrees(["config", "scope", "path", "value"], sig)
    assert agrees(["config", "<x>", "value"], sig) and not agrees(["config", "<x>", "lane"], sig)
