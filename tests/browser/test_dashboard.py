"""The dashboard in Debian's Chromium against a live server (Playwright)."""

from __future__ import annotations

import json
import re
import urllib.request

import pytest

from .conftest import (
    CONTROL_TOKEN,
    VIEWER_SHOWS,
    WATCH_TOKEN,
    free_port,
    get_json,
    recorded_page,
    sid_of,
    start_server,
    stop_server,
    until,
    wait_async,
    wait_dashboard,
)

pytestmark = pytest.mark.browser


def sim_time(page) -> float:
    return float(page.evaluate("Number(document.body.dataset.t || 0)"))


def samples(page) -> int:
    return int(page.evaluate("Number(document.body.dataset.samples || 0)"))


def lane_cell(page, path: str, lane: int | None = 0):
    sel = f".cell[data-path='{path}']" + (f"[data-lane='{lane}']" if lane is not None else "[data-lane='']")
    return page.locator(sel)


def open_group(page, group: str) -> None:
    page.evaluate(f"document.querySelector(\"details[data-group='{group}']\").open = true")


SCENE_BUILT = """() => { const w = document.getElementById('scene').contentWindow;
    return w && w.__viserMutable && Object.keys(w.__viserMutable.nodeRefFromName || {}).length > 3; }"""


def test_page_loads_clean(dashboard):
    """The page and its 3D scene load with no console error (so no CSP refusal) and no request elsewhere."""
    dashboard.wait_for_function(SCENE_BUILT, timeout=60_000)
    log = dashboard.omr_log
    assert log.console_errors == []
    assert log.foreign == []
    assert "/s/" in dashboard.url, "the session id goes into the URL"
    assert dashboard.inner_text("#role") == "control"  # no --token: everyone controls, no watch link to hand out
    assert dashboard.locator("#btn-watch-link").is_hidden()
    assert dashboard.locator("#preset option").count() >= 8


def test_api_docs_work_offline(page, live_server):
    """/docs renders Swagger UI from the local swagger-ui-dist package: every route listed, nothing fetched
    from another origin."""
    page.goto(live_server + "/docs")
    page.wait_for_selector(".opblock-summary-path", timeout=20_000)
    paths = page.locator(".opblock-summary-path").all_inner_texts()
    assert any("/api/sessions" in p for p in paths) and any("/api/runs" in p for p in paths)
    assert page.omr_log.foreign == []
    assert page.omr_log.console_errors == []


def test_scene_connects(dashboard):
    """The embedded viser scene connects and builds its scene tree; the error magnification reaches it."""
    dashboard.wait_for_function(SCENE_BUILT, timeout=60_000)
    assert dashboard.locator("#scene-msg").is_hidden()
    dashboard.evaluate(
        "() => { const s = document.getElementById('error-gain'); s.value = 3; s.dispatchEvent(new Event('input')); }"
    )
    assert dashboard.inner_text("#error-gain-out") == "1000"
    dashboard.click("#sidebar [data-tab='log']")
    dashboard.wait_for_function(
        "() => document.getElementById('log').textContent.includes('error ×1000')", timeout=10_000
    )


def test_play_advances_time_and_charts(dashboard, live_server):
    """Play makes the time readout and the charts advance; pause stops them where the server stopped."""
    n0 = samples(dashboard)
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 1.0", timeout=15_000)
    assert samples(dashboard) > n0 + 100
    assert "s /" in dashboard.inner_text("#time")
    dashboard.keyboard.press("Space")  # pause
    dashboard.wait_for_function(
        "() => document.getElementById('status').textContent.startsWith('paused')", timeout=10_000
    )
    s = get_json(f"{live_server}/api/sessions/{sid_of(dashboard)}")
    assert s["status"] == "paused"
    t1 = s["t"]  # a paused session does not advance: the page settles on the server's time
    dashboard.wait_for_function(f"() => Math.abs(Number(document.body.dataset.t) - {t1}) < 0.05", timeout=10_000)
    dashboard.keyboard.press("ArrowRight")  # step
    dashboard.wait_for_function(f"() => Number(document.body.dataset.t) > {t1}", timeout=10_000)


