"""Hostile 3D viewers (issue 19 items 5, 6, 12): a malformed drag, deep nesting and a kick flood through
``/viser-ws`` cannot close the other viewers, stall the session or flood the pages with errors."""

from __future__ import annotations

import time

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from server.scene import viser_proxy
from server.sessions import disturb
from server.sessions.session import Session
from tests.server.helpers import WsClient, of_type
from tests.server.test_scene_kick import drag, wait
from tests.server.util import new_session
from tests.server.viser_wire import PROTOCOL, camera_message

nested = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats(allow_nan=False)
    | st.text(max_size=40)
    | st.binary(),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=4),
    max_leaves=60,
)


def depth(value) -> int:
    if isinstance(value, dict):
        return 1 + max(map(depth, value.values()), default=0)
    if isinstance(value, list):
        return 1 + max(map(depth, value), default=0)
    return 0


@given(nested, st.integers(0, 12))
def test_depth_within_is_the_nesting_of_the_decoded_value(value, limit):
    """depth_within(encode(v), n) ⇔ depth(v) ≤ n, for any msgpack value, without decoding it."""
    assert viser_proxy.depth_within(msgspec.msgpack.encode(value), limit) == (depth(value) <= limit)


def test_depth_within_refuses_the_recursion_bomb_at_once():
    bomb = b"\x91" * 10_000 + b"\xc0"
    assert not viser_proxy.depth_within(bomb, viser_proxy.MAX_VIEWER_DEPTH)
    assert viser_proxy.depth_within(b"\x91" * 32 + b"\xc0", 32) and not viser_proxy.depth_within(b"\x91" * 33, 32)


def test_bucket_spends_what_it_saved_and_refills_at_its_rate(monkeypatch):
    now = [100.0]
    monkeypatch.setattr(viser_proxy.time, "monotonic", lambda: now[0])
    b = viser_proxy.Bucket(rate=4.0, burst=8)
    assert [b.take() for _ in range(9)] == [True] * 8 + [False]
    now[0] += 0.5  # two tokens back
    assert [b.take() for _ in range(3)] == [True, True, False]
    now[0] += 100.0  # never more than the burst
    assert sum(b.take() for _ in range(20)) == 8


def _viewer(live, sid):
    ws = connect(f"{live.ws_base}/viser-ws/{sid}", subprotocols=[PROTOCOL], max_size=None, open_timeout=10)
    ws.send(camera_message())
    return ws


def _closed_code(ws, timeout: float = 10.0) -> int:
    deadline = time.monotonic() + timeout
    with pytest.raises(ConnectionClosed) as closed:
        while time.monotonic() < deadline:
            ws.recv(timeout=deadline - time.monotonic())
    return closed.value.rcvd.code


def _attached(live, http, sid, n: int):
    """Play the session until ``n`` viewers are on the shared relay."""
    http.post(f"/api/sessions/{sid}/transport", json={"command": "play"}).raise_for_status()
    relay = viser_proxy._relays[live.manager.sessions[sid].viser_port]
    wait(lambda: len(relay.viewers) == n)
    return relay


def test_a_malformed_drag_end_is_dropped_and_every_viewer_keeps_going(live, http):
    """start_position "abc" (viser cannot read it) from one viewer on the shared relay is dropped: the relay's
    upstream stays open, the other viewer keeps receiving batches, and the sender's next drag still kicks."""
    sid = new_session(http, horizon=60.0)["id"]
    session = live.manager.sessions[sid]
    a, b = _viewer(live, sid), _viewer(live, sid)
    try:
        relay = _attached(live, http, sid, 2)
        bad = msgspec.msgpack.decode(drag("/lane0/robot/chassis", (0.0, 0.0, 0.05), (0.0, 1.0, 0.05))[2])
        bad["start_position"] = "abc"
        a.send(msgspec.msgpack.encode(bad))
        a.send(camera_message())
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:  # batches keep coming to both for 1.5 s
            assert isinstance(b.recv(timeout=5), bytes) and isinstance(a.recv(timeout=5), bytes)
        assert relay.up is not None and relay.task is not None and not relay.task.done()
        for m in drag("/lane0/robot/chassis", (0.0, 0.0, 0.05), (0.0, 0.2, 0.05)):
            a.send(m)
        wait(lambda: len(session.sim.disturbances) == 1)
    finally:
        a.close(), b.close()
        http.delete(f"/api/sessions/{sid}")


