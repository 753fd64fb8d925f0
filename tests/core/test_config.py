"""Tests of omr_core.config and omr_core.params: bounds, cross-field rules, live/reset, schema."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from omr_core.config import (
    ConfigError,
    LaneConfig,
    RunConfig,
    apply_change,
    config_error_from,
    config_schema,
    get_value,
    is_live,
)
from omr_core.errors import Allowed
from omr_core.params import GROUPS

PARAMS = config_schema()["x-parameters"]
NUMERIC = [p for p in PARAMS if p["type"] in ("number", "integer", "array")]
ENTRY_KEYS = {
    "scope",
    "path",
    "title",
    "label",
    "description",
    "group",
    "unit",
    "live",
    "scale",
    "type",
    "minimum",
    "maximum",
    "exclusive_minimum",
    "exclusive_maximum",
    "default",
    "enum",
    "items",
    "min_length",
    "max_length",
    "pattern",
    "span",
}
CROSS = {"Mt", "Mt1", "rule_offset", "rule_width", "dt", "record_rate"}


def _ids(p):
    return f"{p['scope']}:{p['path']}"


def _change(scope, path, value, config=None):
    config = config or RunConfig()
    return apply_change(config, scope, 0 if scope == "lane" else None, path, value)


def _refused(scope, path, value):
    with pytest.raises(ConfigError) as info:
        _change(scope, path, value)
    return info.value


def _bound_text(x):
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:.6g}"


# --- single-field bounds -------------------------------------------------------------------------------


@pytest.mark.parametrize("p", NUMERIC, ids=_ids)
def test_every_numeric_parameter_has_finite_bounds(p):
    """Sliders need finite limits: every numeric parameter has min < default < max."""
    lo, hi = p["minimum"], p["maximum"]
    assert lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi) and lo < hi
    for d in p["default"] if p["type"] == "array" else [p["default"]]:
        assert lo < d if p["exclusive_minimum"] else lo <= d
        assert d < hi if p["exclusive_maximum"] else d <= hi


@pytest.mark.parametrize("p", NUMERIC, ids=_ids)
@pytest.mark.parametrize("where", ["above", "below", "nan", "inf", "-inf"])
def test_out_of_range_is_refused_naming_field_and_range(p, where):
    """Every numeric parameter refuses values beyond its bounds, NaN and ±inf, naming field and range."""
    lo, hi = p["minimum"], p["maximum"]
    value = {
        "above": hi + max(1.0, abs(hi)),
        "below": lo - max(1.0, abs(lo)),
        "nan": math.nan,
        "inf": math.inf,
        "-inf": -math.inf,
    }[where]
    if p["type"] == "integer" and where in ("above", "below"):
        value = int(value)
    err = _refused(p["scope"], p["path"], value)
    assert err.field == p["path"] or err.field.startswith((p["path"] + ".", p["path"] + "["))
    assert err.allowed is not None
    assert _bound_text(lo) in err.allowed.text and _bound_text(hi) in err.allowed.text
    assert err.message and isinstance(err, ValueError)


@pytest.mark.parametrize("p", [p for p in NUMERIC if p["path"] not in CROSS], ids=_ids)
def test_inclusive_bounds_are_accepted(p):
    """A value exactly at an inclusive bound is accepted."""
    for bound, exclusive in ((p["minimum"], p["exclusive_minimum"]), (p["maximum"], p["exclusive_maximum"])):
        if not exclusive:
            value = int(bound) if p["type"] == "integer" else bound
            new = _change(p["scope"], p["path"], value)
            got = get_value(new, p["scope"], 0 if p["scope"] == "lane" else None, p["path"])
            assert got == ([value] * 4 if p["type"] == "array" else value)


@pytest.mark.parametrize("p", [p for p in NUMERIC if p["type"] != "array"], ids=_ids)
def test_booleans_are_not_numbers(p):
    """True is refused for a numeric parameter instead of silently becoming 1."""
    err = _refused(p["scope"], p["path"], True)
    assert err.field == p["path"]


def test_integer_fields_refuse_fractions():
    """rule_capacity and sample_cap are integers."""
    assert _refused("lane", "rule_capacity", 10.5).field == "rule_capacity"
    assert _refused("scenario", "sample_cap", 1000.5).allowed.text == "integers in [256, 1048576]"


@pytest.mark.parametrize("p", [p for p in PARAMS if p["enum"]], ids=_ids)
def test_literals_refuse_other_values(p):
    """Literal parameters list their allowed values."""
    err = _refused(p["scope"], p["path"], "nonsense")
    assert err.field == p["path"]
    assert all(repr(x) in err.allowed.text for x in p["enum"]) and err.allowed.choices == p["enum"]


def test_lane_strings():
    """Lane name 1..40 characters, colour #rrggbb."""
    assert _refused("lane", "name", "").allowed.text == "1 to 40 characters"
    assert _refused("lane", "name", "x" * 41).field == "name"
    assert _refused("lane", "colour", "red").allowed.text == "#rrggbb"
    assert _change("lane", "colour", "#CC79A7").lanes[0].colour == "#CC79A7"