def test_slider_changes_parameter_live(dashboard, live_server):
    """A slider moved while running changes the parameter on the server; frames go on with it."""
    sid = sid_of(dashboard)
    received: list[dict] = []
    dashboard.reload()  # the socket opened by the fixture was not being recorded
    dashboard.on(
        "websocket",
        lambda ws: "/ws/" in ws.url and ws.on("framereceived", lambda f: received.append(json.loads(f))),
    )
    wait_dashboard(dashboard)
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 0.3", timeout=15_000)
    slider = lane_cell(dashboard, "k1", 0).locator("input[type=range]")
    slider.focus()
    for _ in range(20):
        dashboard.keyboard.press("ArrowRight")
    dashboard.locator("#time").click()  # release the slider (blur)
    box = lane_cell(dashboard, "k1", 0).locator("input[type=text]")
    want = float(box.input_value())
    assert want != 3.0
    k1 = lambda: get_json(f"{live_server}/api/sessions/{sid}")["config"]["lanes"][0]["k1"]  # noqa: E731
    until(dashboard, lambda: abs(k1() - want) < 1e-9, 10_000, f"the server's k1 at {want}")
    # the server answered each set with an event, and the frames that follow say they were computed with it
    ids = {m["id"] for m in received if m.get("type") == "event" and m.get("kind") == "set" and m.get("path") == "k1"}
    assert ids
    applied = lambda: {a["id"] for m in received if m.get("type") == "frame" for a in m.get("applied") or []}  # noqa: E731
    until(dashboard, lambda: ids & applied(), 30_000, "a frame computed with the change")
    t_change = sim_time(dashboard)
    dashboard.wait_for_function(f"() => Number(document.body.dataset.t) > {t_change + 0.3}", timeout=10_000)
    dashboard.click("#sidebar [data-tab='log']")
    assert "k1" in dashboard.inner_text("#log")
    dashboard.click("#sidebar [data-tab='params']")
    assert lane_cell(dashboard, "k1", 0).locator(".reset").is_visible(), "changed: per-parameter reset shown"
    # typed entry, then the per-parameter reset back to the preset value
    box.fill("4.5")
    box.press("Enter")
    wait_async(
        dashboard,
        f"() => fetch('/api/sessions/{sid}').then(r => r.json()).then(s => s.config.lanes[0].k1 === 4.5)",
        timeout=10_000,
    )
    lane_cell(dashboard, "k1", 0).locator(".reset").click()
    wait_async(
        dashboard, f"() => fetch('/api/sessions/{sid}').then(r => r.json()).then(s => s.config.lanes[0].k1 === 3)"
    )
    assert dashboard.omr_log.console_errors == []


def test_out_of_range_entry_is_refused(dashboard, live_server):
    """An out-of-range or cross-field-invalid entry shows the error and the allowed range; nothing is sent."""
    sid = sid_of(dashboard)
    cell = lane_cell(dashboard, "k1", 0)
    box = cell.locator("input[type=text]")
    box.fill("5000")
    box.press("Enter")
    err = cell.locator(".err")
    err.wait_for(state="visible")
    assert "1000" in err.inner_text() and "allowed" in err.inner_text()
    box.fill("abc")
    box.press("Enter")
    assert "number" in err.inner_text()
    open_group(dashboard, "fuzzy network")
    mt1 = lane_cell(dashboard, "Mt1", 1)
    mt1.locator("input[type=text]").fill("0.7")
    mt1.locator("input[type=text]").press("Enter")
    assert "Mt" in mt1.locator(".err").inner_text()
    cfg = get_json(f"{live_server}/api/sessions/{sid}")["config"]
    assert cfg["lanes"][0]["k1"] == 3.0 and cfg["lanes"][1]["Mt1"] == 0.1


def test_diverging_lane_is_reported(dashboard):
    """An unstable gain is allowed: the ratio turns red and the lane's divergence reason is shown."""
    cell = lane_cell(dashboard, "H", 0)
    box = cell.locator("input[type=text]").first
    box.fill("300")
    box.press("Enter")
    dashboard.wait_for_selector("#stability [data-level='unstable']", timeout=30_000)
    dashboard.click("#btn-play")
    toast = dashboard.locator(".toast.error").filter(has_text=re.compile("diverg", re.I))
    toast.first.wait_for(timeout=20_000)
    assert dashboard.locator("#metrics .lane-status.bad").count() >= 1


