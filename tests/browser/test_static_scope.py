"""The page loads every file it needs from the static allow-list (server/api/static.py): no 404 on load."""

from __future__ import annotations

from tests.browser.conftest import recorded_page, wait_dashboard
from tests.browser.test_dashboard import SCENE_BUILT


def test_the_page_loads_with_no_refused_file(browser, live_server):
    """Every request the page and its 3D viewer make from this origin answers below 400, and the files outside
    the allow-list (package.json, node_modules, the JS tests) answer 404."""
    ctx, pg = recorded_page(browser, live_server)
    failed: list[str] = []
    pg.on("response", lambda r: failed.append(f"{r.status} {r.url}") if r.status >= 400 else None)
    try:
        pg.goto(live_server + "/")
        wait_dashboard(pg)
        pg.wait_for_function(SCENE_BUILT, timeout=90_000)  # the viewer iframe has loaded and built its scene
        assert failed == []
        for path in ("/package.json", "/node_modules/uplot/package.json", "/test/ring.test.js"):
            assert pg.request.get(live_server + path).status == 404, path
    finally:
        ctx.close()
