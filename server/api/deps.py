"""Dependencies: settings, the session manager, ``SessionDep`` (owns the 404), roles and Origin checks."""

from __future__ import annotations

import secrets
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import Depends, WebSocketException, status
from starlette.requests import HTTPConnection

from ..config import Settings
from ..errors import ApiError
from ..session import Session
from ..sessions import SessionManager


def get_settings(conn: HTTPConnection) -> Settings:
    """The app's settings."""
    return conn.app.state.settings


def get_manager(conn: HTTPConnection) -> SessionManager:
    """The app's session manager."""
    return conn.app.state.manager


SettingsDep = Annotated[Settings, Depends(get_settings)]
ManagerDep = Annotated[SessionManager, Depends(get_manager)]


def get_session(sid: str, manager: ManagerDep) -> Session:
    """The session of the path's ``sid``; 404 ``not_found`` if there is none."""
    return manager.get(sid)


SessionDep = Annotated[Session, Depends(get_session)]


def role_of(conn: HTTPConnection, settings: Settings) -> str:
    """``control`` or ``watch``: without a server token everyone controls."""
    if not settings.token:
        return "control"
    given = conn.query_params.get("token") or ""
    auth = conn.headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        given = auth[7:].strip()
    return "control" if given and secrets.compare_digest(given.encode(), settings.token.encode()) else "watch"


def require_control(conn: HTTPConnection, settings: SettingsDep) -> None:
    """Refuse watch-only clients (403 ``forbidden``)."""
    if role_of(conn, settings) != "control":
        raise ApiError(
            "forbidden",
            "this server runs with a token: watch-only clients cannot change "
            "anything (send 'Authorization: Bearer <token>')",
            "token",
        )


Control = Depends(require_control)


def origin_ok(conn: HTTPConnection) -> bool:
    """A browser's Origin must be the origin the page was served from; no Origin (scripts) is allowed."""
    origin = conn.headers.get("origin")
    if origin is None:
        return True
    parts = urlsplit(origin)
    host = conn.headers.get("host", "")
    return parts.scheme in ("http", "https") and parts.netloc.lower() == host.lower()


def check_ws_origin(conn: HTTPConnection) -> None:
    """Websocket dependency: refuse a foreign Origin with close code 1008 (policy violation)."""
    if not origin_ok(conn):
        raise WebSocketException(code=status.WS_1008_POLICY_VIOLATION, reason="origin not allowed")


WsOrigin = Depends(check_ws_origin)
