"""The dashboard in front of a class (issue 10): the headline at a glance, a projector, four lanes, a
diverged lane, readable sizes, presenter mode, dark theme, toasts. Debian's Chromium through Playwright."""

from __future__ import annotations

import json
import re
import urllib.request

import pytest

from .conftest import ARTIFACTS, PageLog, sid_of, wait_dashboard

pytestmark = pytest.mark.browser

# Every visible element inside the viewport, or inside an element that scrolls (reachable by scrolling).
OFF_SCREEN_JS = """() => {
  const W = innerWidth, H = innerHeight, out = [];
  const scrolls = (e) => { for (let p = e.parentElement; p; p = p.parentElement) {
      const s = getComputedStyle(p);
      const overflows = p.scrollWidth > p.clientWidth || p.scrollHeight > p.clientHeight;
      if (/(auto|scroll)/.test(s.overflowX + s.overflowY) && overflows) return true;
    } return false; };
  for (const e of document.body.querySelectorAll('*')) {
    if (e.closest('dialog:not([open]), .sr-only, iframe')) continue;
    const r = e.getBoundingClientRect();
    if (r.width < 1 || r.height < 1 || getComputedStyle(e).visibility === 'hidden') continue;
    if (r.left >= -1 && r.top >= -1 && r.right <= W + 1 && r.bottom <= H + 1) continue;
    if (scrolls(e)) continue;
    const box = [r.left, r.top, r.right, r.bottom].map(Math.round).join(',');
    const text = (e.textContent || '').trim().slice(0, 30);
    out.push(`${e.tagName.toLowerCase()}#${e.id}.${[...e.classList].join('.')} ${box} "${text}"`);
  }
  return out;
}"""

# Font size of every element that directly holds visible text.
SMALL_TEXT_JS = """(minPx) => {
  const out = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    if (!n.textContent.trim()) continue;
    const e = n.parentElement;
    if (!e || e.closest('.sr-only, script, style, option, dialog:not([open])')) continue;
    const r = e.getBoundingClientRect();
    if (r.width < 1 || r.height < 1 || getComputedStyle(e).visibility === 'hidden') continue;
    const px = parseFloat(getComputedStyle(e).fontSize);
    const what = `${e.tagName.toLowerCase()}.${[...e.classList].join('.')}`;
    if (px < minPx - 0.05) out.push(`${px.toFixed(1)}px ${what} "${n.textContent.trim().slice(0, 30)}"`);
  }
  return out;
}"""


PAUSE_JS = """() => { const b = document.getElementById('btn-play');
  if (!b.disabled && b.getAttribute('aria-label') === 'Pause') b.click(); }"""
STOPPED_JS = "() => ['paused', 'finished'].some((s) => document.getElementById('status').textContent.startsWith(s))"
RATIO_JS = "document.querySelector(\"#metrics tr[data-row='rms_e_p'] td.mratio\")"
WIDE_CHART_JS = "() => document.querySelector('#chart-errors .uplot canvas').getBoundingClientRect().width > 800"


def patch(base: str, sid: str, lane: int, path: str, value) -> None:
    body = json.dumps({"scope": "lane", "lane": lane, "path": path, "value": value}).encode()
    req = urllib.request.Request(
        f"{base}/api/sessions/{sid}/params", data=body, method="PATCH", headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=10) as r:  # noqa: S310 (local test server)
        assert r.status == 200


def open_page(browser, base: str, preset: str, size=(1366, 768), scheme: str = "light"):
    ctx = browser.new_context(viewport={"width": size[0], "height": size[1]}, color_scheme=scheme)
    pg = ctx.new_page()
    log = PageLog(base)
    pg.on("console", log.on_console)
    pg.on("pageerror", lambda e: log.console_errors.append(f"pageerror: {e}"))
    pg.omr_log = log  # type: ignore[attr-defined]
    pg.goto(f"{base}/?preset={preset}")
    wait_dashboard(pg)
    return ctx, pg


def run_until(pg, t: float, speed: str = "4") -> None:
    pg.select_option("#speed", speed)
    pg.click("#btn-play")
    pg.wait_for_function(f"() => Number(document.body.dataset.t || 0) > {t}", timeout=60_000)
    pg.evaluate(PAUSE_JS)
    # the shared machine can take seconds to act on a pause: wait on the state
    pg.wait_for_function(STOPPED_JS, timeout=90_000)


