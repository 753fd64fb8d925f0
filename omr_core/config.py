"""Run configuration: pydantic models, schema annotations and validated changes.

Every parameter is a ``Field`` with bounds, a unit and the annotations the page reads (design.md §2):
``x-group``, ``x-scope`` (``scenario`` or ``lane``), ``x-live`` (false: changing it resets the session),
``x-unit`` and ``x-scale``. Defaults and their sources: method.md §10. Paths are dotted field paths
relative to the scenario or to one lane (``"robot.m"``, ``"trajectory.amp_x"``, ``"k1"``, ``"H"``).

Symbols
-------
=============  =========  ============  =====
code           paper      unit          shape
=============  =========  ============  =====
H              H          N·m·s/rad     (4,)
Gamma_r        Γr         rad/(N·m)     scalar
Mt, Mt1        Mt, Mt1    -             scalar
rule_offset    c_new-x1   rad/s         scalar
rule_width     σ_new      rad/s         scalar
k1, k2, k3     k1..k3     1/s           scalar
kappa, D_min   κ, D_min   -, m          scalar
=============  =========  ============  =====
"""

from __future__ import annotations

import copy
import functools
import math
import numbers
import typing
from typing import Annotated, Any, Literal

import annotated_types as at
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from .disturbances import MAX_SCHEDULED, ScheduledDisturbance

GROUPS = (
    "lane",
    "outer loop",
    "inner loop",
    "fuzzy network",
    "preview",
    "trajectory",
    "uncertainty",
    "initial pose",
    "robot",
    "simulation",
)
SCOPES = ("scenario", "lane")
MAX_LANES = 8
SCHEMA_VERSION = 1
PI = math.pi


class ConfigError(ValueError):
    """A refused configuration value: which field, why, and what is allowed."""

    def __init__(self, field: str, message: str, allowed: str | None = None):
        self.field, self.message, self.allowed = field, message, allowed
        super().__init__(f"{field}: {message}" + (f" (allowed: {allowed})" if allowed else ""))


def _p(
    default: Any = None,
    title: str = "",
    description: str = "",
    *,
    group: str,
    scope: str,
    live: bool,
    unit: str = "",
    scale: str = "linear",
    **kw: Any,
) -> Any:
    extra = {"x-group": group, "x-scope": scope, "x-live": live, "x-unit": unit, "x-scale": scale}
    if "default_factory" not in kw:
        kw["default"] = default
    return Field(title=title, description=description, json_schema_extra=extra, **kw)


_robot = functools.partial(_p, group="robot", scope="scenario", live=False)
_traj = functools.partial(_p, group="trajectory", scope="scenario", live=True)
_unc = functools.partial(_p, group="uncertainty", scope="scenario", live=True)
_pose = functools.partial(_p, group="initial pose", scope="scenario", live=False)
_sim = functools.partial(_p, group="simulation", scope="scenario", live=False)
_lane = functools.partial(_p, group="lane", scope="lane", live=True)
_outer = functools.partial(_p, group="outer loop", scope="lane", live=True, unit="1/s", ge=0.0, le=1000.0)
_inner = functools.partial(_p, group="inner loop", scope="lane", live=True)
_fuzzy = functools.partial(_p, group="fuzzy network", scope="lane", live=True)
_prev = functools.partial(_p, group="preview", scope="lane", live=True)


def _json_name(v: Any) -> str:
    """The JSON type name of a Python value (for error messages)."""
    if isinstance(v, bool | np.bool_):
        return "boolean"
    return {str: "string", list: "array", dict: "object", type(None): "null"}.get(type(v), "number")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _json_types(cls, v: Any, info: Any) -> Any:
        """Refuse what lax mode would coerce: ``true`` or ``"4.7"`` for a number, ``"yes"`` or 1 for a flag."""
        kind = cls.model_fields[info.field_name].annotation
        if kind in (float, int) and isinstance(v, bool | str):
            raise PydanticCustomError("number_type", "Input should be a number, not a {got}", {"got": _json_name(v)})
        if kind is bool and not isinstance(v, bool | np.bool_):
            raise PydanticCustomError(
                "boolean_type", "Input should be true or false, not a {got}", {"got": _json_name(v)}
            )
        return v


