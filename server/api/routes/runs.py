"""Runs: import a run record (replayed, digest compared) and the run library (save, list, load, delete)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from ...errors import ApiError, declared
from ...models import ImportResult, RunSave, RunSummary, SessionPublic
from ..deps import Control, ManagerDep, SettingsDep

router = APIRouter(prefix="/api/runs", tags=["runs"])


async def read_limited(request: Request, limit: int) -> bytes:
    """The request body, refusing more than ``limit`` bytes (413) before reading it all."""
    declared = request.headers.get("content-length")
    if declared is not None and declared.isdigit() and int(declared) > limit:
        raise ApiError("too_large", f"the upload has {declared} bytes", "body", {"max_bytes": limit})
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ApiError("too_large", f"the upload exceeds {limit} bytes", "body", {"max_bytes": limit})
        chunks.append(chunk)
    return b"".join(chunks)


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
    """Import a run record: validate, replay, compare digests, open a session that replays it."""
    raw = await read_limited(request, settings.max_upload_bytes)
    return _result(*await manager.import_run(raw))


@router.get("", dependencies=[Control])
def list_runs(manager: ManagerDep) -> list[RunSummary]:
    """Saved runs, newest first."""
    return [RunSummary(**s) for s in manager.library.list()]


@router.post("", status_code=201, dependencies=[Control], responses=declared(404))
async def save_run(body: RunSave, manager: ManagerDep) -> RunSummary:
    """Save a session's current run in the library."""
    record = await manager.get(body.session).call("export")
    return RunSummary(**manager.library.save(record, body.name))


@router.get("/{run_id}", dependencies=[Control], responses=declared(404))
def get_run(run_id: str, manager: ManagerDep) -> Response:
    """A saved run record."""
    return Response(manager.library.read(run_id), media_type="application/json")


@router.post("/{run_id}/load", status_code=201, dependencies=[Control], responses=declared(404, 409, 503))
async def load_run(run_id: str, manager: ManagerDep) -> ImportResult:
    """Open a saved run as a session (replayed, digest compared)."""
    return _result(*await manager.import_run(manager.library.read(run_id)))


@router.delete("/{run_id}", status_code=204, dependencies=[Control], responses=declared(404))
def delete_run(run_id: str, manager: ManagerDep) -> Response:
    """Delete a saved run."""
    manager.library.delete(run_id)
    return Response(status_code=204)
