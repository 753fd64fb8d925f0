"""Every bad input gets a clear 4xx or socket ``error`` naming the problem; the session keeps running."""

from __future__ import annotations

import json

import pytest

from tests.server.conftest import make_server
from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session, preset_config

JSON = {"content-type": "application/json"}


def _err(r, status: int, code: str):
    assert r.status_code == status, r.text
    body = r.json()
    assert set(body) == {"code", "field", "message", "allowed"} and body["code"] == code, body
    return body


@pytest.fixture(scope="module")
def sid(live):
    with live.client() as http:
        s = new_session(http, horizon=60.0)
        http.post(f"/api/sessions/{s['id']}/transport", json={"command": "play"})
        yield s["id"]
        http.delete(f"/api/sessions/{s['id']}")


def test_unknown_session(http):
    """Unknown session ids: 404 with the error shape."""
    _err(http.get("/api/sessions/doesnotexist"), 404, "not_found")
    _err(
        http.patch("/api/sessions/nope/params", json={"scope": "lane", "lane": 0, "path": "k1", "value": 1}),
        404,
        "not_found",
    )
    _err(http.delete("/api/sessions/nope"), 404, "not_found")
    _err(http.get("/api/presets/nope"), 404, "not_found")
    _err(http.get("/api/runs/r_doesnotexist"), 404, "not_found")
    _err(http.get("/api/runs/..%2Fetc"), 404, "not_found")


@pytest.mark.parametrize(
    ("patch", "status", "code", "field"),
    [
        ({"scope": "lane", "lane": 0, "path": "k1", "value": 5000}, 422, "out_of_range", "lanes[0].k1"),
        ({"scope": "lane", "lane": 0, "path": "k1", "value": -1}, 422, "out_of_range", "lanes[0].k1"),
        ({"scope": "lane", "lane": 0, "path": "Mt1", "value": 0.6}, 422, "invalid_value", "lanes[0].Mt1"),
        ({"scope": "lane", "lane": 0, "path": "Mt", "value": 0.05}, 422, "invalid_value", "lanes[0].Mt"),
        ({"scope": "lane", "lane": 0, "path": "nope", "value": 1}, 422, "unknown_field", "lanes[0].nope"),
        ({"scope": "lane", "lane": 7, "path": "k1", "value": 1}, 404, "not_found", "lane"),
        ({"scope": "lane", "path": "k1", "value": 1}, 422, "invalid_message", "lane"),
        ({"scope": "scenario", "path": "dt", "value": 1.0}, 422, "out_of_range", "scenario.dt"),
        (
            {"scope": "scenario", "path": "uncertainty.reading", "value": "square"},
            422,
            "invalid_value",
            "scenario.uncertainty.reading",
        ),
        ({"scope": "lane", "lane": 0, "path": "H", "value": [1, 2]}, 422, "invalid_value", "lanes[0].H"),
        ({"scope": "lane", "lane": 0, "path": "k1", "value": "fast"}, 422, "invalid_value", "lanes[0].k1"),
        ({"scope": "lane", "lane": 0, "path": "k1", "value": 1, "extra": 2}, 422, "unknown_field", "extra"),
        ({"scope": "galaxy", "path": "k1", "value": 1}, 422, "invalid_value", "scope"),
    ],
)
def test_bad_patches(http, sid, patch, status, code, field):
    """Out-of-range, cross-field, unknown and ill-typed changes are refused with their field."""
    body = _err(http.patch(f"/api/sessions/{sid}/params", json=patch), status, code)
    assert body["field"] == field and body["message"]
    assert http.get(f"/api/sessions/{sid}").json()["status"] == "running"


def test_cross_field_message_names_both(http, sid):
    """Mt1 ≥ Mt names both thresholds and the allowed range."""
    body = _err(
        http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 1, "path": "Mt1", "value": 0.5}),
        422,
        "invalid_value",
    )
    assert "Mt1" in body["message"] and ("Mt " in body["message"] or "Mt=" in body["message"])
    assert body["allowed"]["max"] == 0.5 and body["allowed"]["exclusive_max"] is True


@pytest.mark.parametrize(
    "raw",
    [
        '{"scope": "lane", "lane": 0, "path": "k1", "value": NaN}',
        '{"scope": "lane", "lane": 0, "path": "k1", "value": Infinity}',
        '{"scope": "lane", "lane": 0, "path": "k1", "value": 1e999}',
    ],
)
def test_non_finite_rest(http, sid, raw):
    """NaN, Infinity and overflowing numbers are refused."""
    r = http.patch(f"/api/sessions/{sid}/params", content=raw, headers={"content-type": "application/json"})
    assert r.status_code in (400, 422) and r.json()["code"] in ("not_finite", "invalid_json", "invalid_value")


def test_malformed_json_rest(http, sid):
    """Malformed JSON bodies: 4xx invalid_json."""
    r = http.patch(f"/api/sessions/{sid}/params", content="{oops", headers={"content-type": "application/json"})
    _err(r, 422 if r.status_code == 422 else 400, "invalid_json")
    _err(http.post("/api/runs/import", content=b"{not json", headers=JSON), 400, "invalid_json")
    _err(http.post("/api/sessions", json={"preset": "x", "config": {}}), 422, "invalid_value")
    _err(http.post("/api/sessions", json={"preset": "nope"}), 404, "not_found")
    _err(http.post("/api/sessions", json={"config": {"scenario": {"dt": -1}}}), 422, "out_of_range")
    _err(http.post("/api/sessions", json={"bogus": 1}), 422, "unknown_field")