class RobotConfig(_Model):
    """Robot of method.md §1-§3 (Table 3 of the paper was not retrieved: all [PROPOSED])."""

    R: float = _robot(0.05, "R wheel radius", "Mecanum wheel radius.", unit="m", gt=0, le=0.5)
    lx: float = _robot(
        0.20,
        "lx half track width",
        "Lateral distance from the centre to a wheel centre (a half distance, method.md §1).",
        unit="m",
        gt=0,
        le=2.0,
    )
    ly: float = _robot(
        0.15,
        "ly half wheelbase",
        "Longitudinal distance from the centre to a wheel centre (a half distance).",
        unit="m",
        gt=0,
        le=2.0,
    )
    m: float = _robot(
        10.0, "m robot mass", "Robot mass m_r, enters Ξ = m R²/8 of M (eq. 3).", unit="kg", gt=0, le=1000.0
    )
    Iz: float = _robot(
        0.30,
        "Iz yaw inertia",
        "Yaw inertia, enters Υ = Iz R²/(16 L²) of M (eq. 3).",
        unit="kg·m²",
        gt=0,
        le=100.0,
    )
    Iw: float = _robot(
        0.005,
        "Iw wheel spin inertia",
        "Wheel spin inertia incl. reflected rotor; M is "
        "positive definite iff Iw > 0, and dt·h/Iw is the inner-loop stability ratio.",
        unit="kg·m²",
        gt=0,
        le=1.0,
    )
    mu: float = _robot(
        0.05,
        "μ viscous wheel friction",
        "Viscous friction of every wheel, Dω = diag(μ) of eq. (3).",
        unit="N·m·s/rad",
        ge=0,
        le=10.0,
    )
    gyroscopic: bool = _robot(
        False,
        "Gyroscopic term C(v)v",
        "Add the rigid-body gyroscopic term the "
        "paper's ideal model drops, as extra unmodelled dynamics (method.md §3).",
    )


class TrajectoryConfig(_Model):
    """Harmonic reference family of trajectories.py; the default is eq. (28)."""

    shape: Literal["figure_eight", "circle", "line_sine", "custom"] = _traj(
        "figure_eight", "Trajectory shape", "Label of the family member (the ten numbers decide)."
    )
    centre_x: float = _traj(0.0, "cx centre x", "Offset of x_d.", unit="m", ge=-20.0, le=20.0)
    speed_x: float = _traj(
        0.0, "vx drift speed x", "Constant drift of x_d (eq. 31: 1 m/s).", unit="m/s", ge=-5.0, le=5.0
    )
    amp_x: float = _traj(0.1, "ax amplitude x", "Amplitude of x_d's sine.", unit="m", ge=0.0, le=10.0)
    freq_x: float = _traj(0.5, "wx frequency x", "Angular frequency of x_d's sine.", unit="rad/s", ge=0.0, le=20.0)
    phase_x: float = _traj(0.0, "φx phase x", "Phase of x_d's sine.", unit="rad", ge=-2 * PI, le=2 * PI)
    centre_y: float = _traj(0.0, "cy centre y", "Offset of y_d.", unit="m", ge=-20.0, le=20.0)
    amp_y: float = _traj(0.2, "ay amplitude y", "Amplitude of y_d's sine.", unit="m", ge=0.0, le=10.0)
    freq_y: float = _traj(1.0, "wy frequency y", "Angular frequency of y_d's sine.", unit="rad/s", ge=0.0, le=20.0)
    phase_y: float = _traj(
        0.0,
        "φy phase y",
        "Phase of y_d's sine (π/2 turns it into a cosine).",
        unit="rad",
        ge=-2 * PI,
        le=2 * PI,
    )
    heading: float = _traj(0.0, "θd desired heading", "Constant desired heading.", unit="rad", ge=-PI, le=PI)


class UncertaintyConfig(_Model):
    """Lumped uncertainty F of eqs. (4) and (29)."""

    reading: Literal["A", "B", "C", "none"] = _unc(
        "A",
        "F reading of eq. (29)",
        "A: 10 sin(ω1+10t), 10 cos(ω2+5t), 4ω3, 2ω4 (bounded, default); "
        "B: 10 sin ω1 + 10t, ...; C: ..., 4ω3², ω4; none: F = 0 (method.md §9).",
    )
    scale: float = _unc(1.0, "F scale", "Multiplier of F (method.md §10 'physically gentle' mode).", ge=0.0, le=10.0)


