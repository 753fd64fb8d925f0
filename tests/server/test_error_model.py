"""The server's errors carry omr_core.errors.Allowed: one spelling of a bound on REST and websocket."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from server.api.errors import ApiError, from_validation_error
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
