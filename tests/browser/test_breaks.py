"""Break on event in Debian's Chromium (docs/protocol.md §5.4): the shared "pause on" checkboxes, the pause on a rule
birth with Algorithm 1's numbers from the server on the panel and the membership chart, step once more and continue,
a watch link that sees but cannot set; screenshots at 1366×768 and 1920×1080."""

from __future__ import annotations

import re

import pytest

from .conftest import ARTIFACTS, CONTROL_TOKEN, WATCH_TOKEN, get_json, recorded_page, sid_of, until, wait_dashboard
from .test_dashboard import call, lane_cell, open_group, open_with
from .test_teach import SMALL_TEXT, session, show_explain

pytestmark = pytest.mark.browser
NUM = r"([−\-0-9.e+]+)"  # a number as format.js writes it (U+2212 minus)
STATUS_HAS = "(word) => document.getElementById('status').textContent.includes(word)"
PREVIEW_OPEN = """() => document.querySelector(".explain-views [data-view='preview']")
  .getAttribute('aria-pressed') === 'true'"""
PLAN_PICKED = "(t) => !!document.getElementById('pv-plan').selectedOptions[0]?.textContent.endsWith(t)"
BIRTH_H3 = "() => (document.querySelector('#birth-text h3')?.textContent || '').startsWith('Rule #')"
SMALL_BREAK_TEXT = SMALL_TEXT.replace("#preview-text *'", "#preview-text *, #birth-text *, #break-tools *'")
# The new rule's dashed curve, in the chart's canvas: pixels of its colour (#b3261e) around the rule's peak.
RED_NEAR_PEAK = """() => import('/js/ui/uplot-tracked.js').then(m => {
  const u = m.chartsIn(document.getElementById('chart-birth'))[0];
  const b = window.__birth;
  const px = Math.round(u.valToPos(b.new.centre, 'x', true)), py = Math.round(u.valToPos(1, 'y', true));
  const w = 60 * devicePixelRatio, d = u.ctx.getImageData(px - w, py - 6, 2 * w, 12).data;
  let red = 0;
  for (let k = 0; k < d.length; k += 4) if (Math.abs(d[k] - 179) < 30 && d[k + 1] < 80 && d[k + 2] < 80) red++;
  return {red, lo: u.scales.x.min, hi: u.scales.x.max};
})"""


def wait_drawn(page, birth: dict) -> dict:
    """Wait until the birth chart shows the new rule's dashed curve; its pixel count and x range."""
    page.evaluate("b => { window.__birth = b; }", birth)
    drawn = lambda: (r := page.evaluate(RED_NEAR_PEAK))["red"] > 20 and r  # noqa: E731
    return until(page, drawn, 15_000, "the new rule on the chart")


def wait_session(page, live_server, test, what: str, timeout: float = 60_000) -> dict:
    """Wait until the page's session (REST) passes ``test``; return it."""

    def probe() -> dict | None:
        s = session(page, live_server)
        return s if test(s) else None

    return until(page, probe, timeout, what)


def shown(pattern: str, text: str) -> list[float]:
    """The numbers a panel shows where ``pattern`` has ``{N}`` (format.js writes minus as U+2212)."""
    m = re.search(pattern.replace("{N}", NUM), text)
    assert m, f"{pattern!r} not in {text!r}"
    return [float(g.replace("−", "-")) for g in m.groups()]


def wait_break(page, live_server, after_id: int = 0) -> dict:
    """Wait until the session is paused on a rule birth newer than event ``after_id`` and the panel shows it."""

    def paused(s: dict) -> bool:
        brk = s["paused_on"]
        return s["status"] == "paused" and brk is not None and brk["on"] == "rule_birth" and brk["id"] > after_id

    brk = wait_session(page, live_server, paused, "a pause on a rule birth")["paused_on"]
    page.wait_for_function(
        "() => (document.querySelector('#birth-text h3')?.textContent || '')"
        f".startsWith('Rule #{brk['births'][0]['new']['id']} ')",
        timeout=30_000,
    )
    return brk


def paused_on_a_birth_with_rules_before(pg, live_server) -> dict:
    """fig14 (one SOFNN-SMC lane): tick "rule birth", play, then continue to a birth that has rules before it."""
    pg.goto(f"{live_server}/?preset=fig14_rule_growth")
    wait_dashboard(pg)
    pg.wait_for_function("() => document.getElementById('status').textContent.includes('ready')", timeout=30_000)
    show_explain(pg, "alg1")
    pg.check("#brk-rule_birth")
    wait_session(pg, live_server, lambda s: s["breaks"]["rule_birth"], "the break armed")
    pg.click("#btn-play")
    brk = wait_break(pg, live_server)
    while not brk["births"][0]["before"]["id"]:  # the very first birth (step 0) has no rules before it
        pg.click("#brk-continue")
        brk = wait_break(pg, live_server, brk["id"])
    return brk


