"""The configuration schema with its annotations (the page builds its controls from it)."""

from __future__ import annotations

from functools import cache
from typing import Any

from fastapi import APIRouter

from omr_core.config import config_schema
from omr_core.metrics import CATALOGUE
from omr_core.params import SCHEMA_VERSION

router = APIRouter(prefix="/api", tags=["schema"])


@cache
def _payload() -> dict[str, Any]:
    schema = config_schema()
    params = schema.get("x-parameters", [])
    by = {
        (s, live): [p["path"] for p in params if p["scope"] == s and p["live"] == live]
        for s in ("scenario", "lane")
        for live in (True, False)
    }
    return {
        "version": SCHEMA_VERSION,
        "schema": schema,
        "live": {"scenario": by["scenario", True], "lane": by["lane", True]},
        "resetting": {"scenario": by["scenario", False], "lane": by["lane", False]},
        "metrics": [m.wire() for m in CATALOGUE],
    }


@router.get("/schema")
def get_schema() -> dict[str, Any]:
    """JSON schema of RunConfig with x-group, x-scope, x-live, x-unit, x-scale and ``x-parameters``; the metrics."""
    return _payload()