def test_export_then_import_replays_with_matching_digest(dashboard, tmp_path):
    """Export downloads a valid run file (with a live change in it), its CSV and MCAP; import replays it, the digest
    matches."""
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 0.5", timeout=20_000)
    box = lane_cell(dashboard, "k1", 1).locator("input[type=text]")
    box.fill("6")
    box.press("Enter")
    dashboard.click("#sidebar [data-tab='log']")
    dashboard.wait_for_function("() => document.getElementById('log').textContent.includes('k1 3 → 6')", timeout=10_000)
    dashboard.click("#btn-end")
    dashboard.wait_for_function(
        "() => document.getElementById('status').textContent.startsWith('finished')", timeout=60_000
    )
    dashboard.click("[data-tab='runs']")
    with dashboard.expect_download() as dl:
        dashboard.click("#btn-export-json")
    path = tmp_path / "run.json"
    dl.value.save_as(path)
    rec = json.loads(path.read_text())
    assert rec["format"] == "omr-run" and rec["version"] == 2 and rec["digest"]
    assert any(e["path"] == "k1" and e["new"] == 6 for e in rec["events"])
    with dashboard.expect_download() as dl2:
        dashboard.click("#btn-export-csv")
    csv_path = tmp_path / "run.csv"
    dl2.value.save_as(csv_path)
    assert csv_path.read_text().splitlines()[0].startswith("t,")
    with dashboard.expect_download() as dl3:
        dashboard.click("#btn-export-mcap")
    assert dl3.value.suggested_filename.endswith(".mcap")
    mcap_path = tmp_path / "run.mcap"
    dl3.value.save_as(mcap_path)
    assert mcap_path.read_bytes()[:8] == b"\x89MCAP0\r\n"  # the MCAP magic
    old = sid_of(dashboard)
    dashboard.set_input_files("#import-file", str(path))
    dashboard.wait_for_function(f"() => !location.pathname.includes('{old}')", timeout=60_000)
    wait_dashboard(dashboard)
    res = dashboard.locator("#replay-result")
    res.wait_for(timeout=60_000)  # a state wait: the replay of a whole run on a busy machine
    assert "all match the re-simulation" in res.inner_text()
    assert dashboard.omr_log.console_errors == []


def test_preset_picker_loads_each_preset(dashboard, live_server):
    """Each preset opens a session with its lanes and shows what to watch."""
    presets = get_json(f"{live_server}/api/presets")
    assert len(presets) >= 7
    for p in presets:
        old = sid_of(dashboard)
        dashboard.select_option("#preset", p["name"])
        # state waits only (the context's 90 s bound): the new session's URL, its hello drawn, its 3D viewer loaded
        dashboard.wait_for_function("(old) => !location.pathname.includes(old)", arg=old)
        wait_dashboard(dashboard)
        dashboard.wait_for_function(
            f"() => document.querySelectorAll('#metrics thead th').length === {len(p['lanes']) + 1}"
        )
        dashboard.wait_for_function(VIEWER_SHOWS, arg=sid_of(dashboard))
        s = get_json(f"{live_server}/api/sessions/{sid_of(dashboard)}")
        assert s["preset"] == p["name"]
        assert dashboard.locator("#watch").is_visible()
        assert dashboard.inner_text("#watch-text").strip()
    assert dashboard.omr_log.console_errors == []


def test_lost_connection_reconnects(browser, tmp_path):
    """When the server goes away the page says so and reconnects by itself when it is back."""
    port = free_port()
    proc, base = start_server(tmp_path / "data", tmp_path / "a.log", port)
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})
    pg = ctx.new_page()
    try:
        pg.goto(base + "/")
        wait_dashboard(pg)
        old = sid_of(pg)
        stop_server(proc)
        pg.wait_for_selector("#conn:text('reconnecting')", timeout=15_000)
        toast = pg.locator(".toast").filter(has_text="Connection to the server lost")
        toast.first.wait_for(timeout=10_000)
        proc, _ = start_server(tmp_path / "data", tmp_path / "b.log", port)
        pg.wait_for_selector("dialog[open]", timeout=30_000)  # the session is gone: reopen or start fresh
        pg.click("dialog button[value=cancel]")  # "Start fresh"
        pg.wait_for_selector("#conn[data-level='ok']", timeout=30_000)
        pg.wait_for_function(f"() => !location.pathname.includes('{old}')", timeout=30_000)
        wait_dashboard(pg)
    finally:
        ctx.close()
        stop_server(proc)