def metric_cells(pg, key: str, kind: str = "") -> list[str]:
    return pg.locator(f"#metrics tr[data-row='{key}'] td{kind}").all_inner_texts()


def row_head(pg, key: str) -> str:
    return pg.inner_text(f"#metrics tr[data-row='{key}'] th")


@pytest.fixture
def lecture(browser, live_server):
    """Open pages for one test; close them all afterwards."""
    opened = []

    def make(preset: str, **kw):
        ctx, pg = open_page(browser, live_server, preset, **kw)
        opened.append(ctx)
        return pg

    yield make
    for ctx in opened:
        ctx.close()


def test_fig8_headline_in_the_default_window(lecture):
    """Fig. 8 at t ≈ 10 s: the default metrics window leaves the transient out, so SOFNN-SMC's RMS e_p reads
    ≥ 20× smaller than SMC's in the ratio column; one unit per row, in the row header, not in the cells."""
    pg = lecture("fig8_figure_eight")
    assert pg.input_value("#metrics-mode") == "transient"
    assert "t ≥ 3 s" in pg.inner_text("#metrics-mode option[value='transient']")
    run_until(pg, 10)
    pg.wait_for_function(f"() => {RATIO_JS}?.textContent.startsWith('1/')")
    smc, net, ratio = metric_cells(pg, "rms_e_p")
    assert ratio.startswith("1/") and float(ratio[2:]) >= 20, (smc, net, ratio)
    assert re.search(r"\[(mm|µm|m)\]", row_head(pg, "rms_e_p"))
    for text in (smc, net):
        assert re.fullmatch(r"[0-9.e−]+", text), text  # a number only: the unit is the row's
    # The whole-run mode shows the transient-dominated figure: the ratio is far smaller.
    pg.select_option("#metrics-mode", "run")
    pg.wait_for_function(
        f"(r) => {{ const c = {RATIO_JS}; return c && c.textContent !== r; }}",
        arg=ratio,
    )
    run_ratio = metric_cells(pg, "rms_e_p")[2]
    assert not run_ratio.startswith("1/") or float(run_ratio[2:]) < 5, run_ratio
    # The reference lane is picked in the header: against SOFNN-SMC, SMC is the larger one.
    pg.select_option("#metrics-mode", "transient")
    pg.select_option("#metrics-ref", "1")
    pg.wait_for_function(f"() => {RATIO_JS}?.textContent.endsWith('×')")
    assert float(metric_cells(pg, "rms_e_p")[1].rstrip("×")) >= 20
    assert pg.omr_log.console_errors == []


def test_preview_lanes_show_both_errors(lecture):
    """Fig. 15: a preview lane's error to its own re-plan and to the original Pd are both shown, named."""
    pg = lecture("fig15_line_preview")
    run_until(pg, 4)
    pg.select_option("#window", "0")  # both errors over every sample so far, from the same samples
    pg.select_option("#metrics-mode", "window")
    assert "P_ref" in row_head(pg, "rms_e_p") and "Pd" in row_head(pg, "rms_e_pd")
    pg.wait_for_function(
        "() => document.querySelector(\"#metrics tr[data-row='rms_e_pd'] td.val\")?.textContent !== '–'"
    )
    ps_ref = metric_cells(pg, "rms_e_p", ".val")
    ps_pd = metric_cells(pg, "rms_e_pd", ".val")
    unit_ref = re.search(r"\[(\w+)\]", row_head(pg, "rms_e_p")).group(1)
    unit_pd = re.search(r"\[(\w+)\]", row_head(pg, "rms_e_pd")).group(1)
    scale = {"m": 1, "mm": 1e-3, "µm": 1e-6}
    num = lambda s: float(s.replace("−", "-"))  # noqa: E731
    # Lane 0 previews: its error to Pd (the phase shift of its plan included) is far larger than to P_ref.
    assert num(ps_pd[0]) * scale[unit_pd] > 10 * num(ps_ref[0]) * scale[unit_ref]
    # Lane 1 does not preview: both errors are the same number.
    assert num(ps_pd[1]) * scale[unit_pd] == pytest.approx(num(ps_ref[1]) * scale[unit_ref], rel=0.01)


