"""Run import and the run library bound their cost (issue 8): limits before replay, a replay budget, cancel on
disconnect, JSON only, client faults as 4xx; and the caps that keep one request from freezing a session."""

from __future__ import annotations

import json
import socket
import time

import pytest
from websockets.exceptions import ConnectionClosed

from server.api.library import RunLibrary
from tests.server.conftest import make_server
from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session, preset_config

JSON = {"content-type": "application/json"}


def _wait(pred, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.02)


def forged(http, horizon: float, n_lanes: int = 2) -> dict:
    """A small hand-made record with a long replay (no samples)."""
    config = preset_config(http, horizon=horizon)
    config["lanes"] = [dict(config["lanes"][j % 2], name=f"lane {j}") for j in range(n_lanes)]
    lane = {"name": "x", "controller": "smc", "status": "finished", "reason": "", "plans": [], "rule_bases": []}
    return {
        "format": "omr-run",
        "version": 1,
        "software": {},
        "config": config,
        "events": [],
        "steps": round(horizon / config["scenario"]["dt"]),
        "inputs_digest": "",
        "lanes": [dict(lane, metrics={}) for _ in range(n_lanes)],
        "samples": {},
        "digest": "0" * 64,
    }


@pytest.fixture(scope="module")
def record(live):
    """A short export with one live change (lane 1's k2 at step 100)."""
    with live.client() as http:
        return _export(http)


def _export(http) -> str:
    sid = new_session(http, config=preset_config(http, horizon=0.05))["id"]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 100})
    http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 1, "path": "k2", "value": 5.0})
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 400})
    text = http.get(f"/api/sessions/{sid}/export.json").text
    http.delete(f"/api/sessions/{sid}")
    return text


@pytest.fixture
def replays(monkeypatch):
    """Count the replays the server starts."""
    from omr_core import runs

    calls = []
    real = runs.replay
    monkeypatch.setattr(runs, "replay", lambda *a, **k: calls.append(1) or real(*a, **k))
    return calls


def _sessions(live) -> int:
    return len(live.manager.sessions)


@pytest.mark.parametrize("content_type", [None, "text/plain", "application/x-www-form-urlencoded", "text/json"])
def test_import_requires_json(live, http, record, content_type, replays):
    """A cross-site form or text/plain POST is refused (415) and creates no session."""
    before = _sessions(live)
    headers = {"content-type": content_type} if content_type else {}
    r = http.post("/api/runs/import", content=record.encode(), headers=headers)
    assert r.status_code == 415 and r.json()["code"] == "unsupported_media_type", r.text
    assert r.json()["allowed"] == {"choices": ["application/json"]}
    assert _sessions(live) == before and replays == []


def test_faithful_import_lists_what_was_compared(live, http, record):
    """An untouched export reproduces, and the verdict says which sections were compared."""
    r = http.post("/api/runs/import", content=record, headers={"content-type": "application/json; charset=utf-8"})
    assert r.status_code == 201, r.text
    replay = r.json()["replay"]
    assert replay["matches"] and all(replay["sections"].values())
    sections = {"digest", "samples", "metrics", "rule bases", "plans", "lane status", "events", "disturbances"}
    assert set(replay["sections"]) == sections
    assert replay["reason"].startswith("reproduces: digest, samples, metrics, rule bases, plans, lane status")
    http.delete(f"/api/sessions/{r.json()['session']['id']}")


def test_moved_sample_does_not_reproduce(live, http, record):
    """A sample moved by 1 m is found: samples differ, the digest still matches."""
    doc = json.loads(record)
    doc["samples"]["L0.X"][3] += 1.0
    r = http.post("/api/runs/import", json=doc)
    assert r.status_code == 201, r.text
    replay = r.json()["replay"]
    assert not replay["matches"] and replay["sections"]["samples"] is False and replay["sections"]["digest"]
    assert "samples differ" in replay["reason"] and "L0.X at row 3" in replay["reason"]
    http.delete(f"/api/sessions/{r.json()['session']['id']}")


