"""API contracts: REST bodies and responses, and the websocket messages (docs/protocol.md).

Lane and scenario fields reuse :mod:`omr_core.config` models. Websocket client messages form one
discriminated union on ``type``; :data:`CLIENT_MESSAGE` is its module-level ``TypeAdapter``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, field_validator, model_validator

from omr_core.config import MAX_HORIZON, LaneConfig, LaneIndex, RunConfig, RunTime, Speed
from omr_core.disturbances import Disturbance, Lanes
from omr_core.errors import Allowed

PROTOCOL_VERSION = 1
Cid = Annotated[str, Field(max_length=64)] | int | None
StepCount = Annotated[int, Field(ge=1, le=10_000_000)]
"""Steps of one ``step`` command (the server's ``max_step`` bounds it further)."""


def _not_both(a: str, b: str) -> dict[str, Any]:
    """JSON schema of "``a`` and ``b`` are not both given" (null counts as not given)."""
    both = {"required": [a, b], "properties": {a: {"not": {"type": "null"}}, b: {"not": {"type": "null"}}}}
    return {"not": both}


class _Strict(BaseModel):
    """Strict JSON types: lane ``"0"`` or ``true``, ``n: true``, speed ``"4"`` are refused, not coerced."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


def check_finite(value: Any, field: str = "value") -> None:
    """Raise ``ValueError`` if a JSON value holds NaN or ±Infinity anywhere."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{field} must be finite")
    if isinstance(value, list | tuple):
        for v in value:
            check_finite(v, field)
    elif isinstance(value, dict):
        for v in value.values():
            check_finite(v, field)


# --- REST bodies ---------------------------------------------------------------------------------------


class SessionCreate(_Strict):
    """Create a session from a preset name or a full (possibly partial) ``RunConfig``."""

    model_config = ConfigDict(json_schema_extra=_not_both("preset", "config"))

    preset: str | None = Field(None, max_length=64, description="Preset name (GET /api/presets).")
    config: RunConfig | None = Field(None, description="A run configuration; missing fields take defaults.")

    @model_validator(mode="after")
    def _one_source(self) -> SessionCreate:
        if self.preset is not None and self.config is not None:
            raise ValueError("give either 'preset' or 'config', not both")
        return self


class ParamPatch(_Strict):
    """One parameter change (the body of PATCH /params and the websocket ``set``)."""

    scope: Literal["scenario", "lane"]
    lane: LaneIndex | None = Field(None, description="Lane index, required when scope is 'lane'.")
    path: str = Field(min_length=1, max_length=64, description="Dotted field path, e.g. 'k1'.")
    value: Any = Field(description="The new value.")

    @field_validator("value")
    @classmethod
    def _finite(cls, v: Any) -> Any:
        check_finite(v)
        return v


class DisturbCreate(_Strict):
    """One disturbance applied now (the body of POST /disturb and the websocket ``disturb``)."""

    lanes: Lanes | None = Field(None, description="Target lanes, each once (null: all lanes).")
    disturbance: Disturbance = Field(description="What: kick, mass, inertia, scale, friction or noise.")


class TransportCommand(_Strict):
    """A transport command as a REST body."""

    command: Literal["play", "pause", "step", "reset", "speed", "run_to_end", "seek"]
    n: StepCount | None = Field(None, description="Steps for 'step'.")
    speed: Speed | None = Field(None, description="Real-time factor for 'speed'.")
    t: RunTime | None = Field(None, description="Target time for 'seek' [s].")
    drop_later: bool = Field(False, description="'seek': drop the recorded changes at or after t (else replayed).")


ROBOT_SCALE_MAX = 2.0
CameraView = Literal["fit", "plan", "top", "follow", "free"]
RobotLook = Literal["solid", "translucent", "outline"]


class ViewPatch(_Strict):
    """Scene display options (not part of the run); every field optional, the others keep their value."""

    error_gain: float | None = Field(None, ge=1.0, le=10_000.0, description="Error vector magnification.")
    trail_seconds: float | None = Field(None, ge=0.0, le=120.0, description="Trail length [s].")
    camera: CameraView | None = Field(
        None,
        description="Camera of every viewer: 'fit' (reference, plans and robots), 'plan' (the plans and robots), "
        "'top' (top down over 'fit'), 'follow' (lane follow_lane), 'free' (leave the camera alone).",
    )
    follow_lane: LaneIndex | None = Field(None, description="Lane the 'follow' camera follows.")
    robot: RobotLook | None = Field(None, description="Robot body: solid, translucent or outline only.")
    robot_scale: Literal["auto"] | float | None = Field(
        None,
        description="Display scale of the robot, 'auto' or 0.02 to 2 (1 = true size); 'auto' keeps it small "
        "beside the path.",
    )
    show_trail: bool | None = Field(None, description="Layer: trails.")
    show_reference: bool | None = Field(None, description="Layer: the reference path.")
    show_plan: bool | None = Field(None, description="Layer: re-planned Bezier, control polygon, mapping point.")
    show_error: bool | None = Field(None, description="Layer: error vectors.")

    @field_validator("robot_scale")
    @classmethod
    def _scale_bounds(cls, v: Any) -> Any:
        if isinstance(v, float | int) and not 0.02 <= v <= ROBOT_SCALE_MAX:
            raise ValueError(f"robot_scale must be 'auto' or from 0.02 to {ROBOT_SCALE_MAX:g}, not {v:g}")
        return v


