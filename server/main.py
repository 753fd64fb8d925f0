"""The dashboard server: ``create_app(settings)`` and the ``omr-dashboard`` command."""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib import metadata
from pathlib import Path
from urllib.parse import quote

from fastapi import FastAPI

from .api import static, ws
from .api.boundary import Boundary, allowed_hosts
from .api.errors import declare_errors, install_handlers
from .api.routes import disturbances, health, lanes, lessons, pages, presets, runs, schema, sessions, tune
from .api.security import SecurityHeaders
from .api.tune import TuneJobs
from .config import Settings, get_settings
from .scene import viser_proxy
from .sessions.manager import SessionManager
from .workers import MAX_NODE_WITH_WORKERS, Lab, haproxy_binary


class App(FastAPI):
    """The FastAPI app with :class:`SecurityHeaders` outside Starlette's error middleware.

    Starlette answers an unhandled exception (500) from its outermost middleware, outside every middleware
    added with ``add_middleware``; wrapping the whole stack gives that answer the headers too.
    """

    def build_middleware_stack(self):  # noqa: ANN201, D102 - Starlette's ASGI app type
        return SecurityHeaders(super().build_middleware_stack())


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the FastAPI app: REST, websockets, the viewer proxy and the page.

    Parameters
    ----------
    settings : Settings, optional
        Defaults to :func:`server.config.get_settings`.

    Returns
    -------
    FastAPI
        The application; its lifespan owns the session manager.
    """
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.tune = TuneJobs(settings)
        manager = SessionManager(settings, on_delete=app.state.tune.cancel_of)  # a session's jobs end with it
        app.state.manager = manager
        await manager.start()
        try:
            yield
        finally:
            await asyncio.get_running_loop().run_in_executor(None, app.state.tune.shutdown)
            await manager.shutdown()

    app = App(
        title="omr-tuner dashboard",
        version=metadata.version("omr-tuner"),
        lifespan=lifespan,
        docs_url=None,  # served by pages.api_docs from the local swagger-ui-dist package
        redoc_url=None,
        description="Live sessions of the SOFNN-SMC + preview tracker; see docs/protocol.md.",
    )
    app.state.settings = settings
    install_handlers(app)
    for module in (health, presets, schema, sessions, disturbances, lanes, runs, tune, lessons):
        app.include_router(module.router)
    app.include_router(ws.router)
    app.include_router(viser_proxy.router)
    app.include_router(pages.router)
    web = Path(settings.web_dir)
    index = web / "index.html"
    page_html = [index.read_text("utf-8") if index.is_file() else "", bytes(pages.api_docs().body).decode()]
    for path, files in static.mounts(web, page_html):  # only the files the page and /docs load
        app.mount(path, files, name=path.rsplit("/", 1)[-1] or "web")
    app.add_middleware(
        Boundary,
        allowed=allowed_hosts(settings.host, settings.allowed_hosts),
        max_body=settings.max_message_bytes,
        streamed=[app.url_path_for("import_run"), app.url_path_for("open_result")],  # bounded by their routes
    )
    declare_errors(app)
    return app


def start_banner(settings: Settings) -> str:
    """What ``omr-dashboard`` prints at start: the link to open and, with a token, both roles' links."""
    base = f"http://{settings.host}:{settings.port}"
    if not settings.token:
        return f"omr-dashboard: {base}/  (Ctrl-C to stop; no --token: everyone controls)"
    token, watch = quote(settings.token, safe=""), quote(settings.watch_token or "", safe="")
    return (
        f"omr-dashboard: control link {base}/?token={token}  (Ctrl-C to stop)\n"
        f"  watch token {watch}: watchers open {base}/s/SESSION?token={watch}; the page's "
        "'watch link' button copies it for the current session"
    )


def main(argv: list[str] | None = None) -> None:
    """Run the dashboard (``omr-dashboard [--host H] [--port P] [--token T] [--data-dir D] [--workers N] ...``)."""
    import uvicorn

    parser = argparse.ArgumentParser(prog="omr-dashboard", description="Mecanum SOFNN-SMC tuning dashboard.")
    parser.add_argument("--host", default=None, help="interface to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=None, help="port (default 8000)")
    parser.add_argument("--token", default=None, help="control token; without it everyone controls")
    parser.add_argument(
        "--watch-token", default=None, help="watch token (with --token; drawn at random when not given)"
    )
    parser.add_argument("--data-dir", default=None, help="run library directory (default ./data)")
    parser.add_argument(
        "--node",
        default=None,
        metavar="TAG",
        help="tag in front of this server's session ids (TAG.), 1-12 of a-z 0-9, for a reverse proxy that routes "
        "sessions by id to their host (docs/deploy.md)",
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="session worker processes behind HAProxy (default: one per core; 1: one process, as for tests and "
        "notebooks; docs/deploy.md)",
    )
    parser.add_argument(
        "--no-scene",
        action="store_true",
        help="no 3D scene: no viser server per session, the page shows its charts only (a lab of 30 on two cores "
        "meets its latency bars then; docs/deploy.md)",
    )
    parser.add_argument(
        "--allowed-host",
        action="append",
        default=None,
        metavar="NAME",
        help="a host name clients use besides localhost, 127.0.0.1, [::1] and --host (repeatable; e.g. the "
        "machine's LAN address when serving a classroom with --host 0.0.0.0)",
    )
    args = parser.parse_args(argv)
    given = {
        "host": args.host,
        "port": args.port,
        "token": args.token,
        "watch_token": args.watch_token,
        "data_dir": args.data_dir,
        "node": args.node,
        "workers": args.workers,
        "allowed_hosts": args.allowed_host,
        "scene": False if args.no_scene else None,
    }
    overrides = {k: v for k, v in given.items() if v is not None}
    settings = Settings(**overrides)
    workers = settings.workers or len(os.sched_getaffinity(0))
    binary = haproxy_binary() if workers > 1 else None
    if workers > 1 and binary is None:
        if settings.workers:
            parser.error(f"--workers {workers} needs HAProxy in front (apt-get install haproxy)")
        print("omr-dashboard: one process (HAProxy is not installed: apt-get install haproxy for a worker per core)")
    if binary is not None:
        if settings.node and len(settings.node) > MAX_NODE_WITH_WORKERS:
            parser.error(f"--node with --workers takes at most {MAX_NODE_WITH_WORKERS} characters (+ wK per worker)")
        print(start_banner(settings), flush=True)
        print(f"  {workers} session worker processes behind HAProxy (docs/deploy.md)", flush=True)
        Lab(settings, workers, binary).run()
        return
    # Session workers and the event loop share the GIL. Python's 5 ms default measured best on a busy
    # two-vCPU machine (0.5 ms: more forced switches, higher p99 frame gaps); OMR_SWITCH_INTERVAL tunes it.
    sys.setswitchinterval(settings.switch_interval)
    app = create_app(settings)
    print(start_banner(settings), flush=True)
    hosts = ", ".join(sorted(allowed_hosts(settings.host, settings.allowed_hosts)))
    print(f"  answers to Host: {hosts} (more with --allowed-host)", flush=True)
    uvicorn.run(
        app,
        host=settings.host,
        port=settings.port,
        ws="websockets-sansio",
        log_level="warning",
        ws_per_message_deflate=False,
        ws_max_size=settings.max_message_bytes,
        timeout_graceful_shutdown=5,
    )


if __name__ == "__main__":
    main()
