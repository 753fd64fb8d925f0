"""Teach views in Debian's Chromium: explain charts, preview steps, lessons, undo/redo, snapshots, share
links, chart export, the one-click report (and its replay), compare; screenshots at two sizes."""

from __future__ import annotations

import base64
import json
import re
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from server.config import REPO_ROOT

from .conftest import ARTIFACTS, get_json, shown_plots, sid_of, wait_async, wait_dashboard

pytestmark = pytest.mark.browser
CHARTS = "import('/js/ui/uplot-tracked.js').then(m => m.chartsIn(document.getElementById('{id}')))"
SMALL_TEXT = """() => [...document.querySelectorAll(
    '#lessons *, #share *, #history-bar *, .explain-views, #preview-text *')]
  .filter(e => e.offsetParent !== null && [...e.childNodes].some(n => n.nodeType === 3 && n.textContent.trim()))
  .map(e => [e.tagName, e.textContent.slice(0, 30), parseFloat(getComputedStyle(e).fontSize)])
  .filter(x => x[2] < 14)"""


XY_OVERLAY = """c => Object.fromEntries(c[0].series.map((s, i) => [s, i])
  .filter(([s]) => String(s.label).startsWith('me: ')).map(([s, i]) => {
    const [xs, ys] = c[0].data[i];
    const {x, y} = c[0].scales;
    const inside = [...xs].filter((v, k) => v >= x.min && v <= x.max && ys[k] >= y.min && ys[k] <= y.max).length;
    return [s.label, {show: s.show !== false, x: [...xs].map(v => Number.isFinite(v) ? v : null),
                      y: [...ys].map(v => Number.isFinite(v) ? v : null), inside}];
  }))"""


def charts(page, el: str, then: str):
    """Evaluate `then` (a JS arrow taking the uPlot list) on the live charts inside #el."""
    return page.evaluate(CHARTS.format(id=el) + f".then({then})")


def wait_charts(page, el: str, cond: str) -> None:
    wait_async(page, "() => " + CHARTS.format(id=el) + f".then({cond})", timeout=15_000)


def send_json(page, method: str, url: str, body) -> None:
    """A same-origin JSON request from the page."""
    opts = {"method": method, "headers": {"Content-Type": "application/json"}, "body": json.dumps(body)}
    page.evaluate("([u, o]) => fetch(u, o).then(r => r.status)", [url, opts])


def session(page, live_server) -> dict:
    return get_json(f"{live_server}/api/sessions/{sid_of(page)}")


def open_finished(page, live_server, preset: str) -> str:
    """Open a preset, run it to the end, return the session id."""
    page.goto(f"{live_server}/?preset={preset}")
    wait_dashboard(page)
    page.wait_for_function("() => document.getElementById('status').textContent.includes('ready')", timeout=30_000)
    page.click("#btn-end")
    page.wait_for_function("() => document.getElementById('status').textContent.includes('finished')", timeout=180_000)
    return sid_of(page)


def show_explain(page, view: str) -> None:
    page.click("[data-tabs='charts'] [data-tab='explain']")
    page.click(f".explain-views [data-view='{view}']")


def unfold(page) -> bool:
    """Where the chart shown folds (its plots under 120 px, e.g. Preview steps at 1366x768), its plots and step
    text are hidden under the fold's message: take its offer, presenter mode, to read them (True if it did).
    The fold is read once the page has decided it (``shown_plots``), not a fixed number of frames on: it
    measures twice, and a chart lays out a few frames after it is shown (CI of stop 27 read it too early)."""
    if shown_plots(page) != "folded":
        return False
    page.click("#chart-fold button")
    page.wait_for_function("() => document.body.classList.contains('presenter')")
    assert shown_plots(page) != "folded", "presenter mode still folds the chart"
    return True


def wait_config(page, sid: str, js_test: str) -> None:
    wait_async(page, f"() => fetch('/api/sessions/{sid}').then(r => r.json()).then(s => {js_test})", timeout=40_000)


