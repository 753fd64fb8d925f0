"""Security headers on every kind of response: CSP (one policy per part), nosniff, Referrer-Policy."""

from __future__ import annotations

import re

from server.api.security import PAGE_CSP, docs_csp, inline_scripts, sha256_source, viewer_csp, viser_app_script
from server.scene.viser_proxy import ACTIVE_POINTERDOWN, QUIET_CLOCK, viewer_html
from tests.server.util import new_session


def directives(csp: str) -> dict[str, list[str]]:
    """A policy as {directive: sources}."""
    out = {}
    for part in csp.split(";"):
        name, *sources = part.split()
        out[name] = sources
    return out


def test_every_response_carries_the_headers(live, http):
    """Page, static files, API answers (2xx and 4xx), viewer, docs and schema all carry the three headers."""
    sid = new_session(http, horizon=1.0)["id"]
    paths = {
        "/": PAGE_CSP,
        f"/s/{sid}": PAGE_CSP,
        "/js/main.js": PAGE_CSP,
        "/vendor/uplot/uPlot.esm.js": PAGE_CSP,
        "/api/health": PAGE_CSP,
        f"/api/sessions/{sid}": PAGE_CSP,
        "/api/sessions/nope": PAGE_CSP,  # 404
        "/no/such/file": PAGE_CSP,
        "/openapi.json": PAGE_CSP,
        f"/viewer/{sid}/": viewer_csp(),
        "/docs": docs_csp(),
    }
    for path, csp in paths.items():
        r = http.get(path)
        assert r.headers["content-security-policy"] == csp, path
        assert r.headers["x-content-type-options"] == "nosniff", path
        assert r.headers["referrer-policy"] == "no-referrer", path
    r = http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 0, "path": "k1", "value": 5000})
    assert r.status_code == 422 and r.headers["x-content-type-options"] == "nosniff"
    http.delete(f"/api/sessions/{sid}")


def test_page_policy_forbids_inline_script_and_framing():
    """The page's policy: own origin only, no inline script or eval, no plugins, framed only by itself."""
    d = directives(PAGE_CSP)
    assert d["default-src"] == ["'self'"] and d["script-src"] == ["'self'"]
    assert d["object-src"] == ["'none'"] and d["frame-ancestors"] == ["'self'"] and d["base-uri"] == ["'none'"]
    assert not any("unsafe" in s for s in sum(d.values(), []))


def test_viewer_policy_pins_visers_scripts():
    """The viewer allows exactly its two shims (pointerdown, THREE.Clock), viser's loader and the app it inserts (by
    hash), never 'unsafe-inline' script."""
    html = viewer_html().decode()
    [(_, shim), (_, quiet), (attrs, loader)] = inline_scripts(html)
    assert f"<script>{shim}</script>" == ACTIVE_POINTERDOWN and f"<script>{quiet}</script>" == QUIET_CLOCK
    app = viser_app_script(attrs)
    assert app and "viser" in app.lower() and len(app) > 100_000  # the decoded client, not noise
    d = directives(viewer_csp())
    pinned = {sha256_source(shim), sha256_source(quiet), sha256_source(loader), sha256_source(app)}
    assert pinned == set(d["script-src"][:4])
    assert "'unsafe-inline'" not in d["script-src"]
    assert d["connect-src"] == ["'self'", "data:", "blob:"]  # its websocket stays on this origin
    assert d["object-src"] == ["'none'"] and d["frame-ancestors"] == ["'self'"]


def test_docs_policy_pins_swagger_start_script(http):
    """/docs: the one inline start-up script of Swagger UI is pinned by its hash."""
    body = http.get("/docs").text
    hashes = [sha256_source(t) for _, t in inline_scripts(body)]
    assert hashes and all(h in directives(docs_csp())["script-src"] for h in hashes)
    assert not re.search(r"<script[^>]+src=\"https?://", body)  # nothing from a CDN


def test_a_500_carries_the_headers_and_the_error_shape(live, http, monkeypatch):
    """An unhandled exception in a route (forced here) answers 500 ``internal`` with the three headers too."""
    from server.api.routes import presets

    class Broken(dict):
        def values(self):
            raise RuntimeError("forced for the test")

    monkeypatch.setattr(presets, "PRESETS", Broken())
    r = http.get("/api/presets")
    assert r.status_code == 500 and r.json()["code"] == "internal" and "forced" in r.json()["message"]
    assert r.headers["content-security-policy"] == PAGE_CSP
    assert r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["referrer-policy"] == "no-referrer"
