"""Health: ``ready`` once the kernels are compiled."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from ..deps import ManagerDep, SettingsDep

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(manager: ManagerDep, settings: SettingsDep) -> dict[str, Any]:
    """Whether the server is ready, and its limits."""
    from importlib import metadata

    try:
        version = metadata.version("omr-tuner")
    except metadata.PackageNotFoundError:
        version = "unknown"
    ready = manager.ready.is_set()
    return {
        "status": "ready" if ready else "starting",
        "version": version,
        "kernels_warm": ready,
        "warmup": manager.warmup.status(),
        "sessions": len(manager.sessions),
        "limits": {
            "max_sessions": settings.max_sessions,
            "max_lanes": settings.max_lanes,
            "max_horizon": settings.max_horizon,
            "max_upload_bytes": settings.max_upload_bytes,
        },
    }