def test_transport_errors(http, sid):
    """Commands in a wrong state and bad transport values."""
    _err(http.post(f"/api/sessions/{sid}/transport", json={"command": "step"}), 409, "wrong_state")
    _err(http.post(f"/api/sessions/{sid}/transport", json={"command": "fly"}), 422, "invalid_value")
    _err(http.post(f"/api/sessions/{sid}/transport", json={"command": "speed", "speed": 1000}), 422, "out_of_range")
    _err(http.post(f"/api/sessions/{sid}/transport", json={"command": "seek", "t": 1e6}), 422, "out_of_range")
    _err(http.delete(f"/api/sessions/{sid}/lanes/9"), 404, "not_found")


def test_run_file_errors(live, http):
    """Wrong format or version, invalid fields, non-finite numbers and oversized files."""
    sid = new_session(http, config=preset_config(http, horizon=0.2))["id"]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 100})
    record = http.get(f"/api/sessions/{sid}/export.json").json()
    http.delete(f"/api/sessions/{sid}")
    _err(http.post("/api/runs/import", json={**record, "version": 99}), 422, "unsupported_version")
    _err(http.post("/api/runs/import", json={**record, "format": "other"}), 422, "unsupported_version")
    bad = {**record, "steps": "many"}
    _err(http.post("/api/runs/import", json=bad), 422, "invalid_run")
    text = json.dumps(record).replace('"steps": 100', '"steps": NaN')
    r = http.post("/api/runs/import", content=text, headers=JSON)
    assert r.status_code == 422 and r.json()["code"] in ("not_finite", "invalid_run")
    # a tampered digest is not an error: a flagged replay
    tampered = http.post("/api/runs/import", json={**record, "digest": "0" * 64})
    assert tampered.status_code == 201 and tampered.json()["replay"]["matches"] is False
    assert "does not reproduce" in tampered.json()["replay"]["reason"]
    http.delete(f"/api/sessions/{tampered.json()['session']['id']}")


def test_oversized_run_file_is_refused(tmp_path_factory):
    """A run file above the upload limit, sent whole: 413 naming the limit. A 16 KiB limit proves what the default
    256 MiB would, without sending 256 MiB."""
    server = make_server(tmp_path_factory, scene=False, max_upload_mb=1 / 64)
    try:
        limit = server.settings.max_upload_bytes
        with server.client() as http:
            r = http.post("/api/runs/import", content=b"{" + b" " * limit + b"}", headers=JSON)
        body = _err(r, 413, "too_large")
        assert body["allowed"]["max_bytes"] == limit == 16 * 1024
    finally:
        server.stop()


def test_websocket_errors(live, sid):
    """Malformed JSON, unknown types and fields, bad values, wrong version on the socket: ``error``."""
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.recv()
        cases = [
            ("{not json", None, "invalid_json"),
            ("[1, 2]", None, "invalid_message"),
            (json.dumps({"v": 1, "type": "warp", "cid": "a"}), "a", "invalid_message"),
            (json.dumps({"v": 2, "type": "play", "cid": "b"}), "b", "unsupported_version"),
            (
                json.dumps(
                    {
                        "v": 1,
                        "type": "set",
                        "cid": "c",
                        "scope": "lane",
                        "lane": 0,
                        "path": "k1",
                        "value": 1,
                        "colour": "red",
                    }
                ),
                "c",
                "unknown_field",
            ),
            (
                '{"v": 1, "type": "set", "cid": "d", "scope": "lane", "lane": 0, "path": "k1", "value": NaN}',
                "d",
                "not_finite",
            ),
            (
                json.dumps(
                    {"v": 1, "type": "set", "cid": "e", "scope": "lane", "lane": 0, "path": "Mt1", "value": 0.9}
                ),
                "e",
                "invalid_value",
            ),
            (
                json.dumps({"v": 1, "type": "set", "cid": "f", "scope": "lane", "lane": 0, "path": "k1", "value": 1e9}),
                "f",
                "out_of_range",
            ),
            (json.dumps({"v": 1, "type": "step", "cid": "g"}), "g", "wrong_state"),
            (json.dumps({"v": 1, "type": "speed", "cid": "h", "speed": 0}), "h", "out_of_range"),
        ]
        for text, cid, code in cases:
            ws.send_raw(text)
            err = ws.until(of_type("error"))
            assert err["code"] == code and err["cid"] == cid, (text, err)
            assert err["message"]
        ws.ws.send(b"\x00\x01")
        assert ws.until(of_type("error"))["code"] == "invalid_message"
        # still streaming
        t0 = ws.until(of_type("frame"))["t"]
        assert ws.until(lambda m: m["type"] == "frame" and m["t"] > t0)


def test_unknown_session_socket(live):
    """A socket to an unknown session is refused."""
    from websockets.exceptions import InvalidStatus

    with pytest.raises(InvalidStatus):
        WsClient(f"{live.ws_base}/ws/nope")


def test_a_lane_error_is_spelled_as_a_parameter_error(http, sid):
    """One spelling of ``field`` (docs/protocol.md §1): a duplicate lane name is ``lanes[j].name`` as a refused
    gain is ``lanes[0].k1`` (the lane's own validation once answered ``lanes.2.name``)."""
    names = [lane["name"] for lane in http.get(f"/api/sessions/{sid}").json()["lanes"]]
    added = _err(http.post(f"/api/sessions/{sid}/lanes", json={"name": names[0]}), 422, "invalid_value")
    assert added["field"] == f"lanes[{len(names)}].name" and added["message"].startswith(added["field"]), added
    gain = http.patch(f"/api/sessions/{sid}/params", json={"scope": "lane", "lane": 0, "path": "k1", "value": -1})
    assert _err(gain, 422, "out_of_range")["field"] == "lanes[0].k1"
    assert [lane["name"] for lane in http.get(f"/api/sessions/{sid}").json()["lanes"]] == names
