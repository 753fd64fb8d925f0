"""The page on ``omr-dashboard --workers 2`` (docs/deploy.md §3): it opens and reloads a session whose id
carries its worker's tag, and when that worker is killed it says so, in the server's own words, as text."""

from __future__ import annotations

import os
import re
import signal

from tests.server.lab import start_lab, stop_lab, worker_pid

from .conftest import ARTIFACTS, ensure_uplot, recorded_page, wait_dashboard


def _sid(page) -> str:
    m = re.search(r"/s/([a-z0-9]+\.[\w-]+)", page.url)
    assert m, page.url
    return m.group(1)


def test_a_killed_workers_page_says_what_happened(browser, tmp_path):
    ensure_uplot()
    base, proc = start_lab(tmp_path)
    ctx, pg = recorded_page(browser, base)
    try:
        pg.goto(base + "/")
        wait_dashboard(pg)
        sid = _sid(pg)
        pg.reload()  # a reload rejoins the same tagged session
        wait_dashboard(pg)
        assert _sid(pg) == sid
        tag = sid.split(".")[0]
        os.kill(worker_pid(proc, tag), signal.SIGKILL)
        pg.wait_for_selector("dialog[open]", timeout=120_000)
        text = pg.inner_text("#confirm-text")
        assert f"worker {tag} that held this session stopped" in text and "open a new session" in text
        assert "<" not in text
        ARTIFACTS.mkdir(exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / "lab-worker-gone.png"))
        pg.click("#confirm-ok")  # "Reopen its settings": a new session, on a live worker
        pg.wait_for_function(f"() => !location.pathname.includes('{sid}')", timeout=60_000)
        wait_dashboard(pg)
        assert _sid(pg).split(".")[0] != tag
    finally:
        ctx.close()
        stop_lab(proc, tmp_path)
