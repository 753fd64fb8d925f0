"""Presets: one per paper figure, with a "what to watch" text."""

from __future__ import annotations

from fastapi import APIRouter

from omr_core.scenarios import PRESETS

from ..errors import ApiError, declared
from ..models import PresetPublic, PresetSummary

router = APIRouter(prefix="/api/presets", tags=["presets"])


def _summary(p) -> dict:
    return {
        "name": p.name,
        "title": p.title,
        "figure": p.figure,
        "description": p.title,
        "watch": p.what_to_watch,
        "lanes": [lane.name for lane in p.config.lanes],
        "metrics_window": None
        if p.transient is None
        else {"t0": p.transient, "label": f"after the start transient (t ≥ {p.transient:g} s)"},
    }


@router.get("")
def list_presets() -> list[PresetSummary]:
    """Every preset (without its config)."""
    return [PresetSummary(**_summary(p)) for p in PRESETS.values()]


@router.get("/{name}", responses=declared(404))
def get_preset(name: str) -> PresetPublic:
    """One preset with its full configuration."""
    p = PRESETS.get(name)
    if p is None:
        raise ApiError("not_found", f"unknown preset {name!r}", "name", {"choices": list(PRESETS)})
    return PresetPublic(**_summary(p), config=p.config.model_dump(mode="json"))
