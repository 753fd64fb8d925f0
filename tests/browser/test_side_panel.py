"""The side panel in front of a class: its tab bar keeps to one row, nothing in it scrolls sideways (four lanes
named with 40 characters, a value typed into lane 1's H), and a diverged lane reads one line with the full reason
on demand; beside it the XY legend and the metrics show every lane, the chart tabs and the scene heading keep to
one row, and on a short page the scene's view controls fold. Debian's Chromium through Playwright, 1366×768 and
125 % zoom (1093×614 CSS px), some also at 1920×1080."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS, get_json, sid_of, wait_dashboard
from .test_dashboard import call
from .test_lecture import OFF_SCREEN_JS

pytestmark = pytest.mark.browser

NAMES = [f"Lane {k} of four, named long for the class" for k in range(1, 5)]  # 40 characters each
SIZES = [(1366, 768), (1093, 614)]
SIZE_IDS = ["1366", "125%"]
WITH_1920 = {"argvalues": [*SIZES, (1920, 1080)], "ids": [*SIZE_IDS, "1920"]}  # the cards beside the panel

# The side panel's tabs and its collapse button: [top, left, right, accessible text] each, and the strip's [left,
# right]. The strip is the nav; its tabs sit in a role=tablist div (display: contents, so it has no box of its own)
# and the collapse button beside it, outside the tablist.
TABS_JS = """() => { const nav = document.querySelector('#sidebar nav.side-tabs'), n = nav.getBoundingClientRect();
  const boxes = nav.querySelectorAll('[role=tablist] > [role=tab], .collapse');
  return { nav: [n.left, n.right], tabs: [...boxes].map((b) => { const r = b.getBoundingClientRect();
    return [Math.round(r.top), r.left, r.right, b.getAttribute('aria-label') || b.textContent.trim()]; }) }; }"""
# Every element of the side panel that scrolls sideways or is scrolled sideways (a clipped label excepted).
SIDEWAYS_JS = """() => [...document.querySelectorAll('#sidebar, #sidebar *')].filter((e) => {
  if (e.closest('.tab-label, .sr-only')) return false;
  const x = getComputedStyle(e).overflowX;
  return e.scrollLeft !== 0 || (x !== 'visible' && x !== 'clip' && e.scrollWidth > e.clientWidth + 1);
}).map((e) => `${e.tagName}.${[...e.classList].join('.')} ${e.scrollLeft} ${e.scrollWidth}>${e.clientWidth}`)"""
# The left and right edges of each stability row and of the params pane.
ROWS_JS = """() => { const p = document.querySelector("[data-pane='params']").getBoundingClientRect();
  return [[p.left, p.right], [...document.querySelectorAll('#stability .margin-row')].map((r) => {
    const b = r.getBoundingClientRect(); return [b.left, b.right]; })]; }"""
REASONS_SHOWN = "() => document.querySelectorAll('#stability details.reason:not([hidden])').length === 2"


def lecture_session(base: str) -> str:
    """A Fig. 16 session: four lanes named with 40 characters, lanes 1 and 2 at H = 150 (they diverge at once)."""
    cfg = get_json(f"{base}/api/presets/fig16_entry_sweep")["config"]
    for lane, name in zip(cfg["lanes"], NAMES, strict=True):
        lane["name"] = name
    for j in (1, 2):
        cfg["lanes"][j]["H"] = 150.0
    return call(base, "POST", "/api/sessions", {"config": cfg})["id"]


@pytest.fixture
def open_lecture(browser, live_server):
    """Open the lecture session (seeked to t = 1 s, two lanes diverged) at a size; close it afterwards."""
    opened = []

    def make(size):
        from .conftest import recorded_page

        sid = lecture_session(live_server)
        call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "seek", "t": 1.0})
        ctx, pg = recorded_page(browser, live_server, *size)
        opened.append(ctx)
        pg.goto(f"{live_server}/s/{sid}")
        wait_dashboard(pg)
        pg.wait_for_function(REASONS_SHOWN, timeout=60_000)
        return pg

    yield make
    for ctx in opened:
        ctx.close()


@pytest.mark.parametrize("size", SIZES, ids=SIZE_IDS)
def test_side_tabs_keep_to_one_row(open_lecture, size):
    """Whichever tab is selected (the Lanes tab counting two diverged lanes), the side panel's tabs and its
    collapse button sit in one row inside the panel, each named for assistive technology; at 1366 px the selected
    tab's label shows beside its icon."""
    pg = open_lecture(size)
    for tab in ("params", "lanes", "disturb", "runs", "tune", "log", "lessons"):
        pg.click(f"#sidebar [data-tab='{tab}']")
        got = pg.evaluate(TABS_JS)
        (left, right), tabs = got["nav"], got["tabs"]
        assert len({top for top, *_ in tabs}) == 1, (tab, tabs)  # one row
        assert all(left - 1 <= a and b <= right + 1 for _, a, b, _ in tabs), (tab, tabs)  # none cut off
        assert all(name for *_, name in tabs), tabs
        label = pg.locator(f"#sidebar [data-tab='{tab}'] .tab-label").bounding_box()
        assert (label["width"] > 20) == (size[0] == 1366), (tab, label)
    assert "2 diverged" in pg.text_content("#sidebar [data-tab='lanes']")
    assert pg.evaluate(OFF_SCREEN_JS) == []
    assert pg.omr_log.console_errors == []