class BreaksPatch(_Strict):
    """Break on event: which events pause a running session (a viewing aid, not a run event); omitted: unchanged."""

    rule_birth: bool | None = Field(None, description="Pause right after a step in which a rule was born (Alg. 1).")
    divergence: bool | None = Field(None, description="Pause right after the step in which a lane diverged.")
    replan: bool | None = Field(None, description="Pause when a preview lane re-plans (a change re-planned it).")


class BreaksPublic(BaseModel):
    """The session's armed breaks (shared by every viewer, set by controllers)."""

    rule_birth: bool
    divergence: bool
    replan: bool


class LaneCreate(_Strict):
    """Add a lane from a (partial) lane config, or clone an existing lane."""

    model_config = ConfigDict(json_schema_extra=_not_both("config", "clone"))

    config: LaneConfig | None = None
    clone: LaneIndex | None = Field(None, description="Index of the lane to clone.")
    name: str | None = Field(None, min_length=1, max_length=40, description="Name of the new lane.")

    @model_validator(mode="after")
    def _one_source(self) -> LaneCreate:
        if self.config is not None and self.clone is not None:
            raise ValueError("give either 'config' or 'clone', not both")
        return self


class LanePatch(_Strict):
    """Cosmetic lane changes (no reset)."""

    name: str | None = Field(None, min_length=1, max_length=40)
    colour: str | None = Field(None, pattern=r"^#[0-9a-fA-F]{6}$")
    hidden: bool | None = None


class RunSave(_Strict):
    """Save a session's current run in the library."""

    session: str = Field(min_length=8, max_length=64)
    name: str = Field("run", min_length=1, max_length=80)


# --- REST responses ------------------------------------------------------------------------------------


class ErrorBody(BaseModel):
    """Every 4xx body and websocket ``error`` (without ``type``, ``v``, ``cid``): docs/protocol.md §1."""

    code: str = Field(description="Machine-readable kind, e.g. 'out_of_range' (protocol.md §1 table).")
    field: str | None = Field(description="The offending field, e.g. 'lanes[0].k1', 'host', 'body'.")
    message: str = Field(description="A sentence saying what was wrong.")
    allowed: Allowed | None = Field(
        description="What would have been accepted (bounds, choices, max_bytes, …) or null."
    )


class LanePublic(BaseModel):
    """A lane as the page sees it."""

    index: int
    name: str
    controller: str
    colour: str
    hidden: bool
    status: str
    reason: str | None
    diverged_at: float | None = Field(None, description="Time of a diverged lane's last finite step [s].")
    down: list[tuple[float, float]] = Field(
        default_factory=list,
        description="A restarted lane's times down: [diverged at, restarted at] [s] (its samples between repeat its "
        "last sane state; the page leaves them out of its lines and metrics).",
    )
    start: dict[str, Any] | None = Field(
        None,
        description="A lane added to the session: its configuration when added, which its 'changed' marks compare "
        "with (null for the session's first lanes: they compare with their preset).",
    )


class ReplayPublic(BaseModel):
    """Outcome of re-simulating an imported run: the verdict, and whether each recorded section matched."""

    matches: bool
    digest: str
    expected: str
    reason: str | None
    sections: dict[str, bool] = Field(
        default_factory=dict,
        description="digest, samples, metrics, rule bases, plans, lane status, events → matches the re-simulation",
    )


class SessionPublic(BaseModel):
    """A session: transport state, lanes, config and the URLs of its sockets."""

    id: str
    status: str
    step: int
    t: float
    total_steps: int
    horizon: float
    speed: float
    run_to_end: bool
    created: str
    preset: str | None
    replay: ReplayPublic | None
    lanes: list[LanePublic]
    config: dict[str, Any]
    viewer: str | None = Field(description="The 3D viewer's page; null on a server without the 3D scene (--no-scene).")
    viser_ws: str | None = Field(description="The 3D viewer's websocket; null without the 3D scene.")
    ws: str
    clients: int
    breaks: BreaksPublic
    paused_on: dict[str, Any] | None = Field(
        None, description="The break the session is paused on (the 'break' event's body), while paused there."
    )


class EventPublic(BaseModel):
    """An applied change (the websocket ``event`` without ``type``, ``v`` and ``cid``)."""

    model_config = ConfigDict(extra="allow")
    id: int
    kind: str
    step: int
    t: float