@pytest.mark.parametrize("level", ["run", "scenario", "robot", "lane"])
def test_unknown_fields_are_refused(level):
    """extra='forbid' at every level; the error names the field and lists the valid ones."""
    data = RunConfig().model_dump()
    target = {
        "run": data,
        "scenario": data["scenario"],
        "robot": data["scenario"]["robot"],
        "lane": data["lanes"][0],
    }[level]
    target["bogus"] = 1.0
    with pytest.raises(ValidationError) as info:
        RunConfig.model_validate(data)
    err = config_error_from(info.value)
    assert err.field.endswith("bogus") and "bogus" in err.message


def test_unknown_field_inside_nested_change():
    """A nested dict with an unknown key is refused, listing the model's fields."""
    err = _refused("scenario", "robot", {"R": 0.05, "wheels": 4})
    assert err.field == "robot.wheels"
    assert "Iw" in err.allowed.choices and "robot." not in err.allowed.text


def test_unknown_path_scope_lane():
    """Unknown path, scope or lane index raise ConfigError listing what is valid."""
    with pytest.raises(ConfigError) as info:
        _change("lane", "k4", 1.0)
    assert {"k1", "rule_width"} <= set(info.value.allowed.choices)
    with pytest.raises(ConfigError):
        _change("robot", "m", 1.0)
    with pytest.raises(ConfigError) as info:
        apply_change(RunConfig(), "lane", 1, "k1", 1.0)
    assert info.value.field == "lane"
    with pytest.raises(ConfigError):
        apply_change(RunConfig(), "scenario", 0, "dt", 1e-4)


# --- cross-field rules ---------------------------------------------------------------------------------


def test_Mt1_not_below_Mt_names_both():
    """Mt1 < Mt (method.md §5): refused with both names and the allowed range."""
    err = _refused("lane", "Mt1", 0.6)
    assert err.field == "Mt1"
    assert err.message == (
        "Mt1 (access threshold) must be below Mt (growth threshold): got Mt1=0.6, Mt=0.5; allowed Mt1 in (0, 0.5)"
    )
    assert err.allowed == Allowed(min=0, max=0.5, exclusive_min=True, exclusive_max=True, text="(0, 0.5)")
    err = _refused("lane", "Mt", 0.1)
    assert err.field == "Mt" and "Mt1" in err.message and err.allowed.text == "(0.1, 1)"
    assert (err.allowed.min, err.allowed.max) == (0.1, 1.0)  # Mt's own upper bound, from its field
    with pytest.raises(ValidationError) as info:
        LaneConfig(Mt=0.3, Mt1=0.3)
    err = config_error_from(info.value)
    assert err.field == "Mt1" and "Mt" in err.message


