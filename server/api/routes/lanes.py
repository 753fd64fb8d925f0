"""Lanes of a session: add or clone (reset), rename / recolour / hide (no reset), remove (reset)."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import Control, SessionDep
from ..errors import declared
from ..models import EventPublic, LaneCreate, LanePatch, SessionPublic

router = APIRouter(prefix="/api/sessions/{sid}/lanes", tags=["lanes"], dependencies=[Control])


@router.post("", status_code=201, responses=declared(404, 409))
async def add_lane(body: LaneCreate, session: SessionDep) -> SessionPublic:
    """Add a lane from a (partial) lane config, or clone one; resets the session."""
    config = body.config.model_dump() if body.config is not None else None
    if body.config is not None:
        config = {k: v for k, v in config.items() if k in body.config.model_fields_set}
    return SessionPublic(**await session.call("lane_add", config=config, clone=body.clone, name=body.name))


@router.patch("/{j}", responses=declared(404, 409))
async def patch_lane(j: int, body: LanePatch, session: SessionDep) -> SessionPublic:
    """Rename, recolour or hide a lane (no reset)."""
    return SessionPublic(
        **await session.call("lane_patch", lane=j, name=body.name, colour=body.colour, hidden=body.hidden)
    )


@router.delete("/{j}", responses=declared(404, 409))
async def remove_lane(j: int, session: SessionDep) -> SessionPublic:
    """Remove a lane; resets the session."""
    return SessionPublic(**await session.call("lane_remove", lane=j))


@router.post("/{j}/restart", responses=declared(404, 409))
async def restart_lane(j: int, session: SessionDep) -> EventPublic:
    """Restart one lane at the current step from its start state (no reset; recorded as an event)."""
    return EventPublic(**await session.call("restart_lane", lane=j))
