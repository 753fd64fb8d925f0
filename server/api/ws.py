"""The session websocket ``/ws/{sid}`` (docs/protocol.md §5)."""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect, WebSocketException, status
from pydantic import ValidationError

from ..sessions.frames import dumps
from ..sessions.hub import Client
from ..sessions.session import Session
from .deps import ManagerDep, SettingsDep, role_of
from .errors import ApiError, api_error, from_validation_error, non_finite, parse_json
from .messages import SubscribeEvent
from .models import CLIENT_MESSAGE, TRANSPORT_TYPES

router = APIRouter()
UNAUTHORIZED = 4401  # close code: the token is missing or not valid (4000-4999: application codes)


@router.websocket("/ws/{sid}")
async def session_socket(ws: WebSocket, sid: str, manager: ManagerDep, settings: SettingsDep) -> None:
    """Stream a session's frames and events; accept commands.

    A missing or wrong token (server with ``--token``) is accepted and at once closed with code 4401 and the
    plain reason, so that the page can show it (a refused handshake reaches a browser without any reason).
    """
    try:
        role = role_of(ws, settings)
    except ApiError as err:
        await ws.accept()
        await ws.close(code=UNAUTHORIZED, reason=err.message)
        return
    session = manager.sessions.get(sid)
    if session is None:
        raise WebSocketException(code=status.WS_1008_POLICY_VIOLATION, reason="not_found")
    await ws.accept()
    refused = manager.admit(sid, "ws")  # released in the finally below (no await before it)
    if refused:
        await ws.close(code=status.WS_1008_POLICY_VIOLATION, reason=refused)
        return
    client = Client(ws, role, settings.send_queue)
    sender = asyncio.create_task(session.hub.sender(client))
    client.task = sender
    session.submit("join", client=client)
    try:
        while True:
            message = await ws.receive()
            if message["type"] == "websocket.disconnect":
                break
            session.last_activity = asyncio.get_running_loop().time()
            text = message.get("text")
            if text is None:
                _error(
                    client, ApiError("invalid_message", "binary frames are not accepted; send JSON text", None), None
                )
                continue
            try:
                handle(session, client, text)
            except Exception as exc:  # a bug, not the client's fault: say so and keep the socket open
                _error(client, ApiError("internal", f"the server failed on this message: {exc!r}", None), None)
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        manager.release(sid, "ws")
        session.hub.remove(client)
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await sender


def _error(client: Client, err: ApiError, cid: Any) -> None:
    client.put(dumps({"type": "error", "cid": cid, **err.to_dict()}))


def handle(session: Session, client: Client, text: str) -> None:
    """Parse one client message and queue it for the session's worker (errors go back at once)."""
    cid = None
    try:
        data = parse_json(text, "message")
        if not isinstance(data, dict):
            raise ApiError("invalid_message", "a message must be a JSON object with 'type' and 'v'", None)
        raw_cid = data.get("cid")
        cid = raw_cid if isinstance(raw_cid, str | int) and not isinstance(raw_cid, bool) else None
        bad = non_finite(data)
        if bad:
            raise ApiError("not_finite", f"{bad}: NaN and Infinity are not allowed; send a finite number", bad)
        if "v" in data and data["v"] != 1:
            raise ApiError(
                "unsupported_version", f"protocol version {data['v']!r} is not supported", "v", {"versions": [1]}
            )
        try:
            msg = CLIENT_MESSAGE.validate_python(data)
        except ValidationError as exc:  # locations start with the union tag ("step", "n"): name the field only
            raise from_validation_error(exc, tag=data.get("type")) from None
        if client.role != "control" and msg.type != "subscribe":
            raise ApiError(
                "forbidden",
                "watch link: only 'subscribe' is allowed (the teacher's control link can change things)",
                "type",
            )
        if msg.type == "subscribe":
            # the cost is rows × columns, bounded by max_history_values: more rows than this session's columns
            # allow are granted as the most it allows (the ack says how many), not refused
            most = max(10, session.settings.max_history_values // len(session.sim.signal_columns()))
            client.window, client.max_points = msg.window, min(msg.max_points, most)
            session.hub.set_decimation(client, msg.decimation)
            ack = SubscribeEvent(
                type="event",
                id=0,
                cid=cid,
                step=session.sim.step_index,
                t=session.sim.time,
                decimation=msg.decimation,
                window=msg.window,
                max_points=client.max_points,
            )
            client.put(dumps(ack.model_dump()))
            return
        if msg.type == "set":
            fut = session.submit(
                "set",
                scope=msg.scope,
                lane=msg.lane,
                path=msg.path,
                value=msg.value,
                cid=cid,
                origin=client.id,
                drag=msg.drag,
            )
        elif msg.type == "disturb":
            fut = session.submit("disturb", disturbance=msg.disturbance, lanes=msg.lanes, cid=cid, origin=client.id)
        elif msg.type == "restart_lane":
            fut = session.submit("restart_lane", lane=msg.lane, cid=cid, origin=client.id)
        elif msg.type in TRANSPORT_TYPES:
            fut = session.submit(
                "transport",
                command=msg.type,
                cid=cid,
                origin=client.id,
                n=getattr(msg, "n", None),
                speed=getattr(msg, "speed", None),
                t=getattr(msg, "t", None),
                drop_later=getattr(msg, "drop_later", False),
            )
        else:  # view or breaks
            options = msg.model_dump(exclude={"type", "v", "cid"})
            fut = session.submit(msg.type, **options, cid=cid, origin=client.id)
        fut.add_done_callback(lambda f: _report(session, client, f, cid))
    except ApiError as err:
        _error(client, err, cid)


def _report(session: Session, client: Client, fut: Any, cid: Any) -> None:
    exc = fut.exception()
    if exc is None:
        return
    err = api_error(exc)  # a refusal the command did not map is mapped here; anything else is internal
    text = dumps({"type": "error", "cid": cid, **err.to_dict()})
    with contextlib.suppress(RuntimeError):
        session.loop.call_soon_threadsafe(client.put, text)