def set_k1(page, lane: int, value: str) -> None:
    box = page.locator(f".cell[data-path='k1'][data-lane='{lane}'] input[type=text]")
    box.fill(value)
    box.press("Enter")


def test_explain_charts_match_the_run(page, live_server):
    """Eq. (22): the Lyapunov chart's ½ sᵀMs equals ½ sᵀMs of the exported samples (M from the server);
    eq. (27): the band is |F − F̂|/min(h); the phase portrait holds s_i and a finite ṡ_i."""
    sid = open_finished(page, live_server, "fig15_line_preview")
    show_explain(page, "lyapunov")
    wait_charts(page, "chart-lyap", "c => c.length === 2 && c[0].data[0].length > 100")
    got = charts(page, "chart-lyap", "c => [c[0].data[0], c[0].data[1], c[1].data[1], c[1].data[2]].map(a => a.at(-1))")
    t, V, s_norm, band = got
    run = get_json(f"{live_server}/api/sessions/{sid}/export.json", 30)
    dyn = get_json(f"{live_server}/api/sessions/{sid}/dynamics")
    k = int(np.argmin(np.abs(np.array(run["samples"]["t"]) - t)))
    col = lambda n: np.array([run["samples"][f"L0.{n}{i}"][k] for i in range(1, 5)])  # noqa: E731
    s = col("s")
    M = np.array(dyn["M"])
    assert V == pytest.approx(0.5 * s @ M @ s, rel=1e-4)
    assert s_norm == pytest.approx(np.linalg.norm(s), rel=1e-5)
    h = min(run["config"]["lanes"][0]["H"])
    assert band == pytest.approx(np.linalg.norm(col("F") - col("F_hat")) / h, rel=1e-4)
    show_explain(page, "phase")
    wait_charts(page, "chart-phase", "c => c.length === 1 && c[0].data[1][1].filter(Number.isFinite).length > 100")
    assert page.omr_log.console_errors == []


def test_preview_steps_show_the_plan(page, live_server):
    """Figs. 15-16: the four steps in the order of eqs. (17)-(21), each with the plan message's numbers."""
    sid = open_finished(page, live_server, "fig15_line_preview")
    plan = get_json(f"{live_server}/api/sessions/{sid}/export.json", 30)["lanes"][0]["plans"][0]
    show_explain(page, "preview")
    unfold(page)
    page.wait_for_selector("#preview-text h3")
    titles, texts = [], []
    for _ in range(4):
        titles.append(page.inner_text("#preview-text h3"))
        texts.append(page.inner_text("#preview-text"))
        if page.is_enabled("#pv-next"):
            page.click("#pv-next")
    assert titles == ["1. Mapping point", "2. Entry point", "3. Virtual point", "4. Bezier curve"]
    assert f"t_map = {plan['t_map']:.3f} s" in texts[0]
    assert f"d_map = |P0 − Pd(t_map)| = {plan['d_map']:.3f} m" in texts[0]
    assert f"t_ety = {plan['t_ety']:.3f} s" in texts[1]
    assert f"P_vir = ({plan['p_vir'][0]:.3f}, {plan['p_vir'][1]:.3f}) m" in texts[2]
    assert page.inner_text("#pv-count") == "4 / 4" and not page.is_enabled("#pv-next")
    curve = charts(page, "chart-preview", "c => [c[0].data[6][0][0], c[0].data[6][1].at(-1)]")
    assert curve == pytest.approx([plan["p0"][0], plan["p_ety"][1]])
    assert page.omr_log.console_errors == []


