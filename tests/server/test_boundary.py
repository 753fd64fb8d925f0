"""The HTTP and websocket boundary: Host allowlist, Origin, JSON bodies (type, size, depth), strict types, 405."""

from __future__ import annotations

import base64
import json
import os
import socket

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from server.api.errors import MAX_DEPTH, nesting_depth
from server.config import Settings
from tests.server.conftest import START_TIMEOUT_S, make_server
from tests.server.helpers import WsClient, of_type
from tests.server.util import new_session, preset_config
from tests.server.viser_wire import PROTOCOL

JSON = {"content-type": "application/json"}
DEEP = "[" * 100_000 + "]" * 100_000


def _err(r, status: int, code: str, field: str | None = None) -> dict:
    assert r.status_code == status, r.text
    body = r.json()
    assert set(body) == {"code", "field", "message", "allowed"} and body["code"] == code, body
    assert field is None or body["field"] == field, body
    return body


def handshake(port: int, path: str, host: str, origin: str | None = None) -> tuple[int, bytes]:
    """A raw websocket upgrade with exactly these Host and Origin headers: (status, body)."""
    key = base64.b64encode(os.urandom(16)).decode()
    lines = [
        f"GET {path} HTTP/1.1",
        f"Host: {host}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        f"Sec-WebSocket-Key: {key}",
        "Sec-WebSocket-Version: 13",
        f"Sec-WebSocket-Protocol: {PROTOCOL}",
    ]
    if origin:
        lines.append(f"Origin: {origin}")
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
        head, _, body = data.partition(b"\r\n\r\n")
        length = next(
            (int(h.split(b":")[1]) for h in head.split(b"\r\n") if h.lower().startswith(b"content-length:")), 0
        )
        while len(body) < length:
            body += s.recv(65536)
    return int(head.split()[1]), body


@pytest.fixture(scope="module")
def sid(live):
    with live.client() as http:
        s = new_session(http, horizon=60.0)
        yield s["id"]
        http.delete(f"/api/sessions/{s['id']}")


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A server that also answers to lab.example (as ``--allowed-host lab.example`` gives)."""
    server = make_server(tmp_path_factory, allowed_hosts=["lab.example"], scene=False)
    yield server
    server.stop()


# --- Host (DNS rebinding) ------------------------------------------------------------------------------


@pytest.mark.parametrize("host", ["evil.example", "evil.example:8000", "127.0.0.1.evil.example", "localhost.evil"])
def test_forged_host_refused_on_rest(http, host):
    """A rebinding page's requests carry its own name as Host: 421 naming the Host and the allowlist."""
    before = http.get("/api/health").json()["sessions"]
    r = http.post("/api/sessions", json={}, headers={"Host": host})
    body = _err(r, 421, "host_not_allowed", "host")
    assert host in body["message"] and "--allowed-host" in body["message"]
    assert {"localhost", "127.0.0.1", "[::1]"} <= set(body["allowed"]["choices"])
    for path in ("/api/health", "/", "/js/main.js", "/openapi.json", "/api/sessions"):
        _err(http.get(path, headers={"Host": host}), 421, "host_not_allowed")
    assert http.get("/api/health").json()["sessions"] == before


@pytest.mark.parametrize("path", ["/ws/{sid}", "/viser-ws/{sid}"])
def test_forged_host_refused_on_websockets(live, sid, path):
    """Both websockets refuse the handshake of a forged Host with the JSON error (a rebound page gets no 101)."""
    status, body = handshake(live.port, path.format(sid=sid), "evil.example")
    assert status == 421
    assert json.loads(body)["code"] == "host_not_allowed"
    ok, _ = handshake(live.port, path.format(sid=sid), f"127.0.0.1:{live.port}")
    assert ok == 101


@pytest.mark.parametrize("host", ["localhost", "LOCALHOST:1", "127.0.0.1", "[::1]:{port}", "localhost.:{port}"])
def test_loopback_hosts_allowed(live, http, host):
    """The loopback names are served whatever the port (a trailing dot and case do not matter)."""
    assert http.get("/api/health", headers={"Host": host.format(port=live.port)}).status_code == 200