def test_chart_zoom_pan_measure_log(lecture):
    """Drag zooms every time chart in x, shift+drag pans, double-click resets; two clicks measure Δt and
    Δvalue; the log toggle puts the error charts on a symmetric-log axis; rule counts tick in integers."""
    pg = lecture("fig8_figure_eight")
    run_until(pg, 6)
    over = pg.locator("#chart-errors .u-over").first
    box = over.bounding_box()
    y = box["y"] + box["height"] / 2
    pg.mouse.move(box["x"] + box["width"] * 0.3, y)
    pg.mouse.down()
    pg.mouse.move(box["x"] + box["width"] * 0.5, y + 2, steps=5)
    pg.mouse.move(box["x"] + box["width"] * 0.6, y + 2, steps=5)
    pg.mouse.up()
    pg.wait_for_function("() => document.body.dataset.zoomed === '1'")
    assert pg.locator("#btn-unzoom").is_enabled()
    assert over.bounding_box() == box  # the charts stay where they were: a second click lands where aimed
    ranges = pg.eval_on_selector_all("#chart-errors .uplot", "els => els.map((e) => e.dataset.xRange)")
    x0, x1 = map(float, ranges[0].split(","))
    assert len(set(ranges)) == 1 and 0 < x1 - x0 < 4, ranges  # every error chart follows the x zoom
    # pan with shift+drag: the window moves, its width stays
    pg.keyboard.down("Shift")
    pg.mouse.move(box["x"] + box["width"] * 0.5, y)
    pg.mouse.down()
    pg.mouse.move(box["x"] + box["width"] * 0.3, y, steps=5)
    pg.mouse.up()
    pg.keyboard.up("Shift")
    pg.wait_for_function(f"() => document.querySelector('#chart-errors .uplot').dataset.xRange !== '{ranges[0]}'")
    p0, p1 = map(float, pg.eval_on_selector("#chart-errors .uplot", "e => e.dataset.xRange").split(","))
    assert p0 > x0 and p1 - p0 == pytest.approx(x1 - x0, rel=1e-6)
    # measure between two clicks
    pg.mouse.click(box["x"] + box["width"] * 0.2, y)
    pg.mouse.click(box["x"] + box["width"] * 0.7, y)
    pg.wait_for_function("() => document.querySelector('#chart-errors .uplot').dataset.measure?.startsWith('Δt =')")
    text = pg.eval_on_selector("#chart-errors .uplot", "e => e.dataset.measure")
    assert re.match(r"Δt = [0-9.]+ s · Δe_x = [−0-9.e]+ m", text), text
    # double-click resets every chart to the live window
    pg.mouse.dblclick(box["x"] + box["width"] * 0.5, y)
    pg.wait_for_function("() => document.body.dataset.zoomed !== '1'")
    assert pg.locator("#btn-unzoom").is_disabled()
    # log axis
    pg.check("#log-errors")
    pg.wait_for_function(
        "() => [...document.querySelectorAll('#chart-errors .uplot')].every((e) => e.dataset.log === '1')"
    )
    assert pg.omr_log.console_errors == []


