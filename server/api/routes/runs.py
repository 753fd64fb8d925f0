"""Runs: import a run record (replayed, every section compared) and the run library (save, list, load, delete)."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request, Response

from ..deps import Control, ManagerDep, SettingsDep
from ..errors import ApiError, declared
from ..models import ImportResult, RunSave, RunSummary, SessionPublic

router = APIRouter(prefix="/api/runs", tags=["runs"])


async def read_limited(request: Request, limit: int) -> bytearray:
    """The request body, refusing more than ``limit`` bytes (413): the declared length first, then as it streams."""
    declared = request.headers.get("content-length")
    if declared is not None:
        if not declared.isdigit():
            raise ApiError("invalid_message", f"Content-Length {declared!r} is not a number", "content-length")
        if int(declared) > limit:
            raise ApiError("too_large", f"the upload has {declared} bytes", "body", {"max_bytes": limit})
    body = bytearray()
    async for chunk in request.stream():
        if len(body) + len(chunk) > limit:
            raise ApiError("too_large", f"the upload exceeds {limit} bytes", "body", {"max_bytes": limit})
        body += chunk
    return body


def _result(session, replay) -> ImportResult:
    return ImportResult(session=SessionPublic(**session.public()), replay=replay)


@router.post(
    "/import",
    status_code=201,
    dependencies=[Control],
    responses=declared(409, 503),
    openapi_extra={"requestBody": {"required": True, "content": {"application/json": {"schema": {"type": "object"}}}}},
)
async def import_run(request: Request, manager: ManagerDep, settings: SettingsDep) -> ImportResult:
    """Import a run record: check it and every limit, replay it, compare every section, open a session."""
    with manager.import_slot():  # the body goes straight to import_run, which frees it once parsed
        return _result(
            *await manager.import_run(await read_limited(request, settings.max_upload_bytes), request.is_disconnected)
        )


@router.get("", dependencies=[Control])
def list_runs(manager: ManagerDep) -> list[RunSummary]:
    """Saved runs, newest first."""
    return [RunSummary(**s) for s in manager.library.list()]


@router.post("", status_code=201, dependencies=[Control], responses=declared(404, 507))
async def save_run(body: RunSave, manager: ManagerDep) -> RunSummary:
    """Save a session's current run in the library."""
    record = await manager.get(body.session).call("export")
    # serialising a large record takes seconds: not on the event loop
    return RunSummary(**await asyncio.to_thread(manager.library.save, record, body.name))


@router.get("/{run_id}", dependencies=[Control], responses=declared(404))
def get_run(run_id: str, manager: ManagerDep) -> Response:
    """A saved run record."""
    return Response(manager.library.read(run_id), media_type="application/json")


@router.post("/{run_id}/load", status_code=201, dependencies=[Control], responses=declared(404, 409, 413, 422, 503))
async def load_run(run_id: str, request: Request, manager: ManagerDep) -> ImportResult:
    """Open a saved run as a session (replayed, every section compared)."""
    with manager.import_slot():
        return _result(*await manager.import_run(manager.library.read(run_id), request.is_disconnected))


@router.delete("/{run_id}", status_code=204, dependencies=[Control], responses=declared(404))
def delete_run(run_id: str, manager: ManagerDep) -> Response:
    """Delete a saved run."""
    manager.library.delete(run_id)
    return Response(status_code=204)