class PoseConfig(_Model):
    """Initial pose q(0) of the robot (method.md §9); ω(0) = 0."""

    X: float = _pose(0.1, "X0 initial x", "Initial world X of the robot.", unit="m", ge=-20.0, le=20.0)
    Y: float = _pose(0.2, "Y0 initial y", "Initial world Y of the robot.", unit="m", ge=-20.0, le=20.0)
    theta: float = _pose(0.0, "θ0 initial heading", "Initial heading of the robot.", unit="rad", ge=-PI, le=PI)


def _rule_record_rate(v: Any, subject: str | None = None) -> tuple[str, str, str] | None:
    dt, rate = float(v["dt"]), float(v["record_rate"])
    if rate <= 1.0 / dt * (1 + 1e-12):
        return None
    if subject == "dt":
        return (
            "dt",
            f"dt (time step) must be at most 1/record_rate: got dt={dt:g} s, record_rate={rate:g} "
            f"Hz; allowed dt in [1e-05, {min(0.01, 1 / rate):g}]",
            f"[1e-05, {min(0.01, 1 / rate):g}]",
        )
    return (
        "record_rate",
        f"record_rate must not exceed the step rate 1/dt: got record_rate={rate:g} Hz, "
        f"dt={dt:g} s; allowed record_rate in [1, {1 / dt:g}]",
        f"[1, {1 / dt:g}]",
    )


class ScenarioConfig(_Model):
    """What every lane shares: robot, reference, uncertainty, start, time base."""

    robot: RobotConfig = _robot(
        title="Robot", description="Robot parameters (method.md §10).", default_factory=RobotConfig
    )
    trajectory: TrajectoryConfig = _traj(
        title="Reference trajectory", description="Pd(t), eqs. (28)-(32).", default_factory=TrajectoryConfig
    )
    uncertainty: UncertaintyConfig = _unc(
        title="Uncertainty", description="F of eq. (29).", default_factory=UncertaintyConfig
    )
    initial_pose: PoseConfig = _pose(title="Initial pose", description="q(0) = (X, Y, θ).", default_factory=PoseConfig)
    dt: float = _sim(
        1e-4,
        "dt time step",
        "Single-rate control and explicit-Euler step (ZOH on τ).",
        unit="s",
        scale="log",
        ge=1e-5,
        le=1e-2,
    )
    horizon: float = _sim(
        8 * PI, "T horizon", "Run length; the run ends with status finished.", unit="s", gt=0.0, le=3600.0
    )
    record_rate: float = _sim(
        200.0,
        "Recording rate",
        "Rate of the decimated samples (at most 1/dt).",
        unit="Hz",
        scale="log",
        ge=1.0,
        le=1e5,
    )
    margin_rate: float = _sim(
        5.0,
        "Stability margin rate",
        "How often the stability margin (ρ and its envelope ρ̄, method.md §10) is computed, at fixed steps; 0 turns "
        "it off. At most once per step.",
        unit="Hz",
        ge=0.0,
        le=50.0,
    )
    sample_cap: int = _sim(
        16384,
        "Sample buffer cap",
        "Samples kept per session; older history is decimated progressively beyond it.",
        unit="samples",
        ge=256,
        le=1048576,
    )
    speed: float = _sim(
        1.0,
        "Playback speed",
        "Simulated seconds per wall second (server only).",
        unit="×",
        scale="log",
        live=True,
        ge=0.1,
        le=100.0,
    )

    @model_validator(mode="after")
    def _cross_fields(self) -> ScenarioConfig:
        _raise_rules(self.__dict__, (_rule_record_rate,))
        return self


def _rule_thresholds(v: Any, subject: str | None = None) -> tuple[str, str, str] | None:
    Mt, Mt1 = float(v["Mt"]), float(v["Mt1"])
    if Mt1 < Mt:
        return None
    if subject == "Mt":
        return (
            "Mt",
            f"Mt (growth threshold) must be above Mt1 (access threshold): got Mt={Mt:g}, "
            f"Mt1={Mt1:g}; allowed Mt in ({Mt1:g}, 1)",
            f"({Mt1:g}, 1)",
        )
    return (
        "Mt1",
        f"Mt1 (access threshold) must be below Mt (growth threshold): got Mt1={Mt1:g}, "
        f"Mt={Mt:g}; allowed Mt1 in (0, {Mt:g})",
        f"(0, {Mt:g})",
    )