def test_lessons_panel_loads_preset_and_applies_change(dashboard, live_server):
    """Lessons from lessons/*.json: previous/next, load the preset, apply the change through `set`."""
    files = sorted((REPO_ROOT / "lessons").glob("*.json"))
    dashboard.click("#sidebar [data-tab='lessons']")
    dashboard.wait_for_selector("#lesson-body h3")
    assert dashboard.locator("#lesson-pick option").count() == len(files)
    dashboard.select_option("#lesson-pick", "0")
    first = json.loads(files[0].read_text())
    assert dashboard.inner_text("#lesson-body h3") == first["title"]
    dashboard.click("#lesson-next")
    assert dashboard.inner_text("#lesson-body h3") == json.loads(files[1].read_text())["title"]
    dashboard.click("#lesson-prev")
    before = sid_of(dashboard)
    dashboard.click("#lesson-load")
    if dashboard.locator("#confirm[open]").count():
        dashboard.click("#confirm-ok")
    dashboard.wait_for_function(
        f"() => document.getElementById('preset').value === '{first['preset']}'", timeout=20_000
    )
    # a new session of the preset (the default preset is already shown: 'apply' waits for the new one)
    dashboard.wait_for_function(f"() => !location.pathname.includes('/s/{before}')", timeout=30_000)
    dashboard.wait_for_selector("#lesson-apply:enabled", timeout=20_000)
    dashboard.click("#lesson-apply")
    c = first["change"]
    wait_config(dashboard, sid_of(dashboard), f"s.config.scenario.{c['path']} === {json.dumps(c['value'])}")
    assert dashboard.omr_log.console_errors == []


def test_undo_redo_and_snapshots(dashboard, live_server):
    """Ctrl+Z sends the old value back, Ctrl+Shift+Z the new one, and the buttons do the same; a snapshot
    of a lane brings its parameters back."""
    sid = sid_of(dashboard)
    set_k1(dashboard, 0, "4.5")
    wait_config(dashboard, sid, "s.config.lanes[0].k1 === 4.5")
    dashboard.wait_for_selector("#btn-undo:enabled")
    dashboard.click("#metrics-card h2")  # focus out of the text box: its own undo stays native
    dashboard.keyboard.press("Control+z")
    wait_config(dashboard, sid, "s.config.lanes[0].k1 === 3")
    dashboard.keyboard.press("Control+Shift+z")
    wait_config(dashboard, sid, "s.config.lanes[0].k1 === 4.5")
    dashboard.click("#sidebar [data-tab='runs']")
    dashboard.select_option("#snap-lane", "0")
    dashboard.fill("#snap-name", "fast k1")
    dashboard.click("#snap-save")
    dashboard.wait_for_selector("#snap-list .snap-item")
    dashboard.click("#sidebar [data-tab='params']")
    dashboard.click("#btn-undo")
    wait_config(dashboard, sid, "s.config.lanes[0].k1 === 3")
    dashboard.click("#sidebar [data-tab='runs']")
    dashboard.locator("#snap-list .snap-item", has_text="fast k1").locator("button", has_text="apply").click()
    wait_config(dashboard, sid, "s.config.lanes[0].k1 === 4.5")
    stored = dashboard.evaluate("localStorage.getItem('omr.snapshots')")
    assert json.loads(stored)[-1]["params"]["k1"] == 4.5
    assert dashboard.omr_log.console_errors == []


def test_share_link_opens_the_same_config(dashboard, live_server, browser):
    """The link holds the scenario and lanes (difference from the preset); a fresh browser opens it as a new
    session with the same config (hostile links: test_share_fail.py)."""
    sid = sid_of(dashboard)
    set_k1(dashboard, 1, "6")
    wait_config(dashboard, sid, "s.config.lanes[1].k1 === 6")
    dashboard.click("#sidebar [data-tab='runs']")
    dashboard.click("#btn-share")
    url = dashboard.input_value("#share-url")
    code = url.split("share=")[1]
    share = json.loads(base64.urlsafe_b64decode(code + "=" * (-len(code) % 4)))
    assert share["p"] == "fig8_figure_eight" and share["l"][1] == {"k1": 6}
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    pg = ctx.new_page()
    errors = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    try:
        pg.goto(url)
        pg.wait_for_url(re.compile(r"/s/"), timeout=40_000)
        wait_dashboard(pg, 60_000)
        new = get_json(f"{live_server}/api/sessions/{sid_of(pg)}")
        old = get_json(f"{live_server}/api/sessions/{sid}")
        assert new["id"] != sid and new["config"] == old["config"]
        assert errors == []
    finally:
        ctx.close()