def session_json(live_server, page):
    return get_json(f"{live_server}/api/sessions/{sid_of(page)}")


def test_lanes_add_clone_rename_hide_remove(dashboard, live_server):
    """Lanes: add (with the reset announced first), clone, rename, hide, remove; colours follow."""
    dashboard.click("#sidebar [data-tab='lanes']")
    dashboard.select_option(".lane-add select", "smc")
    dashboard.check(".lane-add input[type=checkbox]")
    dashboard.fill(".lane-add input[type=text]", "SMC PS")
    dashboard.click(".lane-add button.primary")
    dashboard.wait_for_selector("dialog[open]")
    assert "restarts the run" in dashboard.inner_text("#confirm-text")
    dashboard.click("#confirm-ok")
    dashboard.wait_for_function("() => document.querySelectorAll('#metrics thead th').length === 4", timeout=10_000)
    s = session_json(live_server, dashboard)
    assert [lane["name"] for lane in s["lanes"]][-1] == "SMC PS"
    assert s["config"]["lanes"][2]["controller"] == "smc" and s["config"]["lanes"][2]["preview"] is True
    colours = [lane["colour"].lower() for lane in s["lanes"]]
    assert len(set(colours)) == 3
    # rename
    name = dashboard.locator(".lane-row[data-lane='2'] input[type=text]")
    name.fill("Baseline PS")
    name.press("Enter")
    dashboard.wait_for_function(
        "() => [...document.querySelectorAll('#metrics thead th')].some(th => th.textContent === 'Baseline PS')",
        timeout=10_000,
    )
    # hide: the lane leaves the charts' legend but keeps running
    dashboard.locator(".lane-row[data-lane='2'] button", has_text="hide").click()
    dashboard.wait_for_function(
        "() => !document.getElementById('xy-legend').textContent.includes('Baseline PS')", timeout=10_000
    )
    assert session_json(live_server, dashboard)["lanes"][2]["hidden"] is True
    # clone lane 0, then remove it again
    dashboard.locator(".lane-row[data-lane='0'] button", has_text="clone").click()
    dashboard.click("#confirm-ok")
    dashboard.wait_for_function("() => document.querySelectorAll('#metrics thead th').length === 5", timeout=10_000)
    dashboard.locator(".lane-row[data-lane='3'] button", has_text="remove").click()
    dashboard.click("#confirm-ok")
    dashboard.wait_for_function("() => document.querySelectorAll('#metrics thead th').length === 4", timeout=10_000)
    assert dashboard.omr_log.console_errors == []


def test_resetting_change_is_announced(dashboard, live_server):
    """A parameter that resets the session asks first; cancel keeps everything, OK applies and resets."""
    open_group(dashboard, "simulation")
    dt = lane_cell(dashboard, "dt", None).locator("input[type=text]")
    dt.fill("0.0002")
    dt.press("Enter")
    dashboard.wait_for_selector("dialog[open]")
    assert "resets the session" in dashboard.inner_text("#confirm-text")
    dashboard.click("dialog button[value=cancel]")
    assert session_json(live_server, dashboard)["config"]["scenario"]["dt"] == 1e-4
    assert dt.input_value() == "0.0001"
    dt.fill("0.0002")
    dt.press("Enter")
    dashboard.click("#confirm-ok")
    wait_async(
        dashboard,
        f"() => fetch('/api/sessions/{sid_of(dashboard)}').then(r => r.json())"
        ".then(s => s.config.scenario.dt === 0.0002)",
    )
    assert session_json(live_server, dashboard)["t"] == 0


