"""One event per drag and lane restarts over the websocket and REST (issue 10; docs/protocol.md §5)."""

from __future__ import annotations

import time

from .helpers import WsClient, of_type
from .util import new_session


def _finished(http, sid: str) -> dict:
    deadline = time.monotonic() + 60
    while (s := http.get(f"/api/sessions/{sid}").json())["status"] != "finished":
        assert time.monotonic() < deadline, "the run did not finish"
        time.sleep(0.05)
    return s


def test_drag_values_are_flagged_and_kept(live, http):
    """While stepping, drag values (drag: true) are each an event; the final one carries no flag; the export and a
    rejoining client's hello keep the flags."""
    sid = new_session(http, horizon=1.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        for k, v in enumerate((3.5, 4.0, 4.5, 5.0)):
            ws.send(type="step", n=100, cid=f"s{k}")
            ws.until(of_type("event", kind="transport", cid=f"s{k}"))
            ws.send(type="set", scope="lane", lane=1, path="k1", value=v, drag=v < 5.0, cid=f"d{k}")
            ev = ws.until(of_type("event", kind="set", cid=f"d{k}"))
            assert ev.get("drag", False) is (v < 5.0) and ("drag" in ev) is (v < 5.0)
    events = http.get(f"/api/sessions/{sid}/export.json").json()["events"]
    assert [(e["step"], e["new"], e.get("drag", False)) for e in events] == [
        (100, 3.5, True),
        (200, 4.0, True),
        (300, 4.5, True),
        (400, 5.0, False),
    ]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        hello = ws.until(of_type("hello"))
        assert [e.get("drag", False) for e in hello["events"]] == [True, True, True, False]
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_a_paused_drag_is_one_event(live, http):
    """Paused, the values of a drag land on one step: the run keeps one event, old before the drag → final."""
    sid = new_session(http, horizon=1.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        for k, v in enumerate((3.5, 4.0, 4.5)):
            ws.send(type="set", scope="lane", lane=1, path="k1", value=v, drag=True, cid=f"d{k}")
        ws.send(type="set", scope="lane", lane=1, path="k1", value=5.0, cid="end")
        end = ws.until(of_type("event", cid="end"))
        assert (end["old"], end["new"]) == (3.0, 5.0)  # the merged event: before the drag → its final value
    events = http.get(f"/api/sessions/{sid}/export.json").json()["events"]
    assert events == [{"step": 0, "scope": "1", "path": "k1", "old": 3.0, "new": 5.0}]
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_drag_must_be_a_boolean(live, http):
    """Types are strict (§2.1): drag "yes" is refused, naming the field."""
    sid = new_session(http, horizon=1.0)["id"]
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        ws.send(type="set", scope="lane", lane=1, path="k1", value=4.0, drag="yes", cid="bad")
        err = ws.until(of_type("error", cid="bad"))
        assert err["code"] == "invalid_value" and err["field"] == "drag"
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_restart_a_diverged_lane(live, http):
    """A diverged lane restarts at the current step (websocket restart_lane): a 'restart' event, the lane runs
    again while the other goes on, the export records it, and a seek back replays it to the same digest."""
    sid = new_session(http, horizon=1.0)["id"]
    http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 1, "path": "H", "value": 150.0})
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 3000})
    lane = http.get(f"/api/sessions/{sid}").json()["lanes"][1]
    assert lane["status"] == "diverged" and "restart the lane" in lane["reason"]
    http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 1, "path": "H", "value": 20.0})
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        ws.send(type="restart_lane", lane=1, cid="r")
        ev = ws.until(of_type("event", cid="r"))
        assert (ev["kind"], ev["lane"], ev["step"], ev["scope"]) == ("restart", 1, 3000, "lane")
    lanes = http.get(f"/api/sessions/{sid}").json()["lanes"]
    assert lanes[1]["status"] == "paused" and lanes[1]["diverged_at"] is None and lanes[0]["status"] == "paused"
    assert lanes[1]["down"] == [[lane["diverged_at"], 0.3]] and lanes[0]["down"] == []  # its time down
    http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
    assert [lane["status"] for lane in _finished(http, sid)["lanes"]] == ["finished", "finished"]
    record = http.get(f"/api/sessions/{sid}/export.json").json()
    assert record["events"][-1] == {"step": 3000, "scope": "1", "path": "", "old": None, "new": None, "kind": "restart"}
    http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 0.0})
    http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
    _finished(http, sid)
    again = http.get(f"/api/sessions/{sid}/export.json").json()
    assert again["digest"] == record["digest"] and again["events"] == record["events"]
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_restart_over_rest_and_refusals(http):
    """POST /lanes/{j}/restart answers with the event; no such lane is 404; at the horizon it is 409."""
    sid = new_session(http, horizon=0.01)["id"]
    r = http.post(f"/api/sessions/{sid}/lanes/0/restart")
    assert r.status_code == 200 and r.json()["kind"] == "restart" and r.json()["lane"] == 0
    r = http.post(f"/api/sessions/{sid}/lanes/7/restart")
    assert r.status_code == 404 and r.json()["code"] == "not_found"
    http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
    _finished(http, sid)
    r = http.post(f"/api/sessions/{sid}/lanes/0/restart")
    assert r.status_code == 409 and r.json()["code"] == "wrong_state", r.text
    assert http.delete(f"/api/sessions/{sid}").status_code == 204