def test_allowed_host_option(lab):
    """A name added with allowed_hosts is served on REST and both websockets; others still are not."""
    with lab.client() as http:
        assert http.get("/api/health", headers={"Host": "lab.example:9999"}).status_code == 200
        body = _err(http.get("/api/health", headers={"Host": "other.example"}), 421, "host_not_allowed")
        assert "lab.example" in body["allowed"]["choices"]
        sid = new_session(http, horizon=1.0)["id"]
        assert handshake(lab.port, f"/ws/{sid}", "lab.example", origin="http://lab.example")[0] == 101
        assert handshake(lab.port, f"/ws/{sid}", "other.example")[0] == 421
        http.delete(f"/api/sessions/{sid}")


def test_allowed_hosts_from_cli_and_env(monkeypatch):
    """``--allowed-host`` repeats; OMR_ALLOWED_HOSTS is comma-separated; a URL is not a host name."""
    import uvicorn

    import server.main as m

    seen = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, **kw: seen.update(app=app))
    m.main(["--workers", "1", "--allowed-host", "lab.example", "--allowed-host", "192.168.1.5"])
    assert seen["app"].state.settings.allowed_hosts == ["lab.example", "192.168.1.5"]
    monkeypatch.setenv("OMR_ALLOWED_HOSTS", "a.example, b.example")
    assert Settings().allowed_hosts == ["a.example", "b.example"]
    with pytest.raises(ValueError, match="not host names"):
        Settings(allowed_hosts=["http://a.example/"])


def test_bound_address_allowed():
    """The bound address is allowed; a wildcard bind adds nothing (clients never type 0.0.0.0)."""
    from server.api.boundary import allowed_hosts

    assert {"10.0.0.7", "lab.example"} <= allowed_hosts("10.0.0.7", ["Lab.Example"])
    assert allowed_hosts("0.0.0.0", []) == {"localhost", "127.0.0.1", "[::1]"}
    assert "[fe80::1]" in allowed_hosts("fe80::1", [])


# --- Origin --------------------------------------------------------------------------------------------


def test_foreign_origin_refused(live, http, sid):
    """An Origin that is not the request's own origin: 403 on REST and on both websockets."""
    before = http.get("/api/health").json()["sessions"]
    body = _err(http.post("/api/sessions", json={}, headers={"Origin": "http://evil.example"}), 403, "forbidden")
    assert body["field"] == "origin" and f"http://127.0.0.1:{live.port}" in body["allowed"]["choices"]
    assert http.get("/api/health").json()["sessions"] == before
    own = f"http://127.0.0.1:{live.port}"
    assert http.get("/api/health", headers={"Origin": own}).status_code == 200
    for path in (f"/ws/{sid}", f"/viser-ws/{sid}"):
        host = f"127.0.0.1:{live.port}"
        assert handshake(live.port, path, host, origin="http://evil.example")[0] == 403
        assert handshake(live.port, path, host, origin=f"http://localhost:{live.port}")[0] == 403  # not this origin
        assert handshake(live.port, path, host, origin=own)[0] == 101


# --- bodies: type, size, depth -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "headers",
    [{"content-type": "text/plain"}, {"content-type": "application/x-www-form-urlencoded"}, {}],
)
def test_non_json_body_refused(live, http, headers):
    """A body not declared application/json (what a cross-site form or no-cors fetch can send): 415, no session."""
    record = _record(http)
    before = http.get("/api/health").json()["sessions"]
    for path, body in (("/api/sessions", "{}"), ("/api/runs/import", json.dumps(record))):
        err = _err(http.post(path, content=body, headers=headers), 415, "unsupported_media_type", "content-type")
        assert "application/json" in err["message"] and err["allowed"]["choices"] == ["application/json"]
    assert http.get("/api/health").json()["sessions"] == before
    assert http.post("/api/sessions", content="{}", headers={"content-type": "application/json; charset=utf-8"})


def _record(http) -> dict:
    sid = new_session(http, config=preset_config(http, horizon=0.05))["id"]
    http.post(f"/api/sessions/{sid}/transport", json={"command": "run_to_end"})
    # The export waits for the deferred margin checks: on a cold numba cache the checked loop still compiles after
    # "ready" (issue 18's two-stage warm-up), for longer than the client's 20 s.
    record = http.get(f"/api/sessions/{sid}/export.json", timeout=START_TIMEOUT_S).json()
    http.delete(f"/api/sessions/{sid}")
    return record


