"""Issue 10: an added lane's "changed" marks compare with its own start, also after a reload (the baseline is
the server's, not the page's memory). Debian's Chromium through Playwright, 1366×768."""

from __future__ import annotations

import pytest

from .conftest import ARTIFACTS, sid_of, wait_dashboard
from .test_dashboard import call

pytestmark = pytest.mark.browser


def marked(pg, path: str, lane: int) -> bool:
    return "changed" in (pg.get_attribute(f".cell[data-path='{path}'][data-lane='{lane}']", "class") or "")


def test_an_added_lane_keeps_its_own_baseline_after_a_reload(dashboard, live_server):
    """A clone of a changed lane and a lane added with its own k2 are unchanged against their start, before and
    after a reload; a change of the clone is marked, and still after a reload."""
    pg, sid = dashboard, sid_of(dashboard)
    call(live_server, "PATCH", f"/api/sessions/{sid}/params", {"scope": "lane", "lane": 1, "path": "k1", "value": 4})
    call(live_server, "POST", f"/api/sessions/{sid}/lanes", {"clone": 1, "name": "clone"})
    body = {"config": {"name": "own", "controller": "sofnn_smc", "k2": 5}}
    call(live_server, "POST", f"/api/sessions/{sid}/lanes", body)
    for reload in (False, True):
        if reload:
            pg.reload()
            wait_dashboard(pg)
        pg.wait_for_selector(".cell[data-path='k2'][data-lane='3']", state="attached")
        assert pg.input_value(".cell[data-path='k1'][data-lane='2'] input[type=text]") == "4"
        assert pg.input_value(".cell[data-path='k2'][data-lane='3'] input[type=text]") == "5"
        assert not marked(pg, "k1", 2) and not marked(pg, "k2", 3), f"reload={reload}"
        assert marked(pg, "k1", 1)  # a preset lane compares with its preset
    call(live_server, "PATCH", f"/api/sessions/{sid}/params", {"scope": "lane", "lane": 2, "path": "k1", "value": 5})
    pg.wait_for_function("() => document.querySelector(\".cell[data-path='k1'][data-lane='2']\").matches('.changed')")
    pg.reload()
    wait_dashboard(pg)
    pg.wait_for_function("() => document.querySelector(\".cell[data-path='k1'][data-lane='2']\")?.matches('.changed')")
    assert not marked(pg, "k2", 3)
    ARTIFACTS.mkdir(exist_ok=True)
    pg.screenshot(path=str(ARTIFACTS / "lane-baseline-after-reload.png"))
    assert pg.omr_log.console_errors == []
