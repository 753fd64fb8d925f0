"""The 3D viewer on the dashboard's origin: viser's bundled page and a websocket proxy to its server.

``GET /viewer/{sid}/`` serves the ``index.html`` shipped in the installed viser wheel (self-contained,
works offline). ``WS /viser-ws/{sid}`` forwards binary frames both ways to the session's viser server on
127.0.0.1 (its port is never exposed), echoing the ``viser-v…`` subprotocol. Viewer messages that would
open a public share tunnel (``ShareUrlRequest``) are dropped; the scene has no GUI controls, so a viewer can
only move its own camera.
"""

from __future__ import annotations

import asyncio
import contextlib
import pathlib
from functools import cache

import msgspec
import websockets
from fastapi import APIRouter, Response, WebSocket, WebSocketDisconnect, WebSocketException, status
from fastapi.responses import RedirectResponse

from .api.deps import ManagerDep, SessionDep
from .errors import declared

router = APIRouter(tags=["viewer"])
# Viewer → viser messages that are dropped: a share URL would tunnel the scene to the internet.
BLOCKED = frozenset({"ShareUrlRequest", "ShareUrlDisconnect"})


def allowed_upstream(data: bytes | str) -> bool:
    """Whether a message from the viewer may reach viser (malformed ones are dropped too)."""
    if not isinstance(data, bytes):
        return False
    try:
        msg = msgspec.msgpack.decode(data)
    except msgspec.DecodeError:
        return False
    return isinstance(msg, dict) and msg.get("type") not in BLOCKED


@cache
def viewer_html() -> bytes:
    """Viser's bundled client page."""
    import viser

    return (pathlib.Path(viser.__file__).parent / "client" / "build" / "index.html").read_bytes()


@router.get("/viewer/{sid}", include_in_schema=False)
def viewer_redirect(sid: str, session: SessionDep) -> RedirectResponse:
    """Add the trailing slash."""
    return RedirectResponse(f"/viewer/{sid}/")


@router.get("/viewer/{sid}/", summary="viser client page of a session", responses=declared(404))
def viewer(sid: str, session: SessionDep) -> Response:
    """Viser's page; open it with ``?websocket=ws://HOST/viser-ws/{sid}``."""
    return Response(viewer_html(), media_type="text/html", headers={"Cache-Control": "no-cache"})


@router.websocket("/viser-ws/{sid}")
async def viser_socket(ws: WebSocket, sid: str, manager: ManagerDep) -> None:
    """Proxy the viewer's websocket to the session's viser server."""
    session = manager.sessions.get(sid)
    port = session.viser_port if session is not None else None
    if port is None:
        raise WebSocketException(code=status.WS_1008_POLICY_VIOLATION, reason="not_found")
    protos = [p for p in ws.scope.get("subprotocols", []) if p.startswith("viser-v")]
    if not protos:
        raise WebSocketException(code=status.WS_1002_PROTOCOL_ERROR, reason="viser subprotocol required")
    refused = manager.admit(sid, "viser")
    if refused:
        await ws.accept(subprotocol=protos[0])
        await ws.close(code=status.WS_1008_POLICY_VIOLATION, reason=refused)
        return
    try:
        await _proxy(ws, port, protos[0])
    finally:
        manager.release(sid, "viser")


async def _proxy(ws: WebSocket, port: int, proto: str) -> None:
    """Forward frames between the viewer and the viser server on ``port``."""
    try:
        up = await websockets.connect(
            f"ws://127.0.0.1:{port}", subprotocols=[proto], max_size=None, compression=None, open_timeout=5
        )
    except (OSError, websockets.InvalidHandshake, TimeoutError):
        raise WebSocketException(code=status.WS_1011_INTERNAL_ERROR, reason="viewer unavailable") from None
    await ws.accept(subprotocol=proto)

    async def downstream() -> None:
        async for m in up:
            await (ws.send_bytes(m) if isinstance(m, bytes) else ws.send_text(m))

    async def upstream() -> None:
        with contextlib.suppress(WebSocketDisconnect):
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                data = msg.get("bytes") if msg.get("bytes") is not None else msg.get("text")
                if data is not None and allowed_upstream(data):
                    await up.send(data)

    tasks = [asyncio.create_task(downstream()), asyncio.create_task(upstream())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        await up.close()
        with contextlib.suppress(Exception):
            await ws.close()
