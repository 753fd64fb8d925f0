"""Tunable parameters: addressing one by its config path, grids over it, and configs with values applied.

A parameter is named as the config schema names it (:func:`omr_core.config.config_schema`, ``x-parameters``):
a scope and a dotted path, written ``"lane.k1"``, ``"lane.H"`` (a number sets all four h_i),
``"lane.Gamma_r"``, ``"scenario.robot.m"``, ``"scenario.trajectory.amp_x"``. Only numbers can be tuned
(``number``, ``integer`` and the ``H`` array); live and resetting parameters alike, since every point is a
fresh simulation. Bounds come from the schema, so a range the configuration would refuse is refused here,
before any work.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..config import ConfigError, RunConfig, apply_change, config_schema

MAX_STEPS = 1000  # grid steps per axis at most
Scale = Literal["linear", "log"]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


@cache
def _numeric_parameters() -> dict[str, dict[str, Any]]:
    """Schema entries of every tunable parameter, keyed ``"scope.path"``."""
    entries = config_schema()["x-parameters"]
    return {f"{e['scope']}.{e['path']}": e for e in entries if e["type"] in ("number", "integer", "array")}


def tunable_parameters() -> list[dict[str, Any]]:
    """Every tunable parameter: its schema entry plus ``name`` (``"scope.path"``), in schema order."""
    return [{"name": name, **e} for name, e in _numeric_parameters().items()]


def parameter(name: str) -> dict[str, Any]:
    """The schema entry of a tunable parameter.

    Parameters
    ----------
    name : str
        ``"lane.<path>"`` or ``"scenario.<path>"``.

    Returns
    -------
    dict
        The ``x-parameters`` entry (scope, path, title, unit, minimum, maximum, type, scale, ...).

    Raises
    ------
    ConfigError
        When the name is not a numeric parameter.
    """
    params = _numeric_parameters()
    if name not in params:
        raise ConfigError("parameter", f"{name!r} is not a tunable (numeric) parameter", ", ".join(params))
    return params[name]


def check_bounds(name: str, low: float, high: float, scale: Scale) -> None:
    """Refuse a range outside the parameter's schema bounds, reversed, or log scale over non-positive values.

    Parameters
    ----------
    name : str
        The parameter (see :func:`parameter`).
    low, high : float
        The range's ends, in the parameter's unit.
    scale : {"linear", "log"}
        Spacing of the range.

    Raises
    ------
    ConfigError
        Naming the parameter and the allowed range.
    """
    e = parameter(name)
    lo_ok = low > e["minimum"] if e["exclusive_minimum"] else low >= e["minimum"]
    hi_ok = high < e["maximum"] if e["exclusive_maximum"] else high <= e["maximum"]
    allowed = (
        f"{'(' if e['exclusive_minimum'] else '['}{e['minimum']:g}, {e['maximum']:g}"
        f"{')' if e['exclusive_maximum'] else ']'}"
    )
    if not (lo_ok and hi_ok):
        raise ConfigError(name, f"range [{low:g}, {high:g}] leaves the parameter's bounds", allowed)
    if high < low:
        raise ConfigError(name, f"range [{low:g}, {high:g}] is reversed", "low ≤ high")
    if scale == "log" and low <= 0:
        raise ConfigError(name, f"a log range needs positive ends, got low={low:g}", "low > 0")


class Axis(_Spec):
    """One swept parameter: its name, range and number of steps."""

    name: str = Field(description="Parameter, 'lane.<path>' or 'scenario.<path>' (e.g. 'lane.k1').")
    low: float = Field(description="First value, in the parameter's unit.")
    high: float = Field(description="Last value, in the parameter's unit.")
    steps: int = Field(ge=1, le=MAX_STEPS, description="Number of values, ends included.")
    scale: Scale = Field("linear", description="linear: equal steps; log: equal ratios.")

    @model_validator(mode="after")
    def _in_bounds(self) -> Axis:
        check_bounds(self.name, self.low, self.high, self.scale)
        return self

    def values(self) -> np.ndarray:
        """The grid values, ends included (rounded for integer parameters)."""
        space = np.geomspace if self.scale == "log" else np.linspace
        v = space(self.low, self.high, self.steps) if self.steps > 1 else np.array([self.low])
        return np.round(v) if parameter(self.name)["type"] == "integer" else v


def grid(axes: list[Axis]) -> list[dict[str, float]]:
    """Every point of a 1-D or 2-D grid, the first axis outermost (row-major).

    Parameters
    ----------
    axes : list of Axis
        One or two axes.

    Returns
    -------
    list of dict
        ``{name: value}`` per point; point ``i * n_1 + j`` holds value ``i`` of axis 0 and ``j`` of axis 1.
    """
    points: list[dict[str, float]] = [{}]
    for axis in axes:
        points = [{**p, axis.name: float(v)} for p in points for v in axis.values()]
    return points


def with_values(base: RunConfig, lane: int | None, values: Mapping[str, float]) -> RunConfig:
    """A copy of ``base`` with parameters set, validated (cross-field rules too).

    Parameters
    ----------
    base : RunConfig
        The configuration the point starts from.
    lane : int or None
        Lane that ``"lane.*"`` parameters address (None: the config must hold one lane, lane 0).
    values : mapping
        ``{name: value}``; an integer parameter takes the rounded value.

    Returns
    -------
    RunConfig
        The changed copy.

    Raises
    ------
    ConfigError
        A refused value (e.g. Mt1 above Mt), naming the field.
    """
    cfg = base
    for name, value in values.items():
        e = parameter(name)
        v = int(round(value)) if e["type"] == "integer" else float(value)
        cfg = apply_change(cfg, e["scope"], (lane or 0) if e["scope"] == "lane" else None, e["path"], v)
    return cfg


def single_lane(base: RunConfig, lane: int) -> RunConfig:
    """The scenario of ``base`` with only lane ``lane`` (what a sweep point or a trial simulates).

    Parameters
    ----------
    base : RunConfig
        A configuration with one or more lanes.
    lane : int
        Index of the lane to keep.

    Returns
    -------
    RunConfig
        One-lane copy.

    Raises
    ------
    ConfigError
        When there is no such lane.
    """
    if not 0 <= lane < len(base.lanes):
        raise ConfigError("lane", f"no lane {lane} in a run of {len(base.lanes)} lane(s)", f"0..{len(base.lanes) - 1}")
    return base.model_copy(update={"lanes": [base.lanes[lane]]})