def _rule_offset(v: Any, subject: str | None = None) -> tuple[str, str, str] | None:
    off, width, Mt = float(v["rule_offset"]), float(v["rule_width"]), float(v["Mt"])
    bound = width * math.sqrt(math.log(1.0 / Mt))
    if abs(off) < bound:  # method.md §5: a new rule must match its own input, mu_new > Mt
        return None
    why = (
        "otherwise a new rule does not match its own input (membership exp(-(offset/width)²) ≤ Mt) "
        "and a rule is added every step"
    )
    got = f"got rule_offset={off:g}, rule_width={width:g}, Mt={Mt:g}"
    if subject == "rule_width":
        lo = abs(off) / math.sqrt(math.log(1.0 / Mt))
        return (
            "rule_width",
            f"rule_width must exceed |rule_offset|/sqrt(ln(1/Mt)) = {lo:.4g}: {why}; "
            f"{got}; allowed rule_width in ({lo:.4g}, 100]",
            f"({lo:.4g}, 100]",
        )
    if subject == "Mt":
        hi = math.exp(-((off / width) ** 2))
        return (
            "Mt",
            f"Mt must be below exp(-(rule_offset/rule_width)²) = {hi:.4g}: {why}; {got}; allowed Mt in (0, {hi:.4g})",
            f"(0, {hi:.4g})",
        )
    return (
        "rule_offset",
        f"|rule_offset| must be below rule_width·sqrt(ln(1/Mt)) = {bound:.4g}: {why}; "
        f"{got}; allowed rule_offset in ({-bound:.4g}, {bound:.4g})",
        f"({-bound:.4g}, {bound:.4g})",
    )


def _raise_rules(values: Any, rules: tuple) -> None:
    for rule in rules:
        hit = rule(values)
        if hit:
            raise PydanticCustomError(
                "cross_field",
                "{message}",
                {"rule": rule.__name__, "field": hit[0], "message": hit[1], "allowed": hit[2]},
            )


_Gain = Annotated[float, Field(gt=0.0, le=1e5)]