@pytest.mark.parametrize(
    ("message", "code", "says"),
    [
        (b"\x91" * 10_000 + b"\xc0", viser_proxy.TOO_DEEP, "levels deep"),
        (msgspec.msgpack.encode({"type": "ViewerCameraMessage", "pad": "x" * 20_000}), viser_proxy.TOO_BIG, "bytes"),
    ],
)
def test_a_bomb_closes_only_its_viewer_with_a_clear_code(live, http, message, code, says):
    """A message nested 10 000 deep (RecursionError in a decoder) or over the size bound closes its viewer
    with 1007 / 1009 and the reason; the session's other viewer is untouched."""
    sid = new_session(http, horizon=60.0)["id"]
    a, b = _viewer(live, sid), _viewer(live, sid)
    try:
        _attached(live, http, sid, 2)
        a.send(message)
        assert _closed_code(a) == code and says in a.close_reason
        for _ in range(5):
            assert isinstance(b.recv(timeout=5), bytes)
    finally:
        a.close(), b.close()
        http.delete(f"/api/sessions/{sid}")


@pytest.fixture
def screened(monkeypatch):
    """How many viewer messages the proxy has screened (passed or dropped), and how many kicks it passed."""
    count = {"messages": 0, "kicks": 0}
    screen = viser_proxy.Viewer.screen

    def spy(self, data, relay_registered=True):
        got = screen(self, data, relay_registered)
        count["messages"] += 1
        count["kicks"] += got is not None and got[0]["type"] == viser_proxy.DRAG
        return got

    monkeypatch.setattr(viser_proxy.Viewer, "screen", spy)
    return count


def _flood(ws, n: int) -> None:
    for k in range(n):
        for m in drag("/lane0/robot/chassis", (0.0, 0.0, 0.05), (0.1 + 0.001 * k, 0.0, 0.05)):
            ws.send(m)


def test_a_kick_flood_is_rate_limited_per_viewer(live, http, screened, monkeypatch):
    """60 drags sent at once from one editor's viewer (within its byte rate): the proxy passes viser at most the
    burst plus the rate over the time taken, each of them lands as one kick, the rest kick nothing; no page
    gets an error."""
    sunk = {"n": 0}
    sink = Session._kick_from_scene

    def counted(self, kick, lanes):
        sink(self, kick, lanes)
        sunk["n"] += 1

    monkeypatch.setattr(Session, "_kick_from_scene", counted)
    sid = new_session(http, horizon=60.0)["id"]
    session = live.manager.sessions[sid]
    with WsClient(f"{live.ws_base}/ws/{sid}") as page:
        page.until(of_type("hello"))
        a = _viewer(live, sid)
        try:
            t0 = time.monotonic()
            _flood(a, 60)
            wait(lambda: screened["messages"] == 1 + 180)  # its camera, then the drags
            took = time.monotonic() - t0
            passed = screened["kicks"]
            wait(lambda: sunk["n"] == passed)  # every kick passed has reached the session
            page.send(type="set", cid="fence", scope="lane", lane=0, path="k1", value=3.5)
            page.until(of_type("event", cid="fence"))  # and its worker has applied them
        finally:
            a.close()
        assert viser_proxy.KICK_BURST <= passed <= viser_proxy.KICK_BURST + viser_proxy.KICKS_PER_S * took + 1
        assert len(session.sim.disturbances) == passed
        assert not [m for m in page.log if m["type"] == "error"]
    http.delete(f"/api/sessions/{sid}")


