"""Issue 10's smaller defects that had no browser test yet: the chart markers' labels, and the metrics of a
finished run opened again. Debian's Chromium through Playwright, 1366×768."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS, sid_of, wait_dashboard
from .test_dashboard import call

pytestmark = pytest.mark.browser

MARKERS = "() => [...document.querySelectorAll('#chart-errors .uplot')].map((e) => e.dataset.markers)"


def test_markers_use_the_panels_label(dashboard, live_server):
    """A change of Γr is marked "Γr" on the charts (the schema's label, as in the panel and the log), not
    "Gamma_r"."""
    sid = sid_of(dashboard)
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 2000})
    body = {"scope": "lane", "lane": 1, "path": "Gamma_r", "value": 2}
    call(live_server, "PATCH", f"/api/sessions/{sid}/params", body)
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "step", "n": 2000})
    dashboard.wait_for_function(f"() => {MARKERS}().every((m) => m === 'Γr')", timeout=30_000)
    assert dashboard.omr_log.console_errors == []


def test_a_finished_run_opened_again_shows_every_metric(dashboard, live_server):
    """A run finished, then opened again (a reload): chattering and time / step read numbers, not "–", and the
    first lane's time per step leaves the kernels' first call out (no compile time: not tens of times the
    other lane's)."""
    sid = sid_of(dashboard)
    call(live_server, "POST", f"/api/sessions/{sid}/transport", {"command": "run_to_end"})
    dashboard.wait_for_function(
        "() => document.getElementById('status').textContent.startsWith('finished')", timeout=120_000
    )
    dashboard.reload()
    wait_dashboard(dashboard)
    dashboard.wait_for_function("() => document.getElementById('status').textContent.startsWith('finished')")
    dashboard.wait_for_function(
        "() => [...document.querySelectorAll(\"#metrics tr[data-row='time_per_step_us'] td.val\")]"
        ".every((td) => /^[0-9.]+$/.test(td.textContent))",
        timeout=30_000,
    )
    cells = {
        row: dashboard.locator(f"#metrics tr[data-row='{row}'] td.val").all_inner_texts()
        for row in ("chattering", "time_per_step_us")
    }
    assert all(text not in ("–", "") for texts in cells.values() for text in texts), cells
    smc, net = (float(x) for x in cells["time_per_step_us"])
    assert 0 < smc < 10 * net, cells  # the compile time (22-656 µs per step before) is left out
    ARTIFACTS.mkdir(exist_ok=True)
    dashboard.screenshot(path=str(ARTIFACTS / "defects-finished-run-metrics.png"))
    assert dashboard.omr_log.console_errors == []
