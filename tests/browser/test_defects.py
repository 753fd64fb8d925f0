"""Issue 10's smaller defects, in Debian's Chromium against a live server (Playwright)."""

from __future__ import annotations

import pytest

from .conftest import (
    ARTIFACTS,
    CONTROL_TOKEN,
    WATCH_TOKEN,
    free_port,
    recorded_page,
    sid_of,
    start_server,
    stop_server,
    wait_async,
    wait_dashboard,
)
from .test_dashboard import call, open_with

pytestmark = pytest.mark.browser


def t_of(page) -> float:
    return float(page.evaluate("() => Number(document.body.dataset.t || 0)"))


def test_reset_asks_by_the_preset_rule(dashboard):
    """`r` and the reset button ask before a run with progress is thrown away; at t = 0 nothing is asked."""
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 0.3", timeout=20_000)
    dashboard.click("#btn-play")  # pause
    dashboard.wait_for_function("() => document.getElementById('status').textContent.startsWith('paused')")
    t = t_of(dashboard)
    dashboard.locator("#time").click()  # focus away from the buttons: the key goes to the page
    dashboard.keyboard.press("r")
    dashboard.wait_for_selector("dialog[open]")
    assert dashboard.inner_text("#confirm-text").startswith("Reset? This starts a new run")
    assert "not saved" in dashboard.inner_text("#confirm-text")
    dashboard.click("dialog button[value=cancel]")
    dashboard.wait_for_selector("dialog[open]", state="detached")
    assert t_of(dashboard) == pytest.approx(t)  # cancelled: the run is kept
    dashboard.click("#btn-reset")
    dashboard.wait_for_selector("dialog[open]")
    dashboard.click("#confirm-ok")
    dashboard.wait_for_function("() => Number(document.body.dataset.t) === 0", timeout=20_000)
    dashboard.keyboard.press("r")  # nothing to lose now: no question
    dashboard.wait_for_timeout(300)  # a dialog opens after a 0 ms timer; give it the chance to appear
    assert dashboard.locator("dialog[open]").count() == 0


def test_log_survives_a_reload_under_the_panels_label(dashboard, live_server):
    """After a reload the log lists the session's changes (sent in hello), labelled as the panel labels them."""
    sid = sid_of(dashboard)
    lanes = call(live_server, "GET", f"/api/sessions/{sid}")["lanes"]
    j = next(lane["index"] for lane in lanes if lane["controller"] != "smc")
    for path, value in (("Gamma_r", 2), ("k1", 4)):
        body = {"scope": "lane", "lane": j, "path": path, "value": value}
        call(live_server, "PATCH", f"/api/sessions/{sid}/params", body)
    dashboard.reload()
    wait_dashboard(dashboard)
    ARTIFACTS.mkdir(exist_ok=True)
    dashboard.click("#sidebar [data-tab='log']")
    dashboard.wait_for_function("() => Number(document.getElementById('log-count').textContent) >= 2")
    text = dashboard.inner_text("#log")
    assert "Γr" in text and "Gamma_r" not in text and "k1 3 → 4" in text
    dashboard.screenshot(path=str(ARTIFACTS / "defects-log-after-reload.png"))


def test_watchers_preset_picker_is_disabled(browser, token_server):
    """A watch link cannot load presets: the picker is greyed out and says why."""
    sid = call(token_server, "POST", "/api/sessions", {"preset": "fig8_figure_eight"}, token=CONTROL_TOKEN)["id"]
    ctx, watcher = open_with(browser, token_server, f"/s/{sid}?token={WATCH_TOKEN}")
    try:
        wait_dashboard(watcher)
        ARTIFACTS.mkdir(exist_ok=True)
        assert watcher.inner_text("#role") == "watching"
        assert watcher.locator("#preset").is_disabled()
        assert "only the teacher" in watcher.get_attribute("#preset", "title")
        watcher.screenshot(path=str(ARTIFACTS / "defects-watcher.png"))
        assert watcher.omr_log.console_errors == []
    finally:
        ctx.close()
        call(token_server, "DELETE", f"/api/sessions/{sid}", token=CONTROL_TOKEN)