def test_over_budget_is_refused_before_replaying(live, http, replays):
    """A forged 3600 s run (a few kB) is refused with its cost and the budget, without a replay."""
    r = http.post("/api/runs/import", json=forged(http, 3600.0))
    assert r.status_code == 409 and r.json()["code"] == "limit", r.text
    body = r.json()
    assert body["field"] == "steps" and body["allowed"]["max"] == live.settings.max_replay_steps
    assert "72000000 lane-steps (36000000 steps × 2 lanes)" in body["message"]
    assert str(live.settings.max_replay_steps) in body["allowed"]["text"]
    assert replays == [1]  # entered, refused before the first step (see tests/core/test_runs.py)


def test_replay_memory_is_refused_before_replaying(live, http, replays):
    """Within the step budget, a replay that would fill gigabytes of samples (8 lanes at 10 kHz) is refused."""
    doc = forged(http, 60.0, n_lanes=8)
    doc["config"]["scenario"].update(record_rate=10_000.0, sample_cap=1_048_576)
    r = http.post("/api/runs/import", json=doc)
    assert r.status_code == 409 and r.json()["field"] == "config.scenario.sample_cap", r.text
    assert r.json()["allowed"]["max_bytes"] == live.settings.budget.session_bytes  # a session's budget (omr_core.cost)
    assert "8 lane(s) recording 600000 rows would hold 2541 MiB" in r.json()["message"]  # × (553 columns × 8 + 16) B


def test_limits_are_checked_before_replaying(tmp_path_factory):
    """With the server full, an import is refused before its replay; so is a horizon above the limit."""
    server = make_server(tmp_path_factory, scene=False, max_sessions=1, max_horizon=10.0)
    try:
        from omr_core import runs

        calls = []
        real = runs.replay
        runs.replay = lambda *a, **k: calls.append(1) or real(*a, **k)
        try:
            with server.client() as http:
                long = http.post("/api/runs/import", json=forged(http, 20.0))
                assert long.status_code == 409 and long.json()["field"] == "config.scenario.horizon", long.text
                new_session(http, config=preset_config(http, horizon=1.0))
                full = http.post("/api/runs/import", json=forged(http, 1.0))
                assert full.status_code == 409 and full.json()["field"] == "sessions", full.text
        finally:
            runs.replay = real
        assert calls == []
    finally:
        server.stop()


def test_replay_is_cancelled_when_the_client_disconnects(tmp_path_factory):
    """The client of a long replay goes away: the replay stops and no session is created."""
    server = make_server(tmp_path_factory, scene=False, max_replay_steps=10**9)
    try:
        with server.client() as http:
            body = json.dumps(forged(http, 3600.0, n_lanes=8)).encode()  # minutes of CPU if it ran
        head = (
            f"POST /api/runs/import HTTP/1.1\r\nHost: 127.0.0.1:{server.port}\r\n"
            f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
        ).encode()
        with socket.create_connection(("127.0.0.1", server.port)) as sock:
            sock.sendall(head + body)
            _wait(lambda: "import" in server.manager._busy)
        _wait(lambda: server.manager.replays_cancelled == 1 and "import" not in server.manager._busy)
        assert server.manager.sessions == {}
    finally:
        server.stop()


def test_declared_length_is_checked_before_reading(live, http):
    """A Content-Length above the limit is refused at once (413), before the body is read."""
    limit = live.settings.max_upload_bytes
    head = (
        f"POST /api/runs/import HTTP/1.1\r\nHost: 127.0.0.1:{live.port}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {limit + 1}\r\n\r\n{{"
    ).encode()
    with socket.create_connection(("127.0.0.1", live.port), timeout=20) as sock:
        sock.sendall(head)  # one byte of a body that would be 256 MiB
        answer = sock.recv(65536).decode()
    assert answer.startswith("HTTP/1.1 413") and '"too_large"' in answer and str(limit) in answer


def _edit(record: str, old: str, new: str) -> str:
    assert old in record
    return record.replace(old, new, 1)