def test_library_save_overlay_load(dashboard, live_server):
    """Save a run to the library, overlay it on the charts, load it back (replayed, digest compared)."""
    dashboard.click("#btn-end")
    dashboard.wait_for_function(
        "() => document.getElementById('status').textContent.startsWith('finished')", timeout=30_000
    )
    dashboard.click("#sidebar [data-tab='runs']")
    dashboard.fill("#runs input[type=text]", "baseline run")
    dashboard.click("#runs button.primary")
    item = dashboard.locator(".run-item").filter(has_text="baseline run")
    item.wait_for(timeout=10_000)
    item.locator("button", has_text="overlay").click()
    dashboard.wait_for_function(
        "() => document.querySelector('#chart-errors .u-legend')?.textContent.includes('baseline run')", timeout=10_000
    )
    old = sid_of(dashboard)
    dashboard.locator(".run-item").filter(has_text="baseline run").locator("button", has_text="load").click()
    dashboard.wait_for_function(f"() => !location.pathname.includes('{old}')", timeout=60_000)
    wait_dashboard(dashboard)
    res = dashboard.locator("#replay-result")
    res.wait_for(timeout=60_000)  # a state wait: the replay of a whole run on a busy machine
    assert "all match the re-simulation" in res.inner_text()
    assert dashboard.omr_log.console_errors == []


def test_seek_goes_back_in_time(dashboard):
    """The time slider seeks (re-simulation) and the readout follows."""
    dashboard.select_option("#speed", "4")
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 6", timeout=20_000)
    dashboard.evaluate(
        "() => { const s = document.getElementById('seek'); s.value = 100;"
        " s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change')); }"
    )
    dashboard.wait_for_function(
        "() => document.getElementById('status').textContent.startsWith('paused')"
        " && Number(document.body.dataset.t) < 3",
        timeout=20_000,
    )
    assert "2.5" in dashboard.inner_text("#time")


def test_switching_preset_with_a_run_asks_first(dashboard):
    """Leaving a run with progress for a preset asks first; cancel keeps the run and the picker."""
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 0.5", timeout=20_000)
    old = sid_of(dashboard)
    dashboard.select_option("#preset", "fig15_line_preview")
    dashboard.wait_for_selector("dialog[open]")
    assert "not saved" in dashboard.inner_text("#confirm-text")
    dashboard.click("dialog button[value=cancel]")
    dashboard.wait_for_selector("dialog[open]", state="detached")
    dashboard.wait_for_function("() => document.getElementById('preset').value === 'fig8_figure_eight'")
    assert sid_of(dashboard) == old
    assert dashboard.eval_on_selector("#preset", "s => s.value") == "fig8_figure_eight"


def test_membership_chart_follows_the_rule_base(dashboard):
    """The membership chart of the chosen wheel lists the rules as they appear and the ones firing."""
    dashboard.click("[data-tab='membership']")
    dashboard.select_option("#mf-lane", label="SOFNN-SMC")
    dashboard.click("#btn-play")
    dashboard.wait_for_function(
        "() => /^[1-9]\\d* rules, [1-9]\\d* firing$/.test(document.getElementById('mf-info').textContent)",
        timeout=20_000,
    )
    dashboard.select_option("#wheel", "3")
    dashboard.wait_for_function("() => /rules, \\d+ firing/.test(document.getElementById('mf-info').textContent)")
    assert dashboard.locator("#chart-mf canvas").count() == 1
    for tab in ("rules", "forces", "torques"):
        dashboard.click(f"[data-tab='{tab}']")
        assert dashboard.locator(f".chart-pane[data-pane='{tab}'] canvas").first.is_visible()
    assert dashboard.omr_log.console_errors == []


# --- Hostile strings and roles -----------------------------------------------------------------------------

HOSTILE = [
    '"><img src=x onerror=document.title=7>',
    "<svg onload=window.__pwned=1>",
    "<script>window.__pwned=2</script>",
]
HOSTILE_RUN = "\"><img src=x onerror=window.__pwned=3> run & <b>'bold'</b>"
TITLE = "Mecanum SOFNN-SMC tuner"


def call(base: str, method: str, path: str, body=None, token: str | None = None):
    """A JSON request to the server; returns the decoded answer."""
    req = urllib.request.Request(base + path, method=method, data=None if body is None else json.dumps(body).encode())
    req.add_header("Content-Type", "application/json")
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    with urllib.request.urlopen(req, timeout=30) as r:  # noqa: S310 (local test server)
        return json.loads(r.read() or b"null")


