"""Tests of omr_core.errors: the one structured ``allowed`` of every refused value (docs/protocol.md §1)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from omr_core.config import PARAMETERS, RunConfig, apply_change
from omr_core.errors import Allowed, ConfigError, as_allowed
from omr_core.params import RULES


@pytest.mark.parametrize(
    "lo_open,hi_open,text",
    [(False, False, "[0, 1000]"), (True, True, "(0, 0.5)"), (True, False, "(0, 1]"), (False, True, "[1e-09, 1)")],
)
def test_interval_keeps_both_flags_and_its_text(lo_open, hi_open, text):
    """Every bound kind: the flags as given, the interval text in the matching brackets."""
    lo, hi = {"[0, 1000]": (0, 1000), "(0, 0.5)": (0, 0.5), "(0, 1]": (0, 1), "[1e-09, 1)": (1e-9, 1)}[text]
    a = Allowed.interval(lo, hi, lo_open, hi_open)
    assert a.wire() == {"min": lo, "max": hi, "exclusive_min": lo_open, "exclusive_max": hi_open, "text": text}


def test_a_one_sided_bound_gets_its_flag_and_nothing_else():
    """A bound alone still says whether it is exclusive; keys not set are not sent."""
    assert Allowed(max=5).wire() == {"max": 5.0, "exclusive_max": False}
    assert Allowed(min=0, exclusive_min=True).wire() == {"min": 0.0, "exclusive_min": True}
    assert Allowed(choices=["a"]).wire() == {"choices": ["a"]}


@pytest.mark.parametrize("bad", [{"exclusive": True}, {"exclusiveMin": True}, {"choices": "'a' or 'b'"}])
def test_other_spellings_are_refused(bad):
    """One spelling: ``exclusive``, ``exclusiveMin`` or a string of choices is a bug, not a wire format."""
    with pytest.raises(ValidationError):
        as_allowed({"min": 0, **bad})


def test_config_error_carries_structure_and_code():
    """A refused change has a structured allowed, its text in the message, and the protocol's code."""
    with pytest.raises(ConfigError) as info:
        apply_change(RunConfig(), "lane", 0, "k1", 5000.0)
    err = info.value
    assert err.code == "out_of_range" and err.allowed.max == 1000 and err.allowed.exclusive_max is False
    assert str(err).endswith("(allowed: [0, 1000])")
    with pytest.raises(ConfigError) as info:
        apply_change(RunConfig(), "lane", 0, "k4", 1.0)
    assert info.value.code == "unknown_field" and "k1" in info.value.allowed.choices
    with pytest.raises(ConfigError) as info:
        apply_change(RunConfig(), "lane", 3, "k1", 1.0)
    assert info.value.code == "not_found" and info.value.allowed.max == 0
    with pytest.raises(ConfigError) as info:
        apply_change(RunConfig(), "lane", 0, "Mt1", 0.7)
    assert info.value.code == "invalid_value"
    assert info.value.allowed == Allowed.interval(0, 0.5, True, True)


def test_every_rule_is_in_the_schema_and_names_its_fields():
    """x-rules lists RULES; each rule's error names its subject and the allowed range of that field."""
    from omr_core.config import config_schema

    assert [r["name"] for r in config_schema()["x-rules"]] == [r.name for r in RULES]
    for rule in RULES:
        v = {"Mt1": 0.6, "Mt": 0.5, "rule_offset": 4.5, "rule_width": 5.0, "record_rate": 2e4, "dt": 1e-4}
        assert not rule.ok(v)
        for subject in rule.fields:
            err = rule.hit(v, PARAMETERS[rule.scope], subject)
            a = err.allowed
            assert err.field == subject and a.text in err.message and rule.text in err.message
            assert a.min is not None and a.max is not None and a.min < a.max
            assert rule.ok({**v, subject: (a.min + a.max) / 2}), "the midpoint of the allowed range fixes it"
