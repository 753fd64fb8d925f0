"""Issue 10: the time charts use the height they have on a projector (1366×768) and at 1920×1080, and presenter
mode makes them larger still. Debian's Chromium through Playwright; screenshots in artifacts/."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS
from .test_lecture import OFF_SCREEN_JS, lecture, run_until  # noqa: F401 (lecture: a fixture)

pytestmark = pytest.mark.browser

# Plot areas (uPlot's .u-over) of the three error charts: [width, height] each.
PLOTS_JS = """() => [...document.querySelectorAll('#chart-errors .u-over')].map((e) => {
  const r = e.getBoundingClientRect(); return [Math.round(r.width), Math.round(r.height)]; })"""
# Time axes drawn (horizontal axes with tick labels; a stack's upper charts have a 4 px stub instead).
AXES_JS = """() => [...document.querySelectorAll('#chart-errors .u-axis')]
  .filter((a) => a.offsetWidth > a.offsetHeight && a.offsetHeight > 30).length"""


def plots(pg, n: int = 3) -> list[list[int]]:
    pg.wait_for_function(f"() => document.querySelectorAll('#chart-errors .u-over').length === {n}")
    return pg.evaluate(PLOTS_JS)


@pytest.mark.parametrize("size", [(1366, 768), (1920, 1080)], ids=["1366", "1920"])
def test_error_charts_are_tall_enough(lecture, size):  # noqa: F811 (the fixture imported above)
    """Each error chart's plot is at least 140 px high in the default layout (one chart tab, not the grid), each
    with its own time axis when side by side; presenter mode gives each a larger plot, at least 160 px high, and
    leaving it brings the default back; nothing leaves the screen."""
    pg = lecture("fig8_figure_eight", size=size)
    run_until(pg, 2)
    default = plots(pg)
    assert all(h >= 140 for _, h in default), default
    assert pg.evaluate(AXES_JS) == 3  # a time axis under each chart (side by side) or under the stack
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / f"charts-default-{size[0]}.png"))
    assert pg.evaluate(OFF_SCREEN_JS) == []
    pg.click("#btn-presenter")
    pg.wait_for_function(
        f"() => [...document.querySelectorAll('#chart-errors .u-over')].every((e) => "
        f"e.getBoundingClientRect().width > {max(w for w, _ in default) + 50})"
    )
    shown = plots(pg)
    assert pg.evaluate(AXES_JS) == 1  # stacked, full width: one time axis under the stack
    assert all(w * h > 1.5 * dw * dh and h >= 160 for (w, h), (dw, dh) in zip(shown, default, strict=True)), shown
    pg.screenshot(path=str(ARTIFACTS / f"charts-presenter-{size[0]}.png"))
    assert pg.evaluate(OFF_SCREEN_JS) == []
    pg.keyboard.press("Escape")
    narrow = max(w for w, _ in default) + 2
    pg.wait_for_function(
        "() => [...document.querySelectorAll('#chart-errors .u-over')].every((e) => "
        f"e.getBoundingClientRect().height >= 140 && e.getBoundingClientRect().width <= {narrow})"
    )
    assert pg.omr_log.console_errors == []
