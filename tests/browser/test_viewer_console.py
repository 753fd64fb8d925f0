"""The 3D viewer's console, in Debian's Chromium: viser's bundled THREE.Clock deprecation is dropped
(``viser_proxy.QUIET_CLOCK``, issue 23), every other warning of the viewer still reaches the console."""

from __future__ import annotations

import pytest

from .conftest import until
from .test_scene_views import open_preset, play_to

pytestmark = pytest.mark.browser

PROBE = "a warning of the viewer's own"
# Chromium's own GL driver diagnostics ("[.WebGL-0x…]GL Driver Message (OpenGL, Performance, …): GPU stall due to
# ReadPixels", at most 4 per page, then "no longer repeat"): written by the browser's software GL at the viewer's
# start, not by a script, so not something a console.warn filter sees. Counted apart, not hidden.
CHROMIUM_GL = "[.WebGL-"


def test_the_viewer_logs_no_three_clock_warning_and_passes_every_other(page, live_server):
    """A Fig. 15 page with the real viewer, played to t > 0.5 s and switched to the plan close-up, logs no script
    warning (no THREE.Clock deprecation); a warning logged inside the viewer's frame still arrives (the filter drops
    one message only)."""
    warnings: list[str] = []
    page.on("console", lambda m: m.type == "warning" and warnings.append(m.text))
    open_preset(page, live_server, "fig15_line_preview")
    play_to(page, 0.5)
    page.select_option("#scene-view", "plan")
    viewer = next(f for f in page.frames if "/viewer/" in f.url)
    viewer.evaluate("(text) => console.warn(text)", PROBE)
    until(page, lambda: PROBE in warnings, what="the viewer's own warning")
    assert not any("THREE.Clock" in w for w in warnings)
    assert [w for w in warnings if w != PROBE and not w.startswith(CHROMIUM_GL)] == []
    assert sum(w.startswith(CHROMIUM_GL) for w in warnings) <= 4
    assert page.omr_log.console_errors == []