@pytest.mark.parametrize("path", ["/api/sessions", "/api/sessions/{sid}/params", "/api/sessions/{sid}/lanes"])
def test_deep_json_rest(http, sid, path):
    """100 000 levels of nesting: 400 too_deep naming the limit, before any parser runs."""
    method = "PATCH" if path.endswith("params") else "POST"
    r = http.request(method, path.format(sid=sid), content=DEEP, headers=JSON)
    body = _err(r, 400, "too_deep", "body")
    assert body["allowed"] == {"max_depth": MAX_DEPTH} and "100000" in body["message"]
    deep_value = {"scope": "lane", "lane": 0, "path": "H", "value": json.loads("[" * 40 + "]" * 40)}
    _err(http.patch(f"/api/sessions/{sid}/params", json=deep_value), 400, "too_deep")


def test_body_size_bounded(live, http, sid):
    """A JSON body above max_message_bytes: 413 with the limit (the import has its own, larger limit)."""
    big = json.dumps({"scope": "lane", "lane": 0, "path": "name", "value": "x" * live.settings.max_message_bytes})
    body = _err(http.patch(f"/api/sessions/{sid}/params", content=big, headers=JSON), 413, "too_large")
    assert body["allowed"] == {"max_bytes": live.settings.max_message_bytes}


def test_deep_websocket_message_keeps_socket(live, sid):
    """A deeply nested message is answered with ``error`` too_deep; the socket stays open and usable."""
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        ws.send_raw(DEEP)
        err = ws.until(of_type("error"))
        assert err["code"] == "too_deep" and err["allowed"] == {"max_depth": MAX_DEPTH}
        ws.send(type="set", cid="after", scope="lane", lane=0, path="k1", value=4.0)
        assert ws.until(of_type("event", cid="after"))["new"] == 4.0


def test_depth_limit_is_exact():
    """32 levels pass, 33 do not; many shallow brackets are not depth (str and bytes alike)."""
    from server.api.errors import ApiError, check_depth

    for kind in (str, bytes):
        as_kind = (lambda t: t.encode()) if kind is bytes else (lambda t: t)
        check_depth(as_kind("[" * MAX_DEPTH + "]" * MAX_DEPTH))
        check_depth(as_kind(json.dumps([[{"a": []}]] * 100)))
        with pytest.raises(ApiError, match="33 levels"):
            check_depth(as_kind("[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)))


@settings(max_examples=200, deadline=None)
@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.text(alphabet='[]{}"\\ab,:\n\u00e9'),
        lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(alphabet='[]{}"\\k'), kids, max_size=4),
        max_leaves=30,
    )
)
def test_nesting_depth_matches_structure(value):
    """nesting_depth of the JSON text equals the depth of the value (brackets inside strings do not count)."""

    def depth(v) -> int:
        if isinstance(v, list):
            return 1 + max((depth(x) for x in v), default=0)
        if isinstance(v, dict):
            return 1 + max((depth(x) for x in v.values()), default=0)
        return 0

    for text in (json.dumps(value), json.dumps(value, ensure_ascii=False, indent=1)):
        assert nesting_depth(text) == depth(value)
        assert nesting_depth(text.encode()) == depth(value)


# --- strict types --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("msg", "field"),
    [
        ({"type": "set", "scope": "lane", "lane": "0", "path": "k1", "value": 4.7}, "lane"),
        ({"type": "set", "scope": "lane", "lane": True, "path": "k1", "value": 4.7}, "lane"),
        ({"type": "set", "scope": "lane", "lane": 0, "path": "k1", "value": "4.7"}, "lanes[0].k1"),
        ({"type": "set", "scope": "lane", "lane": 0, "path": "k1", "value": True}, "lanes[0].k1"),
        ({"type": "set", "scope": "lane", "lane": 0, "path": "preview", "value": 1}, "lanes[0].preview"),
        ({"type": "set", "scope": "lane", "lane": 0, "path": "H", "value": ["20", 20, 20, 20]}, "lanes[0].H"),
        ({"type": "step", "n": True}, "n"),
        ({"type": "step", "n": "5"}, "n"),
        ({"type": "speed", "speed": "4"}, "speed"),
        ({"type": "subscribe", "decimation": 2.0}, "decimation"),
        ({"type": "view", "error_gain": "100"}, "error_gain"),
    ],
)
def test_strict_types_websocket(live, sid, msg, field):
    """Values of the wrong JSON type are refused with the field named, never coerced."""
    with WsClient(f"{live.ws_base}/ws/{sid}") as ws:
        ws.until(of_type("hello"))
        ws.send(cid="s", **msg)
        err = ws.until(lambda m: m.get("cid") == "s")
        assert err["type"] == "error" and err["code"] == "invalid_value" and err["field"] == field, err


