"""Run configuration: the pydantic models of every parameter and the validated changes.

Every parameter is a field made by :func:`omr_core.params.param` (bounds, unit and the annotations the page
reads, design.md §2); the parameter table, the cross-field rules and the schema the page gets are read from
these models by :mod:`omr_core.params`. Defaults and their sources: method.md §10. Paths are dotted field
paths relative to the scenario or to one lane (``"robot.m"``, ``"trajectory.amp_x"``, ``"k1"``, ``"H"``).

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
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from .disturbances import MAX_SCHEDULED, ScheduledDisturbance
from .errors import CODES, Allowed, ConfigError, field_path
from .params import RULE_BY_NAME, SCOPES, allowed_of, check_rules, param, schema, table, walk

MAX_LANES = 8
MAX_HORIZON = 3600.0  # longest run [s]
SPEED_RANGE = (0.1, 100.0)  # playback speed, simulated seconds per wall second

# Named constrained types: a bound used in more than one model is written once, here.
LaneIndex = Annotated[int, Strict(), Field(ge=0, le=MAX_LANES - 1)]
"""A lane index, 0 .. MAX_LANES - 1 (strict: ``"0"``, ``true`` and ``0.0`` are refused, protocol.md §2.1)."""
Speed = Annotated[float, Field(ge=SPEED_RANGE[0], le=SPEED_RANGE[1])]
"""Playback speed [×], within :data:`SPEED_RANGE`."""
RunTime = Annotated[float, Field(ge=0.0, le=MAX_HORIZON)]
"""A time within the longest run [s]."""
PI = math.pi


_robot = functools.partial(param, group="robot", scope="scenario", live=False)
_traj = functools.partial(param, group="trajectory", scope="scenario", live=True)
_unc = functools.partial(param, group="uncertainty", scope="scenario", live=True)
_pose = functools.partial(param, group="initial pose", scope="scenario", live=False)
_sim = functools.partial(param, group="simulation", scope="scenario", live=False)
_lane = functools.partial(param, group="lane", scope="lane", live=True)
_outer = functools.partial(
    param, group="outer loop", scope="lane", live=True, unit="1/s", ge=0.0, le=1000.0, span=(0.0, 30.0)
)
_inner = functools.partial(param, group="inner loop", scope="lane", live=True)
_fuzzy = functools.partial(param, group="fuzzy network", scope="lane", live=True)
_prev = functools.partial(param, group="preview", scope="lane", live=True)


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
        symbol="lx",
    )
    ly: float = _robot(
        0.15,
        "ly half wheelbase",
        "Longitudinal distance from the centre to a wheel centre (a half distance).",
        unit="m",
        gt=0,
        le=2.0,
        symbol="ly",
    )
    m: float = _robot(
        10.0,
        "m robot mass",
        "Robot mass m_r, enters Ξ = m R²/8 of M (eq. 3).",
        unit="kg",
        gt=0,
        le=1000.0,
        span=(0.0, 100.0),
    )
    Iz: float = _robot(
        0.30,
        "Iz yaw inertia",
        "Yaw inertia, enters Υ = Iz R²/(16 L²) of M (eq. 3).",
        unit="kg·m²",
        gt=0,
        le=100.0,
        symbol="Iz",
        span=(0.0, 3.0),
    )
    Iw: float = _robot(
        0.005,
        "Iw wheel spin inertia",
        "Wheel spin inertia incl. reflected rotor; M is "
        "positive definite iff Iw > 0, and dt·h/Iw is the inner-loop stability ratio.",
        unit="kg·m²",
        gt=0,
        le=1.0,
        symbol="Iw",
        span=(0.0, 0.05),
    )
    mu: float = _robot(
        0.05,
        "μ viscous wheel friction",
        "Viscous friction of every wheel, Dω = diag(μ) of eq. (3).",
        unit="N·m·s/rad",
        ge=0,
        le=10.0,
        symbol="μ",
        span=(0.0, 0.5),
    )
    gyroscopic: bool = _robot(
        False,
        "Gyroscopic term C(v)v",
        "Add the rigid-body gyroscopic term the "
        "paper's ideal model drops, as extra unmodelled dynamics (method.md §3).",
    )


class TrajectoryConfig(_Model):
    """The reference Pd(t): a family of trajectories.py's registry and its fields; the default is eq. (28).

    ``family`` picks the family (``trajectories.FAMILIES``); each reads its own fields and ignores the others'.
    The harmonic family's ten numbers make a figure-eight, a circle or a line with a sine (:mod:`omr_core.scenarios`
    ``figure_eight``, ``circle``, ``line_sine``); the rounded square reads the centre, ``side``,
    ``corner_radius``, ``speed``, ``heading`` and ``turn``.
    """

    family: Literal["harmonic", "rounded_square"] = param(
        "harmonic",
        "Trajectory family",
        "harmonic: sines on x and y, eqs. (28), (30)-(32); rounded_square: a square with rounded corners at "
        "constant speed, the heading turning while it translates (trajectories.py).",
        group="trajectory",
        scope="scenario",
        live=False,
    )

    centre_x: float = _traj(0.0, "cx centre x", "Offset of x_d.", unit="m", ge=-20.0, le=20.0)
    speed_x: float = _traj(
        0.0, "vx drift speed x", "Constant drift of x_d (eq. 31: 1 m/s).", unit="m/s", ge=-5.0, le=5.0
    )
    amp_x: float = _traj(0.1, "ax amplitude x", "Amplitude of x_d's sine.", unit="m", ge=0.0, le=10.0, span=(0.0, 1.0))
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
    heading: float = _traj(
        0.0, "θd desired heading", "Desired heading (the rounded square's mean heading).", unit="rad", ge=-PI, le=PI
    )
    side: float = _traj(
        2.0, "L side", "Rounded square: side of the square.", unit="m", ge=0.1, le=20.0, span=(0.1, 5.0)
    )
    corner_radius: float = _traj(
        0.4,
        "r corner radius",
        "Rounded square: radius of the corners (at most L/2: a circle).",
        unit="m",
        gt=0.0,
        le=10.0,
        span=(0.01, 2.5),
    )
    speed: float = _traj(0.3, "v speed", "Rounded square: speed along the path.", unit="m/s", gt=0.0, le=5.0)
    turn: float = _traj(
        0.0,
        "aθ heading swing",
        "Rounded square: θd = θ0 + aθ sin(2π t / T), the robot turning while it translates.",
        unit="rad",
        ge=-PI,
        le=PI,
    )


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
    theta: float = _pose(
        0.0, "θ0 initial heading", "Initial heading of the robot.", unit="rad", ge=-PI, le=PI, symbol="θ"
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
        8 * PI,
        "T horizon",
        "Run length; the run ends with status finished.",
        unit="s",
        gt=0.0,
        le=MAX_HORIZON,
        span=(0.0, 251.0),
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
        span=(256, 163840),
        unit="samples",
        ge=256,
        le=1048576,
    )
    speed: Speed = _sim(
        1.0,
        "Playback speed",
        "Simulated seconds per wall second (server only).",
        unit="×",
        scale="log",
        live=True,
    )

    @model_validator(mode="after")
    def _cross_fields(self) -> ScenarioConfig:
        check_rules(self.__dict__, "scenario", PARAMETERS["scenario"])
        return self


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
    k1: float = _outer(3.0, "k1 outer gain x", "Body-x error gain of the outer P loop, eq. (16).", symbol="k1")
    k2: float = _outer(3.0, "k2 outer gain y", "Body-y error gain, eq. (16); k2 = k1 recommended.", symbol="k2")
    k3: float = _outer(3.0, "k3 outer gain θ", "Heading error gain, eq. (16).", symbol="k3")
    H: list[_Gain] = _inner(
        title="H inner-loop gain",
        description="Sliding-mode gains H = diag(h1..h4) "
        "of eq. (13), one per wheel; a single number is used for all four.",
        unit="N·m·s/rad",
        default_factory=lambda: [20.0] * 4,
        min_length=4,
        max_length=4,
        symbol="H",
        span=(0.0, 200.0),
    )
    Gamma_r: float = _fuzzy(
        2e-4,
        "Γr adaptation weight",
        "Adaptation weight of eq. (12), θ̂̇ = s ζ/Γr: larger is slower learning (γ = 1/Γr).",
        unit="rad/(N·m)",
        scale="log",
        ge=1e-9,
        le=1e3,
        symbol="Γr",
    )
    Mt: float = _fuzzy(
        0.5,
        "Mt growth threshold",
        "A rule is added when the best membership is below Mt (Alg. 1, step 3).",
        gt=0.0,
        lt=1.0,
        symbol="Mt",
    )
    Mt1: float = _fuzzy(
        0.1,
        "Mt1 access threshold",
        "Rules with membership above Mt1 are accessed (Alg. 1, step 4); must be below Mt.",
        gt=0.0,
        lt=1.0,
        symbol="Mt1",
    )
    rule_offset: float = _fuzzy(
        0.5,
        "c_new − x1 new-rule offset",
        "Centre of a new rule relative to the input (Alg. 1: +0.5).",
        unit="rad/s",
        ge=-50.0,
        le=50.0,
        symbol="new-rule offset",
    )
    rule_width: float = _fuzzy(
        5.0,
        "σ_new new-rule width",
        "Width of a new rule (Alg. 1: 5).",
        unit="rad/s",
        gt=0.0,
        le=100.0,
        symbol="new-rule width σ",
    )
    rule_capacity: int = _fuzzy(
        1024,
        "Rule capacity per wheel",
        "Fixed capacity of each rule base; at capacity growth stops.",
        unit="rules",
        live=False,
        ge=1,
        le=4096,
        symbol="rule capacity",
    )
    preview: bool = _prev(
        False,
        "Preview strategy (PS)",
        "Re-plan a Bezier entry when the start lags behind the robot, eqs. (17)-(21).",
    )
    kappa: float = _prev(
        2.0, "κ entry-distance factor", "Entry distance D_e = max(κ·d_map, D_min).", ge=0.0, le=20.0, symbol="κ"
    )
    D_min: float = _prev(
        0.2,
        "D_min minimum entry distance",
        "Lower bound of the entry distance D_e.",
        unit="m",
        ge=0.0,
        le=5.0,
        symbol="D_min",
    )
    eps_lag: float = _prev(
        0.0,
        "ε_lag lag tolerance",
        "Preview when the robot is ahead of the start by more than this along the tangent.",
        unit="m",
        ge=0.0,
        le=5.0,
        symbol="ε_lag",
    )
    tf_floor: float = _prev(
        0.2, "tf floor", "Shortest Bezier duration tf.", unit="s", ge=0.01, le=10.0, symbol="t_f floor"
    )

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
        check_rules(self.__dict__, "lane", PARAMETERS["lane"])
        return self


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
                        "field": field_path(("lanes", j, "name")),
                        "allowed": {"text": "a name no other lane uses"},
                        "message": f"lane names must be unique: lanes {seen[lane.name]} and {j} are both "
                        f"named {lane.name!r}",
                    },
                )
            seen[lane.name] = j
        return self


# --- the parameter table the page and the server read -------------------------------------------------


_NODES = {"scenario": dict(walk(ScenarioConfig)), "lane": dict(walk(LaneConfig))}
PARAMETERS = {scope: table(scope, nodes) for scope, nodes in _NODES.items()}
"""The parameter table: scope → dotted path → entry (:func:`omr_core.params.entry`), the ``x-parameters``."""


def _allowed_at(loc: tuple) -> Allowed | None:
    parts = [str(p) for p in loc if not isinstance(p, int)]
    if parts == ["lanes"]:
        return Allowed(min=1, max=MAX_LANES, text=f"1 to {MAX_LANES} lanes with unique names")
    if parts == ["preset"]:
        return Allowed(text="a preset name or null")
    if len(parts) < 2 or parts[0] not in ("scenario", "lanes"):
        return None
    scope, path = ("scenario" if parts[0] == "scenario" else "lane"), ".".join(parts[1:])
    if path in PARAMETERS[scope]:
        return allowed_of(PARAMETERS[scope][path])
    parent = ".".join(parts[1:-1])
    names = [p.rpartition(".")[2] for p in _NODES[scope] if p.rpartition(".")[0] == parent]
    return Allowed(choices=names, text="one of: " + ", ".join(names))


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
        return ConfigError(field_path((*loc, ctx["field"])), ctx["message"], ctx["allowed"])
    field = field_path(loc) or "config"
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = f"unknown field {str(loc[-1])!r}"
    elif not isinstance(err.get("input"), (dict, list)) and "input" in err:
        msg += f" (got {err['input']!r})"
    return ConfigError(field, msg, _allowed_at(loc), CODES.get(err["type"], "invalid_value"))


def _node(scope: str, path: str) -> Any:
    if scope not in SCOPES:
        raise ConfigError(
            "scope", f"unknown scope {scope!r}", Allowed(choices=list(SCOPES), text="'scenario' or 'lane'")
        )
    if not isinstance(path, str) or path not in _NODES[scope]:
        allowed = Allowed(choices=list(_NODES[scope]), text=", ".join(_NODES[scope]))
        raise ConfigError(str(path), f"unknown {scope} parameter path {path!r}", allowed, "unknown_field")
    return _NODES[scope][path]


def _scope_data(data: Any, scope: str, lane: int | None) -> Any:
    n = len(data["lanes"])
    if scope == "scenario":
        if lane is not None:
            raise ConfigError(
                "lane", f"scenario parameters take lane=None, got {lane!r}", Allowed(choices=[None], text="None")
            )
        return data["scenario"]
    if isinstance(lane, bool) or not isinstance(lane, int) or not 0 <= lane < n:
        allowed = Allowed.interval(0, n - 1, prefix="integers in ")
        raise ConfigError("lane", f"no lane {lane!r} in a run of {n} lane(s)", allowed, "not_found")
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
        rule = RULE_BY_NAME.get(ctx.get("rule"))
        if rule is not None and path in rule.fields:
            err = rule.hit(target, PARAMETERS[scope], subject=path) or err
        prefix = "scenario." if scope == "scenario" else f"{field_path(('lanes', lane))}."
        if err.field.startswith(prefix):
            err = ConfigError(err.field[len(prefix) :], err.message, err.allowed, err.code)
        raise err from None


@functools.cache
def _schema() -> dict[str, Any]:
    return schema(RunConfig, PARAMETERS)


def config_schema() -> dict[str, Any]:
    """JSON schema of RunConfig plus the flat ``x-parameters`` list the page builds its controls from.

    Returns
    -------
    dict
        ``RunConfig.model_json_schema()`` with ``x-schema-version``, ``x-groups`` (display order),
        ``x-parameters``: one entry per leaf parameter with keys scope, path, title, label (``x-symbol``,
        else the title), description, group, unit, live, scale, type, minimum, maximum, exclusive_minimum,
        exclusive_maximum, default, enum, items, min_length, max_length, pattern, span (``x-span``: the
        slider's range, else the allowed range; null for non-numbers), and ``x-rules``: the cross-field rules
        (name, kind, scope, fields, text; :data:`omr_core.params.RULES`).
    """
    return copy.deepcopy(_schema())