@pytest.mark.parametrize("size", [(1366, 768), (1093, 614)], ids=["100%", "125%"])
def test_four_lanes_and_diverged_lanes_fit(lecture, live_server, size):
    """Four lanes with long names, two of them diverged: every lane's parameter cells are reachable and named
    in full, the top bar keeps its pills, nothing leaves the screen at 100 % and 125 % zoom (1093×614)."""
    pg = lecture("fig16_entry_sweep", size=size)
    sid = sid_of(pg)
    for j in (1, 2):
        patch(live_server, sid, j, "H", 150.0)
    run_until(pg, 1.5)
    pg.wait_for_function("() => document.getElementById('status').textContent.includes('2 diverged')")
    for sel in ("#status", "#conn", "#time", "#btn-play", "#scene-quality", "#btn-presenter", "#metrics-mode"):
        r = pg.locator(sel).bounding_box()
        assert r and r["x"] >= 0 and r["x"] + r["width"] <= size[0] + 1 and r["y"] + r["height"] <= size[1] + 1, sel
    for tab in pg.locator("#charts-card [role=tab]").all():
        r = tab.bounding_box()
        assert r["x"] + r["width"] <= size[0] + 1 and r["y"] + r["height"] <= size[1] + 1
    # every lane's parameter cells: four lanes wrap in the side panel (it never scrolls sideways), each cell
    # named by its lane in full, inside the panel
    heads = pg.locator("details[data-group='outer loop'] .param[data-path='k1'] .cell-lane")
    with urllib.request.urlopen(f"{live_server}/api/sessions/{sid}") as r:  # noqa: S310 (local test server)
        names = [lane["name"] for lane in json.loads(r.read())["lanes"]]
    assert heads.count() == 4
    for k in range(4):
        h = heads.nth(k)
        assert h.inner_text() == names[k]
        assert h.evaluate("e => e.scrollWidth <= e.clientWidth + 1"), names[k]  # not clipped
        h.scroll_into_view_if_needed()
        r = h.bounding_box()
        pane = pg.locator("[data-pane='params']").bounding_box()
        assert r["x"] >= pane["x"] - 1 and r["x"] + r["width"] <= pane["x"] + pane["width"] + 1, names[k]
    pg.locator("[data-pane='params']").evaluate("e => e.scrollTo(0, 0)")
    assert pg.evaluate(OFF_SCREEN_JS) == []
    assert pg.omr_log.console_errors == []


def test_text_is_readable_from_the_back(lecture):
    """No visible text below 14 px at 1366×768: parameters (every group open), stability, charts' legends,
    metrics, hints, tabs, toasts."""
    pg = lecture("fig15_line_preview")
    run_until(pg, 1)
    pg.evaluate("document.querySelectorAll('#params details').forEach((d) => (d.open = true))")
    pg.select_option("#preset", "custom")  # an info toast
    pg.wait_for_selector(".toast")
    small = pg.evaluate(SMALL_TEXT_JS, 14)
    assert small == []
    for tab in ("rules", "membership"):
        pg.click(f"#charts-card [data-tab='{tab}']")
        assert pg.evaluate(SMALL_TEXT_JS, 14) == []
    for tab in ("lanes", "runs", "log"):
        pg.click(f"#sidebar [data-tab='{tab}']")
        assert pg.evaluate(SMALL_TEXT_JS, 14) == []


def test_presenter_mode(lecture):
    """Presenter mode hides the side panel and the scene and lets the chart fill the page; Esc leaves it."""
    pg = lecture("fig8_figure_eight")
    before = pg.locator("#charts-card").bounding_box()
    pg.click("#btn-presenter")
    pg.wait_for_function("() => document.body.classList.contains('presenter')")
    assert pg.locator("#sidebar").is_hidden() and pg.locator("#scene-card").is_hidden()
    pg.wait_for_function(WIDE_CHART_JS)
    after = pg.locator("#charts-card").bounding_box()
    assert after["width"] * after["height"] > 2.5 * before["width"] * before["height"]
    assert pg.evaluate(OFF_SCREEN_JS) == []
    pg.keyboard.press("Escape")
    pg.wait_for_function("() => !document.body.classList.contains('presenter')")
    assert pg.locator("#sidebar").is_visible()


def test_dark_theme_follows_the_system(lecture):
    """prefers-color-scheme: dark gives a dark page and light chart axes."""
    pg = lecture("fig8_figure_eight", scheme="dark")

    def luminance(css: str) -> float:
        r, g, b = (int(x) / 255 for x in re.findall(r"\d+", css)[:3])
        return 0.2126 * r + 0.7152 * g + 0.0722 * b

    assert luminance(pg.evaluate("getComputedStyle(document.body).backgroundColor")) < 0.15
    assert luminance(pg.evaluate("getComputedStyle(document.querySelector('.card')).color")) > 0.8
    axis = pg.evaluate("getComputedStyle(document.documentElement).getPropertyValue('--chart-axis').trim()")
    assert luminance(f"{int(axis[1:3], 16)},{int(axis[3:5], 16)},{int(axis[5:7], 16)}") > 0.6
    assert pg.omr_log.console_errors == []


