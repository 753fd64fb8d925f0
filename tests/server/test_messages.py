"""Every server → page message is a member of server.api.messages.ServerMessage, and docs/protocol.md documents
every message type and field of that union."""

from __future__ import annotations

import re
import typing

import pytest
from pydantic import BaseModel

from server.api.messages import SERVER_MESSAGE, EventMessage, ServerMessage
from server.config import REPO_ROOT
from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session, preset_config


def _members(union: typing.Any) -> list[type[BaseModel]]:
    out = []
    for m in typing.get_args(typing.get_args(union)[0]):
        out.extend(_members(m) if typing.get_origin(m) is typing.Annotated else [m])
    return out


def _declared_in(model: type[BaseModel], name: str) -> str:
    """The module of the class that declares field ``name`` of ``model``."""
    return next(c.__module__ for c in model.__mro__ if name in getattr(c, "__annotations__", {}))


def _fields(model: type[BaseModel]) -> dict[str, str]:
    """A model's fields and those of the models it nests (lists and optionals unwrapped), with the module that
    declares each: fields of server.api.models (SessionPublic, ViewPublic, ErrorBody) are documented with them."""
    names: dict[str, str] = {}
    for name, fi in model.model_fields.items():
        names[name] = _declared_in(model, name)
        stack = [fi.annotation]
        while stack:
            t = stack.pop()
            if isinstance(t, type) and issubclass(t, BaseModel) and t.__module__ == "server.api.messages":
                names |= _fields(t)
            stack.extend(typing.get_args(t))
    return names


MESSAGES = _members(ServerMessage)


def test_the_union_tells_the_messages_apart():
    """One model per ``type`` (and per event ``kind``)."""
    kinds = [m.model_fields["kind"].default for m in _members(EventMessage)]
    assert sorted(kinds) == [
        "break", "breaks", "disturb", "lane", "reset", "restart", "set", "status", "subscribe", "transport", "view"
    ]  # fmt: skip
    types = {m.model_fields["type"].annotation.__args__[0] for m in MESSAGES}
    assert types == {"hello", "resync", "frame", "rules", "plan", "reference", "event", "error"}


@pytest.mark.parametrize("model", MESSAGES, ids=lambda m: m.__name__)
def test_protocol_documents_every_message_and_field(model):
    """docs/protocol.md §5.2 names each message (``type``, an event's ``kind``) and each of its fields."""
    doc = (REPO_ROOT / "docs" / "protocol.md").read_text()
    section = doc[doc.index("### 5.2 Server → client") : doc.index("### 5.3")]
    tag = model.model_fields["type"].annotation.__args__[0]
    assert f"**`{tag}`**" in section, tag
    if "kind" in model.model_fields:
        assert f"`{model.model_fields['kind'].default}`" in section
    here = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", section))
    anywhere = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", doc))
    fields = _fields(model)
    missing = sorted(
        f for f, where in fields.items() if f not in (here if where == "server.api.messages" else anywhere)
    )
    assert not missing, f"{model.__name__}: fields not in docs/protocol.md §5.2: {missing}"


def test_every_message_sent_is_a_member_of_the_union(live, http):
    """A session driven through every kind of message: each one received validates against ServerMessage
    (which forbids undeclared fields), and every member of the union is seen."""
    sid = new_session(http, config=preset_config(http, "fig15_line_preview", horizon=20.0))["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        ws.send(type="subscribe", cid="sub", window=10)
        ws.until(of_type("event", kind="subscribe"))
        ws.send(type="view", cid="vw", error_gain=50)
        ws.until(of_type("event", kind="view"))
        ws.send(type="step", n=2000, cid="st")
        ws.until(of_type("event", kind="transport", command="step"))
        ws.send(type="set", cid="k", scope="lane", lane=0, path="k1", value=4.0)
        ws.until(of_type("event", cid="k"))
        ws.send(type="speed", speed=5)
        ws.send(type="play")
        ws.until(lambda m: m["type"] == "frame" and m["t"] > 1.0)
        ws.send(type="set", cid="tr", scope="scenario", path="trajectory.centre_y", value=2.5)
        ws.until(of_type("reference"))
        ws.until(lambda m: m["type"] == "plan" and m["plan"] is not None)  # re-planned from where the robot is
        ws.send(type="set", cid="off", scope="lane", lane=0, path="preview", value=False)
        ws.until(lambda m: m["type"] == "plan" and m["plan"] is None)
        ws.send(type="pause", cid="pa")
        ws.until(of_type("event", cid="pa"))
        ws.send(type="set", cid="bad", scope="lane", lane=0, path="Mt1", value=0.9)
        ws.until(of_type("error", cid="bad"))
        ws.send(type="disturb", cid="kick", disturbance={"kind": "kick", "impulse": 5.0})
        ws.until(of_type("event", kind="disturb"))
        ws.send(type="restart_lane", cid="re", lane=1)
        ws.until(of_type("event", kind="restart"))
        ws.send(type="breaks", cid="br", rule_birth=True)
        ws.until(of_type("event", kind="breaks"))
        ws.send(type="step", n=100_000, cid="to-birth")  # the restarted lane grows rules again: a pause
        ws.until(of_type("event", kind="break"), timeout=60)
        ws.send(type="breaks", cid="br-off", rule_birth=False)
        ws.until(of_type("event", cid="br-off"))
        ws.send(type="seek", t=0.1, cid="sk")
        ws.until(of_type("resync"))
        http.patch(f"/api/sessions/{sid}/lanes/1", json={"hidden": True})
        ws.until(of_type("event", kind="lane"))
        ws.send(type="run_to_end", cid="go")
        ws.until(of_type("event", kind="status", lane=None), timeout=60)
        ws.send(type="reset", cid="r")
        ws.until(of_type("event", kind="reset"))
        ws.until(of_type("hello"))
        seen = set()
        for msg in ws.log:
            seen.add(type(SERVER_MESSAGE.validate_python(msg)))
    http.delete(f"/api/sessions/{sid}")
    assert {m.__name__ for m in MESSAGES} - {m.__name__ for m in seen} == set()