def test_a_viewer_flood_is_read_at_its_byte_rate(live, http, screened):
    """1000 drags (about 330 kB) sent at once are read no faster than VIEWER_BYTES_PER_S after the bucket's
    burst (the socket waits unread meanwhile); the viewer is not closed and the session's other viewer keeps
    receiving batches all along."""
    sid = new_session(http, horizon=60.0)["id"]
    a, b = _viewer(live, sid), _viewer(live, sid)
    try:
        _attached(live, http, sid, 2)
        sent = sum(len(m) for k in range(1000) for m in drag("/lane0/robot/chassis", (0.0, 0.0, 0.05), (k, 0.0, 0.05)))
        t0, start = time.monotonic(), screened["messages"]
        _flood(a, 1000)
        while screened["messages"] < start + 3000:
            assert isinstance(b.recv(timeout=5), bytes)
        took = time.monotonic() - t0
        assert took >= (sent - viser_proxy.VIEWER_BYTES_PER_S) / viser_proxy.VIEWER_BYTES_PER_S * 0.95
        a.send(camera_message())  # still open
        assert isinstance(a.recv(timeout=5), bytes)
    finally:
        a.close(), b.close()
        http.delete(f"/api/sessions/{sid}")


def test_a_refused_scene_kick_is_told_once_to_the_editors(live, http, screened, monkeypatch):
    """Past the disturbance cap every scene kick is refused, but the pages hear it once, not per drag."""
    monkeypatch.setattr(disturb, "MAX_DISTURBANCES", 2)
    done = {"n": 0}
    original = Session._scene_kick_done

    def counted(self, fut):
        original(self, fut)
        done["n"] += 1

    monkeypatch.setattr(Session, "_scene_kick_done", counted)
    sid = new_session(http, horizon=60.0)["id"]
    session = live.manager.sessions[sid]
    with WsClient(f"{live.ws_base}/ws/{sid}") as page:
        page.until(of_type("hello"))
        a = _viewer(live, sid)
        try:
            _flood(a, 6)
            wait(lambda: screened["messages"] == 1 + 18)
            wait(lambda: done["n"] == 6)
            page.send(type="set", cid="fence", scope="lane", lane=0, path="k1", value=3.5)
            page.until(of_type("event", cid="fence"))
        finally:
            a.close()
        errors = [m for m in page.log if m["type"] == "error"]
    assert len(session.sim.disturbances) == 2
    assert len(errors) == 1 and errors[0]["code"] == "limit" and errors[0]["allowed"]["max"] == 2
    http.delete(f"/api/sessions/{sid}")


def test_a_closed_viewers_address_is_benched_for_that_session_only(live, http, monkeypatch):
    """After a bomb closed its viewer, a new viewer of that session from the same address is closed at once
    (1008, with when to retry) until BENCH_S has passed; another session's viewers are not affected."""
    monkeypatch.setattr(viser_proxy, "BENCH_S", 1.5)
    sid, other = new_session(http, horizon=60.0)["id"], new_session(http, horizon=60.0)["id"]
    try:
        a = _viewer(live, sid)
        a.send(b"\x91" * 100 + b"\xc0")
        assert _closed_code(a) == viser_proxy.TOO_DEEP
        benched_at = time.monotonic()
        again = connect(f"{live.ws_base}/viser-ws/{sid}", subprotocols=[PROTOCOL], open_timeout=10)
        assert _closed_code(again) == 1008 and "retry in" in again.close_reason
        elsewhere = _viewer(live, other)
        assert isinstance(elsewhere.recv(timeout=10), bytes)
        elsewhere.close()
        wait(lambda: time.monotonic() > benched_at + 1.6)
        back = _viewer(live, sid)
        assert isinstance(back.recv(timeout=10), bytes)
        back.close()
    finally:
        http.delete(f"/api/sessions/{sid}")
        http.delete(f"/api/sessions/{other}")
