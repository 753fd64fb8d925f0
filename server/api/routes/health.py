"""Health: ``ready`` once the kernels are compiled."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from ..deps import ManagerDep, SettingsDep

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health")
def health(request: Request, manager: ManagerDep, settings: SettingsDep) -> dict[str, Any]:
    """Whether the server is ready, and its limits.

    The version is the app's, read once when it was made: reading the package's metadata parses its METADATA
    file, some milliseconds a call, and HAProxy asks every worker of a lab every second (docs/deploy.md §3).
    """
    ready = manager.ready.is_set()
    return {
        "status": "ready" if ready else "starting",
        "version": request.app.version,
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
