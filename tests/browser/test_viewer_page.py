"""The page's last small defects of issue 23, in Debian's Chromium: Play on a page without a session, the 3D
scene's corner in a plan close-up, and the layout at 1366×768 with four long lane names."""

from __future__ import annotations

import pytest

from .conftest import wait_dashboard
from .test_dashboard import call
from .test_scene_views import READY

pytestmark = pytest.mark.browser

TRANSPORT = ("#btn-play", "#btn-step", "#btn-reset", "#btn-end", "#speed", "#seek")
FULL = {"code": "limit", "field": "sessions", "message": "at most 16 sessions at once", "allowed": {"max": 16}}


def test_play_is_disabled_with_the_reason_on_a_page_without_a_session(page, live_server):
    """The server is full: the page says so at the top, and Play (and the rest of the transport) is disabled with
    the reason on hover and looks it (not the enabled Play's blue); once a session opens, Play is back."""
    full = {"on": True}

    def create(route):
        if full["on"] and route.request.method == "POST":
            return route.fulfill(status=409, json=FULL)
        return route.continue_()

    page.route("**/api/sessions", create)
    page.goto(live_server + "/")
    page.wait_for_selector("#page-msg:not([hidden])")
    assert page.inner_text("#status") == "no session"
    for sel in TRANSPORT:
        assert page.is_disabled(sel), sel
        assert page.get_attribute(sel, "title").startswith("No session"), sel
    background = "(sel) => getComputedStyle(document.querySelector(sel)).backgroundColor"
    assert page.evaluate(background, "#btn-play") == page.evaluate(background, "#btn-step")  # grey like the rest
    full["on"] = False
    page.click("#page-msg-retry")
    wait_dashboard(page)
    page.wait_for_function("() => !document.getElementById('btn-play').disabled")
    assert page.get_attribute("#btn-play", "title").startswith("Play")
    assert page.get_attribute("#btn-step", "title").startswith("Step one sample")
    assert [e for e in page.omr_log.console_errors if "409" not in e] == []


# whether any object of viser's world axes (an axis triad at the origin, near a plan close-up's robots) is drawn
WORLD_AXES = """() => { const m = document.getElementById('scene').contentWindow.__viserMutable;
  const axes = m.nodeRefFromName['/WorldAxes']; if (!axes) return false;
  let top = axes; while (top.parent) top = top.parent; let drawn = false;
  top.traverseVisible((o) => { let q = o; while (q && q !== axes) q = q.parent;
    if (q === axes && (o.isMesh || o.isLine)) drawn = true; });
  return drawn; }"""


def test_the_plan_close_up_shows_no_logo_over_the_robots(page, live_server):
    """Viser's logo link ("About Viser", 2.5 em in the canvas's lower left corner, where a plan close-up puts
    a robot) is not shown in the 3D scene, and no axis triad is drawn (viser's world axes stay hidden)."""
    sid = call(live_server, "POST", "/api/sessions", {"preset": "fig15_line_preview"})["id"]
    try:
        page.goto(f"{live_server}/s/{sid}")
        wait_dashboard(page)
        page.wait_for_function(READY)
        page.select_option("#scene-view", "plan")
        scene = page.frame_locator("#scene")
        scene.locator("canvas").first.wait_for()
        assert scene.locator("a[title='About Viser']").count() == 0
        assert page.evaluate(WORLD_AXES) is False
        assert page.omr_log.console_errors == []
    finally:
        call(live_server, "DELETE", f"/api/sessions/{sid}")


def test_the_pages_own_code_logs_no_warning(page, live_server):
    """The page's own scripts log no console warning: with viser's viewer replaced by an empty page, a page that
    plays and switches the camera view logs none. (With the real viewer, viser's bundle logs three.js's
    "THREE.Clock: This module has been deprecated", from react-three-fiber's store inside viser's client build:
    not the page's to change, and not filtered.)"""
    warnings: list[str] = []
    page.on("console", lambda m: m.type == "warning" and warnings.append(m.text))
    page.route(
        "**/viewer/**",
        lambda route: route.fulfill(status=200, content_type="text/html", body="<!doctype html><title>stub</title>"),
    )
    page.goto(f"{live_server}/?preset=fig15_line_preview")
    wait_dashboard(page)
    page.wait_for_function("() => document.getElementById('scene').contentDocument?.title === 'stub'")
    page.click("#btn-play")
    page.wait_for_function("() => Number(document.body.dataset.t || 0) > 0.5", timeout=60_000)
    page.click("#btn-play")
    page.select_option("#scene-view", "plan")
    assert warnings == []
    assert page.omr_log.console_errors == []


# the metrics table's rows whose lower edge is below its scrolling container's (hidden, wholly or in part)
BELOW = """() => { const el = document.getElementById('metrics'); const b = el.getBoundingClientRect().bottom;
  return [...el.querySelectorAll('tbody tr')].filter((r) => r.getBoundingClientRect().bottom > b + 1).length; }"""


def test_the_metrics_card_says_how_many_rows_are_below_the_fold(page, live_server):
    """At 1366×768 the metrics card holds fewer rows than Fig. 8's table has: a line under the table says how
    many are below, its button scrolls to them, and presenter mode shows the whole table (no line then)."""
    page.route(
        "**/viewer/**", lambda route: route.fulfill(status=200, content_type="text/html", body="<!doctype html>")
    )
    page.goto(f"{live_server}/?preset=fig8_figure_eight")
    wait_dashboard(page)
    page.wait_for_selector("#metrics tbody tr.status-row")
    page.wait_for_function(f"() => ({BELOW})() > 0 && !document.getElementById('metrics-more').hidden")
    n = page.evaluate(BELOW)
    page.wait_for_function(f"() => document.getElementById('metrics-more').textContent.startsWith('{n} more row')")
    page.click("#metrics-more button")
    page.wait_for_function(f"() => ({BELOW})() === 0 && document.getElementById('metrics-more').hidden")
    page.evaluate("() => { document.getElementById('metrics').scrollTop = 0; }")
    page.wait_for_function("() => !document.getElementById('metrics-more').hidden")
    page.click("#btn-presenter")
    page.wait_for_function(f"() => ({BELOW})() === 0 && document.getElementById('metrics-more').hidden")
    assert page.omr_log.console_errors == []
