"""A deleted session is freed by reference counting alone: no reference cycle holds it (issue 19 item 4)."""

from __future__ import annotations

import gc
import time
import weakref

import pytest

from omr_core.engine import Simulation
from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session


@pytest.fixture
def no_gc():
    """The cyclic collector off for the test (what it frees by itself is what reference counting frees)."""
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def _live_simulations() -> int:
    # type(), not isinstance(): isinstance reads a weak proxy's __class__, which raises ReferenceError once the proxy's
    # object is gone (a dead proxy somewhere in the process failed this test once)
    return sum(issubclass(type(o), Simulation) for o in gc.get_objects())


def test_deleted_sessions_leave_no_simulation_behind_without_gc(live, http, no_gc):
    """Create, join, step, kick and delete sessions with the collector off: every session, its Simulation and its
    scene are gone once DELETE has answered and the session's threads have ended (weak references die; with the
    collector off, a reference cycle would keep them for ever), and no Simulation object is left."""
    before = _live_simulations()
    refs = []
    for _ in range(3):
        sid = new_session(http, horizon=2.0)["id"]
        session = live.manager.sessions[sid]
        with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
            ws.recv()
            ws.send(type="play", cid="go")
            ws.until(lambda m: m["type"] == "frame" and m["samples"]["t"])
            ws.send(type="disturb", cid="k", disturbance={"kind": "kick", "impulse": 1.0, "direction": 0.0})
            ws.until(of_type("event", cid="k"))
        refs += [weakref.ref(session), weakref.ref(session.sim), weakref.ref(session.hub)]
        if session.feed.scene is not None:
            refs.append(weakref.ref(session.feed.scene))
        del session
        assert http.delete(f"/api/sessions/{sid}").status_code == 204
    deadline = time.monotonic() + 30  # a state wait: a session's worker thread lets go of it as it ends
    while any(r() is not None for r in refs) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = [r() for r in refs if r() is not None]
    assert not alive, [type(o).__name__ for o in alive]
    assert _live_simulations() <= before  # (an earlier test's Simulation may be freed meanwhile)
