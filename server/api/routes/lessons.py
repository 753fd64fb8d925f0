"""Lessons (``lessons/*.json``) and the quantities the page's "explain" charts need."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel, Field

from omr_core.dynamics import inertia_matrix

from ..deps import SessionDep, SettingsDep, Watcher
from ..errors import declared
from ..lessons import LessonsPublic, load_lessons

router = APIRouter(prefix="/api", tags=["teach"], dependencies=[Watcher])


class DynamicsPublic(BaseModel):
    """Nominal M of eq. (4) for the session's robot, and λmin(H) per lane (the band of eq. (27))."""

    M: list[list[float]] = Field(description="Nominal inertia matrix M, 4×4 [kg·m²].")
    lambda_min_H: list[float] = Field(description="Smallest eigenvalue of H = diag(h) per lane [N·m·s/rad].")


@router.get("/lessons")
def get_lessons(settings: SettingsDep) -> LessonsPublic:
    """Every lesson file of the lessons folder, validated; refused files are listed in ``problems``."""
    return load_lessons(settings.lessons_dir)


@router.get("/sessions/{sid}/dynamics", responses=declared(404))
def get_dynamics(session: SessionDep) -> DynamicsPublic:
    """M (eq. (4), from ``omr_core.dynamics``) and λmin(H) of every lane of the session."""
    config = session.sim.config
    r = config.scenario.robot
    M = inertia_matrix(r.R, r.lx, r.ly, r.m, r.Iz, r.Iw)
    return DynamicsPublic(M=M.tolist(), lambda_min_H=[float(min(lane.H)) for lane in config.lanes])