def test_insane_offset_width_pair_is_refused():
    """|rule_offset| ≥ rule_width·sqrt(ln(1/Mt)) means a rule is added every step (method.md §5)."""
    bound = 5.0 * math.sqrt(math.log(2.0))
    err = _refused("lane", "rule_offset", 4.2)
    assert err.field == "rule_offset"
    assert "rule_width" in err.message and "every step" in err.message
    assert err.allowed.min == pytest.approx(-bound) and err.allowed.max == pytest.approx(bound)
    assert err.allowed.exclusive_min and err.allowed.exclusive_max
    assert _refused("lane", "rule_offset", -4.2).field == "rule_offset"
    assert _change("lane", "rule_offset", -4.1).lanes[0].rule_offset == -4.1
    err = _refused("lane", "rule_width", 0.5)
    assert err.field == "rule_width" and "rule_offset" in err.message
    config = _change("lane", "rule_offset", 4.0)
    err = pytest.raises(ConfigError, apply_change, config, "lane", 0, "Mt", 0.6).value
    assert err.field == "Mt" and "rule_offset" in err.message and "every step" in err.message


@given(off=st.floats(-50, 50), width=st.floats(0.01, 100), Mt=st.floats(0.11, 0.99))
def test_offset_rule_means_new_rule_matches_its_input(off, width, Mt):
    """The pair is accepted exactly when the new rule's membership at its input exceeds Mt, eq. (10)."""
    mu_new = math.exp(-((off / width) ** 2))
    try:
        LaneConfig(rule_offset=off, rule_width=width, Mt=Mt)
        accepted = True
    except ValidationError:
        accepted = False
    if abs(abs(off) - width * math.sqrt(math.log(1 / Mt))) > 1e-9 * max(1.0, width):
        assert accepted == (mu_new > Mt)


def test_record_rate_at_most_step_rate():
    """record_rate ≤ 1/dt, named with both fields."""
    err = _refused("scenario", "record_rate", 20000.0)
    assert err.field == "record_rate" and "dt" in err.message and err.allowed.text == "[1, 10000]"
    err = _refused("scenario", "dt", 0.01)
    assert err.field == "dt" and "record_rate" in err.message
    assert _change("scenario", "record_rate", 10000.0).scenario.record_rate == 10000.0


def test_lanes_count_and_unique_names():
    """1..8 lanes with unique names."""
    data = RunConfig().model_dump()
    for lanes in ([], [dict(data["lanes"][0], name=f"L{j}") for j in range(9)]):
        with pytest.raises(ValidationError) as info:
            RunConfig.model_validate(dict(data, lanes=lanes))
        err = config_error_from(info.value)
        assert err.field == "lanes" and err.allowed.text.startswith("1 to 8")
    two = RunConfig(lanes=[LaneConfig(name="a"), LaneConfig(name="b")])
    err = pytest.raises(ConfigError, apply_change, two, "lane", 1, "name", "a").value
    assert err.field == "name" and "unique" in err.message


# --- H -------------------------------------------------------------------------------------------------


def test_H_scalar_is_broadcast():
    """A single H is used for all four wheels; a list of four is kept; other lengths are refused."""
    assert LaneConfig(H=30).H == [30.0] * 4
    assert _change("lane", "H", 7.5).lanes[0].H == [7.5] * 4
    assert _change("lane", "H", [1, 2, 3, 4]).lanes[0].H == [1.0, 2.0, 3.0, 4.0]
    assert _change("lane", "H", np.array([5.0, 6, 7, 8])).lanes[0].H == [5.0, 6.0, 7.0, 8.0]
    assert _change("lane", "H", np.float64(9.0)).lanes[0].H == [9.0] * 4
    assert _refused("lane", "H", [1.0, 2.0]).field == "H"
    err = _refused("lane", "H", [1.0, 2.0, 0.0, 4.0])
    assert err.field == "H[2]" and "(0, 100000]" in err.allowed.text
    assert _refused("lane", "H", [1.0, 2.0, math.nan, 4.0]).field == "H[2]"
    assert _refused("lane", "H", [1.0, True, 3.0, 4.0]).field == "H"


# --- live and reset (design.md §2) --------------------------------------------------------------------