def test_a_cloned_lane_is_unchanged_against_its_own_start(dashboard, live_server):
    """The "changed" mark of an added lane compares with the lane's starting value, not the schema default."""
    sid = sid_of(dashboard)
    call(live_server, "PATCH", f"/api/sessions/{sid}/params", {"scope": "lane", "lane": 1, "path": "k1", "value": 4})
    dashboard.wait_for_function(
        "() => document.querySelector(\".cell[data-path='k1'][data-lane='1']\").matches('.changed')"
    )
    call(live_server, "POST", f"/api/sessions/{sid}/lanes", {"clone": 1, "name": "clone"})
    clone = ".cell[data-path='k1'][data-lane='2']"
    dashboard.wait_for_selector(clone, state="attached")
    assert dashboard.locator(f"{clone} input[type=text]").input_value() == "4"
    assert "changed" not in (dashboard.get_attribute(clone, "class") or "")
    assert "changed" in (dashboard.get_attribute(".cell[data-path='k1'][data-lane='1']", "class") or "")
    call(live_server, "PATCH", f"/api/sessions/{sid}/params", {"scope": "lane", "lane": 2, "path": "k1", "value": 5})
    dashboard.wait_for_function(f"() => document.querySelector(\"{clone}\").matches('.changed')")


def test_first_load_says_it_waits_for_the_kernels(page, live_server):
    """While /api/health says the kernels are cold, the page says what the server compiles and how far it is,
    from the server's own figures, in one toast that updates (no poll counter), with Play disabled and why."""
    polls = {"n": 0, "release": False}
    warmup = {"stage": "kernel", "what": "compiling the simulation kernel", "step": 1, "steps": 2, "functions": 27}

    def health(route):
        if polls["release"]:
            return route.continue_()
        polls["n"] += 1
        k = min(polls["n"], 3)  # three answers of a server compiling on, then the same one until released
        state = {**warmup, "functions_done": 3 * k, "fraction": 0.2 * k, "elapsed_s": 2.0 * k, "remaining_s": 8 / k}
        return route.fulfill(json={"status": "starting", "kernels_warm": False, "warmup": state, "limits": {}})

    page.route("**/api/health", health)
    page.goto(live_server + "/")
    page.wait_for_function("() => document.getElementById('status').textContent.startsWith('compiling kernels 60 %')")
    while polls["n"] < 6:  # a few more polls of the same state: the toast is updated, not counted
        page.wait_for_timeout(100)
    toast = page.inner_text("#toasts")
    assert "compiling the simulation kernel (step 1 of 2)" in toast and "9 of 27 functions, 60 % of their code" in toast
    assert "about 3 s left" in toast and "about 15 s" not in toast
    assert page.locator("#toasts .toast").count() == 1 and not page.locator("#toasts .times").is_visible()
    title = page.get_attribute("#btn-play", "title")
    assert page.is_disabled("#btn-play") and "until the kernels are compiled" in title
    polls["release"] = True
    wait_dashboard(page)
    assert not page.inner_text("#status").startswith("compiling") and not page.locator("#toasts .times").is_visible()
    assert not page.is_disabled("#btn-play") and page.get_attribute("#btn-play", "title").startswith("Play")


def test_a_restarted_server_is_said_and_the_session_can_be_reopened(browser, tmp_path):
    """Server down: the status pill stops saying "running". Back without the session: the page says that the
    links no longer work and reopens the session's settings on request."""
    port = free_port()
    proc, base = start_server(tmp_path / "data", tmp_path / "a.log", port)
    ctx, pg = recorded_page(browser, base)
    try:
        pg.goto(base + "/")
        wait_dashboard(pg)
        old = sid_of(pg)
        call(base, "PATCH", f"/api/sessions/{old}/params", {"scope": "lane", "lane": 1, "path": "k1", "value": 4})
        pg.click("#btn-play")
        pg.wait_for_function("() => document.getElementById('status').textContent.startsWith('running')")
        stop_server(proc)
        pg.wait_for_function("() => document.getElementById('status').textContent === 'offline'")
        proc, _ = start_server(tmp_path / "data", tmp_path / "b.log", port)
        pg.wait_for_selector("dialog[open]", timeout=60_000)
        text = pg.inner_text("#confirm-text")
        assert "no longer work" in text and old[:8] in text
        assert pg.inner_text("dialog button[value=cancel]") == "Start fresh"
        ARTIFACTS.mkdir(exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / "defects-server-restarted.png"))
        pg.click("#confirm-ok")  # "Reopen its settings"
        pg.wait_for_function(f"() => !location.pathname.includes('{old}')", timeout=30_000)
        wait_dashboard(pg)
        assert call(base, "GET", f"/api/sessions/{sid_of(pg)}")["config"]["lanes"][1]["k1"] == 4
        pg.screenshot(path=str(ARTIFACTS / "defects-reopened.png"))
    finally:
        ctx.close()
        stop_server(proc)