class LaneConfig(_Model):
    """One controller configuration racing on the shared scenario."""

    name: str = _lane("SOFNN-SMC", "Lane name", "Label of the lane (unique in a run).", min_length=1, max_length=40)
    controller: Literal["smc", "sofnn_smc"] = _lane(
        "sofnn_smc",
        "Controller",
        "smc: baseline τ = M ω̇d + Dω ω + H s; sofnn_smc: plus F̂ of the self-organizing fuzzy network, eq. (13).",
    )
    colour: str = _lane(
        "#0072B2",
        "Lane colour",
        "Colour of the lane in the scene and charts (#rrggbb).",
        pattern=r"^#[0-9a-fA-F]{6}$",
    )
    k1: float = _outer(3.0, "k1 outer gain x", "Body-x error gain of the outer P loop, eq. (16).")
    k2: float = _outer(3.0, "k2 outer gain y", "Body-y error gain, eq. (16); k2 = k1 recommended.")
    k3: float = _outer(3.0, "k3 outer gain θ", "Heading error gain, eq. (16).")
    H: list[_Gain] = _inner(
        title="H inner-loop gain",
        description="Sliding-mode gains H = diag(h1..h4) "
        "of eq. (13), one per wheel; a single number is used for all four.",
        unit="N·m·s/rad",
        default_factory=lambda: [20.0] * 4,
        min_length=4,
        max_length=4,
    )
    Gamma_r: float = _fuzzy(
        2e-4,
        "Γr adaptation weight",
        "Adaptation weight of eq. (12), θ̂̇ = s ζ/Γr: larger is slower learning (γ = 1/Γr).",
        unit="rad/(N·m)",
        scale="log",
        ge=1e-9,
        le=1e3,
    )
    Mt: float = _fuzzy(
        0.5,
        "Mt growth threshold",
        "A rule is added when the best membership is below Mt (Alg. 1, step 3).",
        gt=0.0,
        lt=1.0,
    )
    Mt1: float = _fuzzy(
        0.1,
        "Mt1 access threshold",
        "Rules with membership above Mt1 are accessed (Alg. 1, step 4); must be below Mt.",
        gt=0.0,
        lt=1.0,
    )
    rule_offset: float = _fuzzy(
        0.5,
        "c_new − x1 new-rule offset",
        "Centre of a new rule relative to the input (Alg. 1: +0.5).",
        unit="rad/s",
        ge=-50.0,
        le=50.0,
    )
    rule_width: float = _fuzzy(
        5.0, "σ_new new-rule width", "Width of a new rule (Alg. 1: 5).", unit="rad/s", gt=0.0, le=100.0
    )
    rule_capacity: int = _fuzzy(
        1024,
        "Rule capacity per wheel",
        "Fixed capacity of each rule base; at capacity growth stops.",
        unit="rules",
        live=False,
        ge=1,
        le=4096,
    )
    preview: bool = _prev(
        False,
        "Preview strategy (PS)",
        "Re-plan a Bezier entry when the start lags behind the robot, eqs. (17)-(21).",
    )
    kappa: float = _prev(2.0, "κ entry-distance factor", "Entry distance D_e = max(κ·d_map, D_min).", ge=0.0, le=20.0)
    D_min: float = _prev(
        0.2,
        "D_min minimum entry distance",
        "Lower bound of the entry distance D_e.",
        unit="m",
        ge=0.0,
        le=5.0,
    )
    eps_lag: float = _prev(
        0.0,
        "ε_lag lag tolerance",
        "Preview when the robot is ahead of the start by more than this along the tangent.",
        unit="m",
        ge=0.0,
        le=5.0,
    )
    tf_floor: float = _prev(0.2, "tf floor", "Shortest Bezier duration tf.", unit="s", ge=0.01, le=10.0)

    @field_validator("H", mode="before")
    @classmethod
    def _broadcast_H(cls, v: Any) -> Any:
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if isinstance(v, bool | str) or (isinstance(v, (list, tuple)) and any(isinstance(x, bool | str) for x in v)):
            raise PydanticCustomError("number_type", "H takes numbers, not booleans or strings")
        return [float(v)] * 4 if isinstance(v, numbers.Real) else v

    @model_validator(mode="after")
    def _cross_fields(self) -> LaneConfig:
        _raise_rules(self.__dict__, (_rule_thresholds, _rule_offset))
        return self


_RULES = {f.__name__: f for f in (_rule_record_rate, _rule_thresholds, _rule_offset)}
_RULE_SUBJECTS = ("Mt", "Mt1", "rule_offset", "rule_width", "dt", "record_rate")


class RunConfig(_Model):
    """A session: one scenario and 1..8 lanes."""

    scenario: ScenarioConfig = Field(default_factory=ScenarioConfig, description="Shared scenario.")
    lanes: list[LaneConfig] = Field(
        default_factory=lambda: [LaneConfig()],
        min_length=1,
        max_length=MAX_LANES,
        description="Lanes (adding or removing resets).",
        json_schema_extra={"x-live": False},
    )
    preset: str | None = Field(None, max_length=64, description="Preset this config started from.")
    disturbances: list[ScheduledDisturbance] = Field(
        default_factory=list,
        max_length=MAX_SCHEDULED,
        description="Scheduled disturbances (a kick, a plant step or ramp, sensor noise; omr_core.disturbances).",
        json_schema_extra={"x-live": False},
    )

    @model_validator(mode="after")
    def _disturbance_targets(self) -> RunConfig:
        n, horizon = len(self.lanes), self.scenario.horizon
        for i, d in enumerate(self.disturbances):
            lanes = d.lanes or []
            if any(j >= n for j in lanes) or len(set(lanes)) != len(lanes):
                field, message = "lanes", f"disturbance {i} targets lanes {lanes}: each lane once, of lanes 0..{n - 1}"
            elif d.at > horizon:
                field, message = "at", f"disturbance {i} at {d.at:g} s is beyond the horizon {horizon:g} s"
            else:
                continue
            raise PydanticCustomError(
                "cross_field",
                "{message}",
                {
                    "rule": "disturbance_targets",
                    "field": f"disturbances.{i}.{field}",
                    "allowed": f"lanes 0..{n - 1}, each once (null: all), at ≤ the horizon",
                    "message": message,
                },
            )
        return self

    @model_validator(mode="after")
    def _unique_names(self) -> RunConfig:
        seen: dict[str, int] = {}
        for j, lane in enumerate(self.lanes):
            if lane.name in seen:
                raise PydanticCustomError(
                    "cross_field",
                    "{message}",
                    {
                        "rule": "unique_names",
                        "field": f"lanes.{j}.name",
                        "allowed": "a name no other lane uses",
                        "message": f"lane names must be unique: lanes {seen[lane.name]} and {j} are both "
                        f"named {lane.name!r}",
                    },
                )
            seen[lane.name] = j
        return self