RESET = [
    ("scenario", "dt"),
    ("scenario", "horizon"),
    ("scenario", "robot"),
    ("scenario", "robot.m"),
    ("scenario", "robot.Iw"),
    ("scenario", "robot.gyroscopic"),
    ("scenario", "initial_pose"),
    ("scenario", "initial_pose.X"),
    ("scenario", "initial_pose.theta"),
    ("scenario", "lanes"),
    ("scenario", "record_rate"),
    ("scenario", "sample_cap"),
    ("lane", "rule_capacity"),
]
LIVE = [
    ("lane", p)
    for p in (
        "k1",
        "k2",
        "k3",
        "H",
        "Gamma_r",
        "Mt",
        "Mt1",
        "rule_offset",
        "rule_width",
        "preview",
        "kappa",
        "D_min",
        "eps_lag",
        "tf_floor",
        "controller",
        "name",
        "colour",
    )
] + [
    ("scenario", p)
    for p in (
        "uncertainty",
        "uncertainty.reading",
        "uncertainty.scale",
        "trajectory",
        "trajectory.amp_x",
        "trajectory.heading",
        "speed",
    )
]


@pytest.mark.parametrize("scope,path", RESET)
def test_reset_parameters(scope, path):
    """dt, robot, initial pose, horizon, rule capacity and the lanes reset the session."""
    assert is_live(scope, path) is False


@pytest.mark.parametrize("scope,path", LIVE)
def test_live_parameters(scope, path):
    """Gains, H, Γr, thresholds, rule offset/width, preview, κ, D_min, uncertainty, trajectory, speed."""
    assert is_live(scope, path) is True


def test_is_live_covers_every_parameter_and_refuses_unknown():
    """is_live answers for every x-parameters entry and agrees with it; unknown paths are refused."""
    for p in PARAMS:
        assert is_live(p["scope"], p["path"]) is p["live"]
    with pytest.raises(ConfigError) as info:
        is_live("lane", "robot.m")
    assert "Gamma_r" in info.value.allowed.choices


# --- schema ---------------------------------------------------------------------------------------------


def test_x_parameters_entries_are_complete():
    """Each leaf parameter has one entry with every key; groups and scopes are the known ones."""
    assert len({_ids(p) for p in PARAMS}) == len(PARAMS)
    paths = {_ids(p) for p in PARAMS}
    assert {"scenario:robot.m", "scenario:trajectory.amp_x", "lane:k1", "lane:H", "scenario:dt"} <= paths
    assert "scenario:robot" not in paths
    for p in PARAMS:
        assert set(p) == ENTRY_KEYS
        assert p["group"] in GROUPS and p["scope"] in ("scenario", "lane")
        assert p["title"] and p["description"] and isinstance(p["unit"], str)
        assert p["scale"] in ("linear", "log") and isinstance(p["live"], bool)
    by = {p["path"]: p for p in PARAMS}
    assert by["Gamma_r"]["scale"] == "log" and by["Gamma_r"]["title"] == "Γr adaptation weight"
    assert by["k1"]["title"] == "k1 outer gain x" and by["k1"]["group"] == "outer loop"
    assert by["H"]["items"] == 4 and by["H"]["exclusive_minimum"] and by["H"]["maximum"] == 1e5
    assert by["uncertainty.reading"]["enum"] == ["A", "B", "C", "none"]
    assert by["Mt1"]["exclusive_maximum"] and by["Mt1"]["maximum"] == 1.0
    groups = {p["group"] for p in PARAMS}
    assert {
        "robot",
        "outer loop",
        "inner loop",
        "fuzzy network",
        "preview",
        "uncertainty",
        "trajectory",
        "initial pose",
        "simulation",
    } <= groups


def test_json_schema_fields_carry_annotations():
    """Every field of every model in the JSON schema has x-group, x-scope, x-live, x-unit, x-scale."""
    schema = config_schema()
    json.dumps(schema, allow_nan=False)
    for model in (
        "ScenarioConfig",
        "LaneConfig",
        "RobotConfig",
        "TrajectoryConfig",
        "UncertaintyConfig",
        "PoseConfig",
    ):
        props = schema["$defs"][model]["properties"]
        assert props
        for name, prop in props.items():
            for key in ("x-group", "x-scope", "x-live", "x-unit", "x-scale"):
                assert key in prop, (model, name, key)
    assert schema["$defs"]["LaneConfig"]["properties"]["Gamma_r"]["x-scale"] == "log"
    assert schema["$defs"]["RobotConfig"]["properties"]["m"]["x-scope"] == "scenario"
    assert schema["properties"]["lanes"]["maxItems"] == 8
    assert config_schema() is not config_schema()


