"""Issue 23's page items in Debian's Chromium against a live server: a watcher's controls, the session limit,
the transport keys, and the term a diverged lane blames."""

from __future__ import annotations

import pytest

from .conftest import (
    ARTIFACTS,
    CONTROL_TOKEN,
    WATCH_TOKEN,
    get_json,
    recorded_page,
    sid_of,
    start_server,
    stop_server,
    wait_dashboard,
)
from .test_dashboard import call, open_with

pytestmark = pytest.mark.browser

WATCH_REASON = "Watch link: only the teacher's control link changes the run."

# Every control of the visible side pane (and the error × slider) a watcher can use: [what, id or text].
USABLE_CONTROLS = """() => {
  const pane = document.querySelector('#sidebar .tabpane:not([hidden])');
  const all = [...pane.querySelectorAll('input, select, textarea, button'), document.getElementById('error-gain')];
  return all.filter((c) => !c.matches(':disabled') && !c.closest('[data-watch-ok]'))
    .map((c) => `${c.tagName} ${c.id || c.textContent.trim() || c.getAttribute('aria-label')}`);
}"""

# The disabled controls of the visible side pane whose title does not start with the reason.
UNEXPLAINED = """(reason) => [...document.querySelectorAll('#sidebar .tabpane:not([hidden]) :is(input, select, textarea, button)')]
  .filter((c) => c.matches(':disabled') && !c.closest('[data-watch-ok]') && !c.title.startsWith(reason))
  .map((c) => `${c.tagName} ${c.id || c.textContent.trim() || c.getAttribute('aria-label')}`)"""


def test_a_watchers_controls_are_disabled_with_the_reason(browser, token_server):
    """On the watch link every parameter input, the error × slider and every control of every side tab that
    changes the run is disabled and says why on hover; Tune → Start cannot be pressed (it threw a TypeError)."""
    sid = call(token_server, "POST", "/api/sessions", {"preset": "fig8_figure_eight"}, token=CONTROL_TOKEN)["id"]
    ctx, watcher = open_with(browser, token_server, f"/s/{sid}?token={WATCH_TOKEN}")
    try:
        wait_dashboard(watcher)
        assert watcher.inner_text("#role") == "watching"
        inputs = watcher.locator("#params input, #params select")
        assert inputs.count() >= 100
        assert watcher.evaluate("[...document.querySelectorAll('#params input, #params select')].every((c) => c.disabled)")
        assert watcher.locator("#error-gain").is_disabled()
        assert watcher.get_attribute("#error-gain", "title").startswith(WATCH_REASON)
        for tab in ("params", "lanes", "disturb", "runs", "tune", "log", "lessons"):
            watcher.click(f"#sidebar [data-tab='{tab}']")
            assert watcher.evaluate(USABLE_CONTROLS) == [], tab
            assert watcher.evaluate(UNEXPLAINED, WATCH_REASON) == [], tab
        watcher.click("#sidebar [data-tab='tune']")
        assert watcher.locator("#tune-start").is_disabled()
        watcher.click("#sidebar [data-tab='runs']")
        assert watcher.locator("#btn-export-json").is_enabled()  # an export changes nothing: it stays usable
        watcher.click("#sidebar [data-tab='lessons']")
        assert watcher.locator("#lesson-next").is_enabled()  # reading the lessons too
        ARTIFACTS.mkdir(exist_ok=True)
        watcher.click("#sidebar [data-tab='params']")
        watcher.screenshot(path=str(ARTIFACTS / "class-ready-watcher-1366.png"))
        assert watcher.omr_log.console_errors == []
    finally:
        ctx.close()


def sessions(base: str) -> list[str]:
    return [s["id"] for s in get_json(f"{base}/api/sessions")]