def test_pause_on_a_rule_birth_shows_algorithm_1_with_the_servers_numbers(page, live_server):
    """The run pauses right after a birth's step; the panel's x1, M_max, Mt, c_new, σ_new, W and R_tab1 are the
    server's; the chart draws the new rule and spans the search window; step once more advances one step;
    continue pauses at the next birth."""
    brk = paused_on_a_birth_with_rules_before(page, live_server)
    s = session(page, live_server)
    b = brk["births"][0]
    assert s["status"] == "paused" and s["step"] == brk["event_step"] + 1 == b["step"] + 1
    text = page.inner_text("#birth-text")
    assert f"Rule #{b['new']['id']} born" in text and f"wheel {b['wheel']}" in text
    (x,) = shown(r"x1 = ω\d = {N} rad/s", text)
    assert x == pytest.approx(b["x"], rel=1e-5)
    (m_max,) = shown(r"M_max = max μ_k\(x1\) = {N}", text)
    assert m_max == pytest.approx(b["criterion"]["m_max"], rel=1e-3)
    assert f"best match: rule #{b['criterion']['best_id']}" in text
    below, mt = shown(r"M_max {N} < Mt {N}", text)
    assert mt == b["criterion"]["Mt"] and below == pytest.approx(m_max) and below < mt
    c_new, s_new = shown(r"c_new = {N}, σ_new = {N},", text)
    assert c_new == pytest.approx(b["new"]["centre"], rel=1e-5) and s_new == b["new"]["width"]
    (half,) = shown(r"x1 ± σ_max·√ln\(1/Mt1\) = x1 ± {N}", text)
    assert half == pytest.approx(b["access"]["half_width"], rel=1e-3)
    fired = [int(k) for k in re.findall(r"#(\d+) \(μ", text)]
    assert fired == b["access"]["id"] and b["new"]["id"] in fired
    drawn = wait_drawn(page, b)
    assert drawn["lo"] <= b["access"]["lo"] and drawn["hi"] >= b["access"]["hi"]
    assert page.evaluate(SMALL_BREAK_TEXT) == []
    # step once more: one step (dt), still paused; then continue: paused at the next birth, a later step
    step = s["step"]
    page.click("#brk-step")
    assert wait_session(page, live_server, lambda s: s["step"] > step, "one step")["step"] == step + 1
    assert session(page, live_server)["status"] == "paused"
    page.click("#brk-continue")
    nxt = wait_break(page, live_server, brk["id"])
    assert nxt["event_step"] > b["step"]
    page.uncheck("#brk-rule_birth")
    wait_session(page, live_server, lambda s: not s["breaks"]["rule_birth"], "the break disarmed")
    page.click("#sidebar [data-tab='log']")
    assert "paused on a rule birth" in page.inner_text("#log")
    assert page.omr_log.console_errors == []


def test_a_watch_link_sees_the_breaks_and_the_pause_but_cannot_set_them(browser, token_server):
    """The teacher's armed breaks show (checked, greyed) on a watch link, and so does the pause with its numbers."""
    sid = call(token_server, "POST", "/api/sessions", {"preset": "fig14_rule_growth"}, token=CONTROL_TOKEN)["id"]
    call(token_server, "POST", f"/api/sessions/{sid}/breaks", {"divergence": True}, token=CONTROL_TOKEN)
    ctx, watcher = open_with(browser, token_server, f"/s/{sid}?token={WATCH_TOKEN}")
    try:
        wait_dashboard(watcher)
        show_explain(watcher, "alg1")
        assert watcher.is_checked("#brk-divergence") and watcher.is_disabled("#brk-divergence")
        assert watcher.is_disabled("#brk-rule_birth") and watcher.is_disabled("#brk-step")
        call(token_server, "POST", f"/api/sessions/{sid}/breaks", {"rule_birth": True}, token=CONTROL_TOKEN)
        watcher.wait_for_function("() => document.getElementById('brk-rule_birth').checked", timeout=20_000)
        call(token_server, "POST", f"/api/sessions/{sid}/transport", {"command": "play"}, token=CONTROL_TOKEN)
        watcher.wait_for_function(BIRTH_H3, timeout=60_000)
        assert watcher.is_disabled("#brk-continue")
        assert watcher.omr_log.console_errors == []
    finally:
        ctx.close()
        call(token_server, "DELETE", f"/api/sessions/{sid}", token=CONTROL_TOKEN)


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)])
def test_screenshot_of_a_rule_birth(browser, live_server, size):
    """The Algorithm 1 view paused on a rule birth, into artifacts/; its text at least 14 px."""
    ARTIFACTS.mkdir(exist_ok=True)
    ctx, pg = recorded_page(browser, live_server, *size)
    try:
        wait_drawn(pg, paused_on_a_birth_with_rules_before(pg, live_server)["births"][0])
        pg.screenshot(path=str(ARTIFACTS / f"breaks_alg1_{size[0]}x{size[1]}.png"))
        assert pg.evaluate(SMALL_BREAK_TEXT) == []
        pg.click("#btn-presenter")  # the view a projector shows: the chart card fills the page
        pg.wait_for_function("() => document.getElementById('btn-presenter').getAttribute('aria-pressed') === 'true'")
        wait_drawn(pg, session(pg, live_server)["paused_on"]["births"][0])
        pg.screenshot(path=str(ARTIFACTS / f"breaks_alg1_presenter_{size[0]}x{size[1]}.png"))
        assert pg.evaluate(SMALL_BREAK_TEXT) == []
        assert pg.omr_log.console_errors == []
    finally:
        ctx.close()


