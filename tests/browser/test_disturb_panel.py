"""The Disturb panel (issue 13) in Debian's Chromium against a live server: kick, one-lane noise, refused input,
watchers, chart markers, screenshots."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS, CONTROL_TOKEN, WATCH_TOKEN, recorded_page, sid_of, wait_dashboard
from .test_dashboard import call, open_with

pytestmark = pytest.mark.browser

STATUS_HAS = "(word) => document.getElementById('status').textContent.includes(word)"
RECENT = "(n) => document.querySelectorAll('#disturb-recent li').length >= n"


def open_disturb(page) -> None:
    page.click("#sidebar [data-tab='disturb']")
    page.wait_for_selector("#disturb-apply", state="visible")


def test_kick_all_lanes_from_the_panel(dashboard, live_server):
    """A kick from the panel reaches every lane at one step: the run records it, the log and the list show it."""
    sid = sid_of(dashboard)
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 2000})
    open_disturb(dashboard)
    dashboard.fill("#disturb-impulse", "20")
    dashboard.fill("#disturb-direction", "45")
    dashboard.click("#disturb-apply")
    dashboard.wait_for_function(RECENT, arg=1)
    assert "kick 20 N·s at 45° · all lanes" in dashboard.inner_text("#disturb-recent")
    run = call(live_server, "GET", f"/api/sessions/{sid}/export.json")
    (d,) = run["disturbances"]
    assert d["step"] == 2000 and d["lanes"] == [0, 1] and d["disturbance"]["impulse"] == 20.0
    dashboard.click("#sidebar [data-tab='log']")
    assert "SMC, SOFNN-SMC: kick 20 N·s at 45°" in dashboard.inner_text("#log")
    assert dashboard.omr_log.console_errors == []


def test_noise_on_one_lane_with_a_seed(dashboard, live_server):
    """Noise on one chosen lane with its seed; 'noise off' turns it off again; both recorded."""
    sid = sid_of(dashboard)
    open_disturb(dashboard)
    dashboard.select_option("#disturb-kind", "noise")
    dashboard.fill("#disturb-seed", "42")
    dashboard.uncheck("#disturb-all")
    dashboard.check(".disturb-lanes input[value='1']")
    dashboard.click("#disturb-apply")
    dashboard.wait_for_function(RECENT, arg=1)
    dashboard.click("#disturb-noise-off")
    dashboard.wait_for_function(RECENT, arg=2)
    run = call(live_server, "GET", f"/api/sessions/{sid}/export.json")
    on, off = run["disturbances"]
    assert on["lanes"] == [1] and on["disturbance"]["seed"] == 42 and on["disturbance"]["kind"] == "noise"
    assert off["disturbance"]["pose"] == 0 and off["lanes"] == [1]
    assert "noise off" in dashboard.inner_text("#disturb-recent")


def test_out_of_range_kick_is_refused_in_the_page(dashboard, live_server):
    """A kick beyond the schema's bound is refused with the allowed range; nothing reaches the run."""
    sid = sid_of(dashboard)
    open_disturb(dashboard)
    dashboard.fill("#disturb-impulse", "500")
    dashboard.click("#disturb-apply")
    dashboard.wait_for_selector(".toast >> text=outside [0, 100] N·s")
    assert call(live_server, "GET", f"/api/sessions/{sid}/export.json")["disturbances"] == []


def test_watchers_cannot_disturb(browser, token_server):
    """A watch link shows the panel disabled and says why."""
    sid = call(token_server, "POST", "/api/sessions", {"preset": "fig8_figure_eight"}, token=CONTROL_TOKEN)["id"]
    ctx, watcher = open_with(browser, token_server, f"/s/{sid}?token={WATCH_TOKEN}")
    try:
        wait_dashboard(watcher)
        open_disturb(watcher)
        assert watcher.locator("#disturb-apply").is_disabled()
        assert watcher.locator(".disturb-watch").is_visible()
        assert watcher.omr_log.console_errors == []
    finally:
        ctx.close()


def finished_kick(pg, base: str) -> str:
    pg.goto(f"{base}/?preset=fig8_kick")
    wait_dashboard(pg)
    pg.wait_for_function(STATUS_HAS, arg="ready", timeout=30_000)
    pg.click("#btn-end")
    pg.wait_for_function(STATUS_HAS, arg="finished", timeout=180_000)
    return sid_of(pg)


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
def test_screenshots_of_the_disturb_panel(browser, live_server, size):
    """The kick preset run to the end: its scheduled kick listed and marked on the error charts; screenshots."""
    ARTIFACTS.mkdir(exist_ok=True)
    ctx, pg = recorded_page(browser, live_server, *size)
    try:
        finished_kick(pg, live_server)
        open_disturb(pg)
        pg.wait_for_function(RECENT, arg=1)
        assert "10.00 s · kick 20 N·s at 90° · all lanes · scheduled" in pg.inner_text("#disturb-recent")
        pg.select_option("#window", "0")  # the whole run: the marker at 10 s is in view
        pg.wait_for_timeout(500)  # a redraw after the window change (the charts draw on the next frame)
        pg.screenshot(path=str(ARTIFACTS / f"disturb_{size[0]}x{size[1]}.png"))
        assert pg.omr_log.console_errors == []
    finally:
        ctx.close()
