"""Server → page websocket messages (docs/protocol.md §5.2) as one discriminated union of pydantic models.

:data:`SERVER_MESSAGE` validates any message the server sends: ``type`` picks the model, and an ``event``'s
``kind`` picks the event model. Every model forbids fields it does not declare, so a field added to a message
without adding it here (and to docs/protocol.md: ``tests/server/test_messages.py`` checks both) fails the
tests. The hot path (frames, 30 per second) is built as plain data by :mod:`server.sessions.frames` and checked against
these models by the tests; events are built from their models (:mod:`server.sessions.stream` ``_event``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from .models import Cid, ErrorBody, SessionPublic, ViewPublic

Number = float | None  # a non-finite value is sent as null
Point = list[float]


class _Out(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _Message(_Out):
    v: Literal[1] = 1


# --- parts ---------------------------------------------------------------------------------------------


class PlanPublic(_Out):
    """A preview plan (method.md §7) with the points of Pd it refers to."""

    t_start: float
    p0: Point
    p_vir: Point
    p_ety: Point
    t_map: float
    t_ety: float
    tf: float
    d_map: float
    D_e: float
    shift: float
    p_map: Point = Field(description="Pd(t_map), the mapping point.")
    arc: dict[Literal["x", "y"], list[Number]] = Field(description="Pd over [t_map, t_ety].")


class ReferenceBody(_Out):
    """The reference path Pd(t), t in [0, span], as points."""

    span: float
    closed: bool
    x: list[Number]
    y: list[Number]


class WheelRules(_Out):
    """One wheel's rule base, sorted by centre (``centre``/``width`` only in a full message)."""

    id: list[int]
    centre: list[Number] | None = None
    width: list[Number] | None = None
    theta: list[Number]


class MarginPublic(_Out):
    """A lane's stability-margin checks (columns) and their summary (method.md §10)."""

    t: list[float]
    rho: list[Number]
    rho_fast: list[Number]
    rho_bar: list[Number] = Field(description="The envelope ρ̄ over the phase of F's sinusoids, per check.")
    term: list[str | None]
    level: Literal["ok", "warn", "unstable"] | None
    alarm: float = Field(description="ρ̄ above this warns (e^(rate_limit·dt)).")
    rate_limit: float = Field(description="The growth rate ln ρ̄ / dt that warns [1/s]: min(0.03 per step, 300/s).")
    max: Number
    max_t: Number
    max_term: str | None
    first_above_1: Number
    max_rate: Number
    first_alarm: Number
    alarm_term: str | None


class Access(_Out):
    """One wheel's input ω at the frame's last step and the ids of the rules accessed there."""

    omega: Number
    ids: list[int]


class FrameLane(_Out):
    """A lane's read-outs in a frame."""

    index: int
    status: str
    reason: str | None
    diverged_at: Number
    metrics: dict[str, Any]
    access: list[Access]
    n_rules: list[int]
    stability: dict[str, Number]
    margin: MarginPublic


class Applied(_Out):
    """An event first in effect in a frame."""

    id: int
    cid: Cid


# --- messages ------------------------------------------------------------------------------------------


class RulesMessage(_Message):
    """A lane's rule bases."""

    type: Literal["rules"]
    lane: int
    step: int
    full: bool
    wheels: list[WheelRules]


class _Snapshot(_Message):
    session: SessionPublic
    step: int
    t: float
    status: str
    events: list[SetEventBody | RestartEventBody | DisturbEventBody]
    plans: list[list[PlanPublic | None]]
    reference: ReferenceBody
    rules: list[RulesMessage]
    history: dict[str, list[Number]]
    margins: list[MarginPublic]
    stability: list[dict[str, Number]]
    view: ViewPublic
    metrics: list[dict[str, Any]]


class HelloMessage(_Snapshot):
    """Sent on connect, after every reset and lane change."""

    type: Literal["hello"]
    schema_version: int
    role: Literal["control", "watch"]
    columns: list[str]


class ResyncMessage(_Snapshot):
    """Sent instead of missed frames, and after a seek."""

    type: Literal["resync"]
    reason: str | None


class FrameMessage(_Message):
    """The samples and read-outs since the previous frame."""

    type: Literal["frame"]
    seq: int
    wall: float
    step: int
    t: float
    status: str
    speed: float
    rtf: Number
    samples: dict[str, list[Number]]
    lanes: list[FrameLane]
    applied: list[Applied]


class PlanMessage(_Message):
    """A lane re-planned (``plan`` null: its plan was dropped)."""

    type: Literal["plan"]
    lane: int
    step: int
    plan: PlanPublic | None


class ReferenceMessage(_Message, ReferenceBody):
    """The reference path after a live change of the trajectory."""

    type: Literal["reference"]


class ErrorMessage(_Message, ErrorBody):
    """A refused message or a failed command (docs/protocol.md §1)."""

    model_config = ConfigDict(extra="forbid")
    type: Literal["error"]
    cid: Cid = None


# --- events --------------------------------------------------------------------------------------------


def _absent(v: Any) -> bool:
    """An optional field not given is left out of the message (not sent as null)."""
    return v is None


class _EventBody(_Out):
    step: int
    t: float


class SetEventBody(_EventBody):
    """A parameter change: the run's events (exports, markers, the hello's ``events``)."""

    kind: Literal["set"] = "set"
    scope: Literal["scenario", "lane"]
    lane: int | None
    path: str
    old: Any
    new: Any
    resets: bool
    drag: bool | None = Field(None, exclude_if=_absent, description="True: an intermediate value of a drag.")


