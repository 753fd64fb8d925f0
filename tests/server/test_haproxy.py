"""Three servers (``--node a``, ``b``, ``c``) behind the real HAProxy, configured by ``server.haproxy``
(docs/deploy.md §2): a session opened through the proxy is reached on its own host by page, REST, dashboard
websocket and viewer websocket; the run library is shared; a stopped host's sessions answer 503."""

from __future__ import annotations

import subprocess
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import httpx
import pytest

from server import haproxy
from server.config import Settings
from server.workers import haproxy_binary

from .conftest import LiveServer, free_port
from .helpers import reach

ROOT = Path(__file__).resolve().parents[2]
HAPROXY = haproxy_binary()
NODES = {"a": "a", "b": "bw0", "c": "c"}  # the proxy's tag of each host → the --node of its server
WAIT_S = 60  # a bound on the proxy's start and its health checks (1 s apart), not a sleep


def test_the_repos_config_is_the_generators():
    """deploy/haproxy.cfg is what its header's command prints (one source: server/haproxy.py)."""
    text = (ROOT / "deploy" / "haproxy.cfg").read_text()
    assert text == haproxy.config([("a", "10.0.0.11:8000"), ("b", "10.0.0.12:8000")], ":8000")


@pytest.mark.parametrize(
    "servers",
    [
        [],
        [("A", "h:1")],
        [("a", "h:1"), ("a", "h:2")],
        [("a", "h:1"), ("aw3", "h:2")],  # aw3 is also the tag of host a's worker 3
        [("a", "h")],
        [("a", "h:1 x")],
        [("a.b", "h:1")],
    ],
)
def test_bad_servers_are_refused(servers):
    with pytest.raises(ValueError, match="TAG=HOST:PORT"):
        haproxy.config(servers, ":8000")


def _until(what, predicate, timeout: float = WAIT_S):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.1)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    if HAPROXY is None:
        pytest.skip("the haproxy binary is not installed (apt-get install haproxy; scripts/test.sh tries to)")
    shared = tmp_path_factory.mktemp("library")
    # host b stands for a host run with --workers: its ids are its worker's, bw0.…, routed by the proxy's tag b
    hosts = {tag: LiveServer(Settings(data_dir=shared, node=NODES[tag])).start() for tag in NODES}
    port = free_port()
    cfg = tmp_path_factory.mktemp("haproxy") / "haproxy.cfg"
    cfg.write_text(haproxy.config([(t, f"127.0.0.1:{s.port}") for t, s in hosts.items()], f"127.0.0.1:{port}"))
    log = cfg.with_suffix(".log")
    with log.open("wb") as out:
        proc = subprocess.Popen([HAPROXY, "-W", "-db", "-f", str(cfg)], stdout=out, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        with httpx.Client(base_url=base, timeout=20) as c:

            def up() -> bool:
                assert proc.poll() is None, log.read_text()
                try:
                    return c.get("/api/health").status_code == 200
                except httpx.TransportError:
                    return False

            _until("haproxy to answer", up)
        yield base, hosts
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        for server in hosts.values():
            server.stop()


def test_sessions_are_reached_on_their_host_through_the_proxy(lab):
    base, hosts = lab
    with httpx.Client(base_url=base, timeout=30) as c:
        made: dict[str, str] = {}

        def both() -> bool:  # balanced creation: sessions on both hosts (health checks must see both up first)
            sid = c.post("/api/sessions", json={"preset": "fig8_figure_eight"}).raise_for_status().json()["id"]
            made.setdefault(next(t for t, n in NODES.items() if sid.startswith(f"{n}.")), sid)
            return set(made) >= {"a", "b"}

        _until("sessions on both hosts", both)
        for tag, sid in made.items():  # c's too, while c is up
            assert sid in hosts[tag].manager.sessions  # it lives on the host its tag names
            reach(base, sid)
        # a request naming its session in ?session= (the page's save, tune and open-row calls) follows it too
        saved = c.post("/api/runs", params={"session": made["b"]}, json={"session": made["b"], "name": "from b"})
        assert saved.status_code == 201, saved.text
        listed = c.get("/api/runs").json()  # from host a: the run library directory is shared
        assert saved.json()["id"] in {r["id"] for r in listed}
        unknown = c.get("/api/sessions/zz." + "a" * 22)
        assert unknown.status_code == 404 and unknown.json()["code"] == "not_found"


def test_a_stopped_hosts_sessions_answer_503_and_new_ones_open_elsewhere(lab):
    """Host c stops (the other test needs only a and b)."""
    base, hosts = lab
    with httpx.Client(base_url=base, timeout=30) as c:

        def on_c() -> str | None:
            sid = c.post("/api/sessions", json={}).raise_for_status().json()["id"]
            return sid if sid.startswith("c.") else None

        sid = _until("a session on c", on_c)
        hosts["c"].stop()
        gone = _until(
            "the proxy to see c stopped", lambda: (r := c.get(f"/api/sessions/{sid}")).status_code == 503 and r
        )
        body = gone.json()
        assert body["code"] == "unavailable" and "sessions are lost" in body["message"]
        assert c.get(f"/s/{sid}").status_code == 503
        for _ in range(3):
            new = c.post("/api/sessions", json={}).raise_for_status().json()["id"]
            assert new.split(".")[0] in {"a", "bw0"}


class _SlowHealth(BaseHTTPRequestHandler):
    """A server whose ``/api/health`` answers after ``delay`` s (a loaded event loop), everything else at once."""

    delay = 2.5  # past HAProxy's 1 s check interval, within haproxy.CHECK_TIMEOUT_S
    checks: list[float] = []

    def do_GET(self) -> None:  # noqa: N802 - http.server's name
        if self.path == "/api/health":
            self.checks.append(time.monotonic())
            time.sleep(self.delay)  # the stand-in for a busy server, not a wait in the test
        body = b'{"status": "ready"}'
        self.send_response(200)
        self.send_header("content-type", "application/json")
        self.send_header("content-length", str(len(body)))
        self.end_headers()
        try:
            self.wfile.write(body)
        except BrokenPipeError:  # a check still waiting when HAProxy stopped
            pass

    def log_message(self, *_: object) -> None:
        pass


def test_a_server_answering_its_health_check_late_stays_up(tmp_path):
    """A slow health answer is no stop: its sessions are still proxied, never answered 503."""
    if HAPROXY is None:
        pytest.skip("the haproxy binary is not installed (apt-get install haproxy; scripts/test.sh tries to)")
    stub = ThreadingHTTPServer(("127.0.0.1", 0), _SlowHealth)
    stub.daemon_threads = False  # server_close() joins the check in flight
    threading.Thread(target=stub.serve_forever, daemon=True).start()
    port = free_port()
    cfg = tmp_path / "haproxy.cfg"
    cfg.write_text(haproxy.config([("a", f"127.0.0.1:{stub.server_port}")], f"127.0.0.1:{port}"))
    proc = subprocess.Popen([HAPROXY, "-W", "-db", "-q", "-f", str(cfg)])
    try:
        _until("three health checks", lambda: len(_SlowHealth.checks) >= 3, timeout=WAIT_S)  # two answered late
        r = httpx.get(f"http://127.0.0.1:{port}/api/sessions/a.{'x' * 22}", timeout=10)
        assert r.status_code == 200, r.text
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        stub.shutdown()
        stub.server_close()
