"""Loading a preset replaces the session: the 3D viewer lets go of the old one before the page deletes it.

The race (issue 18, item 4): the viewer iframe kept /viewer/{old}/ (or was still about to load it, from a show
queued for the old session) while the old session was deleted, so its requests answered 404 and logged console
errors. Here the new session's socket is held back by a Playwright route, so the page sits between "old session
deleted" and "new session's hello" for as long as the test wants: a deterministic stand-in for a busy machine.
"""

from __future__ import annotations

import re
import urllib.error

import pytest

from .conftest import VIEWER_SHOWS, get_json, sid_of, wait_dashboard

DASHBOARD_SOCKET = re.compile(r"^ws://[^/]+/ws/")  # the session socket, not the viewer's /viser-ws/


def viewer_shows(pg, sid: str) -> None:
    """Wait until the scene iframe has loaded session ``sid``'s viewer."""
    pg.wait_for_function(VIEWER_SHOWS, arg=sid)


def session_gone(base: str, sid: str) -> bool:
    try:
        get_json(f"{base}/api/sessions/{sid}")
    except urllib.error.HTTPError as e:
        return e.code == 404
    return False


@pytest.mark.parametrize("loading", [False, True], ids=["viewer-loaded", "viewer-loading"])
def test_the_viewer_lets_go_of_a_replaced_session(page, live_server, loading):
    """While the new session is on its way the iframe no longer shows the deleted one, nothing asks for
    /viewer/{old}/ or /viser-ws/{old} after its DELETE, nothing answers 404 and the console stays clean; with the
    old viewer loaded, or still loading (its requests held until the old session is gone)."""
    order: list[tuple[str, str]] = []  # (method, url) of every request and socket, in the order the page made them
    page.on("request", lambda r: order.append((r.method, r.url)))
    page.on("websocket", lambda ws: order.append(("WS", ws.url)))
    missing: list[str] = []
    page.on("response", lambda r: missing.append(r.url) if r.status == 404 else None)
    hold = {"sid": None, "viewer": loading}  # the new session socket's messages (all but sid's), the viewer's, wait
    held_messages, held_viewer = [], []

    def route_socket(ws):
        server = ws.connect_to_server()

        def from_server(message):
            if hold["sid"] is not None and hold["sid"] not in ws.url:
                held_messages.append((ws, message))
            else:
                ws.send(message)

        server.on_message(from_server)

    def route_viewer(route):
        if hold["viewer"]:
            held_viewer.append(route)
        else:
            route.continue_()

    page.route_web_socket(DASHBOARD_SOCKET, route_socket)
    page.route(re.compile(r"/viewer/"), route_viewer)
    page.goto(live_server + "/")
    wait_dashboard(page)
    old = sid_of(page)
    if loading:
        page.wait_for_function("(sid) => document.getElementById('scene').src.includes(`/viewer/${sid}/`)", arg=old)
    else:
        viewer_shows(page, old)

    other = next(p["name"] for p in get_json(f"{live_server}/api/presets") if p["name"] != "fig8_figure_eight")
    hold["sid"] = old
    page.select_option("#preset", other)
    page.wait_for_function("(old) => !location.pathname.includes(old)", arg=old)
    while not session_gone(live_server, old):  # the page drops the untouched old session
        page.wait_for_timeout(100)
    new = sid_of(page)
    assert get_json(f"{live_server}/api/sessions/{new}")["preset"] == other
    shown = page.evaluate("() => [document.getElementById('scene').dataset.sid, document.getElementById('scene').src]")
    assert shown[0] != old and old not in shown[1], shown

    hold["viewer"] = False
    for route in held_viewer:  # the old viewer's requests go on now that its session is gone
        try:
            route.continue_()
        except Exception:  # noqa: BLE001 (the browser dropped it when the iframe left: what the fix does)
            pass
    while held_messages:  # the new session's hello and what followed, in order
        ws, message = held_messages.pop(0)
        ws.send(message)
    hold["sid"] = None
    wait_dashboard(page)
    viewer_shows(page, new)

    deleted = next(i for i, (m, u) in enumerate(order) if m == "DELETE" and u.endswith(f"/api/sessions/{old}"))
    late = [u for _, u in order[deleted:] if f"/viewer/{old}" in u or f"/viser-ws/{old}" in u]
    assert late == []
    assert [u for u in missing if "/viewer/" in u or "/viser-ws/" in u] == []
    assert page.omr_log.console_errors == []