def test_seeking_back_offers_to_drop_the_later_changes(dashboard, live_server):
    """A seek back before a recorded change says that play re-applies it, and drops it on request."""
    sid = sid_of(dashboard)
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 500})
    call(
        live_server, "PATCH", f"/api/sessions/{sid}/params", {"scope": "lane", "lane": 1, "path": "Gamma_r", "value": 2}
    )
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 1500})
    dashboard.wait_for_function("() => Number(document.body.dataset.t) >= 0.2")
    dashboard.evaluate(
        "() => { const s = document.getElementById('seek'); s.value = 0;"
        " s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change')); }"
    )
    dashboard.wait_for_selector("dialog[open]")
    text = dashboard.inner_text("#confirm-text")
    assert "1 change was recorded after it (Γr at 0.05 s)" in text and "re-applied" in text
    ARTIFACTS.mkdir(exist_ok=True)
    dashboard.screenshot(path=str(ARTIFACTS / "defects-seek.png"))
    dashboard.click("#confirm-ok")  # "Drop them"
    dashboard.wait_for_function("() => Number(document.body.dataset.t) === 0", timeout=20_000)
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 1000})
    assert call(live_server, "GET", f"/api/sessions/{sid}")["config"]["lanes"][1]["Gamma_r"] != 2


def test_smc_lanes_show_fuzzy_settings_as_not_applicable(dashboard):
    """An SMC lane has no fuzzy network: its cells say so instead of offering controls."""
    dashboard.evaluate("() => { document.querySelector(`details[data-group='fuzzy network']`).open = true; }")
    smc = ".cell[data-path='Gamma_r'][data-lane='0']"
    assert dashboard.inner_text(smc) == "n/a for SMC"
    assert dashboard.locator(f"{smc} input").count() == 0
    assert dashboard.locator(".cell[data-path='Gamma_r'][data-lane='1'] input[type=text]").count() == 1
    dashboard.locator("details[data-group='fuzzy network']").scroll_into_view_if_needed()
    ARTIFACTS.mkdir(exist_ok=True)
    dashboard.screenshot(path=str(ARTIFACTS / "defects-smc-na.png"))


def test_pressing_a_slider_does_not_jump_its_value(dashboard, live_server):
    """A press (no drag) on a parameter slider leaves the value; a drag moves it by the distance dragged."""
    sid = sid_of(dashboard)
    cell = ".cell[data-path='k1'][data-lane='0']"
    slider = dashboard.locator(f"{cell} input[type=range]")
    box = slider.bounding_box()
    x, y = box["x"] + 2, box["y"] + box["height"] / 2  # far from the thumb at k1 = 3
    dashboard.mouse.click(x, y)
    dashboard.wait_for_timeout(300)  # a jump would be sent within the 80 ms throttle; give it the chance
    assert dashboard.locator(f"{cell} input[type=text]").input_value() == "3"
    assert call(live_server, "GET", f"/api/sessions/{sid}")["config"]["lanes"][0]["k1"] == 3
    dashboard.mouse.move(x, y)
    dashboard.mouse.down()
    dashboard.mouse.move(x + 15, y, steps=5)
    dashboard.mouse.up()
    wait_async(dashboard, f"() => fetch('/api/sessions/{sid}').then(r => r.json()).then(s => s.config.lanes[0].k1 > 3)")
