"""A bound used by several models is one named type (omr_core.config), not a literal repeated beside each."""

from __future__ import annotations

import typing

import pytest

from omr_core.config import MAX_LANES, SPEED_RANGE, LaneIndex, RunTime, ScenarioConfig, Speed
from omr_core.tuning.specs import SweepSpec
from server.api.lessons import LessonChange
from server.api.models import LaneCreate, ParamPatch, SeekMsg, SetMsg, SpeedMsg, StepMsg, TransportCommand, ViewPatch


def _hint(model: type, field: str) -> typing.Any:
    return typing.get_type_hints(model, include_extras=True)[field]


@pytest.mark.parametrize(
    ("model", "field", "named"),
    [
        (ParamPatch, "lane", LaneIndex | None),
        (SetMsg, "lane", LaneIndex | None),
        (ViewPatch, "follow_lane", LaneIndex | None),
        (LaneCreate, "clone", LaneIndex | None),
        (LessonChange, "lane", LaneIndex | None),
        (SweepSpec, "lane", LaneIndex),
        (TransportCommand, "speed", Speed | None),
        (SpeedMsg, "speed", Speed),
        (ScenarioConfig, "speed", Speed),
        (TransportCommand, "t", RunTime | None),
        (SeekMsg, "t", RunTime),
    ],
)
def test_fields_use_the_named_type(model, field, named):
    """Each lane index, speed and seek time is declared with its named type."""
    assert _hint(model, field) == named


def test_named_types_carry_the_limits():
    """The lane index ends at MAX_LANES - 1, the speed spans SPEED_RANGE, and StepMsg keeps its own type."""
    assert SetMsg.model_json_schema()["properties"]["lane"]["anyOf"][0]["maximum"] == MAX_LANES - 1
    speed = ScenarioConfig.model_json_schema()["properties"]["speed"]
    assert (speed["minimum"], speed["maximum"]) == SPEED_RANGE
    assert _hint(StepMsg, "n") == _hint(TransportCommand, "n")