class ViewPublic(BaseModel):
    """Current scene display options (``robot_scale_shown``: the scale 'auto' resolved to)."""

    error_gain: float
    trail_seconds: float
    camera: CameraView
    follow_lane: int
    robot: RobotLook
    robot_scale: Literal["auto"] | float
    robot_scale_shown: float
    show_trail: bool
    show_reference: bool
    show_plan: bool
    show_error: bool


class WatchLink(BaseModel):
    """The link a watcher opens: the session page with the watch token (control role only)."""

    path: str = Field(description="`/s/{sid}?token=WATCH`, or `/s/{sid}` when the server has no token.")
    watch_only: bool = Field(description="False without a server token: then anyone with the link controls.")


class ImportResult(BaseModel):
    """A session created from a run record, and whether its replay reproduced the digest."""

    session: SessionPublic
    replay: ReplayPublic


class RunSummary(BaseModel):
    """One saved run in the library."""

    id: str
    name: str
    created: str
    preset: str | None
    lanes: list[str]
    duration: float | None
    steps: int | None
    events: int = Field(description="Changes recorded, as the page counts them: a slider drag is one.")
    digest: str | None
    bytes: int


class MetricsWindow(BaseModel):
    """A metrics window [t0, now] that leaves the start transient out."""

    t0: float = Field(ge=0, description="Start of the window [s].")
    label: str = Field(description="What the window is, for the page's selector.")


class PresetSummary(BaseModel):
    """A preset reproducing a paper figure."""

    name: str
    title: str
    figure: str
    description: str
    watch: str
    lanes: list[str]
    metrics_window: MetricsWindow | None = Field(
        None, description="The page's default metrics window for this preset (after the start transient)."
    )


class PresetPublic(PresetSummary):
    """A preset with its configuration."""

    config: dict[str, Any]


# --- websocket client messages -------------------------------------------------------------------------


class _Msg(_Strict):
    v: Literal[1] = PROTOCOL_VERSION
    cid: Cid = None


class SetMsg(_Msg):
    """Change one parameter."""

    type: Literal["set"]
    scope: Literal["scenario", "lane"]
    lane: LaneIndex | None = None
    path: str = Field(min_length=1, max_length=64)
    value: Any
    drag: bool = Field(
        False, description="An intermediate value of a slider drag (the last one of a drag is sent without it)."
    )

    @field_validator("value")
    @classmethod
    def _finite(cls, v: Any) -> Any:
        check_finite(v)
        return v


class DisturbMsg(_Msg, DisturbCreate):
    """Apply a disturbance before the current step (the fields of :class:`DisturbCreate`)."""

    type: Literal["disturb"]


class RestartLaneMsg(_Msg):
    """Restart one lane at the current step from its start state (a diverged lane comes back)."""

    type: Literal["restart_lane"]
    lane: int = Field(ge=0, le=7)


class PlayMsg(_Msg):
    """Start or resume paced stepping."""

    type: Literal["play"]


class PauseMsg(_Msg):
    """Pause."""

    type: Literal["pause"]


class StepMsg(_Msg):
    """Advance by ``n`` steps (default one sample interval)."""

    type: Literal["step"]
    n: StepCount | None = None


class ResetMsg(_Msg):
    """Start a new run with the current config."""

    type: Literal["reset"]


class SpeedMsg(_Msg):
    """Change the real-time factor."""

    type: Literal["speed"]
    speed: Speed


class RunToEndMsg(_Msg):
    """Run to the horizon as fast as possible."""

    type: Literal["run_to_end"]


class SeekMsg(_Msg):
    """Re-simulate to time ``t``."""

    type: Literal["seek"]
    t: RunTime
    drop_later: bool = Field(False, description="Drop the recorded changes at or after t (else play replays them).")


class ViewMsg(_Msg, ViewPatch):
    """Scene display options (the fields of :class:`ViewPatch`)."""

    type: Literal["view"]


class BreaksMsg(_Msg, BreaksPatch):
    """Arm or disarm the breaks (the fields of :class:`BreaksPatch`)."""

    type: Literal["breaks"]


class SubscribeMsg(_Msg):
    """Per-client stream options."""

    type: Literal["subscribe"]
    decimation: int = Field(1, ge=1, le=1000)
    window: float = Field(30.0, gt=0.0, le=MAX_HORIZON)
    max_points: int = Field(3000, ge=10, le=100_000)


ClientMessage = Annotated[
    SetMsg
    | DisturbMsg
    | RestartLaneMsg
    | PlayMsg
    | PauseMsg
    | StepMsg
    | ResetMsg
    | SpeedMsg
    | RunToEndMsg
    | SeekMsg
    | ViewMsg
    | BreaksMsg
    | SubscribeMsg,
    Field(discriminator="type"),
]
CLIENT_MESSAGE: TypeAdapter[Any] = TypeAdapter(ClientMessage)
TRANSPORT_TYPES = ("play", "pause", "step", "reset", "speed", "run_to_end", "seek")