def test_the_session_limit_says_so_and_a_tab_reuses_its_session(browser, tmp_path):
    """With the server full, a new visitor's page says what happened and what to do at the top (not a hang at
    "connecting…"), and "Try again" joins once a session is free; a tab that opens "/" again keeps its session."""
    proc, base = start_server(tmp_path / "data", tmp_path / "server.log", env={"OMR_MAX_SESSIONS": "2"})
    contexts = []
    try:
        ctx, first = recorded_page(browser, base)
        contexts.append(ctx)
        first.goto(base + "/")
        wait_dashboard(first)
        mine = sid_of(first)
        first.goto(base + "/")  # the brand link, a typed URL: the same tab comes back to its session
        wait_dashboard(first)
        assert sid_of(first) == mine and sessions(base) == [mine]
        other = call(base, "POST", "/api/sessions", {})["id"]  # the server is full now
        ctx, late = recorded_page(browser, base)
        contexts.append(ctx)
        late.goto(base + "/")
        late.wait_for_selector("#page-msg:not([hidden])", timeout=30_000)
        text = late.inner_text("#page-msg-text")
        assert "at most 2 sessions" in text and "Close dashboard tabs" in text, text
        assert late.inner_text("#status") == "no session"
        ARTIFACTS.mkdir(exist_ok=True)
        late.screenshot(path=str(ARTIFACTS / "class-ready-server-full-1366.png"))
        call(base, "DELETE", f"/api/sessions/{other}")
        late.click("#page-msg-retry")
        wait_dashboard(late)
        assert late.locator("#page-msg").is_hidden()
        assert sorted(sessions(base)) == sorted([mine, sid_of(late)])
        # the failed create's 409 is the page's message, not a console error
        assert [e for e in late.omr_log.console_errors if "409" not in e] == []
    finally:
        for c in contexts:
            c.close()
        stop_server(proc)


def test_space_pauses_after_a_lesson_button_was_clicked(dashboard, live_server):
    """Space acts on the transport whatever has focus: after "apply this change" it pauses, and the change is
    not sent a second time (it was re-sent as a no-op and the run went on, 4 times out of 4); → steps."""
    dashboard.click("#sidebar [data-tab='lessons']")
    dashboard.wait_for_selector("#lesson-apply:not([disabled])")
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => document.getElementById('status').textContent.startsWith('running')")
    dashboard.click("#lesson-apply")
    dashboard.wait_for_function("() => document.getElementById('log').textContent.includes('1 → 2')")
    assert dashboard.evaluate("document.activeElement.id") == "lesson-apply"
    dashboard.keyboard.press("Space")
    dashboard.wait_for_function("() => document.getElementById('status').textContent.startsWith('paused')")
    t = float(dashboard.evaluate("document.body.dataset.t"))
    dashboard.keyboard.press("ArrowRight")  # the focus is still on the lesson's button
    dashboard.wait_for_function("(t) => Number(document.body.dataset.t) > t", arg=t, timeout=10_000)
    run = call(live_server, "GET", f"/api/sessions/{sid_of(dashboard)}/export.json")
    sets = [(e["path"], e["new"]) for e in run["events"] if e.get("kind", "set") == "set"]
    assert sets == [("uncertainty.scale", 2.0)], run["events"]


def test_a_diverged_lane_blames_the_servers_term(dashboard, live_server):
    """H = 400 on SOFNN-SMC in the middle of a run (inner ratio 8 over its limit 2): the server's reason blames
    the inner loop's ratio, and so does the lane's one line (it read "dominant: adaptation", the term of the
    margin's last check before the change)."""
    sid = sid_of(dashboard)
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 1.5", timeout=30_000)
    dashboard.click("#btn-play")  # pause: the margin has checked the lane a few times by now
    dashboard.wait_for_function("() => document.getElementById('status').textContent.startsWith('paused')")
    call(live_server, "PATCH", f"/api/sessions/{sid}/params", {"scope": "lane", "lane": 1, "path": "H", "value": 400})
    dashboard.click("#btn-play")
    line = dashboard.locator("#stability .margin-row[data-lane='1'] .diverged-line")
    line.wait_for(state="visible", timeout=60_000)
    reason = call(live_server, "GET", f"/api/sessions/{sid}")["lanes"][1]["reason"]
    assert "the inner-loop ratio" in reason and "lower H or dt" in reason, reason
    assert line.inner_text().endswith("dominant: inner gain"), line.inner_text()
