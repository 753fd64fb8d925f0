"""Issue 10: one slider drag is one change on the page (and every value that acted stays in the run); a diverged
lane says to restart or reset, and restarts on its own. Debian's Chromium through Playwright, 1366×768."""

from __future__ import annotations

import re

import pytest

from .conftest import ARTIFACTS, sid_of, wait_async
from .test_dashboard import call
from .test_lecture import PAUSE_JS, STOPPED_JS, patch

pytestmark = pytest.mark.browser

CELL = ".cell[data-path='k1'][data-lane='1']"
# The server has the value the box shows, and has stepped on since (so that value acted: a slow worker would
# otherwise apply several values at one step, which the run rightly keeps as one event).
SERVER_HAS_BOX = """async ([sid, sel, after]) => {
  const box = document.querySelector(sel + ' input[type=text]').value;
  const s = await (await fetch('/api/sessions/' + sid)).json();
  return String(s.config.lanes[1].k1) === box && s.step > after ? s.step : false;
}"""
MARKERS = "() => [...document.querySelectorAll('#chart-errors .uplot')].map((e) => e.dataset.markers)"


def k1_events(base: str, sid: str) -> list[dict]:
    events = call(base, "GET", f"/api/sessions/{sid}/export.json")["events"]
    return [e for e in events if (e["scope"], e["path"]) == ("1", "k1")]


def test_one_drag_while_running_is_one_change(dashboard, live_server):
    """Mouse down on a k1 slider, several moves (each value applied while the robot runs), up: the run keeps
    every value that acted (drag events, the last one without the flag), the log shows one entry old → final
    and counts it once, and the error charts draw one marker."""
    pg, sid = dashboard, sid_of(dashboard)
    pg.click("#sidebar [data-tab='log']")
    pg.click("#sidebar [data-tab='params']")
    pg.click("#btn-play")
    pg.wait_for_function("() => Number(document.body.dataset.t || 0) > 0.3", timeout=30_000)
    box = pg.locator(f"{CELL} input[type=range]").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    pg.mouse.move(x, y)
    pg.mouse.down()
    value = pg.input_value(f"{CELL} input[type=text]")
    assert value == "3"  # a press does not jump the value
    step = 0
    for k in range(1, 5):
        pg.mouse.move(x + 8 * k, y, steps=2)
        pg.wait_for_function(f"() => document.querySelector(\"{CELL} input[type=text]\").value !== '{value}'")
        value = pg.input_value(f"{CELL} input[type=text]")
        step = wait_async(pg, SERVER_HAS_BOX, [sid, CELL, step], timeout=30_000)
    pg.mouse.up()
    final = pg.input_value(f"{CELL} input[type=text]")
    wait_async(
        pg,
        "async (sid) => { const r = await (await fetch(`/api/sessions/${sid}/export.json`)).json();"
        " const k1 = r.events.filter((e) => e.scope === '1' && e.path === 'k1');"
        " return k1.length && !k1.at(-1).drag; }",
        sid,
        timeout=30_000,
    )
    events = k1_events(live_server, sid)
    assert len(events) >= 3 and len({e["step"] for e in events}) == len(events), events  # each acted: each kept
    assert [e.get("drag", False) for e in events] == [True] * (len(events) - 1) + [False]
    assert events[0]["old"] == 3 and str(events[-1]["new"]) == final
    pg.click("#sidebar [data-tab='log']")
    lines = [li for li in pg.locator("#log li").all_inner_texts() if " k1 " in li]
    assert len(lines) == 1 and re.search(rf"SOFNN-SMC: k1 3 → {re.escape(final)}$", lines[0]), lines
    assert int(pg.inner_text("#log-count")) == pg.locator("#log li").count()  # the count: one per entry
    pg.wait_for_function(f"() => {MARKERS}().every((m) => m === 'k1')", timeout=30_000)
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / "drag-one-change.png"))
    assert pg.omr_log.console_errors == []


def test_a_diverged_lane_restarts_on_its_own(dashboard, live_server):
    """A diverged lane's advice says to restart it or reset; "restart lane" brings it back at the current time
    while the other lane goes on (no reset); the log and the charts show the restart."""
    pg, sid = dashboard, sid_of(dashboard)
    patch(live_server, sid, 1, "H", 150.0)
    pg.click("#btn-play")
    status = pg.locator("#metrics .lane-status.bad")
    status.wait_for(timeout=60_000)
    assert "restart the lane" in pg.locator(".toast.error").first.inner_text()
    pg.click("#sidebar [data-tab='lanes']")
    assert pg.locator(".lane-row[data-lane='1'] .restart-lane").is_visible()
    assert pg.locator(".lane-row[data-lane='0'] .restart-lane").count() == 0
    patch(live_server, sid, 1, "H", 20.0)  # lowering H alone does not bring it back
    assert call(live_server, "GET", f"/api/sessions/{sid}")["lanes"][1]["status"] == "diverged"
    pg.evaluate(PAUSE_JS)
    pg.wait_for_function(STOPPED_JS, timeout=90_000)
    before = call(live_server, "GET", f"/api/sessions/{sid}")
    status.locator("button.restart-lane").click()
    pg.wait_for_function("() => !document.querySelector('#metrics .lane-status.bad')", timeout=30_000)
    now = call(live_server, "GET", f"/api/sessions/{sid}")
    assert now["step"] == before["step"] > 0  # no reset: the run goes on from where it is
    assert [lane["status"] for lane in now["lanes"]] == ["paused", "paused"]
    assert pg.locator("#lanes-status").is_hidden()
    pg.click("#btn-play")
    pg.wait_for_function(f"() => Number(document.body.dataset.t) > {before['t'] + 0.2}", timeout=60_000)
    assert call(live_server, "GET", f"/api/sessions/{sid}")["lanes"][1]["status"] != "diverged"
    pg.wait_for_function(f"() => {MARKERS}().every((m) => m.split('|').includes('restart'))", timeout=30_000)
    pg.click("#sidebar [data-tab='log']")
    assert "SOFNN-SMC: restarted from its start state" in pg.inner_text("#log")
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / "restart-lane.png"))
    assert pg.omr_log.console_errors == []
