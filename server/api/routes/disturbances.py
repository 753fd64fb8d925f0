"""Disturbances: a kick, a plant step or ramp, sensor noise, applied to a session's lanes now (issue 13)."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import Control, SessionDep, Watcher
from ..errors import declared
from ..models import DisturbCreate, EventPublic

router = APIRouter(prefix="/api/sessions", tags=["disturbances"], dependencies=[Watcher])


@router.post("/{sid}/disturb", dependencies=[Control], responses=declared(404, 409))
async def disturb(body: DisturbCreate, session: SessionDep) -> EventPublic:
    """Apply a disturbance before the current step to the given lanes (default: all); the run records it."""
    event = await session.call("disturb", disturbance=body.disturbance, lanes=body.lanes)
    return EventPublic(**event)
