"""A preview re-plan at t = 0 in the page (issue 23, lesson 8): the break, the plan list and Preview steps
follow the new plan, the console stays clean; the metrics show no ratio of the error to Pd."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS, get_json, sid_of, wait_dashboard
from .test_breaks import PLAN_PICKED, PREVIEW_OPEN, arm, paused_on, wait_session
from .test_dashboard import call, lane_cell, open_group
from .test_teach import SMALL_TEXT, show_explain, unfold

pytestmark = pytest.mark.browser
PD_RATIOS = """() => [...document.querySelectorAll('#metrics tr')]
  .filter(tr => tr.querySelector('th')?.textContent.includes('to Pd'))
  .map(tr => [...tr.querySelectorAll('td.mratio')].map(td => [td.textContent, td.title]))"""


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
def test_d_min_at_start_replans_and_the_page_follows(page, live_server, size):
    """Fig. 16, D_min 0.2 -> 0.6 m at t = 0: a pause on the re-plan, plan #2 picked with D_e = 0.6 m."""
    page.set_viewport_size({"width": size[0], "height": size[1]})
    page.goto(f"{live_server}/?preset=fig16_circle_preview")
    wait_dashboard(page)
    sid = sid_of(page)
    arm(page, live_server, "replan")
    open_group(page, "preview")
    box = lane_cell(page, "D_min", 0).locator("input[type=text]")
    box.fill("0.6")
    box.press("Enter")
    s = wait_session(page, live_server, paused_on("replan"), "a pause on the re-plan")
    (plan,) = s["paused_on"]["plans"]
    assert s["paused_on"]["lanes"] == [0] and plan["t_start"] == 0.0 and plan["D_e"] == pytest.approx(0.6)
    page.wait_for_function(PREVIEW_OPEN, timeout=30_000)
    page.wait_for_function(PLAN_PICKED, arg="#2 at t = 0.00 s", timeout=30_000)
    assert page.locator("#pv-plan option").count() == 2
    presenting = unfold(page)  # at 1366x768 the Preview steps fold (page: plots under 120 px): read them full size
    page.click("#pv-next")
    page.wait_for_function("() => document.getElementById('pv-count').textContent === '2 / 4'")
    text = page.inner_text("#preview-text")
    assert "= 0.600 m (plan: 0.600 m)" in text and f"t_ety = {plan['t_ety']:.3f} s" in text
    assert page.evaluate(PD_RATIOS) and all(
        cell[0] == "n/a" and "phase-shifted" in cell[1] for row in page.evaluate(PD_RATIOS) for cell in row
    )
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"replan_d_min_{size[0]}x{size[1]}.png"))
    if presenting:  # back to the dashboard: the side panel's cells
        page.click("#btn-presenter")
        page.wait_for_function("() => !document.body.classList.contains('presenter')")
    lane_cell(page, "preview", 0).locator("input[type=checkbox]").uncheck()  # PS off: a plan message with null
    wait_session(page, live_server, lambda s: not s["config"]["lanes"][0]["preview"], "preview off")
    page.click("#btn-step")  # the frame of that step comes after the plan message
    page.wait_for_function("() => !document.getElementById('time').textContent.startsWith('0.00 s')")
    assert page.locator("#pv-plan option").count() == 2  # the plans made stay listed
    assert page.omr_log.console_errors == []
    call(live_server, "DELETE", f"/api/sessions/{sid}")


def test_replan_without_lag_says_why(page, live_server):
    """Fig. 15, κ = 4 at t = 5 s: the break panel says there is no new plan, with λ and ε_lag."""
    page.goto(f"{live_server}/?preset=fig15_line_preview")
    wait_dashboard(page)
    sid = sid_of(page)
    arm(page, live_server, "replan")
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 50_000})
    wait_session(page, live_server, lambda s: s["step"] == 50_000 and s["status"] == "paused", "step 50 000")
    open_group(page, "preview")
    box = lane_cell(page, "kappa", 0).locator("input[type=text]")
    box.fill("4")
    box.press("Enter")
    s = wait_session(page, live_server, paused_on("replan"), "a pause on the re-plan")
    assert s["paused_on"]["kept"][0]["lane"] == 0
    show_explain(page, "alg1")
    page.wait_for_function("() => document.getElementById('birth-text').textContent.includes('no new plan')")
    text = page.inner_text("#birth-text")
    assert "SOFNN-SMC + PS: no new plan. The robot is not ahead of its reference" in text and "ε_lag = 0 mm" in text
    assert page.omr_log.console_errors == []
    call(live_server, "DELETE", f"/api/sessions/{sid}")


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
def test_lesson_panel_shows_the_claims(dashboard, live_server, size):
    """The lesson panel lists each claim, in words, under what the class should see."""
    dashboard.set_viewport_size({"width": size[0], "height": size[1]})
    lesson = next(x for x in get_json(f"{live_server}/api/lessons")["lessons"] if x["id"] == "08_fig16_circle")
    dashboard.click("#sidebar [data-tab='lessons']")
    dashboard.wait_for_selector("#lesson-body h3")
    dashboard.select_option(
        "#lesson-pick",
        label=next(o for o in dashboard.locator("#lesson-pick option").all_inner_texts() if lesson["title"] in o),
    )
    dashboard.click("#lesson-body details summary")
    items = dashboard.locator("#lesson-body .lesson-claims li").all_inner_texts()
    assert items == lesson["claim_texts"] and "SOFNN-SMC + PS" in items[0]
    assert dashboard.evaluate(SMALL_TEXT) == []
    dashboard.locator("#lesson-body .lesson-claims li").last.scroll_into_view_if_needed()
    ARTIFACTS.mkdir(exist_ok=True)
    dashboard.screenshot(path=str(ARTIFACTS / f"lesson_claims_{size[0]}x{size[1]}.png"))
    assert dashboard.omr_log.console_errors == []
