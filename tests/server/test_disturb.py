"""Disturbances over the websocket and REST (docs/protocol.md §5.1 ``disturb``): validation, roles, replay."""

from __future__ import annotations

import pytest

from .conftest import make_server
from .helpers import WsClient, of_type


def _session(http, preset="fig8_figure_eight"):
    return http.post("/api/sessions", json={"preset": preset}).json()["id"]


def test_disturb_over_the_websocket_is_an_event_for_every_client(live, http):
    """A ``disturb`` is answered with an ``event`` of kind disturb (cid, step, lanes) that every client sees."""
    sid = _session(http)
    with WsClient(f"{live.ws_base}/ws/{sid}") as a, WsClient(f"{live.ws_base}/ws/{sid}") as b:
        a.until(of_type("hello"))
        b.until(of_type("hello"))
        a.send(type="step", n=500)
        a.until(of_type("event", kind="transport"))
        a.send(type="disturb", cid="k1", disturbance={"kind": "kick", "impulse": 3.0, "direction": 45.0})
        ev = a.until(of_type("event", kind="disturb"))
        assert ev["cid"] == "k1" and ev["step"] == 500 and ev["lanes"] == [0, 1]
        assert ev["disturbance"] == {"kind": "kick", "impulse": 3.0, "direction": 45.0, "yaw_impulse": 0.0}
        assert b.until(of_type("event", kind="disturb"))["step"] == 500
        a.send(type="disturb", cid="n", lanes=[1], disturbance={"kind": "noise", "seed": 7})
        assert a.until(of_type("event", kind="disturb"))["lanes"] == [1]
    with WsClient(f"{live.ws_base}/ws/{sid}") as c:  # a client joining later gets them in its hello
        hello = c.until(of_type("hello"))
        assert [e["disturbance"]["kind"] for e in hello["events"] if e["kind"] == "disturb"] == ["kick", "noise"]
    http.delete(f"/api/sessions/{sid}")


@pytest.mark.parametrize(
    ("message", "code", "field"),
    [
        ({"disturbance": {"kind": "kick", "impulse": 1e6}}, "out_of_range", "disturbance.kick.impulse"),
        ({"disturbance": {"kind": "shake"}}, "invalid_message", "disturbance"),
        ({"disturbance": {"kind": "noise", "seed": -1}}, "out_of_range", "disturbance.noise.seed"),
        ({"disturbance": {"kind": "mass", "m": "20"}}, "invalid_value", "disturbance.mass.m"),
        ({"lanes": [3], "disturbance": {"kind": "kick"}}, "not_found", "lanes"),
        ({"lanes": [0, 0], "disturbance": {"kind": "kick"}}, "invalid_value", "lanes"),
        ({"lanes": [], "disturbance": {"kind": "kick"}}, "invalid_value", "lanes"),
        ({"disturbance": {"kind": "friction", "mu": 0.5, "ramp": -1}}, "out_of_range", "disturbance.friction.ramp"),
    ],
)
def test_bad_disturbances_are_refused_with_what_is_allowed(live, http, message, code, field):
    """Out-of-range sizes, unknown kinds, string numbers, missing lanes: an ``error`` naming the field."""
    sid = _session(http)
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        ws.send(type="disturb", cid="bad", **message)
        err = ws.until(of_type("error"))
        assert err["cid"] == "bad" and err["code"] == code, err
        assert (err["field"] or "").startswith(field), err
        r = http.post(f"/api/sessions/{sid}/disturb", json=message)
        assert r.status_code in (404, 409, 422) and r.json()["code"] == code, r.json()
        ws.send(type="step", n=10)  # the session goes on
        ws.until(of_type("event", kind="transport"))
    http.delete(f"/api/sessions/{sid}")


def test_rest_disturb_and_export_replays(live, http):
    """POST /disturb applies at the current step; the exported run holds it and an import reproduces it."""
    sid = _session(http)
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 1000})
    r = http.post(
        f"/api/sessions/{sid}/disturb",
        json={"lanes": [0], "disturbance": {"kind": "scale", "factor": 3.0, "ramp": 0.05}},
    )
    assert r.status_code == 200 and r.json()["step"] == 1000 and r.json()["kind"] == "disturb"
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 2000})
    http.post(f"/api/sessions/{sid}/disturb", json={"disturbance": {"kind": "noise", "seed": 3}})
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 2000})
    raw = http.get(f"/api/sessions/{sid}/export.json").content
    assert b'"disturbances"' in raw
    r = http.post("/api/runs/import", content=raw, headers={"Content-Type": "application/json"})
    assert r.status_code in (200, 201), r.text
    body = r.json()
    assert body["replay"]["matches"], body["replay"]
    new = body["session"]["id"]
    http.post(f"/api/sessions/{new}/transport", json={"command": "step", "n": 5000})
    again = http.get(f"/api/sessions/{new}/export.json").json()
    assert [d["step"] for d in again["disturbances"]] == [1000, 3000]
    for s in (sid, new):
        http.delete(f"/api/sessions/{s}")


def test_seek_back_replays_disturbances(live, http):
    """Seeking back re-simulates with the live disturbances at their steps: the same digest as before."""
    sid = _session(http)
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 300})
    http.post(f"/api/sessions/{sid}/disturb", json={"disturbance": {"kind": "kick", "impulse": 5.0}})
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 700})
    first = http.get(f"/api/sessions/{sid}/export.json").json()
    http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 0.01})
    http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 0.1})
    second = http.get(f"/api/sessions/{sid}/export.json").json()
    assert second["digest"] == first["digest"] and second["disturbances"] == first["disturbances"]
    http.delete(f"/api/sessions/{sid}")


def test_a_preset_schedule_is_announced(live, http):
    """A preset's scheduled kick is applied at its step and announced as an event with scheduled = true."""
    sid = _session(http, "fig8_kick")
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        ws.send(type="seek", t=9.99)  # silent while seeking: the kick is at 10 s
        ws.until(of_type("resync"), timeout=60)
        ws.send(type="step", n=200)
        ev = ws.until(of_type("event", kind="disturb"), timeout=30)
        assert (ev["step"], ev["scheduled"], ev["lanes"]) == (100_000, True, [0, 1])
    export = http.get(f"/api/sessions/{sid}/export.json").json()
    assert [(d["step"], d["scheduled"]) for d in export["disturbances"]] == [(100_000, True)]
    http.delete(f"/api/sessions/{sid}")


def test_watchers_cannot_disturb(tmp_path_factory):
    """Watch role: the websocket ``disturb`` is refused (forbidden) and so is POST /disturb (403)."""
    srv = make_server(tmp_path_factory, token="s3cret", watch_token="look-only")
    try:
        with (
            srv.client(headers={"Authorization": "Bearer s3cret"}) as teacher,
            srv.client(headers={"Authorization": "Bearer look-only"}) as watcher,
        ):
            sid = _session(teacher)
            r = watcher.post(f"/api/sessions/{sid}/disturb", json={"disturbance": {"kind": "kick"}})
            assert r.status_code == 403 and r.json()["code"] == "forbidden"
            with WsClient(f"{srv.ws_base}/ws/{sid}?token=look-only") as ws:
                assert ws.recv()["role"] == "watch"
                ws.send(type="disturb", cid="w", disturbance={"kind": "kick"})
                assert ws.until(of_type("error"))["code"] == "forbidden"
            assert teacher.get(f"/api/sessions/{sid}/export.json").json()["disturbances"] == []
    finally:
        srv.stop()
