"""The stability panel: the server's ratios, the one-step margin ρ and its envelope ρ̄ (method.md §10) live, the
chart, the warning (ρ̄ growing faster than its limit) and the divergence reason that cites it."""

from __future__ import annotations

import re

import pytest

from .conftest import ARTIFACTS, get_json, wait_dashboard
from .test_dashboard import lane_cell

pytestmark = pytest.mark.browser


# The time and advice of a lane's margin row once it reads unstable (null before), read in one task.
UNSTABLE_ROW = """(lane) => {
  const r = document.querySelector(`#stability .margin-row[data-lane='${lane}']`);
  return r && r.dataset.level === "unstable" ? [document.body.dataset.t, r.querySelector(".advice").textContent] : null;
}"""


def margin_row(page, lane: int):
    return page.locator(f"#stability .margin-row[data-lane='{lane}']")


def rho_of(page, lane: int) -> float:
    return float(margin_row(page, lane).locator(".v-rho").inner_text().replace("−", "-"))


def bar_of(page, lane: int) -> float:
    return float(margin_row(page, lane).locator(".v-bar").inner_text().replace("−", "-"))


def test_margin_at_the_defaults_is_below_one(dashboard):
    """Both lanes show ρ ≤ ρ̄ < 1, no growth, level ok, the ratios from the server, and one sentence per term."""
    dashboard.click("#btn-play")
    dashboard.wait_for_function("() => Number(document.body.dataset.t || 0) > 1.5", timeout=30_000)
    dashboard.click("#btn-play")  # pause
    # the page's frames may lag the server's: read ρ and ρ̄ once the pause has arrived, from one (the last) check
    dashboard.wait_for_function("() => document.getElementById('status').textContent.startsWith('paused')")
    for lane in (0, 1):
        row = margin_row(dashboard, lane)
        assert 0.5 < rho_of(dashboard, lane) <= bar_of(dashboard, lane) < 1.0
        assert row.locator(".v-rate").inner_text() == "none"
        assert "warning above 300/s" in row.locator(".lim-rate").inner_text()
        assert row.get_attribute("data-level") == "ok"
        assert row.locator(".v-inner").inner_text() == "0.4"
        assert "dominant term:" in row.locator(".advice").inner_text()
    assert margin_row(dashboard, 1).locator(".v-adapt").inner_text() == "0.025"
    help_text = dashboard.locator("#stability .stab-help").text_content()
    for term in ("inner gain", "F slope", "F̂ slope", "adaptation"):
        assert term in help_text
    size = dashboard.evaluate("parseFloat(getComputedStyle(document.querySelector('#stability .advice')).fontSize)")
    assert size >= 14
    dashboard.click("#charts-card [data-tab='margin']")
    dashboard.wait_for_selector("#chart-margin .u-over", timeout=5_000)
    assert dashboard.omr_log.console_errors == []


def test_h99_warns_before_it_diverges_and_the_reason_cites_the_term(browser, live_server):
    """H = 99 on the fig8 preset (inner ratio 1.98 < 2): the warning (ρ̄ growing faster than 300/s) shows before
    the SMC lane diverges (~0.92 s), the reason cites the margin's warning and its term; screenshots at 1366×768
    and 1920×1080."""
    ARTIFACTS.mkdir(exist_ok=True)
    for w, h in ((1366, 768), (1920, 1080)):
        ctx = browser.new_context(viewport={"width": w, "height": h})
        pg = ctx.new_page()
        errors: list[str] = []
        pg.on("console", lambda m, errors=errors: m.type == "error" and errors.append(m.text))
        pg.goto(f"{live_server}/?preset=fig8_figure_eight")
        wait_dashboard(pg)
        for lane in (0, 1):
            box = lane_cell(pg, "H", lane).locator("input[type=text]").first
            box.fill("99")
            box.press("Enter")
        pg.wait_for_function(
            "() => [...document.querySelectorAll('#stability .v-inner')].every((b) => b.textContent === '1.98')",
            timeout=30_000,
        )
        pg.select_option("#speed", "0.1")  # a check every 0.2 s of simulated time stays on screen for 2 s
        pg.click("#btn-play")
        seen = pg.wait_for_function(UNSTABLE_ROW, arg=0, timeout=30_000).json_value()
        t_warn, advice = float(seen[0]), seen[1]  # the first refresh that showed it, read in the same task
        assert "faster than 300/s" in advice and "inner gain" in advice, advice
        assert "warning" in margin_row(pg, 0).locator(".v-state").inner_text()
        assert float(margin_row(pg, 0).locator(".v-rate").inner_text().rstrip("/s")) > 300
        pg.select_option("#speed", "1")
        reason = margin_row(pg, 0).locator(".reason")
        reason.wait_for(state="visible", timeout=30_000)
        reason.locator("summary").click()  # one line; the full reason on demand
        text = reason.inner_text()
        t_div = float(re.search(r"diverged at t = (0\.9\d+) s", text).group(1))
        assert t_warn < t_div, (t_warn, t_div)
        assert "the stability margin warned at t = " in text and "inner gain" in text
        pg.click("#charts-card [data-tab='margin']")
        pg.wait_for_timeout(400)
        pg.screenshot(path=str(ARTIFACTS / f"stability-{w}.png"))
        sid = pg.url.rsplit("/", 1)[-1].split("?")[0]
        record = get_json(f"{live_server}/api/sessions/{sid}")
        assert record["lanes"][0]["status"] == "diverged"
        ctx.close()
        assert errors == []
