"""Several clients, a client that stops reading, a diverging lane, Origin, token roles, limits, reaping."""

from __future__ import annotations

import time

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.server.conftest import make_server
from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session, preset_config


def test_two_clients_see_the_same_events(live, http):
    """Both clients get frames; a change from one is echoed to both (cid only to the sender)."""
    sid = new_session(http, horizon=10.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as a, WsClient(f"{live.ws_base}/ws/{sid}") as b:
        a.recv(), b.recv()
        a.send(type="play")
        a.send(type="set", cid="mine", scope="scenario", path="uncertainty.scale", value=2.0)
        ea = a.until(of_type("event", kind="set"))
        eb = b.until(of_type("event", kind="set"))
        assert ea["id"] == eb["id"] and ea["cid"] == "mine" and eb["cid"] is None
        fa = a.until(lambda m: m["type"] == "frame" and m["applied"])
        fb = b.until(lambda m: m["type"] == "frame" and m["applied"])
        assert fa["seq"] == fb["seq"] and fa["samples"] == fb["samples"]
        assert http.get(f"/api/sessions/{sid}").json()["clients"] == 2
    http.delete(f"/api/sessions/{sid}")


def test_subscribe_decimation(live, http):
    """A client subscribing with decimation 4 gets every fourth sample."""
    sid = new_session(http, horizon=10.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        ws.send(type="subscribe", decimation=4, cid="sub")
        assert ws.until(of_type("event", kind="subscribe"))["cid"] == "sub"
        ws.send(type="speed", speed=5)
        ws.send(type="play")
        ts = []
        while len(ts) < 40:
            ts += ws.until(of_type("frame"))["samples"]["t"]
        dts = [round(b - a, 6) for a, b in zip(ts, ts[1:], strict=False)]
        assert set(dts) == {0.02}
    http.delete(f"/api/sessions/{sid}")


def test_slow_client_is_resynced_and_memory_bounded(tmp_path_factory):
    """A client that stops reading never grows the server's queue; it gets one resync when it resumes."""
    srv = make_server(tmp_path_factory, send_queue=8)
    try:
        with srv.client() as http:
            sid = new_session(http, config=preset_config(http, horizon=200.0))["id"]
            slow = connect(f"{srv.ws_base}/ws/{sid}", max_size=None, max_queue=1, close_timeout=0.5)
            with WsClient(f"{srv.ws_base}/ws/{sid}") as fast:
                fast.recv()
                fast.send(type="speed", speed=10)
                fast.send(type="play")
                hub = srv.manager.sessions[sid].hub
                deadline = time.monotonic() + 15
                while time.monotonic() < deadline:
                    fast.recv()
                    if any(c.needs_resync for c in hub.clients.values()):
                        break
                stats = [(len(c.queue), c.dropped, c.needs_resync) for c in hub.clients.values()]
                assert any(flag for _, _, flag in stats), stats
                assert all(q <= 8 for q, _, _ in stats)
                # the fast client and the session are not slowed: frames keep coming, in real time (10x)
                t0, n, sim0 = time.monotonic(), 0, srv.manager.sessions[sid].sim.time
                while time.monotonic() - t0 < 2.0:
                    n += fast.recv()["type"] == "frame"
                rtf = (srv.manager.sessions[sid].sim.time - sim0) / (time.monotonic() - t0)
                assert n >= 20 and rtf > 5.0, (n, rtf)  # a stalled client would block it at ~0
                # the slow client resumes: it drains, then gets exactly one resync, then frames
                got, deadline = [], time.monotonic() + 15
                import json

                while time.monotonic() < deadline:
                    m = json.loads(slow.recv(timeout=5))
                    got.append(m["type"])
                    if m["type"] == "resync":
                        assert m["reason"] == "slow_client" and m["history"]["t"]
                        nxt = json.loads(slow.recv(timeout=5))
                        while nxt["type"] != "frame":
                            nxt = json.loads(slow.recv(timeout=5))
                        assert nxt["samples"]["t"][0] > m["history"]["t"][-1] - 1e-9
                        break
                assert got.count("resync") == 1, got[-10:]
            slow.close()
    finally:
        srv.stop()


def test_diverging_lane_stops_others_go_on(live, http):
    """An unstable H makes one lane diverge with a reason naming the ratio; the other runs on.

    The horizon leaves room after the divergence at any load: at 10x a slow client's ``set`` can land seconds
    into the run, and the test then waits for a frame 0.3 s after it (a 3 s horizon once ended first).
    """
    sid = new_session(http, horizon=30.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        ws.send(type="speed", speed=10)
        ws.send(type="play")
        ws.until(lambda m: m["type"] == "frame" and m["t"] > 0.2)
        ws.send(type="set", cid="boom", scope="lane", lane=1, path="H", value=150)
        ev = ws.until(of_type("event", kind="status", lane=1), timeout=10)
        assert ev["status"] == "diverged" and "inner-loop ratio" in ev["reason"]
        fr = ws.until(lambda m: m["type"] == "frame" and m["t"] > ev["t"] + 0.3)
        assert fr["lanes"][1]["status"] == "diverged" and fr["lanes"][0]["status"] == "running"
        assert 0 < fr["lanes"][1]["diverged_at"] <= ev["t"] and fr["lanes"][0]["diverged_at"] is None
        assert fr["lanes"][1]["stability"]["inner"] > 2
    s = http.get(f"/api/sessions/{sid}").json()
    assert s["lanes"][1]["status"] == "diverged" and "ratio" in s["lanes"][1]["reason"]
    assert s["lanes"][1]["diverged_at"] == fr["lanes"][1]["diverged_at"]
    assert http.get(f"/api/sessions/{sid}/export.json").status_code == 200  # no NaN in the file
    http.delete(f"/api/sessions/{sid}")


def test_origin_checked(live, http):
    """A foreign Origin is refused; the served origin is accepted."""
    sid = new_session(http, horizon=1.0)["id"]
    with pytest.raises(InvalidStatus):
        connect(f"{live.ws_base}/ws/{sid}", origin="http://evil.example")
    with pytest.raises(InvalidStatus):
        connect(f"{live.ws_base}/viser-ws/{sid}", origin="http://evil.example", subprotocols=["viser-v1.1.1"])
    with connect(f"{live.ws_base}/ws/{sid}", origin=f"http://127.0.0.1:{live.port}") as ws:
        assert '"hello"' in ws.recv(timeout=5)
    http.delete(f"/api/sessions/{sid}")


def closed_with(url: str) -> tuple[int, str]:
    """The close code and reason of a websocket the server closes at once."""
    from websockets.exceptions import ConnectionClosed

    with connect(url, open_timeout=5) as ws:
        with pytest.raises(ConnectionClosed) as info:
            ws.recv(timeout=5)
    return info.value.rcvd.code, info.value.rcvd.reason


def test_token_roles(tmp_path_factory):
    """With --token: the control token controls, the watch token watches, no or a wrong token is refused."""
    srv = make_server(tmp_path_factory, token="s3cret", watch_token="look-only")
    try:
        with (
            srv.client() as anon,
            srv.client(headers={"Authorization": "Bearer wrong"}) as wrong,
            srv.client(headers={"Authorization": "Bearer look-only"}) as watcher,
            srv.client(headers={"Authorization": "Bearer s3cret"}) as teacher,
        ):
            sid = teacher.post("/api/sessions", json={}).json()["id"]
            for path in ("/api/sessions", f"/api/sessions/{sid}", f"/api/sessions/{sid}/export.json", "/api/runs"):
                r = anon.get(path)
                assert r.status_code == 401 and r.json()["code"] == "unauthorized", path
                assert r.json()["message"] == "this server needs a link with a token: ask for the watch link"
                r = wrong.get(path)
                assert r.status_code == 401 and r.json()["message"] == "the token in this link is not valid", path
            assert anon.post("/api/sessions", json={}).status_code == 401
            assert anon.get(f"/api/sessions/{sid}?token=look-only").status_code == 200  # the link's query form
            for path in ("/api/health", "/api/schema", "/api/presets", "/", f"/s/{sid}", "/js/main.js"):
                assert anon.get(path).status_code == 200, path  # the page can load and show the message
            assert anon.get(f"/viewer/{sid}/").status_code == 200  # guarded by the unguessable sid
            # watch: look and export, never change, never list or create
            assert watcher.get(f"/api/sessions/{sid}").status_code == 200
            assert watcher.get(f"/api/sessions/{sid}/export.json").status_code == 200
            assert watcher.get(f"/api/sessions/{sid}/export.csv").status_code == 200
            for r in (
                watcher.patch(
                    f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 0, "path": "k1", "value": 1}
                ),
                watcher.post("/api/sessions", json={}),
                watcher.get("/api/sessions"),
                watcher.get(f"/api/sessions/{sid}/watch-link"),
            ):
                assert r.status_code == 403 and r.json()["code"] == "forbidden"
            # the teacher hands out the watch link
            link = teacher.get(f"/api/sessions/{sid}/watch-link").json()
            assert link == {"path": f"/s/{sid}?token=look-only", "watch_only": True}
            # websockets: same roles; a missing or wrong token is closed with 4401 and the plain reason
            assert closed_with(f"{srv.ws_base}/ws/{sid}") == (
                4401,
                "this server needs a link with a token: ask for the watch link",
            )
            assert closed_with(f"{srv.ws_base}/ws/{sid}?token=nope") == (4401, "the token in this link is not valid")
            with WsClient(f"{srv.ws_base}/ws/{sid}?token=look-only") as ws:
                assert ws.recv()["role"] == "watch"
                ws.send(type="play", cid="x")
                assert ws.until(of_type("error"))["code"] == "forbidden"
                ws.send(type="subscribe", decimation=2)
                ws.until(of_type("event", kind="subscribe"))
            with WsClient(f"{srv.ws_base}/ws/{sid}?token=s3cret") as ctl:
                assert ctl.recv()["role"] == "control"
                ctl.send(type="play", cid="y")
                assert ctl.until(of_type("event", kind="transport"))["cid"] == "y"
            assert teacher.delete(f"/api/sessions/{sid}").status_code == 204
    finally:
        srv.stop()


def test_without_token_everyone_controls(live, http):
    """No server token: no token needed, the role is control, and the shared link is the plain session link."""
    sid = new_session(http, horizon=1.0)["id"]
    assert http.get(f"/api/sessions/{sid}/watch-link").json() == {"path": f"/s/{sid}", "watch_only": False}
    with WsClient(f"{live.ws_base}/ws/{sid}?token=anything") as ws:
        assert ws.recv()["role"] == "control"
    http.delete(f"/api/sessions/{sid}")


def test_limits_and_reaping(tmp_path_factory):
    """Session, lane and horizon limits; idle sessions are reaped and their viser port freed."""
    import socket

    srv = make_server(tmp_path_factory, max_sessions=2, max_lanes=2, max_horizon=100.0, idle_timeout=1.0)
    try:
        with srv.client() as http:
            a = new_session(http, horizon=1.0)["id"]
            r = http.post("/api/sessions", json={"config": preset_config(http, horizon=500.0)})
            assert r.status_code == 409 and r.json()["code"] == "limit" and "horizon" in r.json()["field"]
            r = http.patch(f"/api/sessions/{a}/params", json={"scope": "scenario", "path": "horizon", "value": 500})
            assert r.status_code == 409 and r.json()["code"] == "limit"
            r = http.post(f"/api/sessions/{a}/lanes", json={})
            assert r.status_code == 409 and r.json()["code"] == "limit"
            new_session(http, horizon=1.0)
            r = http.post("/api/sessions", json={})
            assert r.status_code == 409 and r.json()["field"] == "sessions"
            port = srv.manager.sessions[a].viser_port
            deadline = time.monotonic() + 10
            while srv.manager.sessions:  # the reaper runs every idle_timeout/4 (polling REST would keep them)
                assert time.monotonic() < deadline
                time.sleep(0.1)
            with socket.socket() as s:
                s.bind(("127.0.0.1", port))
    finally:
        srv.stop()