def test_chart_export_png_and_svg(dashboard):
    """PNG from the canvas; SVG built from the data: polylines per series, text labels, parseable XML."""
    dashboard.click("#btn-step")
    dashboard.wait_for_function("() => Number(document.body.dataset.samples) > 0", timeout=15_000)
    with dashboard.expect_download() as dl:
        dashboard.locator("#xy-card .teach-export", has_text="PNG").click()
    assert Path(dl.value.path()).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with dashboard.expect_download() as dl:
        dashboard.locator("#charts-card .teach-export", has_text="SVG").click()
    root = ET.fromstring(Path(dl.value.path()).read_text())
    ns = "{http://www.w3.org/2000/svg}"
    assert root.tag == f"{ns}svg"
    assert len(root.findall(f".//{ns}polyline")) >= 2 and root.findall(f".//{ns}text")
    assert not root.findall(f".//{ns}script") and not root.findall(f".//{ns}foreignObject")


class _Report(HTMLParser):
    """Reads the embedded run and every src/href of a report."""

    def __init__(self) -> None:
        super().__init__()
        self.run, self.refs, self.scripts, self.svgs, self._in = None, [], 0, 0, False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.refs += [v for k, v in attrs if k in ("src", "href")]
        self.svgs += tag == "svg"
        if tag == "script":
            self.scripts += 1
            self._in = a.get("id") == "omr-run" and a.get("type") == "application/json"

    def handle_data(self, data):
        if self._in:
            self.run = json.loads(data)

    def handle_endtag(self, tag):
        self._in = False


def test_report_is_self_contained_and_replays(page, live_server):
    """One HTML file: charts drawn as inline SVG, metrics, events, config and the run JSON (escaped: a hostile
    lane name cannot close the script); it opens offline without running script, and imports and replays."""
    page.goto(f"{live_server}/?preset=fig15_line_preview")
    wait_dashboard(page)
    sid = sid_of(page)
    hostile = "</script><b>x</b><!--"
    send_json(page, "PATCH", f"/api/sessions/{sid}/lanes/0", {"name": hostile})
    wait_config(page, sid, f"s.config.lanes[0].name === {json.dumps(hostile)}")
    page.click("#btn-end")
    page.wait_for_function("() => document.getElementById('status').textContent.includes('finished')", timeout=180_000)
    page.click("#sidebar [data-tab='runs']")
    with page.expect_download(timeout=60_000) as dl:
        page.click("#btn-report")
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / "teach_report.html"  # kept to look at; a file name ending .html opens as HTML
    dl.value.save_as(path)
    html = path.read_text()
    rep = _Report()
    rep.feed(html)
    assert rep.scripts == 1, "only the data block, no executable script"
    assert rep.run == get_json(f"{live_server}/api/sessions/{sid}/export.json", 30)
    assert rep.run["lanes"][0]["name"] == hostile, "the hostile name is in the embedded run, intact"
    assert rep.svgs >= 4 and rep.refs == [], "every chart is drawn inline; nothing is referenced"
    assert "Content-Security-Policy" in html and "RMS e_p [" in html
    # open it offline: no request leaves the file, nothing runs
    report_page = page.context.new_page()
    dialogs, requests = [], []
    report_page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    report_page.on("request", lambda r: requests.append(r.url) if not r.url.startswith(("file:", "data:")) else None)
    report_page.goto(path.as_uri())
    assert report_page.locator("h1").inner_text().startswith("Run report")
    assert report_page.locator("svg").count() == rep.svgs and dialogs == [] and requests == []
    report_page.screenshot(path=str(ARTIFACTS / "teach_report_1366x768.png"))
    report_page.close()
    # the lecturer imports it: replayed, digest compared
    page.set_input_files("#report-file", str(path))
    page.wait_for_function(
        "() => document.getElementById('replay-result')?.textContent.includes('all match the re-simulation')",
        timeout=180_000,
    )
    assert sid_of(page) != sid
    assert page.omr_log.console_errors == []