def hostile_session(base: str, names: list[str]) -> str:
    """A session created over REST whose lanes carry the given names."""
    cfg = get_json(f"{base}/api/presets/fig8_figure_eight")["config"]
    for lane, name in zip(cfg["lanes"], names, strict=True):
        lane["name"] = name
    return call(base, "POST", "/api/sessions", {"config": cfg})["id"]


NOTHING_RAN = f"""() => document.title === {TITLE!r} && window.__pwned === undefined
    && !document.querySelector('img[src="x"], svg[onload], #layout script, #sidebar script, .toasts img')"""

# Every place a lane name shows, read back as text (or attribute) for each lane.
NAMES_SHOWN = """(names) => {
  const text = (sel) => [...document.querySelectorAll(sel)].map((e) => e.textContent);
  const out = {};
  out.metrics = text('#metrics thead th').slice(1);
  out.paramHeads = text('#params details[open] .lane-heads span').slice(0, names.length);
  out.stability = [...document.querySelectorAll('#stability .ratio')].map((e) => e.title);
  out.laneInputs = [...document.querySelectorAll('.lane-row input[type=text]')].map((e) => e.value);
  out.legend = names.map((n) => document.getElementById('xy-legend').textContent.includes(n));
  const uLegend = document.querySelector('#chart-errors .u-legend')?.textContent || '';
  out.chartLegend = names.map((n) => uLegend.includes(n));
  return out;
}"""


def assert_names_literal(page, names: list[str]) -> None:
    """Each name appears as exactly its own text in the metrics, parameter heads, stability rows, lane tab
    and legends, and nothing in it ran."""
    page.wait_for_function(
        "(names) => JSON.stringify([...document.querySelectorAll('#metrics thead th')].slice(1)"
        ".map((e) => e.textContent)) === JSON.stringify(names)",
        arg=names,
        timeout=30_000,
    )
    shown = page.evaluate(NAMES_SHOWN, names)
    assert shown["metrics"] == names
    assert shown["paramHeads"] == names
    assert shown["stability"] == names
    assert shown["laneInputs"] == names
    assert all(shown["legend"]) and all(shown["chartLegend"]), shown
    assert page.evaluate(NOTHING_RAN)


def test_hostile_names_reach_the_page_as_text(page, live_server, tmp_path):
    """Lane and run names that are markup (on create via REST, by a websocket `set` of `name`, inside an
    imported run file and a saved library run) show literally everywhere and run nothing."""
    dialogs: list[str] = []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    sid = hostile_session(live_server, HOSTILE[:2])
    page.goto(f"{live_server}/s/{sid}")
    wait_dashboard(page)
    assert_names_literal(page, HOSTILE[:2])
    # a websocket `set` of `name` from another client renames lane 1; the log shows old → new as text
    page.evaluate(
        """([sid, name]) => new Promise((done) => {
             const ws = new WebSocket(`${location.origin.replace(/^http/, 'ws')}/ws/${sid}`);
             const msg = {v: 1, type: 'set', scope: 'lane', lane: 1, path: 'name', value: name};
             ws.onopen = () => ws.send(JSON.stringify(msg));
             ws.onmessage = (e) => { if (JSON.parse(e.data).kind === 'set') { ws.close(); done(); } };
           })""",
        [sid, HOSTILE[2]],
    )
    names = [HOSTILE[0], HOSTILE[2]]
    assert_names_literal(page, names)
    page.click("#sidebar [data-tab='log']")
    page.wait_for_function("(n) => document.getElementById('log').textContent.includes(n)", arg=HOSTILE[2])
    assert page.evaluate("(n) => document.getElementById('log').textContent.includes(n)", HOSTILE[1])
    # a saved run with a hostile name: the run list, the overlay legend and the toast show it as text
    page.click("#btn-end")
    page.wait_for_function("() => document.getElementById('status').textContent.startsWith('finished')", timeout=60_000)
    page.click("#sidebar [data-tab='runs']")
    page.fill("#runs input[type=text]", HOSTILE_RUN)
    page.click("#runs button.primary")
    item = page.locator(".run-item .rname").filter(has_text=HOSTILE_RUN)
    item.wait_for(timeout=30_000)
    assert item.inner_text() == HOSTILE_RUN
    assert page.locator(".toast").filter(has_text=HOSTILE_RUN).count() == 1
    page.locator(".run-item").filter(has_text=HOSTILE_RUN).locator("button", has_text="overlay").click()
    page.wait_for_function(
        "(n) => document.querySelector('#chart-errors .u-legend')?.textContent.includes(n)", arg=HOSTILE_RUN
    )
    assert page.evaluate(NOTHING_RAN)
    # an imported run file carrying the names
    path = tmp_path / "hostile.json"
    with urllib.request.urlopen(f"{live_server}/api/sessions/{sid}/export.json", timeout=60) as r:  # noqa: S310
        path.write_bytes(r.read())
    page.set_input_files("#import-file", str(path))
    page.wait_for_function(f"() => !location.pathname.includes('{sid}')", timeout=60_000)
    wait_dashboard(page)
    page.locator("#replay-result").wait_for(timeout=60_000)  # a state wait: the replay of a whole run
    assert_names_literal(page, names)
    # the saved run loaded back from the library
    imported = sid_of(page)
    page.click("#sidebar [data-tab='runs']")
    page.locator(".run-item").filter(has_text=HOSTILE_RUN).locator("button", has_text="load").click()
    page.wait_for_function(f"() => !location.pathname.includes('{imported}')", timeout=60_000)
    wait_dashboard(page)
    assert_names_literal(page, names)
    assert dialogs == [] and page.title() == TITLE
    assert page.omr_log.console_errors == []