@pytest.mark.parametrize(
    ("path", "method", "body", "field"),
    [
        ("params", "PATCH", {"scope": "lane", "lane": "0", "path": "k1", "value": 4.7}, "lane"),
        ("params", "PATCH", {"scope": "lane", "lane": True, "path": "k1", "value": 4.7}, "lane"),
        ("params", "PATCH", {"scope": "lane", "lane": 0, "path": "k1", "value": "4.7"}, "lanes[0].k1"),
        ("transport", "POST", {"command": "step", "n": True}, "n"),
        ("transport", "POST", {"command": "seek", "t": "1"}, "t"),
        ("view", "POST", {"trail_seconds": "5"}, "trail_seconds"),
        ("lanes/0", "PATCH", {"hidden": "yes"}, "hidden"),
        ("lanes", "POST", {"clone": True}, "clone"),
    ],
)
def test_strict_types_rest(http, sid, path, method, body, field):
    """REST bodies are typed as strictly as the websocket."""
    _err(http.request(method, f"/api/sessions/{sid}/{path}", json=body), 422, "invalid_value", field)


def test_strict_types_in_config(http):
    """A session config with a string horizon or a numeric flag is refused, naming the field."""
    _err(http.post("/api/sessions", json={"config": {"scenario": {"horizon": "2"}}}), 422, "invalid_value")
    r = http.post("/api/sessions", json={"config": {"lanes": [{"preview": "yes"}]}})
    assert _err(r, 422, "invalid_value")["field"].endswith("preview")


def test_strict_types_in_run_file(http):
    """An imported run with ``steps: true`` or a string event step is refused, naming the field."""
    record = _record(http)
    _err(http.post("/api/runs/import", json={**record, "steps": True}), 422, "invalid_run", "steps")
    event = {"step": "0", "scope": "0", "path": "k1", "old": 3.0, "new": 4.0}
    _err(http.post("/api/runs/import", json={**record, "events": [event]}), 422, "invalid_run", "events[0].step")


# --- 405 -----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("method", "path", "allow"),
    [
        ("PUT", "/api/sessions", "GET, POST"),
        ("PUT", "/api/sessions/x", "DELETE, GET"),
        ("POST", "/api/health", "GET"),
        ("POST", "/api/sessions/x/export.csv", "GET"),
        ("POST", "/css/app.css", "GET, HEAD"),
    ],
)
def test_method_not_allowed_lists_allow(http, method, path, allow):
    """405 carries the methods of every route on the path in ``Allow`` and in ``allowed.choices``."""
    r = http.request(method, path)
    body = _err(r, 405, "method_not_allowed", "method")
    assert r.headers["allow"] == allow and body["allowed"]["choices"] == allow.split(", ")


# --- OpenAPI -------------------------------------------------------------------------------------------


def test_openapi_declares_every_error(http):
    """Every operation lists the statuses it can answer, each with the ErrorBody schema."""
    spec = http.get("/openapi.json").json()
    assert "HTTPValidationError" not in spec["components"]["schemas"]
    assert set(spec["components"]["schemas"]["ErrorBody"]["required"]) == {"code", "field", "message", "allowed"}
    for path, operations in spec["paths"].items():
        for method, op in operations.items():
            errors = {c for c in op["responses"] if c[0] in "45"}
            assert {"403", "421"} <= errors, (method, path)
            if "requestBody" in op:
                assert {"400", "413", "415", "422"} <= errors, (method, path)
            if any(p in path for p in ("{sid}", "{run_id}", "{name}")):
                assert "404" in errors, (method, path)
            for code in errors:
                schema = op["responses"][code]["content"]["application/json"]["schema"]
                assert schema == {"$ref": "#/components/schemas/ErrorBody"}, (method, path, code)
    assert {"404", "409", "503"} <= set(spec["paths"]["/api/sessions"]["post"]["responses"])
    assert {"404", "409"} <= set(spec["paths"]["/api/sessions/{sid}/transport"]["post"]["responses"])