@pytest.mark.parametrize(
    ("edit", "status", "code", "field"),
    [
        (
            lambda t: _edit(t, '"events":[', '"events":[' + "[" * 100_000 + "]" * 100_000 + ","),
            422,
            "invalid_run",
            "body",
        ),
        (lambda t: _edit(t, '"path":"k2"', '"path":"__class__"'), 422, "invalid_run", "events[0].path"),
        (lambda t: _edit(t, '"path":"k2"', '"path":"not_a_parameter"'), 422, "invalid_run", "events[0].path"),
        (lambda t: _edit(t, '"path":"k2"', '"path":"dt"'), 422, "invalid_run", "events[0].path"),
        (lambda t: _edit(t, '"scope":"1"', '"scope":"9"'), 422, "invalid_run", "events[0].scope"),
        (lambda t: _edit(t, '"new":5.0', '"new":-1.0'), 422, "invalid_run", "events[0].new"),
        (lambda t: _edit(t, '"new":5.0', '"new":1e999'), 422, "not_finite", "events"),
        (lambda t: _edit(t, '"new":5.0', '"new":Infinity'), 422, "not_finite", "body"),
        (lambda t: _edit(t, '"steps":500', '"steps":true'), 422, "invalid_run", "steps"),
        (lambda t: _edit(t, '"steps":500', '"steps":5000000'), 422, "invalid_run", "steps"),
        (lambda t: _edit(t, '"samples":{"t":[', '"samples":{"t":["0",'), 422, "invalid_run", "samples.t[0]"),
    ],
)
def test_client_faults_in_a_run_file_are_4xx(live, http, record, edit, status, code, field):
    """Deep nesting, non-parameter and resetting event paths, lanes out of range, non-finite, wrong types."""
    r = http.post("/api/runs/import", content=edit(record), headers=JSON)
    assert r.status_code == status and r.json()["code"] == code, r.text
    assert r.json()["field"] == field and r.json()["message"]


# --- one request must not freeze a session or the server -------------------------------------------------


def test_step_is_capped(live, http):
    """'step' asks at most max_step steps (REST and websocket), answered with the limit."""
    sid = new_session(http, config=preset_config(http, horizon=100.0))["id"]
    limit = live.settings.max_step
    r = http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": limit + 1})
    assert r.status_code == 422 and r.json()["field"] == "n" and r.json()["allowed"]["max"] == limit, r.text
    with WsClient(f"{live.ws_base}/ws/{sid}") as c:
        c.until(of_type("hello"))
        c.send(type="step", n=limit + 1, cid="s1")
        err = c.until(of_type("error", cid="s1"))
        assert err["code"] == "out_of_range" and err["allowed"]["max"] == limit
    assert http.get(f"/api/sessions/{sid}").json()["step"] == 0
    http.delete(f"/api/sessions/{sid}")


def test_subscribe_history_is_capped(tmp_path_factory):
    """A subscribe asking for more history than max_history_values is granted the most it allows (the ack says
    how many); lanes added later are clamped."""
    server = make_server(tmp_path_factory, scene=False, max_history_values=10_000)
    try:
        with server.client() as http:
            sid = new_session(http, config=preset_config(http, horizon=5.0))["id"]
            http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 20_000})
            with WsClient(f"{server.ws_base}/ws/{sid}") as c:
                hello = c.until(of_type("hello"))
                columns = len(hello["columns"])
                c.send(type="subscribe", max_points=100_000, window=3600, cid="big")
                assert c.until(of_type("event", cid="big"))["max_points"] == 10_000 // columns
                http.post(f"/api/sessions/{sid}/lanes", json={"clone": 0}).raise_for_status()
                hello = c.until(of_type("hello"))
                rows = len(hello["history"]["t"])
                assert rows * len(hello["columns"]) <= 10_000
    finally:
        server.stop()


def test_connections_per_session_are_capped(tmp_path_factory):
    """A connection beyond max_clients is closed with code 1008 and a reason that gives the limit."""
    server = make_server(tmp_path_factory, scene=False, max_clients=2)
    try:
        with server.client() as http:
            sid = new_session(http, config=preset_config(http, horizon=5.0))["id"]
        url = f"{server.ws_base}/ws/{sid}"
        with WsClient(url) as a, WsClient(url) as b:
            a.until(of_type("hello")), b.until(of_type("hello"))
            with WsClient(url) as c, pytest.raises(ConnectionClosed) as closed:
                c.recv()
            assert closed.value.rcvd.code == 1008 and "at most 2" in closed.value.rcvd.reason
        _wait(lambda: not server.manager.connections)
        with WsClient(url) as again:  # the slots are freed on close
            again.until(of_type("hello"))
    finally:
        server.stop()


