"""The server's errors carry omr_core.errors.Allowed: one spelling of a bound on REST and websocket."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from omr_core.config import RunConfig, apply_change
from omr_core.errors import ConfigError, field_path
from omr_core.runs import RunError
from server.api.errors import ApiError, api_error, from_validation_error
from server.api.models import CLIENT_MESSAGE


def _refused(message: dict) -> dict:
    with pytest.raises(ValidationError) as info:
        CLIENT_MESSAGE.validate_python(message)
    return from_validation_error(info.value, tag=message["type"]).to_dict()


def test_pydantic_bounds_map_to_min_max_and_both_flags():
    """gt/ge/lt/le of a message field become min/max with exclusive_min/exclusive_max (never ``exclusive``)."""
    assert _refused({"type": "subscribe", "window": 0.0})["allowed"] == {"min": 0.0, "exclusive_min": True}
    assert _refused({"type": "subscribe", "window": 1e9})["allowed"] == {"max": 3600.0, "exclusive_max": False}
    assert _refused({"type": "speed", "speed": 0.01})["allowed"] == {"min": 0.1, "exclusive_min": False}


def test_an_unknown_choice_is_text_not_a_string_of_choices():
    """pydantic's literal context is a sentence: it goes to ``text``, not to ``choices`` (a list)."""
    err = _refused({"type": "set", "scope": "robot", "path": "k1", "value": 1})
    assert err["code"] == "invalid_value" and "'scenario'" in err["allowed"]["text"] and "choices" not in err["allowed"]


def test_a_misspelt_allowed_is_a_bug():
    """ApiError validates its ``allowed``: a key outside the model fails where it is written."""
    with pytest.raises(ValidationError):
        ApiError("out_of_range", "x", "x", {"min": 0, "exclusive": True})
    assert ApiError("limit", "x", "x", {"max": 3}).to_dict()["allowed"] == {"max": 3.0, "exclusive_max": False}


# --- one mapper (issue 20 item 6): every refusal becomes an ApiError in server/api/errors.py ----------------

SERVER = Path(__file__).resolve().parents[2] / "server"
REFUSALS = {"ConfigError", "ValidationError", "RunError"}


def _caught(handler: ast.ExceptHandler) -> set[str]:
    types = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
    return {t.attr if isinstance(t, ast.Attribute) else getattr(t, "id", "") for t in types if t is not None}


def test_no_module_but_errors_py_maps_a_refusal():
    """An ``except ConfigError/ValidationError/RunError`` in server/ hands the error to ``api_error`` (or to a
    function that does) instead of building an ApiError from its parts: one mapping, one spelling of ``field``."""
    bad = []
    for path in SERVER.rglob("*.py"):
        if path.name == "errors.py" and path.parent.name == "api":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ExceptHandler) and _caught(node) & REFUSALS and node.name:
                for call in (n for stmt in node.body for n in ast.walk(stmt) if isinstance(n, ast.Call)):
                    uses = {a.id for a in ast.walk(call) if isinstance(a, ast.Name)} | {
                        a.attr for a in ast.walk(call) if isinstance(a, ast.Attribute)
                    }
                    if getattr(call.func, "id", None) == "ApiError" and node.name in uses:
                        bad.append(f"{path.relative_to(SERVER.parent)}:{call.lineno}")
    assert not bad, f"these build an ApiError from a caught refusal; call errors.api_error: {bad}"


@given(st.lists(st.one_of(st.integers(0, 99), st.from_regex(r"[a-z_][a-z0-9_]{0,8}", fullmatch=True)), max_size=6))
def test_field_path_spells_indices_in_brackets(loc):
    """Names joined by dots, indices in brackets: ``lanes[0].k1``, ``H[2]``; no ``lanes.0``, no empty part."""
    got = field_path(loc)
    if not loc:
        assert got is None
        return
    assert not re.search(r"(^|\.)\d", got) and ".." not in got and not got.startswith(".")
    assert re.findall(r"\[(\d+)\]", got) == [str(p) for p in loc if isinstance(p, int)]
    assert [p for p in re.split(r"[.\[\]]", got) if p and not p.isdigit()] == [p for p in loc if isinstance(p, str)]


def test_api_error_maps_every_refusal_with_one_spelling():
    """A RunConfig's own validation, a refused change and a run file's error read the same way."""
    lane = RunConfig().lanes[0].model_dump()
    with pytest.raises(ValidationError) as info:
        RunConfig.model_validate({"lanes": [lane, lane]})
    dup = api_error(info.value)
    assert (dup.code, dup.field) == ("invalid_value", "lanes[1].name") and dup.message.startswith("lanes[1].name: ")
    with pytest.raises(ValidationError) as info:
        RunConfig.model_validate({"lanes": [{**lane, "k1": -1.0}]})
    gain = api_error(info.value)
    assert (gain.code, gain.field, gain.allowed.min) == ("out_of_range", "lanes[0].k1", 0.0)
    with pytest.raises(ConfigError) as change:
        apply_change(RunConfig(), "lane", 0, "H", [1.0, 2.0, 0.0, 4.0])
    assert api_error(change.value, "lanes[0]").field == "lanes[0].H[2]"
    assert api_error(ConfigError("spec.axes", "x"), "spec").field == "spec.axes"  # already under the prefix
    run = api_error(RunError("file", "not JSON", kind="invalid_json"), field="body", allowed={"max_bytes": 9})
    assert (run.code, run.field, run.message, run.allowed.max_bytes) == ("invalid_json", "body", "body: not JSON", 9)
    assert api_error(KeyError("x")).code == "internal" and api_error(run) is run