def test_security_headers_reach_the_browser(page, live_server):
    """The page, a script and an API answer carry the CSP, nosniff and no-referrer; the page obeys it."""
    res = page.goto(live_server + "/")
    assert "script-src 'self'" in res.headers["content-security-policy"]
    assert res.headers["x-content-type-options"] == "nosniff" and res.headers["referrer-policy"] == "no-referrer"
    wait_dashboard(page)
    # a script the page did not ship is refused (inline script is not allowed by the policy)
    page.evaluate(
        "() => { const s = document.createElement('script'); s.textContent = 'window.__inline = 1';"
        " document.head.append(s); }"
    )
    assert page.evaluate("window.__inline") is None
    assert page.omr_log.csp_violations, "the refusal is reported"
    page.omr_log.console_errors.clear()  # this test's own probe, not a page fault


def open_with(browser, base: str, path: str, **context):
    ctx, pg = recorded_page(browser, base, **context)
    pg.goto(base + path)
    return ctx, pg


def test_roles_show_and_watch_link(browser, token_server):
    """With --token: the control link shows "control" and copies the watch link; the watch link shows
    "watching", exports but cannot change; a missing or wrong token shows the server's message plainly."""
    ctl_ctx, ctl = open_with(
        browser, token_server, f"/?token={CONTROL_TOKEN}", permissions=["clipboard-read", "clipboard-write"]
    )
    contexts = [ctl_ctx]
    try:
        wait_dashboard(ctl)
        sid = sid_of(ctl)
        assert ctl.inner_text("#role") == "control"
        ctl.click("#btn-watch-link")
        ctl.locator(".toast").filter(has_text="Watch link copied").wait_for(timeout=10_000)
        link = ctl.evaluate("navigator.clipboard.readText()")
        assert link == f"{token_server}/s/{sid}?token={WATCH_TOKEN}"
        # the watcher
        w_ctx, watcher = open_with(browser, token_server, link[len(token_server) :])
        contexts.append(w_ctx)
        wait_dashboard(watcher)
        assert sid_of(watcher) == sid
        assert watcher.inner_text("#role") == "watching" and watcher.locator("#btn-watch-link").is_hidden()
        assert watcher.locator("#btn-play").is_disabled()
        watcher.click("#sidebar [data-tab='runs']")
        with watcher.expect_download() as dl:
            watcher.click("#btn-export-json")  # clickable: not greyed out like "add lane"
        assert json.loads(dl.value.path().read_text())["format"] == "omr-run"
        watcher.click("#sidebar [data-tab='lanes']")
        assert watcher.locator("#lanes .lane-add button.primary").is_disabled()
        # no token, a wrong token: the server's sentence, and no session is created behind the user's back
        for path, message in (
            (f"/s/{sid}", "this server needs a link with a token: ask for the watch link"),
            (f"/s/{sid}?token=not-it", "the token in this link is not valid"),
            ("/", "this server needs a link with a token: ask for the watch link"),
        ):
            ctx, pg = open_with(browser, token_server, path)
            contexts.append(ctx)
            pg.locator(".toast.error").filter(has_text=message).wait_for(timeout=20_000)
            assert pg.inner_text("#role") == "no access" and pg.inner_text("#conn") == "refused"
            assert pg.inner_text("#scene-msg") == message and pg.locator("#btn-play").is_disabled()
            assert pg.omr_log.csp_violations == []
        # the session socket without a token: closed with 4401 and the sentence, which the page's socket reports
        # once (no reconnect loop: the same link cannot do better)
        states = watcher.evaluate(
            """(sid) => import('/js/socket.js').then(({ createSocket }) => new Promise((done) => {
                 const seen = [];
                 createSocket(sid, { onMessage: () => {}, onState: (s, info) => {
                   seen.push([s, info?.reason ?? null]);
                   if (s === 'unauthorized') setTimeout(() => done(seen), 1500);
                 } }, null);
               }))""",
            sid,
        )
        assert states == [
            ["connecting", None],
            ["open", None],  # accepted, so that the close can carry a reason
            ["unauthorized", "this server needs a link with a token: ask for the watch link"],
        ]
        sessions = call(token_server, "GET", "/api/sessions", token=CONTROL_TOKEN)
        assert [s["id"] for s in sessions] == [sid]
        assert ctl.omr_log.console_errors == [] and watcher.omr_log.console_errors == []
    finally:
        for ctx in contexts:
            ctx.close()


