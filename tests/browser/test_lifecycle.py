"""The page's session lifecycle (web/js/life.js): pagehide closes the session socket, the session stays; a page
back from the back/forward cache (pageshow, persisted) opens it again and shows the session as before."""

from __future__ import annotations

from .conftest import get_json, sid_of, until


def test_pagehide_closes_the_socket_and_pageshow_opens_it_again(dashboard, live_server):
    sid = sid_of(dashboard)
    clients = lambda: get_json(f"{live_server}/api/sessions/{sid}")["clients"]  # noqa: E731
    until(dashboard, lambda: clients() == 1, what="one client")
    dashboard.evaluate("window.dispatchEvent(new PageTransitionEvent('pagehide', { persisted: true }))")
    # the page let go of its socket: nothing holds a cached page's connection
    until(dashboard, lambda: clients() == 0, what="no client")
    assert sid_of(dashboard) == sid
    dashboard.evaluate("window.dispatchEvent(new PageTransitionEvent('pageshow', { persisted: true }))")
    until(dashboard, lambda: clients() == 1, what="one client")
    dashboard.wait_for_selector("#conn[data-level='ok']")
    assert sid_of(dashboard) == sid and get_json(f"{live_server}/api/sessions/{sid}")["id"] == sid
    assert dashboard.omr_log.console_errors == []
