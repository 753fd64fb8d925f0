"""The page: ``/`` and ``/s/{sid}`` serve ``web/index.html`` (no-cache); the rest is mounted statically."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import FileResponse, RedirectResponse

from ...errors import ApiError
from ..deps import SettingsDep

router = APIRouter(tags=["pages"], include_in_schema=False)
NO_CACHE = {"Cache-Control": "no-cache"}


def _index(settings) -> FileResponse:
    path = settings.web_dir / "index.html"
    if not path.is_file():
        raise ApiError("not_found", f"the page is not built: {path} is missing", None)
    return FileResponse(path, media_type="text/html", headers=NO_CACHE)


@router.get("/")
def index(settings: SettingsDep) -> FileResponse:
    """The dashboard page."""
    return _index(settings)


@router.get("/s/{sid}")
def session_page(sid: str, settings: SettingsDep) -> FileResponse:
    """The same page for a shared or reloaded session URL."""
    return _index(settings)


@router.get("/s/{sid}/")
def session_page_slash(sid: str) -> RedirectResponse:
    """Normalise a trailing slash."""
    return RedirectResponse(f"/s/{sid}")