@pytest.mark.parametrize("size", SIZES, ids=SIZE_IDS)
def test_nothing_in_the_side_panel_scrolls_sideways(open_lecture, size):
    """Four lanes with 40-character names: typing into lane 1's H cell scrolls nothing sideways, the stability
    rows stay fully inside the panel, and every lane's cell names its lane in full."""
    pg = open_lecture(size)
    box = pg.locator(".cell[data-path='H'][data-lane='1'] input[type=text]").first
    box.click()
    box.press("End")
    box.type("5")
    assert box.input_value().endswith("5")
    assert pg.evaluate(SIDEWAYS_JS) == []
    box.press("Escape")
    pg.locator("[data-pane='params']").evaluate("e => e.scrollTo(0, 0)")
    (left, right), rows = pg.evaluate(ROWS_JS)
    assert len(rows) == 4 and all(left - 1 <= a and b <= right + 1 for a, b in rows), (left, right, rows)
    for k, name in enumerate(NAMES):
        label = pg.locator(f".cell[data-path='k1'][data-lane='{k}'] .cell-lane")
        label.scroll_into_view_if_needed()
        assert label.inner_text() == name
        r = label.bounding_box()
        assert left - 1 <= r["x"] and r["x"] + r["width"] <= right + 1, name
    assert pg.evaluate(SIDEWAYS_JS) == []
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / f"side-panel-4lanes-{size[0]}.png"))
    assert pg.omr_log.console_errors == []


def test_diverged_lane_reads_one_line_with_the_reason_on_demand(open_lecture):
    """A diverged lane's stability row: one line (diverged at … s, the margin's dominant term); the server's full
    reason opens from the keyboard under it, inside the side panel; the toast is short and covers no chart."""
    pg = open_lecture((1366, 768))
    reason = pg.locator("#stability .margin-row[data-lane='1'] details.reason")
    line = reason.locator("summary")
    text = line.inner_text()
    assert text.startswith("diverged at 0.00") and "dominant: inner gain" in text, text
    height = line.evaluate("e => e.getBoundingClientRect().height / parseFloat(getComputedStyle(e).fontSize)")
    assert height < 1.8, (text, height)  # one line (two would be ~2.4 font sizes high)
    full = reason.locator(".reason-text")
    assert full.is_hidden()
    assert pg.locator("#stability .margin-row[data-lane='1'] .advice").is_hidden()
    line.focus()
    pg.keyboard.press("Enter")
    full.wait_for(state="visible")
    assert "the stability margin warned at t = " in full.inner_text() and "restart the lane" in full.inner_text()
    side = pg.locator("#sidebar").bounding_box()
    r = full.bounding_box()
    assert side["x"] <= r["x"] and r["x"] + r["width"] <= side["x"] + side["width"]
    pg.keyboard.press("Enter")
    full.wait_for(state="hidden")
    # The Lanes tab: the same line, the same reason on demand.
    pg.click("#sidebar [data-tab='lanes']")
    lane_line = pg.locator(".lane-row .meta details.reason summary").first
    assert lane_line.inner_text() == text
    # A third lane diverges: its toast is short and sits over the side panel, not over the charts.
    sid = pg.url.rsplit("/s/", 1)[1].split("?")[0]
    call(
        pg.omr_log.origin,
        "PATCH",
        f"/api/sessions/{sid}/params",
        {"scope": "lane", "lane": 3, "path": "H", "value": 150},
    )
    pg.click("#btn-play")
    toast = pg.locator(".toast.error")
    toast.first.wait_for(timeout=60_000)
    t = toast.first.bounding_box()
    charts = pg.locator("#charts-card").bounding_box()
    assert t["x"] + t["width"] <= charts["x"] or t["y"] + t["height"] <= charts["y"], (t, charts)
    assert len(toast.first.inner_text()) < 200, toast.first.inner_text()
    assert pg.omr_log.console_errors == []


# The XY legend's lane entries: [left, right, top, bottom, title] each, and the legend's box.
LEGEND_JS = """() => { const g = document.getElementById('xy-legend'), b = g.getBoundingClientRect();
  return { box: [b.left, b.right, b.top, b.bottom, g.scrollHeight > g.clientHeight],
    lanes: [...g.querySelectorAll('.lg-lane')].map((e) => { const r = e.getBoundingClientRect();
      return [r.left, r.right, r.top, r.bottom, e.title]; }) }; }"""