# --- the parameter table the page and the server read -------------------------------------------------


def _walk(model: type[BaseModel], prefix: str = ""):
    for name, fi in model.model_fields.items():
        yield prefix + name, fi
        if isinstance(fi.annotation, type) and issubclass(fi.annotation, BaseModel):
            yield from _walk(fi.annotation, prefix + name + ".")


def _entry(scope: str, path: str, fi: Any) -> dict[str, Any]:
    extra, ann = fi.json_schema_extra, fi.annotation
    e = {
        "scope": scope,
        "path": path,
        "title": fi.title,
        "description": fi.description,
        "group": extra["x-group"],
        "unit": extra["x-unit"],
        "live": extra["x-live"],
        "scale": extra["x-scale"],
        "type": None,
        "minimum": None,
        "maximum": None,
        "exclusive_minimum": False,
        "exclusive_maximum": False,
        "default": fi.get_default(call_default_factory=True),
        "enum": None,
        "items": None,
        "min_length": None,
        "max_length": None,
        "pattern": None,
    }
    meta = list(fi.metadata)
    if typing.get_origin(ann) is Literal:
        e["type"], e["enum"] = "string", list(typing.get_args(ann))
    elif typing.get_origin(ann) is list:
        item = typing.get_args(typing.get_args(ann)[0])[1]
        e["type"], e["items"] = "array", fi.get_default(call_default_factory=True).__len__()
        meta = list(item.metadata)
    else:
        e["type"] = {bool: "boolean", int: "integer", float: "number", str: "string"}[ann]
    for m in meta:
        if isinstance(m, (at.Gt, at.Ge)):
            e["minimum"] = m.gt if isinstance(m, at.Gt) else m.ge
            e["exclusive_minimum"] = isinstance(m, at.Gt)
        elif isinstance(m, (at.Lt, at.Le)):
            e["maximum"] = m.lt if isinstance(m, at.Lt) else m.le
            e["exclusive_maximum"] = isinstance(m, at.Lt)
        elif isinstance(m, at.MinLen):
            e["min_length"] = m.min_length
        elif isinstance(m, at.MaxLen):
            e["max_length"] = m.max_length
        elif getattr(m, "pattern", None):
            e["pattern"] = m.pattern
    if e["type"] in ("number", "array"):
        e["minimum"], e["maximum"] = float(e["minimum"]), float(e["maximum"])
    return e


_NODES = {"scenario": dict(_walk(ScenarioConfig)), "lane": dict(_walk(LaneConfig))}
_PARAMS = {
    scope: {
        path: _entry(scope, path, fi)
        for path, fi in nodes.items()
        if not (isinstance(fi.annotation, type) and issubclass(fi.annotation, BaseModel))
    }
    for scope, nodes in _NODES.items()
}


