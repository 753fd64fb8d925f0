"""Dependencies: settings, the session manager, ``SessionDep`` (owns the 404) and roles.

Host and Origin are checked for every request by :class:`server.boundary.Boundary`.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends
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
