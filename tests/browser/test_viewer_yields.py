"""The 3D viewer yields to the charts when its frames are costly (issue 23, ``frameGap`` in web/js/ui/scene.js).

In software WebGL a viewer frame holds the page's main thread until the GPU process has drawn it and read it back.
Here every viewer frame is made to cost at least ``COST_MS`` of the main thread (a busy wait in its ``clear``, which
three.js calls once per frame), and the run plays at 4x: a frame would hold the charts back by 0.48 s of run time,
over the budget, so the viewer draws rarely (at most ``RARE_SHARE`` of the main thread, one frame every 2.4 s or
more). Without the budget it draws at its yield rate (2 a second) or holds (one every 2 s) and catches up.
"""

from __future__ import annotations

import time

import pytest

from .conftest import until
from .test_scene_views import open_preset

pytestmark = pytest.mark.browser

COST_MS = 120
RARE_SHARE = 0.05  # web/js/ui/scene.js
WINDOW_S = 5.0

COSTLY = """(ms) => {
  window.__frames = 0;
  const clear = WebGL2RenderingContext.prototype.clear;
  WebGL2RenderingContext.prototype.clear = function (...a) {
    window.__frames += 1;
    const t0 = performance.now();
    while (performance.now() - t0 < ms);
    return clear.apply(this, a);
  };
}"""


def test_costly_viewer_frames_at_4x_make_the_viewer_draw_rarely(page, live_server):
    open_preset(page, live_server, "fig8_figure_eight")
    viewer = next(f for f in page.frames if "/viewer/" in f.url)
    viewer.evaluate(COSTLY, COST_MS)
    until(page, lambda: viewer.evaluate("window.__frames") > 0, what="a costly viewer frame")
    page.select_option("#speed", "4")
    page.click("#btn-play")
    until(page, lambda: float(page.evaluate("Number(document.body.dataset.t || 0)")) > 2.0, what="the run plays")
    t0, n0 = time.monotonic(), viewer.evaluate("window.__frames")
    t_run0 = float(page.evaluate("Number(document.body.dataset.t)"))
    page.wait_for_timeout(WINDOW_S * 1000)
    drawn = viewer.evaluate("window.__frames") - n0
    wall = time.monotonic() - t0
    played = float(page.evaluate("Number(document.body.dataset.t)")) - t_run0
    assert played > 2.0, "the run kept playing through the window"
    gap = COST_MS / 1000 / RARE_SHARE  # s: the least gap between the viewer's frames
    assert drawn <= wall / gap + 2, f"{drawn} viewer frames in {wall:.1f} s, at most one per {gap:.1f} s expected"
    assert page.omr_log.console_errors == []
