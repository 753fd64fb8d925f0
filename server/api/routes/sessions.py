"""Sessions: create, list, inspect, delete, change a parameter, transport, view, breaks, export."""

from __future__ import annotations

import re
from datetime import UTC, datetime
from urllib.parse import quote

from fastapi import APIRouter, Response

from ..deps import Control, ManagerDep, SessionDep, SettingsDep, Watcher
from ..errors import declared
from ..models import (
    BreaksPatch,
    BreaksPublic,
    EventPublic,
    ParamPatch,
    SessionCreate,
    SessionPublic,
    TransportCommand,
    ViewPatch,
    ViewPublic,
    WatchLink,
)

router = APIRouter(prefix="/api/sessions", tags=["sessions"], dependencies=[Watcher])


@router.post("", status_code=201, dependencies=[Control], responses=declared(404, 409, 503))
async def create_session(body: SessionCreate, manager: ManagerDep) -> SessionPublic:
    """Start a session from a preset (default) or a full config."""
    config = manager.config_from(body.preset, body.config)
    session = await manager.create(config)
    return SessionPublic(**session.public())


@router.get("", dependencies=[Control])
def list_sessions(manager: ManagerDep) -> list[SessionPublic]:
    """Every live session."""
    return [SessionPublic(**s.public()) for s in manager.sessions.values()]


@router.get("/{sid}", responses=declared(404))
def get_session(session: SessionDep) -> SessionPublic:
    """One session."""
    return SessionPublic(**session.public())


@router.get("/{sid}/watch-link", dependencies=[Control], responses=declared(404))
def watch_link(session: SessionDep, settings: SettingsDep) -> WatchLink:
    """The session's watch link, for the teacher to hand out (watchers may look, export, not change)."""
    if not settings.watch_token:
        return WatchLink(path=f"/s/{session.id}", watch_only=False)
    return WatchLink(path=f"/s/{session.id}?token={quote(settings.watch_token, safe='')}", watch_only=True)


@router.delete("/{sid}", status_code=204, dependencies=[Control], responses=declared(404))
async def delete_session(sid: str, session: SessionDep, manager: ManagerDep) -> Response:
    """Stop a session, its worker and its viser server."""
    await manager.delete(sid)
    return Response(status_code=204)


@router.patch("/{sid}/params", dependencies=[Control], responses=declared(404, 409))
async def patch_param(body: ParamPatch, session: SessionDep) -> EventPublic:
    """Change one parameter (live: at the next chunk boundary; resetting: restarts the run)."""
    event = await session.call("set", scope=body.scope, lane=body.lane, path=body.path, value=body.value)
    return EventPublic(**event)


@router.post("/{sid}/transport", dependencies=[Control], responses=declared(404, 409))
async def transport(body: TransportCommand, session: SessionDep) -> SessionPublic:
    """Play, pause, step, reset, speed, run to end, seek."""
    await session.call(
        "transport", command=body.command, n=body.n, speed=body.speed, t=body.t, drop_later=body.drop_later
    )
    return SessionPublic(**session.public())


@router.post("/{sid}/view", dependencies=[Control], responses=declared(404))
async def view(body: ViewPatch, session: SessionDep) -> ViewPublic:
    """Scene display options: error magnification, trail length, camera view, robot look, layers."""
    return ViewPublic(**await session.call("view", **body.model_dump()))


@router.post("/{sid}/breaks", dependencies=[Control], responses=declared(404))
async def breaks(body: BreaksPatch, session: SessionDep) -> BreaksPublic:
    """Break on event: pause the run right after a rule birth, a divergence or a re-plan (a viewing aid)."""
    return BreaksPublic(**await session.call("breaks", **body.model_dump()))


def export_name(preset: str | None, sid: str, ext: str, now: datetime | None = None) -> str:
    """A download's file name: preset, UTC time of the export, session id prefix.

    Parameters
    ----------
    preset, sid, ext
        The session's preset (None: ``custom``), its id and the file type.
    now
        The time stamped (default: now, UTC).

    Returns
    -------
    str
        E.g. ``fig8_figure_eight-2026-12-15T0930-sPdRCF8S.json``; the preset is reduced to ``[A-Za-z0-9_-]``
        (at most 40 characters) so that the header stays one plain quoted token whatever the config said.
    """
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", preset or "")[:40].strip("_") or "custom"
    stamp = (now or datetime.now(UTC)).strftime("%Y-%m-%dT%H%M")
    return f"{stem}-{stamp}-{re.sub(r'[^A-Za-z0-9_-]', '', sid)[:8]}.{ext}"


def _attachment(session: SessionDep, ext: str) -> dict[str, str]:
    return {"Content-Disposition": f'attachment; filename="{export_name(session.sim.config.preset, session.id, ext)}"'}


@router.get("/{sid}/export.json", responses=declared(404))
async def export_json(session: SessionDep, manager: ManagerDep) -> Response:
    """The run record (design.md §3) as a download (one export at a time on the server: others wait)."""
    from omr_core.runs import dumps

    async with manager.exporting:
        text = await manager.write_export(dumps, await session.call("export"))  # a second of CPU for a large record
    return Response(text, media_type="application/json", headers=_attachment(session, "json"))


MCAP_TYPE = "application/octet-stream"  # MCAP has no registered media type


@router.get(
    "/{sid}/export.mcap",
    response_class=Response,
    responses={
        200: {
            "description": "The run as MCAP (omr_core.mcapfile).",
            "content": {MCAP_TYPE: {"schema": {"type": "string", "format": "binary"}}},
        },
        **declared(404, 409),
    },
)
async def export_mcap(session: SessionDep, manager: ManagerDep) -> Response:
    """The run as MCAP, for Foxglove or PlotJuggler: poses, re-plans, every signal, the config, events, digest."""
    from omr_core.mcapfile import mcap_bytes

    with manager.export_slot():  # one at a time: the largest run takes ~11 s of one core
        async with manager.exporting:
            data = await manager.write_export(mcap_bytes, await session.call("export"))
    return Response(data, media_type=MCAP_TYPE, headers=_attachment(session, "mcap"))


@router.get("/{sid}/export.csv", responses=declared(404))
async def export_csv(session: SessionDep, manager: ManagerDep) -> Response:
    """The retained samples as CSV (one export at a time on the server: others wait)."""
    async with manager.exporting:
        text = await session.call("export_csv")
    return Response(text, media_type="text/csv", headers=_attachment(session, "csv"))