def paused_on(kind: str):
    """A session test: paused on a break of ``kind``."""
    return lambda s: s["status"] == "paused" and (s["paused_on"] or {}).get("on") == kind


def arm(page, live_server, kind: str) -> None:
    """Tick the "pause on" box of ``kind`` in the Algorithm 1 view and wait until the session has it armed."""
    show_explain(page, "alg1")
    page.check(f"#brk-{kind}")
    wait_session(page, live_server, lambda s: s["breaks"][kind], f"the {kind} break armed")


def test_pause_on_a_divergence_shows_the_lane_and_its_reason(page, live_server):
    """fig8 with SOFNN-SMC's h = 150 (dt·h/Iw = 3, past the explicit step's limit of method.md §10): with
    "divergence" ticked, play pauses right after the step in which that lane diverged, the other lane in
    lockstep; the panel names the lane and the server's reason, the status shows the pause; continue plays on."""
    cfg = get_json(f"{live_server}/api/presets/fig8_figure_eight")["config"]
    cfg["scenario"]["horizon"] = 1.0
    cfg["lanes"][1]["H"] = [150.0] * 4
    sid = call(live_server, "POST", "/api/sessions", {"config": cfg})["id"]
    page.goto(f"{live_server}/s/{sid}")
    wait_dashboard(page)
    arm(page, live_server, "divergence")
    page.click("#btn-play")
    s = wait_session(page, live_server, paused_on("divergence"), "a pause on a divergence")
    brk = s["paused_on"]
    (d,) = brk["diverged"]
    assert brk["lanes"] == [1] and d["lane"] == 1 and s["step"] == brk["event_step"] + 1
    assert [lane["status"] for lane in s["lanes"]] == ["paused", "diverged"]
    page.wait_for_function(
        "() => document.querySelector('#birth-text h3')?.textContent === 'Paused on a divergence'", timeout=30_000
    )
    assert f"SOFNN-SMC: {d['reason']}" in page.inner_text("#birth-text")
    page.wait_for_function(STATUS_HAS, arg="paused", timeout=20_000)
    assert page.is_enabled("#brk-continue")
    page.click("#brk-continue")  # the SMC lane goes on to the end; no second divergence to stop at
    wait_session(page, live_server, lambda s: s["status"] == "finished", "the run finished", timeout=120_000)
    assert page.omr_log.console_errors == []
    call(live_server, "DELETE", f"/api/sessions/{sid}")


def test_pause_on_a_re_plan_opens_the_preview_steps_on_the_new_plan(page, live_server):
    """fig15 with "re-plan" ticked, paused at step 500 (t = 0.05 s, where the preview lane lags its reference): a
    new κ typed into the preview lane's cell re-plans it there; the session stays paused on that re-plan and the
    page says so and opens Preview steps on the plan made at that step. (Typed while running, the change lands at
    whatever step the run has reached, and from about 2 s on the lane often no longer lags: no re-plan.)"""
    page.goto(f"{live_server}/?preset=fig15_line_preview")
    wait_dashboard(page)
    sid = sid_of(page)
    arm(page, live_server, "replan")
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 500})
    wait_session(page, live_server, lambda s: s["step"] == 500 and s["status"] == "paused", "step 500")
    open_group(page, "preview")  # the cell's group may be folded
    box = lane_cell(page, "kappa", 0).locator("input[type=text]")
    box.fill("0.5")
    box.press("Enter")
    s = wait_session(page, live_server, paused_on("replan"), "a pause on a re-plan")
    brk = s["paused_on"]
    (plan,) = brk["plans"]
    assert brk["lanes"] == [0] and brk["step"] == s["step"] == 500 and s["lanes"][0]["status"] == "paused"
    assert plan["t_start"] == pytest.approx(500 * 1e-4)
    page.wait_for_function(PREVIEW_OPEN, timeout=30_000)
    page.wait_for_function(PLAN_PICKED, arg=f"at t = {plan['t_start']:.2f} s", timeout=30_000)
    assert page.locator("#pv-plan option").count() >= 2  # the first plan at t = 0 and the re-plan
    text = page.evaluate("() => document.getElementById('birth-text').textContent")
    assert "Paused on a re-plan" in text and "SOFNN-SMC + PS re-planned" in text
    assert page.evaluate(SMALL_BREAK_TEXT) == []
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "breaks_replan_1366x768.png"))
    assert page.omr_log.console_errors == []
    call(live_server, "DELETE", f"/api/sessions/{sid}")
