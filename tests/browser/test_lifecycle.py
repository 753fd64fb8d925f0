"""The page's session lifecycle (web/js/life.js): pagehide closes the session socket, the session stays; a page
back from the back/forward cache (pageshow, persisted) opens it again and shows the session as before."""

from __future__ import annotations

import time

from .conftest import get_json, sid_of


def _until(page, test, timeout: float = 30.0) -> None:
    """Wait until ``test()`` holds (the server's state, polled), failing after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while not test():
        assert time.monotonic() < end, "timed out waiting"
        page.wait_for_timeout(50)


def test_pagehide_closes_the_socket_and_pageshow_opens_it_again(dashboard, live_server):
    sid = sid_of(dashboard)
    clients = lambda: get_json(f"{live_server}/api/sessions/{sid}")["clients"]  # noqa: E731
    _until(dashboard, lambda: clients() == 1)
    dashboard.evaluate("window.dispatchEvent(new PageTransitionEvent('pagehide', { persisted: true }))")
    _until(dashboard, lambda: clients() == 0)  # the page let go of its socket: nothing holds a cached page's connection
    assert sid_of(dashboard) == sid
    dashboard.evaluate("window.dispatchEvent(new PageTransitionEvent('pageshow', { persisted: true }))")
    _until(dashboard, lambda: clients() == 1)
    dashboard.wait_for_selector("#conn[data-level='ok']")
    assert sid_of(dashboard) == sid and get_json(f"{live_server}/api/sessions/{sid}")["id"] == sid
    assert dashboard.omr_log.console_errors == []
