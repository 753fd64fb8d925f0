"""Issue 23's page items in Debian's Chromium against a live server: a watcher's controls, the session limit,
the transport keys, and the term a diverged lane blames."""

from __future__ import annotations

from pathlib import Path

import pytest

from .conftest import (
    ARTIFACTS,
    CONTROL_TOKEN,
    WAIT_FLOOR_MS,
    WATCH_TOKEN,
    get_json,
    recorded_page,
    shown_plots,
    sid_of,
    start_server,
    stop_server,
    wait_dashboard,
)
from .test_dashboard import call, open_with
from .test_lecture import run_until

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
UNEXPLAINED = """(reason) => [...document.querySelectorAll(
    '#sidebar .tabpane:not([hidden]) :is(input, select, textarea, button)')]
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
        every = "[...document.querySelectorAll('#params input, #params select')].every((c) => c.disabled)"
        assert watcher.evaluate(every)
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


CHART_VIEWS = [(tab, None) for tab in ("errors", "rules", "forces", "torques", "membership", "margin")] + [
    ("explain", view) for view in ("lyapunov", "phase", "preview", "alg1")
]


def show(pg, tab: str, view: str | None) -> None:
    """Show a chart tab (and an Explain view) and wait until the page has decided whether it folds."""
    pg.click(f"#charts-card [data-tab='{tab}']")
    if view:
        pg.click(f".explain-views [data-view='{view}']")
    pg.wait_for_function("() => document.body.dataset.foldSettled === '1'", timeout=WAIT_FLOOR_MS)


@pytest.mark.parametrize("size", [(1366, 768, 1), (1093, 614, 1.25)], ids=["1366", "125%"])
def test_every_chart_is_readable_or_folds_into_presenter_mode(browser, live_server, size):
    """Every chart tab (and every Explain view) draws each plot at least 120 px high, or says on the chart that it
    is too small and offers presenter mode, where it is drawn at least 120 px high (at 125 % zoom the e_x plots
    were 28×75 px, the Lyapunov plot 326×5; at 1366 the top Lyapunov plot 519×6)."""
    w, h, dpr = size
    ctx, pg = recorded_page(browser, live_server, w, h, device_scale_factor=dpr)
    try:
        pg.goto(live_server + "/?preset=fig15_line_preview")  # a plan: the Preview steps view has one to draw
        wait_dashboard(pg)
        run_until(pg, 2)
        seen = {}
        for tab, view in CHART_VIEWS:
            show(pg, tab, view)
            plots = shown_plots(pg)
            seen[view or tab] = plots
            if plots == "folded":
                assert pg.locator("#chart-fold").is_visible()
                assert "too small to read" in pg.inner_text("#chart-fold").lower()
            else:
                assert plots and all(ph >= 120 for _, ph in plots), (view or tab, plots)
        ARTIFACTS.mkdir(exist_ok=True)
        show(pg, "errors", None)
        pg.screenshot(path=str(ARTIFACTS / f"class-ready-charts-{w}.png"))
        folded = [(tab, view) for tab, view in CHART_VIEWS if seen[view or tab] == "folded"]
        if folded:
            show(pg, *folded[0])
            pg.click("#chart-fold button")  # into presenter mode: every chart unfolds, readable
            pg.wait_for_function("() => document.body.classList.contains('presenter')")
            for tab, view in CHART_VIEWS:
                show(pg, tab, view)
                plots = shown_plots(pg)
                assert plots != "folded" and all(ph >= 120 for _, ph in plots), (view or tab, plots)
            show(pg, "errors", None)
            pg.screenshot(path=str(ARTIFACTS / f"class-ready-charts-presenter-{w}.png"))
        assert pg.omr_log.console_errors == []
    finally:
        ctx.close()


def test_esc_clears_a_measurement_before_it_leaves_presenter_mode(dashboard):
    """One Esc, one thing: the first clears the measurement between two clicks, the second leaves presenter mode."""
    run_until(dashboard, 1)
    dashboard.click("#btn-presenter")
    dashboard.wait_for_function("() => document.body.classList.contains('presenter')")
    dashboard.wait_for_function("() => document.body.dataset.folded !== '1'")
    box = dashboard.locator("#chart-errors .u-over").first.bounding_box()
    y = box["y"] + box["height"] / 2
    dashboard.mouse.click(box["x"] + box["width"] * 0.2, y)
    dashboard.mouse.click(box["x"] + box["width"] * 0.7, y)
    measured = "() => !!document.querySelector('#chart-errors .uplot').dataset.measure"
    dashboard.wait_for_function(measured)
    dashboard.keyboard.press("Escape")
    dashboard.wait_for_function(f"() => !({measured[6:]})")
    assert dashboard.evaluate("document.body.classList.contains('presenter')")
    dashboard.keyboard.press("Escape")
    dashboard.wait_for_function("() => !document.body.classList.contains('presenter')")


AXE = Path(__file__).resolve().parents[2] / "web" / "node_modules" / "axe-core" / "axe.min.js"
# The critical and serious violations axe-core finds on the page as shown: [rule, impact, first targets].
AXE_RUN = """() => axe.run(document, { resultTypes: ['violations'] }).then((r) => r.violations
  .filter((v) => v.impact === 'critical' || v.impact === 'serious')
  .map((v) => [v.id, v.impact, v.nodes.slice(0, 3).map((n) => n.target.join(' '))]))"""


def test_axe_finds_no_critical_or_serious_violation(dashboard):
    """axe-core 4.14.1 (web/node_modules, from npm) on the home page and on every side-panel tab: no critical and
    no serious violation (there were tablist children, #D55E00 text at 3.86:1, an unfocusable scrolling metrics
    area, and on Tune unlabelled inputs and unnamed selects)."""
    assert AXE.exists(), "axe-core is missing: run `npm ci` in web/"
    dashboard.evaluate(AXE.read_text())  # evaluated by the driver: the page's CSP does not apply
    assert dashboard.evaluate("axe.version") == "4.14.1"
    dashboard.wait_for_selector("#tune-start", state="attached")
    found = {}
    for tab in ("params", "lanes", "disturb", "runs", "tune", "log", "lessons"):
        dashboard.click(f"#sidebar [data-tab='{tab}']")
        found[tab] = dashboard.evaluate(AXE_RUN)
    assert found == {tab: [] for tab in found}, found


def test_lanes_tab_shows_no_null_and_takes_forty_emoji(dashboard, live_server):
    """A healthy lane's row has no literal "null"; a lane name of 40 emoji (the schema's 40 characters) is kept
    whole (the field's maxLength counted UTF-16 units and cut it at 39)."""
    dashboard.click("#sidebar [data-tab='lanes']")
    dashboard.wait_for_selector("#lanes .lane-row")
    assert "null" not in dashboard.inner_text("#lanes")
    box = dashboard.locator("#lanes .lane-row[data-lane='1'] input[type=text]")
    box.fill("🤖" * 41)
    assert len(box.input_value()) == 40
    box.press("Enter")
    dashboard.wait_for_function(
        "() => [...document.querySelector(\"#lanes .lane-row[data-lane='1'] input\").value].length === 40"
        " && document.activeElement.tagName !== 'INPUT'"
    )
    name = ""
    for _ in range(100):  # the rename is a REST call: wait on the server's state
        name = call(live_server, "GET", f"/api/sessions/{sid_of(dashboard)}")["lanes"][1]["name"]
        if name == "🤖" * 40:
            break
        dashboard.wait_for_timeout(100)
    assert name == "🤖" * 40


def test_the_snapshot_lane_stays_chosen(dashboard):
    """Saving a snapshot of lane 1 keeps lane 1 chosen (it went back to lane 0, so a SOFNN-SMC snapshot was
    applied to SMC)."""
    dashboard.click("#sidebar [data-tab='runs']")
    dashboard.select_option("#snap-lane", "1")
    dashboard.fill("#snap-name", "mine")
    dashboard.click("#snap-save")
    dashboard.wait_for_selector("#snap-list .snap-item")
    assert dashboard.input_value("#snap-lane") == "1"


def test_a_viewer_that_fails_to_load_says_so_once(page, live_server):
    """With the viewer's page refused, the scene says it could not be loaded and the page logs no error (it threw
    a requestAnimationFrame error every 3 s)."""
    page.route("**/viewer/**", lambda route: route.abort())
    page.goto(live_server + "/")
    wait_dashboard(page)
    page.wait_for_function("() => document.getElementById('scene-msg').textContent.includes('could not be loaded')")
    page.wait_for_timeout(7000)  # an absence: two of the render-scale probe's 3 s rounds
    assert page.omr_log.console_errors == []


def test_the_3d_scene_is_dark_in_the_dark_theme(browser, live_server):
    """In the system's dark theme the viewer is asked for viser's dark mode: the scene is dark, not white."""
    import io

    from PIL import Image, ImageStat

    ctx, pg = recorded_page(browser, live_server, color_scheme="dark")
    try:
        pg.goto(live_server + "/")
        wait_dashboard(pg)
        pg.wait_for_function(
            """() => { const w = document.getElementById('scene').contentWindow;
              return w && w.__viserMutable && Object.keys(w.__viserMutable.nodeRefFromName || {}).length > 3; }""",
            timeout=90_000,
        )
        assert "darkMode" in pg.get_attribute("#scene", "src")
        pg.wait_for_timeout(1000)  # a frame drawn in the scheme (the viewer renders on demand)
        shot = Image.open(io.BytesIO(pg.locator("#scene").screenshot())).convert("L")
        ARTIFACTS.mkdir(exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / "class-ready-dark-1366.png"))
        assert ImageStat.Stat(shot).median[0] < 100, ImageStat.Stat(shot).median
    finally:
        ctx.close()


