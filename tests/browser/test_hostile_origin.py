"""Hostile pages in Chromium: a cross-site page on another loopback port, and a DNS-rebinding page.

The cross-site page is served by a second HTTP server on 127.0.0.1 (another port, hence another origin)
and posts ``text/plain`` (and type-less) bodies with ``mode: "no-cors"``, the requests a browser sends
without a CORS preflight. The rebinding page runs in a Chromium whose resolver maps ``evil.example`` to
127.0.0.1, so its same-origin requests reach the dashboard with ``Host: evil.example:PORT``, as after a
DNS rebind.
"""

from __future__ import annotations

import http.server
import json
import threading
import urllib.request
from urllib.error import HTTPError

import pytest

from .chromium import CHROMIUM, CHROMIUM_ARGS
from .conftest import free_port, get_json

pytestmark = pytest.mark.browser
ATTACK = "<!doctype html><title>attacker</title><p>nothing to see</p>"


def post_json(url: str, body: dict) -> dict:
    req = urllib.request.Request(  # noqa: S310 (local test server)
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}, method="POST"
    )
    with urllib.request.urlopen(req, timeout=30) as r:  # noqa: S310
        return json.loads(r.read())


def sessions(base: str) -> set[str]:
    return {s["id"] for s in get_json(f"{base}/api/sessions")}


@pytest.fixture
def attacker():
    """An HTTP server on another loopback port serving a harmless-looking page: its origin."""

    class Page(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 (http.server API)
            body = ATTACK.encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", free_port()), Page)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.fixture
def run_record(live_server) -> str:
    """The text of a short exported run (what an attacker would post to the import)."""
    sid = post_json(f"{live_server}/api/sessions", {"preset": "fig8_figure_eight"})["id"]
    post_json(f"{live_server}/api/sessions/{sid}/transport", {"command": "step", "n": 50})
    with urllib.request.urlopen(f"{live_server}/api/sessions/{sid}/export.json", timeout=30) as r:  # noqa: S310
        text = r.read().decode()
    urllib.request.urlopen(  # noqa: S310
        urllib.request.Request(f"{live_server}/api/sessions/{sid}", method="DELETE"), timeout=30
    ).close()
    return text


def test_cross_site_simple_posts_create_nothing(page, live_server, attacker, run_record):
    """no-cors POSTs with text/plain or no type, to create and to import, from another origin: no session."""
    page.goto(attacker + "/")
    before = sessions(live_server)
    settled = page.evaluate(
        """async ([base, record]) => {
            const send = (path, body, headers) =>
                fetch(base + path, { method: "POST", mode: "no-cors", body, headers }).then(() => "sent", String);
            return Promise.all([
                send("/api/sessions", "{}", { "Content-Type": "text/plain" }),
                send("/api/runs/import", record, { "Content-Type": "text/plain" }),
                send("/api/runs/import", new Blob([record]), {}),
                send("/api/sessions", new Blob(["{}"]), {}),
            ]);
        }""",
        [live_server, run_record],
    )
    assert settled == ["sent"] * 4  # the browser did send them (an opaque answer is still an answer)
    assert sessions(live_server) == before


@pytest.fixture
def rebinding_browser(browser):
    """A second Chromium whose resolver maps evil.example to 127.0.0.1 (a rebound name).

    Chromium's own Local Network Access block (a public page may not call loopback) is turned off: Firefox
    and Safari have none, and a user can grant it; the server must not rely on it.
    """
    b = browser.browser_type.launch(
        executable_path=CHROMIUM,
        headless=True,
        args=[
            *CHROMIUM_ARGS,
            "--host-resolver-rules=MAP evil.example 127.0.0.1",
            "--disable-features=LocalNetworkAccessChecks,BlockInsecurePrivateNetworkRequests,"
            "PrivateNetworkAccessSendPreflights",
        ],
    )
    yield b
    b.close()


def test_rebound_name_is_refused(rebinding_browser, live_server):
    """A page on evil.example:PORT (same origin as the rebound dashboard) gets 421 on REST and no websocket."""
    port = live_server.rsplit(":", 1)[1]
    evil = f"http://evil.example:{port}"
    sid = post_json(f"{live_server}/api/sessions", {"preset": "fig8_figure_eight"})["id"]
    before = sessions(live_server)
    ctx = rebinding_browser.new_context()
    try:
        pg = ctx.new_page()
        # the attacker's own page, as served before the rebind; everything after goes to 127.0.0.1
        pg.route(f"{evil}/", lambda route: route.fulfill(body=ATTACK, content_type="text/html"))
        pg.goto(f"{evil}/")
        result = pg.evaluate(
            """async (sid) => {
                const r = await fetch("/api/sessions", {
                    method: "POST", headers: { "Content-Type": "application/json" }, body: "{}" });
                const ws = await new Promise((resolve) => {
                    const w = new WebSocket(`ws://${location.host}/ws/${sid}`);
                    w.onopen = () => { w.close(); resolve("open"); };
                    w.onerror = () => resolve("refused");
                });
                return { status: r.status, body: await r.json(), ws };
            }""",
            sid,
        )
    finally:
        ctx.close()
    assert result["status"] == 421 and result["body"]["code"] == "host_not_allowed", result
    assert f"evil.example:{port}" in result["body"]["message"]
    assert result["ws"] == "refused"
    assert sessions(live_server) == before
    with pytest.raises(HTTPError) as exc:  # the same probe without a browser
        urllib.request.urlopen(  # noqa: S310
            urllib.request.Request(f"{live_server}/api/health", headers={"Host": "evil.example"}), timeout=10
        )
    exc.value.close()
    assert exc.value.code == 421
    urllib.request.urlopen(  # noqa: S310
        urllib.request.Request(f"{live_server}/api/sessions/{sid}", method="DELETE"), timeout=30
    ).close()