def _num(x: float) -> str:
    """A bound as a reader writes it: 1048576, 0.5, 1e-09."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:.6g}"


def _allowed(e: dict[str, Any]) -> str:
    if e["enum"] is not None:
        return "one of " + ", ".join(repr(x) for x in e["enum"])
    if e["type"] == "boolean":
        return "true or false"
    if e["type"] == "string":
        return f"{e['min_length']} to {e['max_length']} characters" if e["pattern"] is None else "#rrggbb"
    lo = f"{'(' if e['exclusive_minimum'] else '['}{_num(e['minimum'])}"
    hi = f"{_num(e['maximum'])}{')' if e['exclusive_maximum'] else ']'}"
    if e["type"] == "array":
        return f"{e['items']} values, each in {lo}, {hi} (a single number is used for all)"
    return ("integers in " if e["type"] == "integer" else "") + f"{lo}, {hi}"


def _allowed_at(loc: tuple) -> str | None:
    parts = [str(p) for p in loc if not isinstance(p, int)]
    if parts == ["lanes"]:
        return f"1 to {MAX_LANES} lanes with unique names"
    if parts == ["preset"]:
        return "a preset name or null"
    if len(parts) < 2 or parts[0] not in ("scenario", "lanes"):
        return None
    scope, path = ("scenario" if parts[0] == "scenario" else "lane"), ".".join(parts[1:])
    if path in _PARAMS[scope]:
        return _allowed(_PARAMS[scope][path])
    parent = ".".join(parts[1:-1])
    names = [p.rpartition(".")[2] for p in _NODES[scope] if p.rpartition(".")[0] == parent]
    return "one of: " + ", ".join(names)


def config_error_from(exc: ValidationError) -> ConfigError:
    """Turn the first error of a pydantic ValidationError into a ConfigError.

    Parameters
    ----------
    exc : pydantic.ValidationError
        The error raised while validating a config model.

    Returns
    -------
    ConfigError
        With the dotted location, the message and the allowed range derived from the field's bounds.
    """
    err = exc.errors()[0]
    loc, ctx = tuple(err["loc"]), err.get("ctx") or {}
    if "rule" in ctx:
        return ConfigError(".".join(str(p) for p in (*loc, ctx["field"])), ctx["message"], ctx["allowed"])
    field = ".".join(str(p) for p in loc) or "config"
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = f"unknown field {str(loc[-1])!r}"
    elif not isinstance(err.get("input"), (dict, list)) and "input" in err:
        msg += f" (got {err['input']!r})"
    return ConfigError(field, msg, _allowed_at(loc))


def _node(scope: str, path: str) -> Any:
    if scope not in SCOPES:
        raise ConfigError("scope", f"unknown scope {scope!r}", "'scenario' or 'lane'")
    if not isinstance(path, str) or path not in _NODES[scope]:
        raise ConfigError(str(path), f"unknown {scope} parameter path {path!r}", ", ".join(_NODES[scope]))
    return _NODES[scope][path]


def _scope_data(data: Any, scope: str, lane: int | None) -> Any:
    n = len(data["lanes"])
    if scope == "scenario":
        if lane is not None:
            raise ConfigError("lane", f"scenario parameters take lane=None, got {lane!r}", "None")
        return data["scenario"]
    if isinstance(lane, bool) or not isinstance(lane, int) or not 0 <= lane < n:
        raise ConfigError("lane", f"no lane {lane!r} in a run of {n} lane(s)", f"integers in [0, {n - 1}]")
    return data["lanes"][lane]


def is_live(scope: str, path: str) -> bool:
    """Whether a parameter is applied while running (False: changing it resets the session).

    Parameters
    ----------
    scope : {"scenario", "lane"}
        Where the parameter lives. ``("scenario", "lanes")`` asks about the set of lanes (reset).
    path : str
        Dotted field path, e.g. ``"robot.m"``, ``"trajectory.amp_x"``, ``"k1"``, ``"H"``.

    Returns
    -------
    bool
        The field's ``x-live`` annotation.
    """
    if scope == "scenario" and path == "lanes":
        return False
    return bool(_node(scope, path).json_schema_extra["x-live"])


def get_value(config: RunConfig, scope: str, lane: int | None, path: str) -> Any:
    """Return a parameter's current value as plain data (a nested model as a dict).

    Parameters
    ----------
    config : RunConfig
        The run configuration.
    scope : {"scenario", "lane"}
        Where the parameter lives.
    lane : int or None
        Lane index for scope "lane"; None for "scenario".
    path : str
        Dotted field path.

    Returns
    -------
    object
        The value (float, int, bool, str, list or dict).
    """
    _node(scope, path)
    obj: Any = _scope_data({"scenario": config.scenario, "lanes": config.lanes}, scope, lane)
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj.model_dump() if isinstance(obj, BaseModel) else copy.deepcopy(obj)


def apply_change(config: RunConfig, scope: str, lane: int | None, path: str, value: Any) -> RunConfig:
    """Copy of ``config`` with one parameter changed, fully re-validated (cross-field rules too).

    Live or reset is not checked here (see :func:`is_live`); the engine decides what a change does.

    Parameters
    ----------
    config : RunConfig
        The current configuration (not modified).
    scope : {"scenario", "lane"}
        Where the parameter lives.
    lane : int or None
        Lane index for scope "lane"; None for "scenario".
    path : str
        Dotted field path; a nested model path (``"trajectory"``) takes a dict of its fields.
    value : object
        The new value.

    Returns
    -------
    RunConfig
        The validated copy.

    Raises
    ------
    ConfigError
        Unknown scope, lane or path, or a refused value; ``field`` is relative to the scope when the
        error lies in it.
    """
    _node(scope, path)
    data = config.model_dump()
    target = _scope_data(data, scope, lane)
    *parents, leaf = path.split(".")
    node = target
    for part in parents:
        node = node[part]
    node[leaf] = value.model_dump() if isinstance(value, BaseModel) else value
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        err = config_error_from(exc)
        ctx = exc.errors()[0].get("ctx") or {}
        if ctx.get("rule") in _RULES and path in _RULE_SUBJECTS:
            hit = _RULES[ctx["rule"]](target, subject=path)
            err = ConfigError(hit[0], hit[1], hit[2]) if hit else err
        prefix = "scenario." if scope == "scenario" else f"lanes.{lane}."
        if err.field.startswith(prefix):
            err = ConfigError(err.field[len(prefix) :], err.message, err.allowed)
        raise err from None


@functools.cache
def _schema() -> dict[str, Any]:
    schema = RunConfig.model_json_schema()
    schema["x-schema-version"] = SCHEMA_VERSION
    schema["x-groups"] = list(GROUPS)
    schema["x-parameters"] = [dict(e) for scope in SCOPES for e in _PARAMS[scope].values()]
    return schema


def config_schema() -> dict[str, Any]:
    """JSON schema of RunConfig plus the flat ``x-parameters`` list the page builds its controls from.

    Returns
    -------
    dict
        ``RunConfig.model_json_schema()`` with ``x-schema-version``, ``x-groups`` (display order) and
        ``x-parameters``: one entry per leaf parameter with keys scope, path, title, description, group,
        unit, live, scale, type, minimum, maximum, exclusive_minimum, exclusive_maximum, default, enum,
        items, min_length, max_length, pattern.
    """
    return copy.deepcopy(_schema())


schema = config_schema  # the name internals.md §2 uses


def stability_ratios(scenario: ScenarioConfig, lane: LaneConfig) -> dict[str, float]:
    r"""Explicit-Euler stability ratios of method.md §10.

    .. math:: r_{inner} = dt\,\lambda_{max}(M^{-1}H) < 2, \qquad r_{adapt} = dt / (\Gamma_r \min_i h_i) < 1

    Parameters
    ----------
    scenario : ScenarioConfig
        Gives dt and the robot (M of eq. (3)).
    lane : LaneConfig
        Gives H, Γr and the controller (the adaptation ratio is 0 for ``smc``).

    Returns
    -------
    dict
        ``inner``, ``inner_limit`` (2), ``inner_warn`` (1), ``adaptation``, ``adaptation_limit`` (1),
        ``adaptation_warn`` (0.5).
    """
    from .dynamics import inertia_matrix

    r = scenario.robot
    M = inertia_matrix(r.R, r.lx, r.ly, r.m, r.Iz, r.Iw)
    h = np.sqrt(np.asarray(lane.H, dtype=np.float64))
    # λ(M⁻¹H) = λ(H^½ M⁻¹ H^½), symmetric positive definite
    lam = float(np.linalg.eigvalsh(h[:, None] * np.linalg.inv(M) * h[None, :]).max())
    adapt = 0.0 if lane.controller == "smc" else scenario.dt / (lane.Gamma_r * min(lane.H))
    return {
        "inner": scenario.dt * lam,
        "inner_limit": 2.0,
        "inner_warn": 1.0,
        "adaptation": adapt,
        "adaptation_limit": 1.0,
        "adaptation_warn": 0.5,
    }