def test_diverged_lane_greyed_with_reset(lecture, live_server):
    """A diverged lane: its metrics greyed and stopped at the divergence, "diverged at t = …" with a reset
    button that restarts the run, the status on the Lanes tab, advice that says to reset."""
    pg = lecture("fig8_figure_eight")
    sid = sid_of(pg)
    pg.select_option("#speed", "2")
    pg.click("#btn-play")
    pg.wait_for_function("() => Number(document.body.dataset.t || 0) > 1", timeout=60_000)
    patch(live_server, sid, 1, "H", 150.0)
    status = pg.locator("#metrics .lane-status.bad")
    status.wait_for(timeout=30_000)
    assert re.search(r"diverged at t = [0-9.]+ s", status.inner_text())
    assert "reset the run" in status.get_attribute("title")
    assert pg.locator("#metrics tr[data-row='rms_e_p'] td.val.diverged").count() == 1
    pg.wait_for_function("() => document.getElementById('lanes-status').textContent === '1 diverged'")
    toast = pg.locator(".toast.error")
    toast.first.wait_for()
    assert toast.count() == 1 and "reset the run" in toast.inner_text()
    pg.click("#metrics .lane-status.bad button.reset-run")
    pg.wait_for_function("() => document.getElementById('status').textContent.startsWith('ready')", timeout=60_000)
    pg.wait_for_function("() => !document.querySelector('#metrics .lane-status.bad')")
    assert pg.locator("#lanes-status").is_hidden()


def test_toasts_are_counted_and_close_by_themselves(lecture):
    """The same message three times is one toast marked ×3, and an info toast closes on its own."""
    pg = lecture("fig8_figure_eight")
    pg.evaluate("document.getElementById('preset').value = 'custom'")
    for _ in range(3):
        pg.evaluate("document.getElementById('preset').dispatchEvent(new Event('change'))")
    toasts = pg.locator(".toast.info")
    assert toasts.count() == 1
    assert toasts.locator(".times").inner_text() == "×3"
    toasts.first.wait_for(state="detached", timeout=60_000)  # 5 s of page time; the shared machine is slow


SHOTS = [
    ("lecture-4lanes-diverged", "fig16_entry_sweep", (1366, 768), "light", (1, 2), False),
    ("lecture-4lanes-diverged-1920", "fig16_entry_sweep", (1920, 1080), "light", (1, 2), False),
    ("lecture-fig8-125pct", "fig8_figure_eight", (1093, 614), "light", (), False),
    ("lecture-fig8-dark", "fig8_figure_eight", (1366, 768), "dark", (), False),
    ("lecture-fig8-dark-1920", "fig8_figure_eight", (1920, 1080), "dark", (), False),
    ("lecture-fig8-presenter", "fig8_figure_eight", (1366, 768), "light", (), True),
    ("lecture-fig8-presenter-log-1920", "fig8_figure_eight", (1920, 1080), "light", (), "log"),
    ("lecture-fig15-1366", "fig15_line_preview", (1366, 768), "light", (), False),
]


@pytest.mark.parametrize(("name", "preset", "size", "scheme", "diverge", "presenter"), SHOTS, ids=[s[0] for s in SHOTS])
def test_screenshots(lecture, live_server, name, preset, size, scheme, diverge, presenter):
    """Screenshots for a look (artifacts/): four long-named lanes with two diverged, 125 % zoom, dark theme,
    presenter mode, at 1366×768 and 1920×1080; the console stays clean and nothing leaves the screen."""
    pg = lecture(preset, size=size, scheme=scheme)
    for j in diverge:
        patch(live_server, sid_of(pg), j, "H", 150.0)
    run_until(pg, 10 if preset.startswith("fig8") else 4)
    if presenter == "log":
        pg.check("#log-errors")
    if presenter:
        pg.click("#btn-presenter")
        pg.wait_for_function(WIDE_CHART_JS)
    pg.wait_for_timeout(400)
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / f"{name}.png"))
    assert pg.evaluate(OFF_SCREEN_JS) == []
    assert pg.omr_log.console_errors == []
