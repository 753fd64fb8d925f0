"""On a ``--token`` server every route needs the token, except the few the page needs to load and say what is
wrong (docs/protocol.md §2): the walk goes over ``app.routes``, so a route added later cannot forget it."""

from __future__ import annotations

import re

import pytest
from fastapi.routing import iter_route_contexts
from starlette.routing import Mount
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tests.server.conftest import make_server
from tests.server.util import new_session
from tests.server.viser_wire import PROTOCOL

CONTROL, WATCH = "s3cret", "look-only"
# open to everyone (docs/protocol.md §2): the page, its static files and what it needs before it has a role
PUBLIC = {
    "/",
    "/s/{sid}",
    "/s/{sid}/",
    "/docs",
    "/openapi.json",
    "/api/health",
    "/api/schema",
    "/api/presets",
    "/api/presets/{name}",
    "/viewer/{sid}",  # viser's bundled page, no session data; its socket needs the token
    "/viewer/{sid}/",
}


@pytest.fixture(scope="module")
def token_live(tmp_path_factory):
    srv = make_server(tmp_path_factory, token=CONTROL, watch_token=WATCH)
    yield srv
    srv.stop()


def _routes(app) -> list[tuple[str, list[str]]]:
    """(path, methods) of every route of the app ([] for a websocket route; mounts are the static files)."""
    return [
        (rc.path, sorted(rc.methods or [])) for rc in iter_route_contexts(app.routes) if not isinstance(rc.route, Mount)
    ]


def _fill(path: str, sid: str) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: sid if m.group(1) == "sid" else "0", path)


def test_every_route_but_the_public_ones_needs_the_token(token_live):
    """Without a token: every HTTP route outside PUBLIC answers 401, every websocket closes with 4401; the
    public ones answer without one (so the list cannot grow a route that needs no token by mistake)."""
    with token_live.client(headers={"Authorization": f"Bearer {CONTROL}"}) as http:
        sid = new_session(http, horizon=30.0)["id"]  # a real session: a route without the check would answer it
    routes = _routes(token_live.app)
    assert len(routes) > 40 and {p for p, _ in routes} >= PUBLIC
    open_, walked = [], 0
    with token_live.client() as anon:
        for path, methods in routes:
            url = _fill(path, sid)
            if not methods:  # a websocket route
                proto = [PROTOCOL] if path.startswith("/viser-ws") else None
                with (
                    connect(f"{token_live.ws_base}{url}", subprotocols=proto) as ws,
                    pytest.raises(ConnectionClosed) as c,
                ):
                    ws.recv(timeout=10)
                walked += 1
                if c.value.rcvd.code != 4401:
                    open_.append((path, "ws", c.value.rcvd.code))
                continue
            for method in methods:
                if method == "HEAD":
                    continue
                body = {"json": {}} if method in ("POST", "PATCH", "PUT") else {}
                status = anon.request(method, url, **body).status_code
                walked += 1
                if (status == 401) == (path in PUBLIC):
                    open_.append((path, method, status))
    assert walked > 40
    assert not open_, open_
    with token_live.client(headers={"Authorization": f"Bearer {CONTROL}"}) as http:
        assert http.get(f"/api/sessions/{sid}/dynamics").status_code == 200
        http.delete(f"/api/sessions/{sid}")