# The metrics table's lane headers: [left, right, title] each, and whether the card scrolls sideways.
METRICS_JS = """() => { const m = document.getElementById('metrics'), b = m.getBoundingClientRect();
  return { box: [b.left, b.right], sideways: m.scrollWidth > m.clientWidth,
    heads: [...m.querySelectorAll('thead .lane-head')].map((e) => { const r = e.getBoundingClientRect();
      return [r.left, r.right, e.title]; }) }; }"""


@pytest.mark.parametrize("size", **WITH_1920)
def test_xy_legend_and_metrics_show_every_lane(open_lecture, size):
    """Four lanes with 40-character names, two diverged: the XY legend shows an entry for every lane inside its
    box (a long name cut, its title in full) and does not scroll; the metrics table shows every lane's column
    without scrolling sideways, each header titled with the lane's full name."""
    pg = open_lecture(size)
    legend = pg.evaluate(LEGEND_JS)
    left, right, top, bottom, scrolls = legend["box"]
    assert [t for *_, t in legend["lanes"]] == NAMES and not scrolls, legend
    assert all(
        left - 1 <= a and b <= right + 1 and top - 1 <= c and d <= bottom + 1 for a, b, c, d, _ in legend["lanes"]
    )
    pg.wait_for_function("() => document.querySelectorAll('#metrics .lane-status.bad').length === 2")
    got = pg.evaluate(METRICS_JS)
    (left, right), heads = got["box"], got["heads"]
    assert [t for *_, t in heads] == NAMES and not got["sideways"], got
    assert all(left - 1 <= a and b <= right + 1 for a, b, _ in heads), got
    assert pg.omr_log.console_errors == []


# The top of each chart tab and of each item of the 3D scene card's heading.
HEADS_JS = """() => { const tops = (q) => [...document.querySelectorAll(q)].map((e) => e.getBoundingClientRect().top);
  return { tabs: tops('nav[data-tabs=charts] button'), scene: tops('#scene-card > .card-head > *') }; }"""


@pytest.mark.parametrize("size", **WITH_1920)
def test_chart_tabs_and_scene_heading_keep_to_one_row(open_lecture, size):
    """Beside a metrics card wide enough for four lanes, the chart card's seven tabs and the 3D scene card's
    heading (title, error slider, quality) each keep to one row, at 1366 and 1920 px and at 125 % zoom."""
    pg = open_lecture(size)
    heads = pg.evaluate(HEADS_JS)
    assert len(heads["tabs"]) == 7 and max(heads["tabs"]) - min(heads["tabs"]) < 1, heads
    assert len(heads["scene"]) == 3 and max(heads["scene"]) - min(heads["scene"]) < 12, heads


# The scene card's view controls: the fold button's state, which controls show, the bar's and the 3D view's heights
# (the view's box: the iframe inside is scaled by the render quality).
TOOLS_JS = """() => { const $ = (id) => document.getElementById(id), shown = (id) => $(id).checkVisibility();
  const fold = $('scene-tools-fold');
  return { fold: shown('scene-tools-fold'), expanded: fold.getAttribute('aria-expanded'), text: fold.textContent,
    view: shown('scene-view'), trail: shown('scene-show_trail'), hint: shown('scene-kick-hint'),
    bar: $('scene-tools').offsetHeight, scene: $('scene').parentElement.offsetHeight }; }"""


@pytest.mark.parametrize("size", **WITH_1920)
def test_scene_controls_fold_on_a_narrow_card(open_lecture, live_server, size):
    """At 125 % zoom the 3D scene card's view controls fold behind one button that names the view, beside the
    kick hint, so the 3D view keeps most of the card; the button opens them and a camera change still reaches
    the session. At 1366 and 1920 px there is no button and every control shows."""
    pg = open_lecture(size)
    got = pg.evaluate(TOOLS_JS)
    if size[0] > 1200:
        assert not got["fold"] and got["view"] and got["trail"] and got["hint"], got
        return
    assert got["fold"] and got["expanded"] == "false" and not got["view"] and not got["trail"] and got["hint"], got
    assert got["text"] == "fit path + plan · translucent ▾" and got["bar"] < 48 and got["scene"] > 2 * got["bar"], got
    pg.click("#scene-tools-fold")
    got = pg.evaluate(TOOLS_JS)
    assert got["expanded"] == "true" and got["view"] and got["trail"], got
    pg.select_option("#scene-view", "top")
    pg.wait_for_function("() => document.getElementById('scene-tools-fold').textContent.startsWith('top down')")
    assert call(live_server, "POST", f"/api/sessions/{sid_of(pg)}/view", {})["camera"] == "top"  # {}: a read
    pg.click("#scene-tools-fold")
    assert pg.evaluate(TOOLS_JS)["view"] is False
    assert pg.omr_log.console_errors == []