def test_compare_a_saved_run(page, live_server):
    """A saved run's metrics beside the live ones over the same window, with units: the finished run compared
    with its own saved copy reads the same number on both sides (ratio 1×) for every lane and metric, and the
    saved path is overlaid on the charts."""
    sid = open_finished(page, live_server, "fig15_line_preview")
    send_json(page, "POST", "/api/runs", {"session": sid, "name": "me"})
    page.click("#sidebar [data-tab='runs']")  # opening the tab reloads the list of saved runs
    has_me = "() => [...document.querySelectorAll('#cmp-run option')].some(o => o.textContent === 'me')"
    page.wait_for_function(has_me, timeout=20_000)
    page.select_option("#cmp-run", label="me")
    run_id = page.eval_on_selector("#cmp-run", "s => s.value")
    page.click("#btn-compare")
    page.wait_for_selector("#cmp-table tbody tr", timeout=60_000)
    note = page.inner_text("#cmp-table .teach-note")
    assert note.startswith("Both over t ∈ [0, ") and "the same span of “me”" in note, note
    saved = get_json(f"{live_server}/api/runs/{run_id}", 30)["lanes"]
    # each cell's text from the DOM: a row's innerText has its tabs only while it is laid out, and the table is
    # redrawn every second
    rows = page.eval_on_selector_all("#cmp-table tbody tr", "rs => rs.map(r => [...r.cells].map(c => c.textContent))")
    assert len(rows) >= 10
    names = [lane["name"] for lane in saved]
    for lane, metric, live, ref, ratio in rows:
        assert lane in names and live == ref and ratio == "1×", (lane, metric, live, ref, ratio)
    assert any(re.fullmatch(r"RMS e_p \[(m|mm|µm)\]", r[1]) for r in rows), "units in the metric column"
    record = get_json(f"{live_server}/api/runs/{run_id}", 30)
    # the saved path is on the XY chart: one series per saved lane, shown, holding the run file's points, and
    # on screen (the chart's ranges cover them)
    paths = charts(page, "chart-xy", XY_OVERLAY)
    assert sorted(paths) == sorted(f"me: {name}" for name in names)
    for j, name in enumerate(names):
        p = paths[f"me: {name}"]
        assert p["show"] and p["x"] == record["samples"][f"L{j}.X"] and p["y"] == record["samples"][f"L{j}.Y"]
        assert len(p["x"]) > 100 and p["inside"] > 0.95 * len(p["x"])
    ARTIFACTS.mkdir(exist_ok=True)
    page.locator("#xy-card").screenshot(path=str(ARTIFACTS / "teach_compare_xy_1366x768.png"))
    assert page.omr_log.console_errors == []


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
def test_screenshots_of_teach_views(browser, live_server, size):
    """Each new view at 1366×768 and 1920×1080 into artifacts/; text in the new views is at least 14 px;
    the console stays clean."""
    ARTIFACTS.mkdir(exist_ok=True)
    ctx = browser.new_context(viewport={"width": size[0], "height": size[1]})
    pg = ctx.new_page()
    errors = []
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    try:
        sid = open_finished(pg, live_server, "fig15_line_preview")
        tag = f"{size[0]}x{size[1]}"
        for view in ("lyapunov", "phase", "preview"):
            show_explain(pg, view)
            pg.wait_for_timeout(500)
            pg.screenshot(path=str(ARTIFACTS / f"teach_{view}_{tag}.png"))
        for tab in ("lessons", "runs"):
            pg.click(f"#sidebar [data-tab='{tab}']")
            pg.wait_for_timeout(300)
            pg.screenshot(path=str(ARTIFACTS / f"teach_{tab}_{tag}.png"))
        pg.locator("#share-url").scroll_into_view_if_needed()
        pg.screenshot(path=str(ARTIFACTS / f"teach_share_{tag}.png"))
        assert pg.evaluate(SMALL_TEXT) == []
        assert sid and errors == []
    finally:
        ctx.close()