def test_a_heatmap_click_asks_before_its_reset(dashboard):
    """With a run in progress, a click on a Tune point (which adds a lane and restarts at t = 0) asks first, by the
    page's reset rule: cancelled, nothing changes; confirmed, the lane is added."""
    from .test_tune_view import _axis, _open_tab, _wait_done

    _open_tab(dashboard)
    dashboard.select_option("#tune-lane", "1")
    _axis(dashboard, 0, "lane.k1", 2, 6, 2, False)
    _axis(dashboard, 1, "lane.H", 20, 40, 1, False)
    dashboard.click("#tune-start")
    assert _wait_done(dashboard).startswith("complete: 2/2")
    run_until(dashboard, 0.3)
    box = dashboard.locator("#tune-plot").bounding_box()
    # the cells span x ∈ [58, width − 158] (the colour bar is right of them), y ∈ [12, height − 40]
    point = (box["x"] + 58 + (box["width"] - 158) * 3 / 4, box["y"] + 12 + (box["height"] - 52) / 2)  # k1 = 6
    dashboard.mouse.click(*point)
    dashboard.wait_for_selector("dialog[open]")
    assert dashboard.inner_text("#confirm-text").startswith("Add point")
    dashboard.click("dialog button[value=cancel]")
    dashboard.wait_for_selector("dialog[open]", state="detached")
    assert dashboard.locator("#stability .margin-row").count() == 2  # no lane added
    dashboard.mouse.click(*point)
    dashboard.wait_for_selector("dialog[open]")
    dashboard.click("#confirm-ok")
    three = "() => document.querySelectorAll('#stability .margin-row').length === 3"
    dashboard.wait_for_function(three, timeout=30_000)
