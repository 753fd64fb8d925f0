"""Dependencies: settings, the session manager, ``SessionDep`` (owns the 404), roles and the teacher.

Host and Origin are checked for every request by :class:`server.api.boundary.Boundary`.
"""

from __future__ import annotations

import ipaddress
import secrets
from typing import Annotated

from fastapi import Depends
from starlette.requests import HTTPConnection

from ..config import Settings
from ..sessions.manager import SessionManager
from ..sessions.session import Session
from .errors import ApiError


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


NO_TOKEN = "this server needs a link with a token: ask for the watch link"
BAD_TOKEN = "the token in this link is not valid"


def role_of(conn: HTTPConnection, settings: Settings) -> str:
    """``control`` or ``watch`` from the request's token (``Authorization: Bearer`` or ``?token=``).

    Without a server token everyone controls. With one, the control token gives ``control``, the watch token
    ``watch``; a missing or wrong token is refused (401 ``unauthorized``), never taken for a watcher.
    """
    if not settings.token:
        return "control"
    given = conn.query_params.get("token") or ""
    auth = conn.headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        given = auth[7:].strip()
    if not given:
        raise ApiError("unauthorized", NO_TOKEN, "token")
    for role, token in (("control", settings.token), ("watch", settings.watch_token or "")):
        if secrets.compare_digest(given.encode(), token.encode()):
            return role
    raise ApiError("unauthorized", BAD_TOKEN, "token")


def require_role(conn: HTTPConnection, settings: SettingsDep) -> str:
    """Any valid role (401 ``unauthorized`` without a valid token when the server has one)."""
    return role_of(conn, settings)


def require_control(conn: HTTPConnection, settings: SettingsDep) -> None:
    """Refuse watch-only clients (403 ``forbidden``) and clients without a valid token (401)."""
    if role_of(conn, settings) != "control":
        raise ApiError(
            "forbidden",
            "this is a watch link: watchers cannot change anything (the teacher's control link can)",
            "token",
        )


def is_teacher(conn: HTTPConnection, settings: SettingsDep) -> bool:
    """Whether the caller is the teacher, who may see and stop every session's tuning jobs (protocol.md §4.4).

    With a server token: the holder of the control token (only the teacher's link controls). Without one, where
    every client controls: a client on the server's own machine (a loopback address, as uvicorn reports it; it
    takes ``X-Forwarded-For`` only from 127.0.0.1), so on a LAN server the teacher is whoever runs it.
    """
    if settings.token:
        return role_of(conn, settings) == "control"
    try:
        ip = ipaddress.ip_address(conn.client.host if conn.client else "")
    except ValueError:
        return False
    mapped = getattr(ip, "ipv4_mapped", None)  # ::ffff:127.0.0.1 on a dual-stack socket
    return (mapped or ip).is_loopback


TeacherDep = Annotated[bool, Depends(is_teacher)]
Watcher = Depends(require_role)
Control = Depends(require_control)
