"""The page's last small defects of issue 23, in Debian's Chromium: Play on a page without a session, the 3D
scene's corner in a plan close-up, the layout at 1366×768 with four long lane names, and every metrics row at
1366×768."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS, recorded_page, wait_dashboard
from .test_dashboard import call
from .test_lecture import run_until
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
    plays and switches the camera view logs none. (The real viewer's console: test_viewer_console.py.)"""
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


def test_the_metrics_card_says_how_many_rows_are_below_the_fold(browser, live_server):
    """At 125 % zoom (1093×614 CSS px) the metrics card holds fewer rows than Fig. 8's table has: a line under the
    table says how many are below, its button scrolls to them, and presenter mode shows the whole table (no line
    then)."""
    ctx, page = recorded_page(browser, live_server, 1093, 614, device_scale_factor=1.25)
    try:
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
    finally:
        ctx.close()


# Every metrics row's box, the table's scroll box, the page's height, whether the table scrolls sideways, and the
# plot boxes' heights (XY and the error charts).
METRICS_BOXES = """() => { const el = document.getElementById('metrics'); const box = (e) => e.getBoundingClientRect();
  const h = (q) => [...document.querySelectorAll(q)].map((e) => Math.round(box(e).height));
  return { rows: [...el.querySelectorAll('tbody tr')].map((r) => [r.dataset.row || r.className, box(r).top,
             box(r).bottom, box(r).left, box(r).right]),
           scroller: [box(el).top, box(el).bottom, box(el).left, box(el).right], height: innerHeight,
           sideways: el.scrollWidth > el.clientWidth, more: !document.getElementById('metrics-more').hidden,
           xy: h('#xy-card .u-over'), errors: h('#chart-errors .u-over') }; }"""


@pytest.mark.parametrize("preset", ["fig8_figure_eight", "fig15_line_preview"])
def test_every_metrics_row_shows_at_1366(browser, live_server, preset):
    """At 1366×768 every row of the metrics table (Fig. 15's preview race has 14, with the errors to Pd) lies inside
    the viewport and the table's box, unscrolled and not scrolling sideways, with no "rows below" line; the XY plot
    stays at least 120 px high and the error plots 140 px (artifacts/metrics-1366-*.png)."""
    ctx, pg = recorded_page(browser, live_server, 1366, 768)
    try:
        pg.route(
            "**/viewer/**", lambda route: route.fulfill(status=200, content_type="text/html", body="<!doctype html>")
        )
        pg.goto(f"{live_server}/?preset={preset}")
        wait_dashboard(pg)
        run_until(pg, 2)  # every cell holds a number (the widest the table gets)
        pg.wait_for_selector("#metrics tbody tr.status-row")
        got = pg.evaluate(METRICS_BOXES)
        ARTIFACTS.mkdir(exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / f"metrics-1366-{preset}.png"))
        top, bottom, left, right = got["scroller"]
        outside = [r for r in got["rows"] if r[1] < top - 1 or r[2] > min(bottom, got["height"]) + 1]
        assert outside == [], (outside, got["scroller"])
        assert all(left - 1 <= r[3] and r[4] <= right + 1 for r in got["rows"]), got
        assert not got["sideways"] and not got["more"], got
        assert got["xy"] and min(got["xy"]) >= 120 and min(got["errors"]) >= 140, got
        assert pg.omr_log.console_errors == []
    finally:
        ctx.close()
