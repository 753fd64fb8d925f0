"""The page: ``/`` and ``/s/{sid}`` serve ``web/index.html`` (no-cache); the rest is mounted statically.

``/docs`` is Swagger UI for the REST API, served from the npm package ``swagger-ui-dist`` next to uPlot,
so the API reference works offline like the rest of the dashboard.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse

from ..deps import SettingsDep
from ..errors import ApiError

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


@router.get("/docs")
def api_docs() -> HTMLResponse:
    """Swagger UI on this origin (no request leaves the machine: no CDN, no validator badge)."""
    return get_swagger_ui_html(
        openapi_url="/openapi.json",
        title="omr-tuner dashboard: REST API",
        swagger_js_url="/vendor/swagger-ui/swagger-ui-bundle.js",
        swagger_css_url="/vendor/swagger-ui/swagger-ui.css",
        swagger_favicon_url="data:,",
        swagger_ui_parameters={"validatorUrl": None},
    )
