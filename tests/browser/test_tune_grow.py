"""The Tune tab grown toward optuna-dashboard and MATLAB's tools, in Debian's Chromium: the preset's metrics
window by default, a colour bar and hover read-out, 14 px canvas text, a sortable trial table whose rows open
a point (asking first), parameter importance from the server and parallel coordinates; signal requirements
reach a study's constraints."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS, get_json
from .test_tune_view import _axis, _open_tab, _wait_done

pytestmark = pytest.mark.browser


def _num(text: str) -> float:
    return float(text.replace("−", "-"))


def test_sweep_scores_the_presets_window_and_shows_what_a_tuner_reads(dashboard, live_server):
    _open_tab(dashboard)
    assert dashboard.input_value("#tune-t0") == "3", "Fig. 8's window after the start transient, t ≥ 3 s"
    assert "t ≥ 3 s" in dashboard.inner_text("#tune-window-hint")
    dashboard.select_option("#tune-lane", "1")
    _axis(dashboard, 0, "lane.k1", 1, 10, 4, False)
    _axis(dashboard, 1, "lane.H", 5, 80, 3, True)
    dashboard.click("#tune-start")
    assert _wait_done(dashboard).startswith("complete: 12/12")
    (job, *_) = get_json(f"{live_server}/api/tune/jobs")
    assert job["spec"]["window"] == {"t0": 3.0, "t1": None, "band": 0.001}
    assert "scored over t ∈ [3, end] s" in dashboard.inner_text("#tune-info")
    # windowed, the errors are tens of µm (the start transient would give ~17-21 mm)
    rows = get_json(f"{live_server}/api/tune/jobs/{job['id']}/rows")["rows"]
    assert max(r["metrics"]["rms_e_p"] for r in rows) < 2e-3
    assert dashboard.evaluate("() => document.getElementById('tune-plot').getContext('2d').font").startswith("14px")
    # hover read-out: the cell under the pointer, its parameters and value with the unit
    box = dashboard.locator("#tune-plot").bounding_box()
    dashboard.mouse.move(box["x"] + 58 + (box["width"] - 158) / 8, box["y"] + 12 + (box["height"] - 52) * 5 / 6)
    hover = dashboard.inner_text("#tune-hover")
    assert hover.startswith("point 0: lane.k1 = 1, lane.H = 5 → rms_e_p = ") and hover.endswith("m"), hover
    # the trial table: every row, parameters and metrics with units; sorting by rms_e_p puts the best first
    head = [h.rstrip(" ▲▼") for h in dashboard.locator("#tune-trials thead th").all_inner_texts()]
    assert head[:4] == ["point", "status", "lane.k1", "lane.H"] and any(h.startswith("rms_e_p [") for h in head)
    assert "settling_e_p [s]" in head and dashboard.locator("#tune-trials tbody tr").count() == 12
    col = next(k for k, h in enumerate(head) if h.startswith("rms_e_p ["))
    dashboard.locator("#tune-trials thead th").nth(col).locator("button").click()
    values = [_num(r.split("\t")[col]) for r in dashboard.locator("#tune-trials tbody tr").all_inner_texts()]
    assert values == sorted(values)
    best = min(rows, key=lambda r: r["metrics"]["rms_e_p"])
    assert dashboard.locator("#tune-trials tbody tr").first.inner_text().startswith(f"{best['index']}\t")
    # importance (Optuna on the server) and parallel coordinates (a line per finished row)
    dashboard.wait_for_selector("#tune-importance meter", timeout=30_000)
    names = dashboard.locator("#tune-importance .tune-imp span:first-child").all_inner_texts()
    assert sorted(names) == ["lane.H", "lane.k1"]
    assert dashboard.locator("#tune-parallel svg polyline").count() == 12
    ARTIFACTS.mkdir(exist_ok=True)
    for part in ("plot", "trials", "importance", "parallel"):
        dashboard.locator(f"#tune-{part}").screenshot(path=str(ARTIFACTS / f"tune_{part}_1366x768.png"))
    # a table row opens the point as a lane, after asking: cancel keeps the run, OK adds the lane
    dashboard.locator("#tune-trials tbody tr").first.click()
    assert "restarts the run" in dashboard.inner_text("#confirm-text")
    dashboard.click("#confirm button[value=cancel]")
    assert dashboard.locator("#metrics thead th").count() == 3
    dashboard.locator("#tune-trials tbody tr").first.click()
    dashboard.click("#confirm-ok")
    dashboard.wait_for_function("() => document.querySelectorAll('#metrics thead th').length === 4", timeout=20_000)
    assert f"#{best['index']}" in dashboard.inner_text("#metrics thead")
    assert dashboard.omr_log.console_errors == []


def test_signal_requirements_become_the_studys_constraints(dashboard, live_server):
    _open_tab(dashboard)
    dashboard.select_option("#tune-kind", "study")
    dashboard.select_option("#tune-lane", "1")
    _axis(dashboard, 0, "lane.k1", 1, 9, None, False)
    dashboard.fill("#tune-count", "3")
    dashboard.fill("#tune-req-limit-0", "300")
    dashboard.select_option("#tune-req-1", "overshoot_e_x")
    dashboard.fill("#tune-req-limit-1", "0.5")
    dashboard.fill("#tune-band", "0.5")
    dashboard.click("#tune-start")
    assert _wait_done(dashboard).startswith("complete: 3/3")
    (job, *_) = get_json(f"{live_server}/api/tune/jobs")
    assert job["spec"]["constraints"] == [
        {"metric": "peak_tau", "limit": 300.0},
        {"metric": "overshoot_e_x", "limit": 0.5},
    ]
    assert job["spec"]["window"] == {"t0": 3.0, "t1": None, "band": 0.0005}
    assert dashboard.locator("#tune-trials thead th").all_inner_texts()[3] == "objective"
    assert dashboard.omr_log.console_errors == []


@pytest.mark.parametrize("size", [(1366, 768), (1093, 614), (1920, 1080)], ids=["1366", "125%", "1920"])
def test_screenshots_of_the_grown_tune_view(browser, live_server, tmp_path, size):
    """A 4 × 3 sweep result opened in the Tune tab at 1366×768, 125 % zoom and 1920×1080 (artifacts/): the
    plot, its colour bar, the table, importance and parallel coordinates fit the panel's width; text ≥ 14 px."""
    from omr_core.scenarios import get_preset
    from omr_core.tuning import Axis, SweepSpec, run_sweep, save

    from .conftest import recorded_page, wait_dashboard

    base = get_preset("fig8_figure_eight")
    base = base.model_copy(update={"scenario": base.scenario.model_copy(update={"horizon": 4.0})})
    axes = [Axis(name="lane.k1", low=1, high=10, steps=4), Axis(name="lane.H", low=5, high=80, steps=3, scale="log")]
    path, _ = save(run_sweep(base, SweepSpec(lane=1, axes=axes, window={"t0": 3.0})), tmp_path / "r.json")
    ctx, page = recorded_page(browser, live_server, *size)
    try:
        page.goto(live_server + "/")
        wait_dashboard(page)
        _open_tab(page)
        page.set_input_files("#tune-file", str(path))
        assert _wait_done(page).startswith("complete: 12/12")
        page.wait_for_selector("#tune-importance meter", timeout=30_000)
        panel = page.locator("#tune").bounding_box()
        for part in ("plot", "trials", "importance", "parallel"):
            box = page.locator(f"#tune-{part}").bounding_box()
            assert box["x"] >= panel["x"] - 1 and box["x"] + box["width"] <= panel["x"] + panel["width"] + 1, part
        small = page.evaluate(
            """() => [...document.querySelectorAll('#tune-trials *, #tune-importance *, #tune-hover, #tune-info')]
              .filter(e => e.offsetParent !== null
                && [...e.childNodes].some(n => n.nodeType === 3 && n.textContent.trim()))
              .map(e => [e.tagName, parseFloat(getComputedStyle(e).fontSize)]).filter(x => x[1] < 14)"""
        )
        assert small == []
        ARTIFACTS.mkdir(exist_ok=True)
        page.locator("#tune-plot").scroll_into_view_if_needed()
        page.screenshot(path=str(ARTIFACTS / f"tune_view_{size[0]}x{size[1]}.png"))
        page.locator("#tune-parallel").scroll_into_view_if_needed()
        page.screenshot(path=str(ARTIFACTS / f"tune_view_lower_{size[0]}x{size[1]}.png"))
        assert page.omr_log.console_errors == []
    finally:
        ctx.close()
