"""GET /api/sessions/{sid}/export.mcap: the session's run as MCAP, every sample the JSON export's."""

from __future__ import annotations

import io
import json
import time

from mcap.reader import make_reader

from omr_core.mcapfile import CHANNELS

from .util import new_session


def test_the_mcap_export_holds_the_json_exports_samples(http):
    """A finished session's MCAP download: named like the other exports, every JSON channel's every sample the
    JSON export's, the same digest."""
    sid = new_session(http, horizon=0.3)["id"]
    assert http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 3000}).status_code == 200
    record = http.get(f"/api/sessions/{sid}/export.json").json()
    r = http.get(f"/api/sessions/{sid}/export.mcap")
    assert r.status_code == 200 and r.headers["content-type"] == "application/octet-stream"
    assert r.headers["content-disposition"].endswith(f'-{sid[:8]}.mcap"')
    reader = make_reader(io.BytesIO(r.content))
    assert {m.name: m.metadata for m in reader.iter_metadata()}["run"]["digest"] == record["digest"]
    got: dict[str, list[dict]] = {}
    for _, channel, message in reader.iter_messages():
        got.setdefault(channel.topic, []).append(json.loads(message.data))
    for j in range(2):
        for topic, (_, signals, _) in CHANNELS.items():
            rows = got[f"/lane{j}/{topic}"]
            assert [m["t"] for m in rows] == record["samples"]["t"]
            for s in signals:
                assert [m[s] for m in rows] == record["samples"][f"L{j}.{s}"]
    assert http.delete(f"/api/sessions/{sid}").status_code == 204


def test_the_route_is_declared_with_its_binary_answer(http):
    """The OpenAPI document names the download's media type and the unknown session's 404."""
    op = http.get("/openapi.json").json()["paths"]["/api/sessions/{sid}/export.mcap"]["get"]
    assert set(op["responses"]["200"]["content"]) == {"application/octet-stream"}
    assert "404" in op["responses"]
    assert http.get("/api/sessions/nope/export.mcap").json()["code"] == "not_found"


def test_one_conversion_at_a_time(live, http, monkeypatch):
    """While one session's run is being converted, a second conversion answers 409 limit (max 1); then it works."""
    import asyncio
    import threading

    release, real = threading.Event(), live.manager.write_export

    async def held(write, record):  # the conversion (in the export process) waits for the test's release
        await asyncio.to_thread(release.wait, 60)
        return await real(write, record)

    monkeypatch.setattr(live.manager, "write_export", held)
    sid = new_session(http, horizon=0.1)["id"]
    first: list[int] = []
    worker = threading.Thread(target=lambda: first.append(http.get(f"/api/sessions/{sid}/export.mcap").status_code))
    worker.start()
    try:
        deadline = time.monotonic() + 60
        while "mcap" not in live.manager._busy:  # a state wait: the first request holds the slot
            assert time.monotonic() < deadline, "the first conversion never started"
            time.sleep(0.01)
        r = http.get(f"/api/sessions/{sid}/export.mcap")
        assert r.status_code == 409
        assert (r.json()["code"], r.json()["field"], r.json()["allowed"]["max"]) == ("limit", "export.mcap", 1)
    finally:
        release.set()
        worker.join(60)
    assert first == [200]
    assert http.get(f"/api/sessions/{sid}/export.mcap").status_code == 200
    assert http.delete(f"/api/sessions/{sid}").status_code == 204