# --- get / apply --------------------------------------------------------------------------------------


def test_apply_change_returns_validated_copy():
    """apply_change leaves the original alone and changes exactly one value."""
    config = RunConfig()
    new = apply_change(config, "lane", 0, "k1", 5.0)
    assert new.lanes[0].k1 == 5.0 and config.lanes[0].k1 == 3.0
    assert new.model_copy(update={"lanes": config.lanes}) == config
    new = apply_change(config, "scenario", None, "robot.m", 12.0)
    assert get_value(new, "scenario", None, "robot.m") == 12.0
    traj = dict(get_value(config, "scenario", None, "trajectory"), amp_x=0.5)
    new = apply_change(config, "scenario", None, "trajectory", traj)
    assert new.scenario.trajectory.amp_x == 0.5
    err = pytest.raises(ConfigError, apply_change, config, "scenario", None, "trajectory", dict(traj, shape="circle"))
    assert err.value.field == "trajectory.shape" and err.value.code == "unknown_field"  # the numbers are the shape
    assert get_value(config, "lane", 0, "H") == [20.0] * 4


def test_round_trip_json():
    """A config survives JSON export and import unchanged."""
    config = RunConfig(lanes=[LaneConfig(name="a", H=[1, 2, 3, 4]), LaneConfig(name="b", controller="smc")])
    assert RunConfig.model_validate_json(config.model_dump_json()) == config


def test_defaults_are_method_section_10():
    """Defaults: method.md §10 and internals.md §2."""
    c = RunConfig()
    r, lane, s = c.scenario.robot, c.lanes[0], c.scenario
    assert (r.R, r.lx, r.ly, r.m, r.Iz, r.Iw) == (0.05, 0.2, 0.15, 10, 0.3, 0.005)
    assert (r.mu, r.gyroscopic) == (0.05, False)
    assert (lane.k1, lane.k2, lane.k3, lane.H, lane.Gamma_r) == (3, 3, 3, [20.0] * 4, 2e-4)
    assert (lane.Mt, lane.Mt1, lane.rule_offset, lane.rule_width) == (0.5, 0.1, 0.5, 5)
    assert lane.rule_capacity == 1024
    assert (lane.preview, lane.kappa, lane.D_min, lane.eps_lag, lane.tf_floor) == (False, 2, 0.2, 0, 0.2)
    assert (s.dt, s.horizon, s.record_rate, s.sample_cap, s.speed) == (1e-4, 8 * math.pi, 200, 16384, 1.0)
    assert (s.initial_pose.X, s.initial_pose.Y, s.initial_pose.theta) == (0.1, 0.2, 0.0)
    assert (s.uncertainty.reading, s.uncertainty.scale) == ("A", 1.0)
    t = s.trajectory
    assert (t.amp_x, t.freq_x, t.amp_y, t.freq_y) == (0.1, 0.5, 0.2, 1)
    assert (t.speed_x, t.centre_x, t.centre_y) == (0, 0, 0)


# --- every trajectory parameter is the reference ---------------------------------------------------------


@pytest.mark.parametrize("p", [p for p in PARAMS if p["path"].startswith("trajectory.")], ids=_ids)
def test_every_trajectory_parameter_changes_the_reference(p):
    """No field of the trajectory is a mere label: each one changes the kernel's parameter array."""
    from omr_core.scenarios import trajectory_array

    base = RunConfig()
    e = p["span"]
    new = next(v for v in p["enum"] if v != p["default"]) if p["enum"] else e[0] + 0.37 * (e[1] - e[0])
    changed = _change("scenario", p["path"], new, base)
    assert not np.array_equal(
        trajectory_array(changed.scenario.trajectory), trajectory_array(base.scenario.trajectory)
    ), p["path"]