class RestartEventBody(_EventBody):
    """A lane restarted at this step from its start state (a run event, like a ``set``)."""

    kind: Literal["restart"] = "restart"
    scope: Literal["lane"]
    lane: int
    resets: bool


class DisturbEventBody(_EventBody):
    """A disturbance applied before step ``step`` to ``lanes`` (a run event, exported under ``disturbances``)."""

    kind: Literal["disturb"] = "disturb"
    lanes: list[int]
    disturbance: dict[str, Any] = Field(description="The disturbance model's fields (its ``kind`` among them).")
    scheduled: bool


class BreaksEventBody(_EventBody):
    """The session's armed breaks after a ``breaks`` command (§5.4: a viewing aid, not a run event)."""

    kind: Literal["breaks"] = "breaks"
    rule_birth: bool
    divergence: bool
    replan: bool


class BreakEventBody(_EventBody):
    """The run paused on an armed break, right after the step ``event_step`` of the event (§5.4)."""

    kind: Literal["break"] = "break"
    on: Literal["rule_birth", "divergence", "replan"]
    event_step: int
    lanes: list[int]
    births: list[dict[str, Any]] | None = Field(None, exclude_if=_absent, description="Algorithm 1's numbers.")
    diverged: list[dict[str, Any]] | None = Field(None, exclude_if=_absent)
    plans: list[PlanPublic] | None = Field(None, exclude_if=_absent)
    kept: list[dict[str, Any]] | None = Field(
        None, exclude_if=_absent, description="Re-planned lanes without start lag: {lane, lag, eps_lag, phase}."
    )


class TransportEventBody(_EventBody):
    """A transport command done (``n`` for ``step``, ``dropped`` for ``seek``)."""

    kind: Literal["transport"] = "transport"
    command: str
    status: str
    speed: float
    n: int | None = Field(None, exclude_if=_absent)
    dropped: int | None = Field(None, exclude_if=_absent)


class ResetEventBody(_EventBody):
    """A new run with the current config."""

    kind: Literal["reset"] = "reset"
    status: str


class LaneEventBody(_EventBody):
    """A lane added, cloned, removed, renamed, recoloured or hidden."""

    kind: Literal["lane"] = "lane"
    action: Literal["add", "clone", "remove", "rename", "colour", "hide"]
    lane: int
    resets: bool
    old: str | None = Field(None, exclude_if=_absent)
    new: str | None = Field(None, exclude_if=_absent)
    hidden: bool | None = Field(None, exclude_if=_absent)


class StatusEventBody(_EventBody):
    """A lane changed status (``lane`` null: the whole session finished)."""

    kind: Literal["status"] = "status"
    lane: int | None
    status: str
    reason: str | None


class ViewEventBody(_EventBody, ViewPublic):
    """The scene display options after a ``view`` command (every option, as ``ViewPublic``)."""

    model_config = ConfigDict(extra="forbid")
    kind: Literal["view"] = "view"


class SubscribeEventBody(_EventBody):
    """The acknowledgement of a ``subscribe`` (only to its client, ``id`` 0)."""

    kind: Literal["subscribe"] = "subscribe"
    decimation: int
    window: float
    max_points: int


EventBodyModel = (
    SetEventBody
    | RestartEventBody
    | DisturbEventBody
    | BreaksEventBody
    | BreakEventBody
    | TransportEventBody
    | ResetEventBody
    | LaneEventBody
    | StatusEventBody
    | ViewEventBody
    | SubscribeEventBody
)
"""Any event body (what :meth:`server.sessions.stream.StreamMixin._event` sends)."""


class _EventMessage(_Message):
    type: Literal["event"]
    id: int = Field(description="Increases within a session (0: a subscribe acknowledgement).")
    cid: Cid = None


class SetEvent(_EventMessage, SetEventBody):
    """``event`` kind ``set``."""


class RestartEvent(_EventMessage, RestartEventBody):
    """``event`` kind ``restart``."""


class DisturbEvent(_EventMessage, DisturbEventBody):
    """``event`` kind ``disturb``."""


class BreaksEvent(_EventMessage, BreaksEventBody):
    """``event`` kind ``breaks``."""


class BreakEvent(_EventMessage, BreakEventBody):
    """``event`` kind ``break``."""


class TransportEvent(_EventMessage, TransportEventBody):
    """``event`` kind ``transport``."""


class ResetEvent(_EventMessage, ResetEventBody):
    """``event`` kind ``reset``."""


class LaneEvent(_EventMessage, LaneEventBody):
    """``event`` kind ``lane``."""


class StatusEvent(_EventMessage, StatusEventBody):
    """``event`` kind ``status``."""


class ViewEvent(_EventMessage, ViewEventBody):
    """``event`` kind ``view``."""


class SubscribeEvent(_EventMessage, SubscribeEventBody):
    """``event`` kind ``subscribe``."""


EventMessage = Annotated[
    SetEvent
    | RestartEvent
    | DisturbEvent
    | BreaksEvent
    | BreakEvent
    | TransportEvent
    | ResetEvent
    | LaneEvent
    | StatusEvent
    | ViewEvent
    | SubscribeEvent,
    Field(discriminator="kind"),
]
ServerMessage = Annotated[
    HelloMessage
    | ResyncMessage
    | FrameMessage
    | RulesMessage
    | PlanMessage
    | ReferenceMessage
    | EventMessage
    | ErrorMessage,
    Field(discriminator="type"),
]
SERVER_MESSAGE: TypeAdapter[Any] = TypeAdapter(ServerMessage)
"""Validates one server → page message (a parsed JSON object)."""
