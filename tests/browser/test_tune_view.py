"""The Tune tab in Debian's Chromium: a 2-D sweep drawn as a heatmap, a point opened as a lane, a study."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS

pytestmark = pytest.mark.browser


def _axis(page, k: int, name: str, low: float, high: float, steps: int | None, log: bool) -> None:
    row = page.locator(f".tune-param[data-axis='{k}']")
    row.locator("select").select_option(name)
    inputs = row.locator("input.num")
    inputs.nth(0).fill(str(low))
    inputs.nth(1).fill(str(high))
    if steps is not None:
        inputs.nth(2).fill(str(steps))
    row.locator("input[type=checkbox]").set_checked(log)


def _open_tab(page) -> None:
    page.click("#sidebar [data-tab='tune']")
    page.wait_for_selector(".tune-param[data-axis='1']")
    page.wait_for_function("() => document.getElementById('tune-lane').options.length === 2")


def _wait_done(page, timeout: float = 120_000) -> str:
    page.wait_for_function(
        "() => /^(complete|cancelled|failed)/.test(document.getElementById('tune-state').textContent)", timeout=timeout
    )
    return page.inner_text("#tune-state")


def test_sweep_heatmap_marks_diverged_points_and_opens_a_point(dashboard):
    """A 3 × 2 sweep finishes, the heatmap counts its diverged points, and a click adds that point as a lane."""
    _open_tab(dashboard)
    dashboard.select_option("#tune-lane", "1")
    _axis(dashboard, 0, "lane.k1", 2, 6, 3, False)
    _axis(dashboard, 1, "lane.H", 20, 5000, 2, True)
    dashboard.click("#tune-start")
    assert _wait_done(dashboard).startswith("complete: 6/6")
    assert "6 rows, 3 diverged or refused" in dashboard.inner_text("#tune-info")
    ARTIFACTS.mkdir(exist_ok=True)
    dashboard.locator("#tune-plot").screenshot(path=str(ARTIFACTS / "tune_heatmap.png"))
    box = dashboard.locator("#tune-plot").bounding_box()
    # the cells span x ∈ [58, width − 158] (the colour bar is right of them), y ∈ [12, height − 40]
    x = box["x"] + 58 + (box["width"] - 158) * 5 / 6
    y = box["y"] + 12 + (box["height"] - 52) * 3 / 4
    dashboard.mouse.click(x, y)  # k1 = 6, h = 20
    assert "restarts the run" in dashboard.inner_text("#confirm-text")
    dashboard.click("#confirm-ok")
    dashboard.wait_for_function("() => document.querySelectorAll('#metrics thead th').length === 4", timeout=20_000)
    assert "SOFNN-SMC #4" in dashboard.inner_text("#metrics thead")
    assert dashboard.omr_log.console_errors == []


def test_study_shows_its_best_trial_and_applies_it(dashboard):
    """A 4-trial study finishes with a best trial, and 'apply best' sets its k1 on the lane."""
    _open_tab(dashboard)
    dashboard.select_option("#tune-kind", "study")
    dashboard.select_option("#tune-lane", "1")
    _axis(dashboard, 0, "lane.k1", 1, 9, None, False)
    dashboard.fill("#tune-count", "4")
    dashboard.click("#tune-start")
    assert _wait_done(dashboard).startswith("complete: 4/4")
    text = dashboard.inner_text("#tune-summary")
    assert text.startswith("best trial")
    k1 = float(text.split("lane.k1 = ")[1].split(")")[0])
    dashboard.click("#tune-apply")
    dashboard.wait_for_function(
        "() => [...document.querySelectorAll('#log li')].some(li => li.textContent.includes('k1'))", timeout=20_000
    )
    assert 1 <= k1 <= 9 and dashboard.omr_log.console_errors == []


def test_a_result_file_opens_again(dashboard, tmp_path):
    """A result file written by omr_core opens in the Tune tab with all its rows drawn."""
    from omr_core.scenarios import get_preset
    from omr_core.tuning import Axis, SweepSpec, run_sweep, save

    base = get_preset("fig8_figure_eight")
    base = base.model_copy(update={"scenario": base.scenario.model_copy(update={"horizon": 0.2})})
    spec = SweepSpec(
        lane=1, axes=[Axis(name="lane.k1", low=1, high=3, steps=2), Axis(name="lane.k2", low=1, high=3, steps=2)]
    )
    path, _ = save(run_sweep(base, spec), tmp_path / "r.json")
    _open_tab(dashboard)
    dashboard.set_input_files("#tune-file", str(path))
    assert _wait_done(dashboard).startswith("complete: 4/4")
    assert dashboard.inner_text("#tune-info").startswith("4 rows, 0 diverged")
    assert dashboard.omr_log.console_errors == []


def test_robustness_with_chosen_noise_sigma(dashboard, live_server):
    """The sensor-noise σ fields show the model's defaults and bounds; a σ beyond its bound is refused in the
    page with the allowed range; the chosen σ reaches the job's spec (and so its result file)."""
    from .test_dashboard import call

    _open_tab(dashboard)
    dashboard.select_option("#tune-kind", "robust")
    assert dashboard.locator("#tune-sigma").is_hidden()
    dashboard.check("#tune-noise")
    assert dashboard.locator("#tune-noise-omega").input_value() == "0.05"
    assert dashboard.get_attribute("#tune-noise-pose", "max") == "0.5"
    dashboard.fill("#tune-noise-pose", "0.9")
    dashboard.click("#tune-start")
    dashboard.wait_for_selector(".toast >> text=σ of X, Y: 0.9 is outside [0, 0.5] m")
    dashboard.fill("#tune-noise-pose", "0.002")
    dashboard.fill("#tune-noise-omega", "0.2")
    dashboard.fill("#tune-count", "2")
    dashboard.click("#tune-start")
    assert _wait_done(dashboard, timeout=240_000).startswith("complete: 2/2")
    (job, *_) = call(live_server, "GET", "/api/tune/jobs")
    assert job["spec"]["noise"]["sigma"] | {"seed": 0} == {
        "kind": "noise",
        "pose": 0.002,
        "heading": 0.002,
        "omega": 0.2,
        "seed": 0,
    }
    assert dashboard.omr_log.console_errors == []