def test_viewer_connections_per_session_are_capped(live, http):
    """The 3D viewer's socket has the same cap: one beyond it is closed with the reason."""
    from websockets.sync.client import connect

    from tests.server.viser_wire import PROTOCOL

    sid = new_session(http, config=preset_config(http, horizon=5.0))["id"]
    url, limit = f"{live.ws_base}/viser-ws/{sid}", live.settings.max_clients
    live.manager.connections[(sid, "viser")] = limit  # as if the session had that many viewers
    try:
        with connect(url, subprotocols=[PROTOCOL]) as ws, pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=10)
        assert closed.value.rcvd.code == 1008 and f"at most {limit}" in closed.value.rcvd.reason
        assert live.manager.connections[(sid, "viser")] == limit
    finally:
        del live.manager.connections[(sid, "viser")]
    http.delete(f"/api/sessions/{sid}")


def test_events_per_run_are_capped(live, http, monkeypatch):
    """A change beyond the events a run file may hold is refused with the limit (so every export imports)."""
    from server.sessions import changes

    monkeypatch.setattr(changes, "MAX_EVENTS", 2)
    sid = new_session(http, config=preset_config(http, horizon=5.0))["id"]
    patch = {"scope": "lane", "lane": 0, "value": 4.0}  # three paths: changes of one path at one step merge
    for path in ("k1", "k2"):
        assert http.patch(f"/api/sessions/{sid}/params", json={**patch, "path": path}).status_code == 200
    r = http.patch(f"/api/sessions/{sid}/params", json={**patch, "path": "k3"})
    assert r.status_code == 409 and r.json()["code"] == "limit" and r.json()["allowed"]["max"] == 2, r.text
    http.delete(f"/api/sessions/{sid}")


def test_streamed_body_is_counted(tmp_path_factory):
    """Without a Content-Length (chunked upload) the body is counted as it arrives and refused past the limit."""
    server = make_server(tmp_path_factory, scene=False, max_upload_mb=0.01)
    try:

        def chunks():
            yield b'{"format":"omr-run",'
            for _ in range(100):
                yield b" " * 1000

        with server.client() as http:
            r = http.post("/api/runs/import", content=chunks(), headers=JSON)
        assert r.status_code == 413 and r.json()["allowed"]["max_bytes"] == server.settings.max_upload_bytes
        assert "exceeds" in r.json()["message"]
    finally:
        server.stop()


def test_library_size_is_capped(tmp_path_factory):
    """A save that would take the library over max_library_mb is refused (507) with the sizes."""
    server = make_server(tmp_path_factory, scene=False, max_library_mb=0.05)
    try:
        with server.client() as http:
            sid = new_session(http, config=preset_config(http, horizon=0.5))["id"]
            http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 5000})
            r = http.post("/api/runs", json={"session": sid, "name": "too big"})
            assert r.status_code == 507 and r.json()["code"] == "library_full", r.text
            assert r.json()["allowed"]["max_bytes"] == server.settings.max_library_bytes
            assert str(server.settings.max_library_bytes) in r.json()["message"]
            assert http.get("/api/runs").json() == []
    finally:
        server.stop()


def test_stale_temporary_files_are_removed(tmp_path):
    """Temporary files a crash left in the library are removed when it opens; saved runs stay."""
    runs = tmp_path / "runs"
    runs.mkdir()
    (runs / ".r_abcdefgh.json.x1y2.tmp").write_bytes(b"partial")
    (runs / "r_abcdefgh.json").write_text("{}")
    RunLibrary(tmp_path)
    assert sorted(p.name for p in runs.iterdir()) == ["r_abcdefgh.json"]


def test_default_limits_admit_what_the_docs_say():
    """The defaults admit every preset's replay even with 8 lanes, the page's history at 8 lanes, a class of 40."""
    from omr_core.config import MAX_LANES
    from omr_core.engine import SIGNAL_NAMES
    from omr_core.scenarios import PRESETS, get_preset
    from server.config import Settings

    s = Settings()
    for name in PRESETS:
        sc = get_preset(name).scenario
        assert round(sc.horizon / sc.dt) * MAX_LANES <= s.max_replay_steps, name
    assert 3000 * (1 + MAX_LANES * len(SIGNAL_NAMES)) <= s.max_history_values
    assert s.max_clients >= 40