XY_REFERENCE = """() => import('/js/ui/uplot-tracked.js')
  .then(m => m.chartsIn(document.getElementById('chart-xy')))
  .then(c => { const u = c[0]; const i = u.series.findIndex(s => s.label === 'reference Pd');
               return [Array.from(u.data[i][0]), Array.from(u.data[i][1])]; })"""


def test_the_page_shows_the_schema_and_the_servers_reference(dashboard, live_server):
    """The panel's groups come in the schema's x-groups order, and the XY chart draws Pd as the server's
    points (omr_core.trajectories.sample over path_span), moved when the trajectory changes live."""
    import numpy as np

    from omr_core.config import RunConfig
    from omr_core.scenarios import trajectory_array
    from omr_core.trajectories import path_span, sample

    groups = get_json(f"{live_server}/api/schema")["schema"]["x-groups"]
    shown = dashboard.evaluate("() => [...document.querySelectorAll('#params details')].map(d => d.dataset.group)")
    assert shown == [g for g in groups if g in shown] and len(shown) >= 8
    sid = sid_of(dashboard)
    config = RunConfig.model_validate(get_json(f"{live_server}/api/sessions/{sid}")["config"])
    traj = trajectory_array(config.scenario.trajectory)
    wait_async(dashboard, f"() => ({XY_REFERENCE})().then(([x]) => x.length > 0)", timeout=15_000)
    xs, ys = dashboard.evaluate(f"() => ({XY_REFERENCE})()")
    x, y, _, _ = sample(traj, np.linspace(0.0, path_span(traj, config.scenario.horizon), len(xs)))
    np.testing.assert_allclose(xs, x, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(ys, y, rtol=1e-6, atol=1e-9)
    body = {"scope": "scenario", "path": "trajectory.centre_y", "value": config.scenario.trajectory.centre_y + 0.5}
    req = urllib.request.Request(
        f"{live_server}/api/sessions/{sid}/params",
        json.dumps(body).encode(),
        {"Content-Type": "application/json"},
        method="PATCH",
    )
    urllib.request.urlopen(req, timeout=30).close()  # noqa: S310 - the test's own server
    want = float(y[0]) + 0.5
    wait_async(dashboard, f"() => ({XY_REFERENCE})().then(([x, y]) => Math.abs(y[0] - {want}) < 1e-6)", timeout=15_000)
    assert dashboard.omr_log.console_errors == []
